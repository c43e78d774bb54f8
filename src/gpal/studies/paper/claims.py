"""The seed paper's claims as data: each with the paper's own wording, its quoted value
and the rule of :mod:`gpal.studies.verdicts` (or one below) that tests it on our trials.

These wordings and quoted values are the only things of the reproduction report typed
by hand; the configurations name the paper's strategy and horizon grid (science-blind
strategies at their sample spacings, GPAL at its NN, local and global horizons).
"""

from __future__ import annotations

import numpy as np

from gpal.reference.choices import NOISELESS_THINNED_SPIRAL, SCRIPTS_LOCAL
from gpal.strategies import declared_configs
from gpal.studies.causes import Statistic, of_summaries
from gpal.studies.verdicts import (
    Check,
    Claim,
    Config,
    NoStatistic,
    Outcome,
    Results,
    describe,
    in_range,
    lowest,
    only,
    range_verdict,
    rates,
    ratio_range,
    share_verdict,
)

BLIND: tuple[Config, ...] = declared_configs("spiral", "boustrophedon")
GPAL: tuple[Config, ...] = declared_configs("gpal")
EVERYONE: tuple[Config, ...] = (*BLIND, *GPAL)
NN, LOCAL, GLOBAL = GPAL


def noise_penalty(lo: float, hi: float) -> Check:
    """Median converged RMSE, noisy minus noiseless parabola, per GPAL horizon."""
    column = "rmse_at_converge"

    def check(r: Results) -> Outcome:
        deltas = np.asarray(
            [r.median("parabola_noisy", c, column) - r.median("parabola", c, column) for c in GPAL]
        )
        deltas = deltas[np.isfinite(deltas)]
        return Outcome(describe(deltas), range_verdict(deltas, lo, hi), "per GPAL horizon, medians")

    def statistic(r: Results) -> Statistic | NoStatistic:
        pairs = [
            (r.values("parabola_noisy", c, column), r.values("parabola", c, column)) for c in GPAL
        ]
        pairs = [(noisy, clean) for noisy, clean in pairs if noisy.size and clean.size]
        if not pairs:
            return "no GPAL horizon converged on both parabolas"
        what = "median over GPAL horizons of the noisy minus the noiseless median RMSE"
        samples = tuple(sample for pair in pairs for sample in pair)
        return Statistic(what, samples, of_summaries(median_of_pair_differences, "median"), lo, hi)

    return Check(check, statistic)


def median_of_pair_differences(summaries: list[np.ndarray]) -> np.ndarray:
    """The median of summaries[0] - summaries[1], summaries[2] - summaries[3], ..."""
    return np.median(np.stack(summaries[0::2]) - np.stack(summaries[1::2]), axis=0)


def identical_blind(surface: str) -> Check:
    """Science-blind trials of one configuration give the same metrics for every seed."""

    def check(r: Results) -> Outcome:
        hits = []
        for c in r.present(surface, BLIND):
            rows = r.rows(surface, c)
            hits.append(rows[["final_rmse", "distance_total"]].nunique().max() == 1)
        return Outcome(
            f"{sum(hits)} of {len(hits)} configurations identical across seeds",
            share_verdict(hits),
            "a fixed path on a noiseless surface gives the same data for every seed",
        )

    return Check(check)


TREND_COLUMNS = ("samples_to_converge", "distance_to_converge", "rmse_at_converge")


def horizon_trend() -> Check:
    """Per surface: GPAL NN beats local, and local beats global, in median samples,
    distance and RMSE until convergence."""

    def check(r: Results) -> Outcome:
        hits, notes = [], []
        for surface in sorted(r.trials.surface.unique()):
            for column in TREND_COLUMNS:
                med = [r.median(surface, c, column) for c in GPAL]
                if all(np.isfinite(med)):
                    hits.append(med[0] <= med[1] <= med[2])
                    if not hits[-1]:
                        notes.append(f"{surface}/{column.split('_')[0]}")
        ours = f"NN <= local <= global in {sum(hits)} of {len(hits)} (surface, metric) pairs"
        return Outcome(ours, share_verdict(hits), "fails: " + ", ".join(notes) if notes else "")

    def statistic(r: Results) -> Statistic | NoStatistic:
        samples = []
        for surface in sorted(r.trials.surface.unique()):
            for column in TREND_COLUMNS:
                triple = [r.values(surface, c, column) for c in GPAL]
                if all(v.size for v in triple):
                    samples += triple
        if not samples:
            return "no surface where every GPAL horizon converged"
        what = "share of (surface, metric) pairs with NN <= local <= global"
        return Statistic(what, tuple(samples), of_summaries(ordered_share, "median"), 1.0, 1.0)

    return Check(check, statistic)


def ordered_share(summaries: list[np.ndarray]) -> np.ndarray:
    """The share of consecutive triples (a, b, c) of summaries with a <= b <= c."""
    a, b, c = (np.stack(summaries[k::3]) for k in range(3))
    return np.mean((a <= b) & (b <= c), axis=0)


def gpal_vs_blind() -> Check:
    """GPAL configurations converge and find the minimum more often than science-blind."""

    def check(r: Results) -> Outcome:
        t = r.trials
        gp = t[t.strategy == "gpal"]
        blind = t[t.strategy.isin({"spiral", "boustrophedon"})]
        conv = (gp.converged.mean(), blind.converged.mean())
        found = (gp.found_minimum.mean(), blind.found_minimum.mean())
        hits = [conv[0] > conv[1], found[0] > found[1]]
        ours = (
            f"convergence GPAL {100 * conv[0]:.0f}% vs blind {100 * conv[1]:.0f}%; "
            f"minimum found GPAL {100 * found[0]:.0f}% vs blind {100 * found[1]:.0f}%"
        )
        return Outcome(ours, share_verdict(hits), "over all surfaces")

    return Check(check)


SAMPLES, DISTANCE, RMSE = "samples_to_converge", "distance_to_converge", "rmse_at_converge"
C_SAMPLES, C_DISTANCE, C_RMSE = "compat_samples", "compat_distance", "compat_rmse"

CLAIMS: tuple[Claim, ...] = (
    # noiseless parabola
    Claim("parabola", "All exploration strategies are able to converge.", "100 % of trials",
          rates("parabola", (*BLIND, *GPAL), 1.0)),
    Claim("parabola", "The local GPAL strategy needs between 54 – 107 samples to learn the surface "
          "well (12% - 24%).", "54-107 samples", in_range("parabola", LOCAL, SAMPLES, 54, 107,
                                                           compat=C_SAMPLES)),
    Claim("parabola", "The GPAL local strategy travels less distance (1 – 1.95 km) than any other "
          "strategy", "1-1.95 km", in_range("parabola", LOCAL, DISTANCE, 1.0, 1.95,
                                           compat=C_DISTANCE, unit=" km")),
    Claim("parabola", "... travels less distance ... than any other strategy", "lowest distance",
          lowest("parabola", LOCAL, DISTANCE, (*BLIND, *GPAL), compat=C_DISTANCE)),
    Claim("parabola", "The GPAL local strategy consistently converges to less RMS error (0.011 – "
          "0.024)", "0.011-0.024", in_range("parabola", LOCAL, RMSE, 0.011, 0.024, compat=C_RMSE),
          choice=SCRIPTS_LOCAL),
    Claim("parabola", "... converges to less RMS error ... than any other strategy", "lowest RMSE",
          lowest("parabola", LOCAL, RMSE, (*BLIND, *GPAL), compat=C_RMSE)),
    Claim("parabola", "All strategies can precisely locate the global minimum.", "100 % of trials",
          rates("parabola", (*BLIND, *GPAL), 1.0, column="found_minimum")),
    Claim("parabola", "The spiral and Boustrephedon strategies result in identical models (no "
          "variance in box-whisker plots)", "identical across trials", identical_blind("parabola")),
    # noisy parabola
    Claim("parabola_noisy", "the GPAL strategies converge at significantly less samples than the "
          "naïve spiral and Boustrephedon 1Δx strategy", "GPAL < 1 dx",
          lowest("parabola_noisy", LOCAL, SAMPLES, (("spiral", "1"), ("boustrophedon", "1")),
                 compat=C_SAMPLES)),
    Claim("parabola_noisy", "but at a similar number of samples than the 2Δx strategies",
          "similar (read as 75-125 %)",
          ratio_range("parabola_noisy", LOCAL, (("spiral", "2"), ("boustrophedon", "2")), SAMPLES,
                      75, 125), choice=NOISELESS_THINNED_SPIRAL),
    Claim("parabola_noisy", "the increase in error from the noiseless to noisy converged RMS error "
          "only raised 0.04", "+0.04 (read as 0.02-0.06)", noise_penalty(0.02, 0.06)),
    Claim("parabola_noisy", "All strategies can precisely locate the global minimum.",
          "100 % of trials", rates("parabola_noisy", (*BLIND, *GPAL), 1.0, column="found_minimum")),
    # noiseless Townsend
    Claim("townsend", "Only the GPAL local exploration strategy converged in 100% of the trials.",
          "local 100 %, others < 100 %", only("townsend", (LOCAL,), EVERYONE)),
    Claim("townsend", "The global GPAL exploration strategy never converged.", "0 %",
          rates("townsend", (GLOBAL,), 0.0)),
    Claim("townsend", "Spiral and Boustrephedon converge in the 2Δx trial", "2 dx converge",
          rates("townsend", (("spiral", "2"), ("boustrophedon", "2")), 1.0)),
    Claim("townsend", "... converge in the 2Δx trial (the other science-blind horizons do not)",
          "others 0 %", rates("townsend", [c for c in BLIND if c[1] != "2"], 0.0)),
    Claim("townsend", "GPAL local strategy converged after sampling 11 – 26% of the total samples",
          "11-26 %", in_range("townsend", LOCAL, "fraction_to_converge", 11, 26, scale=100,
                              unit="%")),
    Claim("townsend", "The GPAL local strategy only needed 21 – 51 % of the distance of the Spiral "
          "or Boustrephedon strategy.", "21-51 %",
          ratio_range("townsend", LOCAL, BLIND, DISTANCE, 21, 51)),
    Claim("townsend", "The converged RMS error of the local GPAL strategy is 25 – 136% more error "
          "than the Spiral and Boustrephedon strategies", "+25-136 %",
          ratio_range("townsend", LOCAL, BLIND, RMSE, 25, 136, minus_one=True)),
    # noisy Townsend
    Claim("townsend_noisy", "the GPAL local strategy consistently converges 100% of the time",
          "100 %", rates("townsend_noisy", (LOCAL,), 1.0)),
    Claim("townsend_noisy", "Only the local GPAL strategy can precisely locate the global minimum.",
          "only local",
          only("townsend_noisy", (LOCAL,), EVERYONE, column="found_minimum", full=False)),
    # lunar 3 km
    Claim("lunar_3km", "the NN strategy requires 35 – 66 samples (20% - 39%) to converge",
          "35-66 samples", in_range("lunar_3km", NN, SAMPLES, 35, 66, compat=C_SAMPLES)),
    Claim("lunar_3km", "The local strategy needs 52 – 76 samples (31% - 45%)", "52-76 samples",
          in_range("lunar_3km", LOCAL, SAMPLES, 52, 76, compat=C_SAMPLES)),
    Claim("lunar_3km", "The global strategy requires 48 – 70 samples (28% - 41%) to converge.",
          "48-70 samples", in_range("lunar_3km", GLOBAL, SAMPLES, 48, 70, compat=C_SAMPLES)),
    Claim("lunar_3km", "the NN horizon performed significantly better than the local strategy, "
          "reducing the distance necessary by (17% - 54%)", "17-54 % less",
          ratio_range("lunar_3km", NN, (LOCAL,), DISTANCE, -54, -17, minus_one=True)),
    Claim("lunar_3km", "the only science-blind method to converge is the spiral method for fine "
          "resolution maps (1Δx and 2Δx)", "spiral 1, 2 dx only",
          only("lunar_3km", (("spiral", "1"), ("spiral", "2"), *GPAL), EVERYONE, full=False)),
    Claim("lunar_3km", "the GPAL strategies can consistently identify the global minimum location, "
          "whereas the science-blind strategies cannot.", "GPAL yes, blind no",
          only("lunar_3km", GPAL, EVERYONE, column="found_minimum")),
    Claim("lunar_3km", "The NN strategy converged to RMS error values lower than the local "
          "strategy.", "NN < local", lowest("lunar_3km", NN, RMSE, (LOCAL,), compat=C_RMSE)),
    # lunar 6 km
    Claim("lunar_6km", "All GPAL strategies guaranteed convergence.", "100 %",
          rates("lunar_6km", GPAL, 1.0)),
    Claim("lunar_6km", "The NN strategy outperformed the other strategies in sampling",
          "NN fewest samples", lowest("lunar_6km", NN, SAMPLES, (*BLIND, *GPAL), compat=C_SAMPLES)),
    Claim("lunar_6km", "The NN strategy outperformed the other strategies in ... distance",
          "NN shortest distance",
          lowest("lunar_6km", NN, DISTANCE, (*BLIND, *GPAL), compat=C_DISTANCE)),
    Claim("lunar_6km", "The GPAL strategies needed less samples to converge than the naïve 1Δx "
          "strategies", "GPAL < 1 dx",
          lowest("lunar_6km", LOCAL, SAMPLES, (("spiral", "1"), ("boustrophedon", "1")))),
    Claim("lunar_6km", "The RMS error showed the NN strategy converged on the least amount of "
          "error", "NN lowest RMSE", lowest("lunar_6km", NN, RMSE, (*BLIND, *GPAL), compat=C_RMSE)),
    # conclusions
    Claim("all", "the smallest prediction and waypoint horizons yielded ... faster convergence, "
          "shorter traverse distances, and better model predictions.", "NN best, global worst",
          horizon_trend()),
    Claim("all", "the greedy GPAL exploration strategies offered more guarantees of RMS error "
          "convergence ... and consistent global minimum identification", "GPAL > blind",
          gpal_vs_blind()),
)  # fmt: skip


SURFACE_TITLES = {
    "parabola": "Noiseless parabola",
    "parabola_noisy": "Noisy parabola",
    "townsend": "Noiseless Townsend",
    "townsend_noisy": "Noisy Townsend",
    "lunar_3km": "Lunar crater, 3 km",
    "lunar_6km": "Lunar crater, 6 km",
    "all": "Conclusions (all surfaces)",
}
