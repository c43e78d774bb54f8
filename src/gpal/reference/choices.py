"""gpal with the authors' scripts' choices: the claims the seed paper's scripts reproduce
and gpal does not, re-checked on gpal's trials with each documented departure
(docs/algorithm.md) switched to the scripts' side.

Each choice is attached to its claim in :mod:`gpal.studies.paper.claims`. It says which
departures it switches and how, from gpal's own trials and the trials of
``workflow/config_scripts_choices.yaml``: gpal run with the scripts' choices on the
noiseless parabola (their thinned spiral, D23; their local's disk and step, D7; a fresh
float32 fit at every sample, D24). When the claim then holds, the miss is a demonstrated
departure of gpal's, not a defect.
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


def scripts_local(gpal: Results, choices: Results) -> Results | None:
    """The scripts' GPAL local as their code runs it: their disk and step (``gpal_disk``
    3, D7) with a fresh float32 fit at every sample (fit mode paper, precision float32,
    D24), standing in for gpal's local trials, same seeds."""
    return _replaced(gpal, "parabola", LOCAL, choices.rows("parabola", ("gpal_disk", "3")))


def noiseless_thinned_spiral(gpal: Results, choices: Results) -> Results | None:
    """D2 and D23: the scripts' noisy parabola learns the truth, so the noiseless
    parabola's trials stand in, and their spiral 2 dx keeps its rings 1 cell apart."""
    twin = gpal.with_twin("parabola_noisy", "parabola")
    thinned = choices.rows("parabola", ("spiral_thinned", "2"))
    return _replaced(twin, "parabola_noisy", ("spiral", "2"), thinned)


#: The scripts' local: their disk and step (D7), a fresh float32 fit at every sample (D24).
SCRIPTS_LOCAL = Choice(
    "D7 + D24 (the scripts' local: variance in a 3 sqrt(3) dx disk, visited cells included, "
    "and their step, gpal_disk 3; a fresh float32 fit at every sample)",
    scripts_local,
)
#: D2 and D23 on the noisy parabola.
NOISELESS_THINNED_SPIRAL = Choice(
    "D2 + D23 (the noiseless parabola's trials, the scripts' thinned spiral 2 dx)",
    noiseless_thinned_spiral,
)
