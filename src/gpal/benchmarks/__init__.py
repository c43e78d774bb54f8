"""Benchmarks of the pipeline, each a ``gpal bench`` subcommand: speed (``gpal bench
speed``: :mod:`speed_run` runs the trials, :mod:`speed_analysis` makes the numbers,
:mod:`speed_report` the Markdown), the full grid's wall time (``gpal bench grid``),
the fast fit's closed-form gradient against autograd (``gpal bench gradient``), the
time Snakemake takes to plan a run of N trials (``gpal bench dag``, the trial cap) and
the CPU of one animation (``gpal bench animation``). Whether fast may stand in for paper
(``gpal bench compare-fit-modes``) is :mod:`gpal.validation`.

They write Markdown + machine-readable files into ``results/benchmarks``. They measure;
they never invent a number they did not measure.
"""
