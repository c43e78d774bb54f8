"""Is ``fit: fast`` a faithful stand-in for ``fit: paper``? A verdict from paired traces.

For every (surface, horizon) that has gpal traces in both fit modes, every metric of
:data:`METRICS` is computed per trial (:func:`gpal.metrics.trial_metrics`) over the
seeds both modes ran, and the fast mode's median is compared with the paper mode's
interquartile range [Q1, Q3] (numpy's linear quantiles, bounds inclusive). The fast
mode passes a comparison when its median lies inside. ``converged`` is the 0/1
indicator, so its comparison is the same rule applied to the convergence rate (the
rates are reported too). Metrics defined only for converged trials use the converged
trials of each mode; a comparison with fewer than two paper values is reported as
"n/a" and does not count, but a fast mode with no value where paper has some fails.

The verdict line says whether fast may become the default: yes only if no comparison
failed and at least one comparison could be made. A path-agreement table explains the
result: for each seed, the sample at which the fast path first leaves the paper path.

Traces are found by path: ``{traces_dir}/fit={mode}/surface={s}/strategy=gpal/
horizon={h}/seed={n}.parquet``. Usage::

    python -m gpal.benchmarks.validate --traces-dir results/validation \\
        --out-dir results/benchmarks [--surfaces-dir data/surfaces | --raw-dir DIR]
    python -m gpal.benchmarks.validate --traces FILE... --surfaces FILE... \\
        --min-settled 10 --out-dir results/benchmarks       (the Snakemake rule)
"""

from __future__ import annotations

import argparse
import os
import re
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow.parquet as pq

from gpal.metrics import MIN_SETTLED, SurfaceFacts, trial_metrics

MODES = ("paper", "fast")
#: The compared metrics: per-trial columns of trial_metrics, with a label for the report.
METRICS: dict[str, str] = {
    "samples_to_converge": "samples until convergence",
    "distance_to_converge": "distance until convergence",
    "rmse_at_converge": "RMSE upon convergence",
    "final_rmse": "final RMSE",
    "converged": "converged (0/1; median vs IQR of the indicator)",
}
TRACE_RE = re.compile(
    r"fit=(?P<mode>[^/]+)/surface=(?P<surface>[^/]+)/strategy=gpal/"
    r"horizon=(?P<horizon>[^/]+)/seed=(?P<seed>\d+)\.parquet$"
)
FactsLookup = Callable[[str], SurfaceFacts]


def index_traces(paths: Sequence[Path]) -> pd.DataFrame:
    """The keys of every path that follows the trace pattern (others are ignored)."""
    rows = []
    for path in sorted(Path(p) for p in paths):
        match = TRACE_RE.search(path.as_posix())
        if match and match["mode"] in MODES:
            rows.append({**match.groupdict(), "seed": int(match["seed"]), "path": path})
    return pd.DataFrame(rows, columns=["mode", "surface", "horizon", "seed", "path"])


def find_traces(traces_dir: Path) -> pd.DataFrame:
    """Every trace under ``traces_dir`` that follows the path pattern, with its keys."""
    return index_traces(list(Path(traces_dir).glob("fit=*/surface=*/strategy=gpal/*/*.parquet")))


def paired(index: pd.DataFrame) -> pd.DataFrame:
    """Only the (surface, horizon, seed) trials present in both modes: a paired design."""
    counts = index.groupby(["surface", "horizon", "seed"])["mode"].nunique()
    both = counts[counts == len(MODES)].index
    keyed = index.set_index(["surface", "horizon", "seed"])
    return keyed.loc[keyed.index.isin(both)].reset_index()


def facts_from_files(
    surface_files: Sequence[Path] = (),
    surfaces_dir: Path | None = None,
    raw_dir: Path | None = None,
) -> FactsLookup:
    """Surface facts from gridded surface files (listed, or ``{surfaces_dir}/{name}.parquet``),
    else built from the catalog (lunar surfaces need ``raw_dir``)."""
    from gpal.database import surface_facts
    from gpal.storage import read_surface
    from gpal.surfaces import CATALOG, build_surface, find_raw_files

    listed = {read_surface(Path(p)).name: Path(p) for p in surface_files}
    cache: dict[str, SurfaceFacts] = {}

    def lookup(name: str) -> SurfaceFacts:
        if name not in cache:
            if name in listed:
                surface = read_surface(listed[name])
            elif surfaces_dir is not None:
                surface = read_surface(Path(surfaces_dir) / f"{name}.parquet")
            else:
                spec = CATALOG[name]
                lunar = spec.kind == "lunar" and raw_dir is not None
                raw = find_raw_files(Path(raw_dir), spec) if lunar else None  # type: ignore[arg-type]
                surface = build_surface(spec, raw)
            cache[name] = surface_facts(surface)
        return cache[name]

    return lookup


def metrics_of(
    index: pd.DataFrame, facts: FactsLookup, min_settled: int = MIN_SETTLED
) -> pd.DataFrame:
    """One row per trace: its mode and keys plus the compared metrics."""
    from gpal.storage import read_trace

    rows = []
    for entry in index.itertuples(index=False):
        trace = read_trace(entry.path)
        result = trial_metrics(trace, facts(entry.surface), min_settled)
        row = {"mode": entry.mode, "surface": entry.surface, "horizon": entry.horizon}
        row["seed"] = entry.seed
        row.update({name: result[name] for name in METRICS})
        row["converged"] = float(bool(result["converged"]))
        rows.append(row)
    frame = pd.DataFrame(rows, columns=["mode", "surface", "horizon", "seed", *METRICS])
    return frame.astype({name: float for name in METRICS})


def first_divergence(paper: np.ndarray, fast: np.ndarray) -> float:
    """The 1-based sample at which the fast path first visits another cell than the paper
    path, or NaN when the paths are identical."""
    common = min(len(paper), len(fast))
    differ = np.flatnonzero(paper[:common] != fast[:common])
    if differ.size:
        return float(differ[0] + 1)
    return float("nan") if len(paper) == len(fast) else float(common + 1)


def path_agreement(index: pd.DataFrame) -> pd.DataFrame:
    """Per paired trial: its length and the sample at which the two paths part (NaN: never).

    This explains the verdict: the modes share every fit up to ``dense_until``, so their
    paths agree there, and part soon after the first step the fast mode does not refit."""
    rows = []
    for (surface, horizon, seed), group in paired(index).groupby(["surface", "horizon", "seed"]):
        cells = {
            entry.mode: pq.read_table(entry.path, columns=["cell"])["cell"].to_numpy()
            for entry in group.itertuples(index=False)
        }
        rows.append(
            {
                "surface": surface,
                "horizon": horizon,
                "seed": seed,
                "samples": len(cells["paper"]),
                "parts_at": first_divergence(cells["paper"], cells["fast"]),
            }
        )
    return pd.DataFrame(rows, columns=["surface", "horizon", "seed", "samples", "parts_at"])


def agreement_lines(paths: pd.DataFrame) -> list[str]:
    """The path-agreement table of the report, one row per (surface, horizon)."""
    out = [
        "",
        "Path agreement (same seed in both modes): trials whose fast path is the paper path",
        "throughout, and the sample at which the others part (median, range):",
        "",
        "| surface | horizon | trials | identical paths | parts at, median | parts at, range "
        "| samples per trial |",
        "|---|---|---|---|---|---|---|",
    ]
    for (surface, horizon), group in paths.groupby(["surface", "horizon"], sort=True):
        parted = group["parts_at"].dropna()
        if parted.empty:
            median, spread = "—", "—"
        else:
            median, spread = f"{parted.median():.0f}", f"{parted.min():.0f}-{parted.max():.0f}"
        out.append(
            f"| {surface} | {horizon} | {len(group)} | {group['parts_at'].isna().sum()} "
            f"| {median} | {spread} | {group['samples'].max()} |"
        )
    return out


@dataclass(frozen=True)
class Comparison:
    """One (surface, horizon, metric) comparison of the fast median with the paper IQR."""

    surface: str
    horizon: str
    metric: str
    seeds: int
    paper_n: int
    fast_n: int
    paper_q1: float
    paper_median: float
    paper_q3: float
    fast_median: float
    paired_median_difference: float  # median over seeds of fast - paper (both defined)
    paired_p: float  # two-sided sign-flip test of the mean paired difference
    status: str  # inside | outside | fast has no value | n/a

    @property
    def counts(self) -> bool:
        return self.status != "n/a"

    @property
    def passed(self) -> bool:
        return self.status == "inside"


def sign_flip_p(diffs: np.ndarray, draws: int = 20000) -> float:
    """Two-sided p-value that the mean paired difference is 0 (random sign flips).

    Exact over all 2^k sign patterns for k <= 16 pairs, else ``draws`` seeded draws.
    """
    diffs = np.asarray(diffs, dtype=np.float64)
    observed = abs(diffs.mean())
    if diffs.size <= 16:
        patterns = (np.arange(2**diffs.size)[:, None] >> np.arange(diffs.size)) & 1
        signs = 1.0 - 2.0 * patterns
    else:
        signs = np.random.default_rng(0).choice([-1.0, 1.0], size=(draws, diffs.size))
    means = np.abs(signs @ diffs) / diffs.size
    return float(np.mean(means >= observed - 1e-12 * max(1.0, observed)))


def holm(p_values: Sequence[float]) -> list[float]:
    """Holm step-down adjustment (family-wise error), NaN kept as NaN."""
    p = np.asarray(p_values, dtype=np.float64)
    adjusted = np.full(p.shape, np.nan)
    finite = np.flatnonzero(np.isfinite(p))
    order = finite[np.argsort(p[finite])]
    running = 0.0
    for rank, i in enumerate(order):
        running = max(running, min(1.0, (len(order) - rank) * p[i]))
        adjusted[i] = running
    return adjusted.tolist()


@dataclass(frozen=True)
class RuleOutcome:
    """The acceptance rule on one metric: candidate median against the reference IQR."""

    reference_n: int
    candidate_n: int
    q1: float
    median: float
    q3: float
    candidate_median: float
    status: str  # inside | outside | fast has no value | n/a


def iqr_rule(reference: np.ndarray, candidate: np.ndarray) -> RuleOutcome:
    """Is the candidate's median inside the reference's [Q1, Q3]? NaN values are dropped.

    Fewer than two reference values: "n/a" (does not count); no candidate value where
    the reference has some: a failure ("fast has no value")."""
    nan = float("nan")
    reference = reference[np.isfinite(reference)]
    candidate = candidate[np.isfinite(candidate)]
    q1, med, q3 = np.quantile(reference, [0.25, 0.5, 0.75]) if reference.size else (nan,) * 3
    candidate_median = float(np.median(candidate)) if candidate.size else nan
    if reference.size < 2:
        status = "n/a"
    elif not candidate.size:
        status = "fast has no value"
    else:
        status = "inside" if q1 <= candidate_median <= q3 else "outside"
    return RuleOutcome(
        int(reference.size), int(candidate.size), float(q1), float(med), float(q3),
        candidate_median, status,
    )  # fmt: skip


def compare_one(
    surface: str, horizon: str, metric: str, paper: np.ndarray, fast: np.ndarray, seeds: int
) -> Comparison:
    """Fast median vs paper IQR for one metric (NaN values, i.e. unconverged, dropped).

    ``paper`` and ``fast`` are ordered by seed; when they have the same length their
    seed-by-seed differences give the paired median difference (a bias indicator).
    """
    nan = float("nan")
    both = np.isfinite(paper) & np.isfinite(fast) if paper.shape == fast.shape else None
    diffs = fast[both] - paper[both] if both is not None else np.empty(0)
    paired = float(np.median(diffs)) if diffs.size else nan
    p_value = sign_flip_p(diffs) if diffs.size else nan
    rule = iqr_rule(paper, fast)
    return Comparison(
        surface, horizon, metric, seeds, rule.reference_n, rule.candidate_n, rule.q1,
        rule.median, rule.q3, rule.candidate_median, paired, p_value, rule.status,
    )  # fmt: skip


def compare(metrics: pd.DataFrame) -> list[Comparison]:
    """Every (surface, horizon, metric) comparison, in a stable order."""
    out = []
    for (surface, horizon), group in metrics.groupby(["surface", "horizon"], sort=True):
        by_mode = {mode: group[group["mode"] == mode].sort_values("seed") for mode in MODES}
        seeds = int(by_mode["paper"]["seed"].nunique())
        for metric in METRICS:
            out.append(
                compare_one(
                    str(surface),
                    str(horizon),
                    metric,
                    by_mode["paper"][metric].to_numpy(),
                    by_mode["fast"][metric].to_numpy(),
                    seeds,
                )
            )
    return out


#: Seeds per half the self-check needs: with fewer, an IQR says little.
MIN_HALF = 3
#: False alarms named in the self-check table (all are in its CSV).
SHOWN = 4


def self_check(metrics: pd.DataFrame) -> pd.DataFrame:
    """The acceptance rule applied to each mode against itself.

    For every (mode, surface, horizon, metric): the median over the first half of the
    seeds (sorted; with an odd count the last seed is left out) against the IQR of the
    second half, over the paired trials the verdict uses: the design of the verdict with
    the same method on both sides. Every "outside" is therefore a false alarm, and their
    share calibrates the verdict: a rule that rejects a mode against itself at this seed
    count cannot tell fast from paper. Groups with fewer than :data:`MIN_HALF` seeds per
    half are left out. This does not enter the verdict.
    """
    rows = []
    for (mode, surface, horizon), group in metrics.groupby(["mode", "surface", "horizon"]):
        seeds = np.sort(group["seed"].unique())
        half = len(seeds) // 2
        if half < MIN_HALF:
            continue
        first = group[group["seed"].isin(seeds[:half])]
        second = group[group["seed"].isin(seeds[half : 2 * half])]
        for metric in METRICS:
            outcome = iqr_rule(second[metric].to_numpy(), first[metric].to_numpy())
            rows.append(
                {
                    "mode": mode,
                    "surface": surface,
                    "horizon": horizon,
                    "metric": metric,
                    "candidate_seeds": f"{seeds[0]}-{seeds[half - 1]}",
                    "reference_seeds": f"{seeds[half]}-{seeds[2 * half - 1]}",
                    **outcome.__dict__,
                }
            )
    columns = ["mode", "surface", "horizon", "metric", "candidate_seeds", "reference_seeds"]
    return pd.DataFrame(rows, columns=[*columns, *RuleOutcome.__dataclass_fields__])


def self_check_lines(check: pd.DataFrame) -> list[str]:
    """The self-check section of the report: false alarms per mode, and which."""
    if check.empty:
        return ["", f"Self-check of the rule: needs at least {2 * MIN_HALF} seeds per mode."]
    out = [
        "",
        "Self-check of the rule (each mode against itself: median of the first half of the",
        "seeds against the IQR of the second half; the same method on both sides, so every",
        "'outside' is a false alarm of the rule at this seed count):",
        "",
        "| mode | candidate seeds | reference seeds | comparisons | outside | which (first "
        f"{SHOWN}; all in fast_vs_paper_self_check.csv) |",
        "|---|---|---|---|---|---|",
    ]
    for mode in [m for m in MODES if m in set(check["mode"])]:
        group = check[check["mode"] == mode]
        counted = group[group["status"] != "n/a"]
        failed = counted[counted["status"] != "inside"]
        names = [f"{r.surface}/h={r.horizon}/{r.metric}" for r in failed.itertuples()]
        which = ", ".join(names[:SHOWN]) + (
            f" and {len(names) - SHOWN} more" * (len(names) > SHOWN)
        )
        out.append(
            f"| {mode} | {group['candidate_seeds'].iloc[0]} | {group['reference_seeds'].iloc[0]} "
            f"| {len(counted)} | {len(failed)} | {which or '—'} |"
        )
    return out


def verdict(comparisons: Sequence[Comparison]) -> tuple[bool, str]:
    """Whether fast may become the default, with the one-line reason."""
    counted = [c for c in comparisons if c.counts]
    failed = [c for c in counted if not c.passed]
    if not counted:
        return False, "VERDICT: no comparison possible (no paired traces with values): keep paper"
    if failed:
        names = ", ".join(f"{c.surface}/h={c.horizon}/{c.metric}" for c in failed)
        return False, (
            f"VERDICT: fast may NOT become the default: {len(failed)} of {len(counted)} "
            f"medians lie outside the paper IQR ({names})"
        )
    return True, (
        f"VERDICT: fast may become the default: all {len(counted)} fast medians lie inside "
        "the paper interquartile range"
    )


def comparison_table(comparisons: Sequence[Comparison]) -> pd.DataFrame:
    frame = pd.DataFrame([c.__dict__ for c in comparisons])
    if frame.empty:
        return pd.DataFrame(columns=[*Comparison.__dataclass_fields__, "passed"])
    frame["passed"] = [c.passed if c.counts else None for c in comparisons]
    frame["paired_p_holm"] = holm([c.paired_p for c in comparisons])
    return frame


def _fmt(value: float) -> str:
    return "—" if not np.isfinite(value) else f"{value:.4g}"


def paired_summary(comparisons: Sequence[Comparison]) -> str:
    """One sentence on the paired tests: is any fast - paper difference significant?"""
    adjusted = holm([c.paired_p for c in comparisons])
    tested = [(p, c) for p, c in zip(adjusted, comparisons, strict=True) if np.isfinite(p)]
    if not tested:
        return "Paired sign-flip tests: no paired values."
    p_min, worst = min(tested, key=lambda t: t[0])
    significant = sum(p < 0.05 for p, _ in tested)
    return (
        f"Paired sign-flip tests of fast - paper (Holm-adjusted over {len(tested)}): "
        f"{significant} significant at 5 %; smallest adjusted p = {p_min:.3g} "
        f"({worst.surface}/h={worst.horizon}/{worst.metric})."
    )


def markdown(
    comparisons: Sequence[Comparison],
    metrics: pd.DataFrame,
    line: str,
    paths: pd.DataFrame | None = None,
    check: pd.DataFrame | None = None,
) -> str:
    """The report: one table row per comparison, convergence rates, path agreement,
    the rule's self-check, then the verdict."""
    out = [
        "# fast vs paper fit mode",
        "",
        "Fast median against the paper interquartile range [Q1, Q3] over the seeds both",
        "modes ran (gpal strategy). Metrics after convergence use converged trials only.",
        "Seeds are paired (same start cell and noise in both modes); the paired median",
        "difference and a sign-flip test are a bias indicator and do not enter the verdict.",
        "Note: once a fast path leaves the paper path its metrics are a fresh draw, and the",
        "median of a few seeds falls outside another few seeds' IQR often even for the",
        "same method; read an 'outside' together with the paired test.",
        "",
        "| surface | horizon | metric | seeds | n paper | n fast | paper Q1 | paper median "
        "| paper Q3 | fast median | paired median fast - paper | paired p | result |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for c in comparisons:
        out.append(
            f"| {c.surface} | {c.horizon} | {METRICS[c.metric]} | {c.seeds} | {c.paper_n} "
            f"| {c.fast_n} | {_fmt(c.paper_q1)} | {_fmt(c.paper_median)} | {_fmt(c.paper_q3)} "
            f"| {_fmt(c.fast_median)} | {_fmt(c.paired_median_difference)} "
            f"| {_fmt(c.paired_p)} | {c.status} |"
        )
    if not metrics.empty:
        rates = metrics.groupby(["surface", "horizon", "mode"])["converged"].mean().unstack()
        out += [
            "",
            "Convergence rate:",
            "",
            "| surface | horizon | paper | fast |",
            "|---|---|---|---|",
        ]
        for (surface, horizon), row in rates.iterrows():
            out.append(
                f"| {surface} | {horizon} | {row.get('paper', np.nan):.2f} "
                f"| {row.get('fast', np.nan):.2f} |"
            )
    if paths is not None and not paths.empty:
        out += agreement_lines(paths)
    if check is not None:
        out += self_check_lines(check)
    out += ["", paired_summary(comparisons), "", line, ""]
    return "\n".join(out)


def run(
    index: pd.DataFrame, out_dir: Path, facts: FactsLookup, min_settled: int = MIN_SETTLED
) -> tuple[bool, list[Comparison]]:
    """Compare the indexed traces, write ``fast_vs_paper.md``, ``.csv`` and the self-check
    ``fast_vs_paper_self_check.csv``; return the verdict."""
    metrics = metrics_of(paired(index), facts, min_settled)
    comparisons = compare(metrics)
    ok, line = verdict(comparisons)
    check = self_check(metrics)
    out_dir.mkdir(parents=True, exist_ok=True)
    comparison_table(comparisons).to_csv(out_dir / "fast_vs_paper.csv", index=False)
    check.to_csv(out_dir / "fast_vs_paper_self_check.csv", index=False)
    paths = path_agreement(index)
    report = markdown(comparisons, metrics, line, paths, check)
    (out_dir / "fast_vs_paper.md").write_text(report)
    return ok, comparisons


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    source = parser.add_mutually_exclusive_group(required=True)
    source.add_argument("--traces-dir", type=Path, help="folder holding fit={mode}/... traces")
    source.add_argument("--traces", type=Path, nargs="+", help="the trace files themselves")
    parser.add_argument("--out-dir", required=True, type=Path)
    parser.add_argument("--surfaces", type=Path, nargs="*", default=[], help="surface files")
    parser.add_argument("--surfaces-dir", type=Path, help="folder of {surface}.parquet files")
    parser.add_argument(
        "--raw-dir",
        type=Path,
        default=os.environ.get("GPAL_RAW_MIRROR"),
        help="raw LAMP/DEM folder, for lunar surfaces given by no surface file",
    )
    parser.add_argument("--min-settled", type=int, default=MIN_SETTLED)
    return parser


def main(argv: Sequence[str] | None = None) -> None:
    parser = _parser()
    args = parser.parse_args(argv)
    if args.traces_dir is not None and not args.traces_dir.is_dir():
        parser.exit(2, f"validate: error: --traces-dir {args.traces_dir} is not a folder\n")
    missing = [str(p) for p in args.traces or [] if not p.exists()]
    if missing:
        parser.exit(2, f"validate: error: trace(s) missing: {', '.join(missing[:3])}\n")
    index = find_traces(args.traces_dir) if args.traces_dir else index_traces(args.traces)
    facts = facts_from_files(args.surfaces, args.surfaces_dir, args.raw_dir)
    _, comparisons = run(index, args.out_dir, facts, args.min_settled)
    print(verdict(comparisons)[1], file=sys.stderr)


if __name__ == "__main__":
    main()
