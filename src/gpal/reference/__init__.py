"""The authors' public scripts run beside gpal as a reference implementation.

The scripts (``xfyna/Action_Cost_AL`` and ``xfyna/AL-BNN-GP``, pinned commits) are
obtained and checksummed like raw data, never copied into gpal. :mod:`.scripts` says
what each script runs and how its variables name the policies; :mod:`.harness` runs
one verified script, byte-identical, in a working folder of its own (seeded, plotting
off, stall guard, every fitted model observed); :mod:`.reader` turns what the run left
into gpal traces marked ``implementation = authors``; :mod:`.standin` makes the DEM the
lunar scripts open, whose content is not public (docs/reference.md).
"""
