"""speed.md: the speed benchmark's measured numbers, its targets, the full-grid time,
the equivalence check, where the fast trial's process time goes, and the time-per-step
table (the numbers come from :mod:`gpal.benchmarks.speed_analysis`)."""

from __future__ import annotations

import pandas as pd

from gpal.benchmarks.machine import machine_text
from gpal.benchmarks.speed_analysis import TrialRun
from gpal.studies.pages import figure_line, markdown_table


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


def markdown(report: dict, table: pd.DataFrame, figure: str) -> str:
    """speed.md: the measured numbers, the targets, the time-per-step table and its
    figure (``figure``: its file, beside speed.md)."""
    runs = [TrialRun(**r) for r in report["runs"]]
    env = report["environment"]
    out = [
        "# gpal speed benchmark",
        "",
        f"Commit `{env['git_commit']}`, Python {env['python']}, torch {env['torch']}, "
        f"{machine_text(env)}, one torch thread per job; load average at start "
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
        figure_line("time per step", figure),
        "",
        markdown_table(table, compact=True),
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
