"""gpal with the authors' scripts' choices: the claims the seed paper's scripts reproduce
and gpal does not, re-checked on gpal's trials with each documented departure
(docs/algorithm.md) switched to the scripts' side.

Each choice is attached to its claim in :mod:`gpal.studies.paper.claims`. It says which
departures it switches and how, from gpal's own trials and the trials of
``workflow/config_scripts_choices.yaml``: gpal run with the scripts' choices on the
noiseless parabola (their thinned spiral, D23; a fresh float32 fit at every sample,
D24). When the claim then holds, the miss is a demonstrated departure of gpal's, not a
defect.
"""

from __future__ import annotations

import pandas as pd

from gpal.studies.verdicts import Choice, Config, Results

LOCAL = ("gpal", "3")


def _replaced(results: Results, surface: str, config: Config, by: pd.DataFrame) -> Results | None:
    """``results`` with the trials of ``config`` on ``surface`` replaced by ``by`` (any
    surface and configuration, relabelled as these); None when ``by`` has no trial."""
    if by.empty:
        return None
    t = results.trials
    mine = (t.surface == surface) & (t.strategy == config[0]) & (t.horizon == config[1])
    stand_in = by.assign(surface=surface, strategy=config[0], horizon=config[1])
    return Results(pd.concat([t[~mine], stand_in], ignore_index=True), results.label)


def fresh_fits(gpal: Results, choices: Results) -> Results | None:
    """The scripts' fit, a fresh float32 fit at every sample: gpal's local trials in fit
    mode paper at precision float32, same seeds."""
    return _replaced(gpal, "parabola", LOCAL, choices.rows("parabola", LOCAL))


def noiseless_thinned_spiral(gpal: Results, choices: Results) -> Results | None:
    """D2 and D23: the scripts' noisy parabola learns the truth, so the noiseless
    parabola's trials stand in, and their spiral 2 dx keeps its rings 1 cell apart."""
    twin = gpal.with_twin("parabola_noisy", "parabola")
    thinned = choices.rows("parabola", ("spiral_thinned", "2"))
    return _replaced(twin, "parabola_noisy", ("spiral", "2"), thinned)


#: The scripts fit afresh at every sample, in float32 (D24).
FRESH_FITS = Choice(
    "a fresh float32 fit at every sample (fit mode paper, precision float32; D24)", fresh_fits
)
#: D2 and D23 on the noisy parabola.
NOISELESS_THINNED_SPIRAL = Choice(
    "D2 + D23 (the noiseless parabola's trials, the scripts' thinned spiral 2 dx)",
    noiseless_thinned_spiral,
)
