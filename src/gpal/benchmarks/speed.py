"""How fast are the fit modes? Trial timings, time per step, and peak memory per job.

Every trial runs as its own ``gpal trial`` subprocess (one at a time, one BLAS thread,
exactly what a Snakemake job runs), so its wall time and peak resident memory are
those of a real job: the peak RSS comes from ``os.wait4``, i.e. the kernel's
``ru_maxrss`` of that one child. Measured:

(a) the parabola gpal horizon-3 trial in ``paper`` and ``fast`` mode, with the speed-up
    of the trial loop (sum of the trace's ``step_seconds``) and of the whole process;
(b) the full-grid wall time is *not* measured here: the pipeline measures it and can
    pass it in with ``--grid-seconds FILE`` (a JSON object with ``seconds`` or a bare
    number); without that file the report says "not measured";
(c) time per step against the number of samples for one long townsend gpal trial in
    fast mode: a table (per block of samples) and a PNG;
(d) peak RSS of every trial job above;
(e) an equivalence check of the fast mode's machinery: the same parabola trial in fast
    mode with ``dense_until`` beyond the budget, i.e. refitting at every sample like
    paper mode but through the closed-form gradient and the exact posterior update; its
    path must be the paper path and its RMSE curve the paper curve (to rounding);
(f) where the fast trial's process time goes outside its loop: the same trial once more
    under ``python -X importtime``, its import time summed per top-level package.

Writes ``speed.md`` and ``speed.json`` (and ``speed_townsend_steps.png``) into
``--out-dir``. Usage::

    python -m gpal.benchmarks.speed --out-dir results/benchmarks [--grid-seconds FILE]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from gpal.benchmarks.fit_traces import first_divergence

#: The speed targets of the project, checked and reported (never asserted).
TARGET_SPEEDUP = 20.0
TARGET_PAPER_S_PER_SAMPLE = 0.5
TARGET_TOWNSEND_SECONDS = 15.0
TARGET_PEAK_RSS_MB = 1024.0
BLOCK = 100  # samples per row of the time-per-step table
#: fast-mode settings that refit at every sample: ``dense_until`` beyond any budget
EVERY_STEP = {"fit": {"dense_until": 10**9}}
EVERY_STEP_LABEL = "fast, refit every step"


@dataclass(frozen=True)
class TrialRun:
    """One ``gpal trial`` subprocess: what ran, how long, how much memory."""

    surface: str
    strategy: str
    horizon: str
    seed: int
    fit: str
    samples: int
    refits: int
    wall_seconds: float
    trial_seconds: float  # sum of step_seconds: the trial loop alone
    fit_seconds: float  # sum of fit_seconds: GP updates (refits and exact appends)
    refit_seconds: float  # fit_seconds of the steps that refitted hyperparameters
    peak_rss_mb: float

    @property
    def seconds_per_sample(self) -> float:
        return self.trial_seconds / max(self.samples, 1)


@dataclass(frozen=True)
class TrialJob:
    """One benchmark trial: the ``gpal trial`` a Snakemake job runs (gpal strategy).

    ``settings`` go to ``--settings-json``; ``label`` names the fit in the report."""

    surface: str
    horizon: str
    fit: str
    seed: int = 0
    settings: dict | None = None
    label: str | None = None

    def command(self, out: Path, python_flags: Sequence[str] = ()) -> list[str]:
        """The command line, for this interpreter (``python_flags`` go before ``-m``)."""
        command = [
            sys.executable, *python_flags, "-m", "gpal.cli", "trial", "--surface", self.surface,
            "--strategy", "gpal", "--horizon", self.horizon, "--seed", str(self.seed),
            "--fit", self.fit, "--out", str(out),
        ]  # fmt: skip
        if self.settings:
            command += ["--settings-json", json.dumps(self.settings)]
        return command


def import_seconds(importtime_log: str) -> dict[str, float]:
    """Seconds spent importing each top-level package, from ``python -X importtime`` output
    (the self time of every module, summed by the first part of its dotted name)."""
    totals: dict[str, float] = {}
    for line in importtime_log.splitlines():
        if not line.startswith("import time:"):
            continue
        fields = line[len("import time:") :].split("|")
        if len(fields) != 3 or not fields[0].strip().isdigit():
            continue  # the header line
        package = fields[2].strip().split(".")[0]
        totals[package] = totals.get(package, 0.0) + int(fields[0]) / 1e6
    return dict(sorted(totals.items(), key=lambda item: -item[1]))


def import_profile(job: TrialJob, out: Path) -> dict[str, float]:
    """(f): the import time per package of one run of ``job`` under ``-X importtime``."""
    command = job.command(out, python_flags=("-X", "importtime"))
    child = subprocess.run(command, capture_output=True, text=True, check=False)
    if child.returncode != 0:
        raise RuntimeError(f"{' '.join(command)} failed: {child.stderr.strip()[-500:]}")
    return import_seconds(child.stderr)


def run_trial_job(job: TrialJob, out: Path) -> tuple[TrialRun, pd.DataFrame]:
    """Run one trial as a child process and measure it (wall clock and ``ru_maxrss``)."""
    command = job.command(out)
    started = time.perf_counter()
    child = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    assert child.stderr is not None
    stderr = child.stderr.read()
    _, status, usage = os.wait4(child.pid, 0)
    wall = time.perf_counter() - started
    child.returncode = os.waitstatus_to_exitcode(status)
    if child.returncode != 0:
        raise RuntimeError(f"{' '.join(command)} failed: {stderr.decode().strip()[-500:]}")
    from gpal.storage import read_trace

    trace = read_trace(out)
    refit = trace["refit"].fillna(False).astype(bool)
    run = TrialRun(
        surface=job.surface,
        strategy="gpal",
        horizon=job.horizon,
        seed=job.seed,
        fit=job.label or job.fit,
        samples=len(trace),
        refits=int(refit.sum()),
        wall_seconds=wall,
        trial_seconds=float(trace["step_seconds"].sum()),
        fit_seconds=float(trace["fit_seconds"].fillna(0).sum()),
        refit_seconds=float(trace.loc[refit, "fit_seconds"].sum()),
        peak_rss_mb=usage.ru_maxrss / 1024.0,  # Linux reports kilobytes
    )
    return run, trace


def step_table(trace: pd.DataFrame, block: int = BLOCK) -> pd.DataFrame:
    """Time per step by block of samples.

    Columns: mean step time; mean exact-append update (steps without a refit); total
    refit time; mean time outside the GP update (strategy, trace row); block total.
    """
    frame = trace.sort_values("step").reset_index(drop=True)
    frame["samples"] = frame["step"] + 1
    frame["block"] = (frame["step"] // block) * block
    frame["has_model"] = frame["fit_seconds"].notna()
    frame["refit"] = frame["refit"].fillna(False).astype(bool)
    frame["fit_seconds"] = frame["fit_seconds"].fillna(0.0)
    frame["other_seconds"] = frame["step_seconds"] - frame["fit_seconds"]
    frame["append_seconds"] = frame["fit_seconds"].where(~frame["refit"] & frame["has_model"])
    frame["refit_seconds"] = frame["fit_seconds"].where(frame["refit"], 0.0)
    grouped = frame.groupby("block")
    table = pd.DataFrame(
        {
            "samples_from": grouped["samples"].min(),
            "samples_to": grouped["samples"].max(),
            "refits": grouped["refit"].sum().astype(int),
            "mean_step_ms": grouped["step_seconds"].mean() * 1e3,
            "mean_append_ms": grouped["append_seconds"].mean() * 1e3,
            "refit_seconds_total": grouped["refit_seconds"].sum(),
            "mean_other_ms": grouped["other_seconds"].mean() * 1e3,
            "block_seconds": grouped["step_seconds"].sum(),
        }
    ).reset_index(drop=True)
    table["cumulative_seconds"] = table["block_seconds"].cumsum()
    return table


def plot_steps(trace: pd.DataFrame, path: Path) -> None:
    """Step time against samples (refits marked) and the cumulative trial time."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    frame = trace.sort_values("step")
    samples = frame["step"].to_numpy() + 1
    seconds = frame["step_seconds"].to_numpy()
    refit = frame["refit"].fillna(False).astype(bool).to_numpy()
    fig, ax = plt.subplots(figsize=(7.5, 4.2))
    ax.semilogy(samples[~refit], seconds[~refit] * 1e3, ".", ms=2, label="exact append")
    ax.semilogy(samples[refit], seconds[refit] * 1e3, "o", ms=4, color="C3", label="refit")
    ax.set_xlabel("samples")
    ax.set_ylabel("step time (ms)")
    twin = ax.twinx()
    twin.plot(samples, np.cumsum(seconds), color="k", lw=1, label="cumulative (s)")
    twin.set_ylabel("cumulative trial time (s)")
    lines = ax.get_legend_handles_labels()
    more = twin.get_legend_handles_labels()
    ax.legend(lines[0] + more[0], lines[1] + more[1], loc="upper left", fontsize=8)
    ax.set_title(f"{frame['surface'].iloc[0]} gpal h={frame['horizon'].iloc[0]}: fast mode")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def read_grid_seconds(path: Path | None) -> dict[str, object] | None:
    """The pipeline's measured full-grid wall time: JSON with ``seconds`` (and any notes,
    e.g. ``fit_mode`` and ``commit``, which the report prints beside it), or a number."""
    if path is None:
        return None
    text = Path(path).read_text().strip()
    try:
        value = json.loads(text)
    except json.JSONDecodeError:
        raise SystemExit(f"speed: error: {path} is neither JSON nor a number") from None
    record = value if isinstance(value, dict) else {"seconds": value}
    if not isinstance(record.get("seconds"), int | float):
        raise SystemExit(f"speed: error: {path} has no numeric 'seconds'")
    return {**record, "source": str(path)}


def environment() -> dict[str, object]:
    """Where and under what load the numbers were taken (the machine may be shared)."""
    import torch

    from gpal.storage import git_commit, library_versions

    return {
        "python": platform.python_version(),
        "machine": platform.machine(),
        "cpu_count": os.cpu_count(),
        "torch_threads_in_jobs": 1,
        "load_average_start": list(os.getloadavg()),
        "git_commit": git_commit(),
        "libraries": library_versions(),
        "torch": torch.__version__,
    }


def equivalence(paper: pd.DataFrame, every_step: pd.DataFrame) -> dict[str, object]:
    """(e): does fast mode refitting at every step retrace paper mode's trial?"""
    parts_at = first_divergence(paper["cell"].to_numpy(), every_step["cell"].to_numpy())
    same = bool(np.isnan(parts_at))
    rmse = np.abs(paper["rmse_true"].to_numpy() - every_step["rmse_true"].to_numpy())
    return {
        "same_path": same,
        "parts_at_sample": None if same else parts_at,
        "max_abs_rmse_difference": float(np.nanmax(rmse)) if same else None,
    }


def targets(paper: TrialRun, fast: TrialRun, town: TrialRun, runs: Sequence[TrialRun]) -> dict:
    """Each speed target with the measured value and whether it is met."""
    speedup = paper.trial_seconds / fast.trial_seconds
    peak = max(r.peak_rss_mb for r in runs)
    return {
        "fast_speedup_trial_loop": _target(speedup, ">=", TARGET_SPEEDUP),
        "fast_speedup_wall": _target(paper.wall_seconds / fast.wall_seconds, ">=", TARGET_SPEEDUP),
        "paper_seconds_per_sample": _target(
            paper.seconds_per_sample, "<=", TARGET_PAPER_S_PER_SAMPLE
        ),
        "townsend_fast_trial_seconds": _target(town.trial_seconds, "<=", TARGET_TOWNSEND_SECONDS),
        "townsend_fast_wall_seconds": _target(town.wall_seconds, "<=", TARGET_TOWNSEND_SECONDS),
        "peak_rss_mb": _target(peak, "<=", TARGET_PEAK_RSS_MB),
    }


def _target(value: float, op: str, bound: float) -> dict[str, object]:
    met = value >= bound if op == ">=" else value <= bound
    return {"value": value, "target": f"{op} {bound:g}", "met": bool(met)}


def grid_lines(grid: dict[str, object] | None) -> list[str]:
    """Section (b): the full-grid wall time the pipeline measured, if it passed one."""
    out = ["", "## Full grid (b)", ""]
    if grid is None:
        out.append(
            "Not measured by this benchmark: the pipeline measures the full-grid wall time "
            "and passes it with `--grid-seconds FILE`."
        )
        return out
    about = ", ".join(f"{k} {v}" for k, v in grid.items() if k not in ("seconds", "source"))
    out.append(
        f"Measured by the pipeline: {float(grid['seconds']):.1f} s"  # type: ignore[arg-type]
        f"{f' ({about})' if about else ''} (from `{grid['source']}`)."
    )
    return out


def markdown(report: dict, table: pd.DataFrame) -> str:
    """speed.md: the measured numbers, the targets, the time-per-step table."""
    runs = [TrialRun(**r) for r in report["runs"]]
    env = report["environment"]
    out = [
        "# gpal speed benchmark",
        "",
        f"Commit `{env['git_commit']}`, Python {env['python']}, torch {env['torch']}, "
        f"{env['cpu_count']} CPUs, one torch thread per job; load average at start "
        f"{', '.join(f'{v:.2f}' for v in env['load_average_start'])}, at end "
        f"{', '.join(f'{v:.2f}' for v in report['load_average_end'])} "
        "(the machine may be shared: timings include any contention).",
        "",
        "## Trials (each a `gpal trial` subprocess)",
        "",
        "| trial | fit | samples | refits | trial loop s | s/sample | GP updates s "
        "| of which refits s | process wall s | peak RSS MB |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in runs:
        out.append(
            f"| {r.surface} {r.strategy} h={r.horizon} seed={r.seed} | {r.fit} | {r.samples} "
            f"| {r.refits} | {r.trial_seconds:.2f} | {r.seconds_per_sample:.4f} "
            f"| {r.fit_seconds:.2f} | {r.refit_seconds:.2f} | {r.wall_seconds:.2f} "
            f"| {r.peak_rss_mb:.0f} |"
        )
    out += ["", "## Targets", "", "| target | measured | bound | met |", "|---|---|---|---|"]
    for name, t in report["targets"].items():
        out.append(f"| {name} | {t['value']:.3g} | {t['target']} | {'yes' if t['met'] else 'NO'} |")
    out += grid_lines(report["grid"])
    every = report["every_step"]
    out += ["", "## Fast mode refitting at every step vs paper mode (e)", ""]
    if every["same_path"]:
        out.append(
            f"Same path as paper mode; largest |RMSE difference| over the trial "
            f"{every['max_abs_rmse_difference']:.2g}; trial loop "
            f"{every['speedup_trial_loop']:.1f}x faster than paper mode."
        )
    else:
        out.append(
            f"DIFFERENT path from paper mode: the paths part at sample "
            f"{every['parts_at_sample']:.0f} (trial loop {every['speedup_trial_loop']:.1f}x "
            "faster)."
        )
    out += startup_lines(report)
    out += [
        "",
        "## Time per step, townsend fast (c)",
        "",
        "![time per step](speed_townsend_steps.png)",
        "",
        markdown_table(table),
        "",
    ]
    return "\n".join(out)


#: Packages named one by one in section (f); the rest are summed.
SHOWN_PACKAGES = 6


def startup_lines(report: dict) -> list[str]:
    """Section (f): the fast trial's time outside its loop, and the imports within it."""
    fast = next(TrialRun(**r) for r in report["runs"] if r["fit"] == "fast")
    imports = report["imports"]
    outside = fast.wall_seconds - fast.trial_seconds
    total = sum(imports.values())
    named = list(imports.items())[:SHOWN_PACKAGES]
    rest = total - sum(seconds for _, seconds in named)
    out = [
        "",
        "## Where the fast trial's process time goes (f)",
        "",
        f"Process wall {fast.wall_seconds:.2f} s = trial loop {fast.trial_seconds:.2f} s "
        f"+ {outside:.2f} s outside the loop. Imports, from a second run of the same trial "
        f"under `python -X importtime` (self time per module, summed per package): "
        f"{total:.2f} s in all; the remaining {outside - total:.2f} s are the interpreter, "
        "model construction, reading the surface and writing the trace.",
        "",
        "| package | import s |",
        "|---|---|",
    ]
    out += [f"| {package} | {seconds:.3f} |" for package, seconds in named]
    out.append(f"| {len(imports) - len(named)} other packages | {rest:.3f} |")
    return out


def markdown_table(table: pd.DataFrame) -> str:
    """A DataFrame as a Markdown table, numbers to 3 significant digits."""

    def cell(value: object) -> str:
        if isinstance(value, float | np.floating):
            return "—" if not np.isfinite(value) else f"{value:.3g}"
        return str(value)

    lines = ["| " + " | ".join(table.columns) + " |", "|" + "---|" * len(table.columns)]
    lines += ["| " + " | ".join(cell(v) for v in row) + " |" for row in table.to_numpy(object)]
    return "\n".join(lines)


def run(out_dir: Path, grid_seconds: Path | None, seed: int = 0) -> dict:
    """Run the benchmark trials one after another and write the report files."""
    out_dir.mkdir(parents=True, exist_ok=True)
    report: dict[str, object] = {"environment": environment()}
    with tempfile.TemporaryDirectory(prefix="gpal-speed-") as tmp:
        work = Path(tmp)
        parabola_fast = TrialJob("parabola", "3", "fast", seed)
        paper, paper_trace = run_trial_job(
            TrialJob("parabola", "3", "paper", seed), work / "paper.parquet"
        )
        fast, _ = run_trial_job(parabola_fast, work / "fast.parquet")
        every_step = TrialJob("parabola", "3", "fast", seed, EVERY_STEP, EVERY_STEP_LABEL)
        every, every_trace = run_trial_job(every_step, work / "every.parquet")
        town, trace = run_trial_job(TrialJob("townsend", "3", "fast", seed), work / "town.parquet")
        imports = import_profile(parabola_fast, work / "imports.parquet")
    runs = [paper, fast, every, town]
    table = step_table(trace)
    plot_steps(trace, out_dir / "speed_townsend_steps.png")
    report.update(
        {
            "load_average_end": list(os.getloadavg()),
            "runs": [asdict(r) for r in runs],
            "parabola_speedup_trial_loop": paper.trial_seconds / fast.trial_seconds,
            "parabola_speedup_wall": paper.wall_seconds / fast.wall_seconds,
            "every_step": {
                **equivalence(paper_trace, every_trace),
                "speedup_trial_loop": paper.trial_seconds / every.trial_seconds,
            },
            "townsend_steps": table.to_dict(orient="records"),
            "targets": targets(paper, fast, town, runs),
            "grid": read_grid_seconds(grid_seconds),
            "imports": imports,
        }
    )
    (out_dir / "speed.json").write_text(json.dumps(report, indent=2, default=float) + "\n")
    (out_dir / "speed.md").write_text(markdown(report, table))
    return report


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out-dir", type=Path, default=Path("results/benchmarks"))
    parser.add_argument(
        "--grid-seconds", type=Path, help="file with the pipeline's measured full-grid time"
    )
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    report = run(args.out_dir, args.grid_seconds, args.seed)
    for name, t in report["targets"].items():  # type: ignore[union-attr]
        print(f"{name}: {t['value']:.3g} (target {t['target']}, met: {t['met']})", file=sys.stderr)


if __name__ == "__main__":
    main()
