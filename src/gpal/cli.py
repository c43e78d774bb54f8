"""`gpal` command line: the subcommands the Snakemake rules (and users) call.

Only this module touches argv, paths and exit codes. Every known failure is a
one-line message on stderr naming the problem and the fix, with exit status 2,
and nothing is written.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Sequence
from dataclasses import fields, replace
from pathlib import Path
from typing import NoReturn

EXIT_USAGE = 2


class _Parser(argparse.ArgumentParser):
    """argparse, but errors are one line (no usage dump) and name the allowed values."""

    def error(self, message: str) -> NoReturn:
        self.exit(EXIT_USAGE, f"{self.prog}: error: {message} (see --help)\n")


def _fail(message: str) -> NoReturn:
    print(f"gpal: error: {message}", file=sys.stderr)
    raise SystemExit(EXIT_USAGE)


def _settings_from_json(text: str | None) -> dict[str, object]:
    """Trial settings given as JSON: n0, budget_fraction, budget_samples, base_seed,
    variance_stop, fit, and stop (a stopping rule) with stopping (the rules' parameters)."""
    from gpal.gp import FitSettings

    if not text:
        return {}
    try:
        settings = json.loads(text)
    except json.JSONDecodeError as err:
        _fail(f"--settings-json is not valid JSON ({err.msg}): pass a JSON object")
    if not isinstance(settings, dict):
        _fail("--settings-json must be a JSON object")
    allowed = {
        "n0",
        "budget_fraction",
        "budget_samples",
        "base_seed",
        "variance_stop",
        "fit",
        "stop",
        "stopping",
    }
    unknown = sorted(set(settings) - allowed)
    if unknown:
        _fail(f"--settings-json has unknown key(s) {unknown}: allowed are {sorted(allowed)}")
    fit = settings.get("fit", {})
    fit_names = {f.name for f in fields(FitSettings)}
    if not isinstance(fit, dict) or set(fit) - fit_names:
        _fail(f"--settings-json 'fit' must be an object with keys among {sorted(fit_names)}")
    return settings


def _catalog_from_json(text: str | None):  # -> dict[str, SurfaceSpec]
    """The surface catalog, with the ``--catalog-json`` entries merged over it."""
    from gpal.surfaces import load_catalog

    if not text:
        return load_catalog()
    try:
        extra = json.loads(text)
    except json.JSONDecodeError as err:
        _fail(f"--catalog-json is not valid JSON ({err.msg}): pass a JSON object of entries")
    return load_catalog(extra)


def _load_surface(args: argparse.Namespace):  # -> Surface
    from gpal.raw import mirror_dir
    from gpal.storage import read_surface
    from gpal.surfaces import build_surface, find_raw_files

    noise_variance = getattr(args, "noise_variance", None)
    if args.surface_file:
        if noise_variance is not None:
            _fail(
                "--noise-variance cannot change a --surface-file: "
                "rebuild the file with `gpal grid-surface --noise-variance V`"
            )
        surface = read_surface(Path(args.surface_file))
        if surface.name != args.surface:
            _fail(f"{args.surface_file} holds surface {surface.name!r}, not {args.surface!r}")
        return surface
    catalog = _catalog_from_json(args.catalog_json)
    if args.surface not in catalog:
        _fail(f"unknown surface {args.surface!r}: use one of {', '.join(catalog)}")
    spec = catalog[args.surface]
    if getattr(args, "noise_model", None):
        spec = replace(spec, noise_model=args.noise_model)
    if noise_variance is not None:
        if spec.noise_model == "none":
            noisy = [name for name, s in catalog.items() if s.noise_model != "none"]
            _fail(f"--noise-variance applies to the noisy surfaces ({', '.join(noisy)}) only")
        spec = replace(spec, noise_variance=noise_variance)  # SurfaceSpec validates it
    raw_files = None
    if spec.is_raster:
        raw_dir = mirror_dir(args.raw_dir)
        explicit = args.raster and (args.dem or not spec.dem_file)
        if not raw_dir and not explicit:
            _fail(f"surface {args.surface} is built from rasters: pass --raw-dir DIR")
        raw_files = find_raw_files(
            raw_dir,
            spec,
            dem=Path(args.dem) if args.dem else None,
            raster=Path(args.raster) if args.raster else None,
        )
    return build_surface(spec, raw_files)


class _ProgressLine:
    """One stderr line per 10 % of the budget."""

    def __init__(self, label: str) -> None:
        self.label = label
        self.started = time.perf_counter()
        self.next_decile = 1

    def __call__(self, done: int, total: int) -> None:
        while done * 10 >= self.next_decile * total and self.next_decile <= 10:
            elapsed = time.perf_counter() - self.started
            print(
                f"{self.label}: {done}/{total} samples ({self.next_decile * 10}%), {elapsed:.1f} s",
                file=sys.stderr,
                flush=True,
            )
            self.next_decile += 1


def cmd_trial(args: argparse.Namespace) -> None:
    import torch

    from gpal.gp import FitSettings
    from gpal.settings import check_stopping_settings, check_trial_settings
    from gpal.simulate import TrialConfig, run_trial

    torch.set_num_threads(1)  # one core per job; Snakemake runs jobs side by side
    from gpal.storage import write_trace

    _check_writable(Path(args.out))
    settings = _settings_from_json(args.settings_json)
    fit_settings = dict(settings.pop("fit", {}))  # type: ignore[call-overload]
    if args.fit and fit_settings.get("mode", args.fit) != args.fit:
        _fail(f"--fit {args.fit} contradicts fit.mode {fit_settings['mode']!r} in --settings-json")
    fit = FitSettings(**{**fit_settings, "mode": args.fit or fit_settings.get("mode", "paper")})
    if args.stop and settings.get("stop", args.stop) != args.stop:
        _fail(f"--stop {args.stop} contradicts stop {settings['stop']!r} in --settings-json")
    if args.stop:
        settings["stop"] = args.stop
    check_stopping_settings(settings)
    config = TrialConfig(
        surface=args.surface,
        strategy=args.strategy,
        horizon=args.horizon,
        seed=args.seed,
        fit=fit,
        **settings,  # type: ignore[arg-type]
    )
    trial_keys = {k: v for k, v in settings.items() if k not in ("stop", "stopping")}
    check_trial_settings({**trial_keys, "fit": fit_settings})  # what TrialConfig does not check
    if (args.shadow_every is None) != (args.shadow_out is None):
        _fail("--shadow-every and --shadow-out go together: give both or neither")
    if args.shadow_every is not None:
        if args.shadow_every < 1:
            _fail(f"--shadow-every {args.shadow_every} must be a positive number of samples")
        if fit.mode != "fast":
            _fail("--shadow-every compares fast fits with paper fits: use --fit fast")
        _check_writable(Path(args.shadow_out))
    surface = _load_surface(args)
    label = f"{args.surface}/{args.strategy}/h={args.horizon}/seed={args.seed}"
    shadow = None
    if args.shadow_every is not None:
        from gpal.benchmarks.shadow import ShadowFits

        def said(row: dict[str, object]) -> None:
            print(
                f"{label}: shadow paper fit at n = {row['n']}: RMSE fast {row['rmse_fast']:.4g}, "
                f"paper {row['rmse_paper']:.4g} ({row['paper_fit_seconds']:.1f} s)",
                file=sys.stderr,
                flush=True,
            )

        shadow = ShadowFits(surface, fit, args.shadow_every, progress=said)
    trace = run_trial(surface, config, progress=_ProgressLine(label), observer=shadow)
    if shadow is not None:
        from gpal.storage import write_table

        keys = {"surface": args.surface, "horizon": config.horizon, "seed": args.seed}
        write_table(shadow.frame().assign(**keys), Path(args.shadow_out), config.as_dict())
    write_trace(
        trace,
        Path(args.out),
        {**config.as_dict(), "surface_info": surface.describe()},
        final_posterior=trace.attrs.get("final_posterior"),
    )
    print(f"{label}: wrote {len(trace)} rows to {args.out}", file=sys.stderr)


def cmd_grid_surface(args: argparse.Namespace) -> None:
    from gpal.storage import write_surface

    _check_writable(Path(args.out))
    surface = _load_surface(args)
    write_surface(surface, Path(args.out))
    print(f"{surface.name}: {surface.size} cells -> {args.out}", file=sys.stderr)


def cmd_obtain_raw(args: argparse.Namespace) -> None:
    from gpal.raw import mirror_dir, obtain

    _check_writable(Path(args.out))
    origin = obtain(args.name, args.sha256, Path(args.out), mirror_dir(args.mirror), args.url)
    print(f"{args.name}: sha256 ok, from {origin}", file=sys.stderr)


def cmd_derive_dem(args: argparse.Namespace) -> None:
    from gpal.dem import DemRecipe, Window, derive_dem

    _check_writable(Path(args.out))
    recipe = DemRecipe(
        encoding=args.encoding,
        band=args.band,
        scale=args.scale,
        offset=args.offset,
        nodata=args.nodata,
        crs=args.crs,
        corner_xy_m=tuple(args.corner_xy_m) if args.corner_xy_m else None,
        cell_m=args.cell_m,
        window=Window(*args.window) if args.window else None,
    )
    height, width = derive_dem(Path(args.source), recipe, Path(args.out))
    print(f"{args.source}: {height} x {width} cells, metres -> {args.out}", file=sys.stderr)


def cmd_build_db(args: argparse.Namespace) -> None:
    from gpal.database import build_database, export_summary

    _check_writable(Path(args.out))
    if args.tables:
        _check_writable(Path(args.tables) / "summary.csv")
    expected = None
    if args.expect_settings:
        try:
            expected = json.loads(args.expect_settings)
        except json.JSONDecodeError as err:
            _fail(f"--expect-settings is not valid JSON ({err.msg}): pass a JSON object")
        objects = isinstance(expected, dict) and all(
            isinstance(by_surface, dict) and all(isinstance(v, dict) for v in by_surface.values())
            for by_surface in expected.values()
        )
        if not objects:
            _fail(
                "--expect-settings must map each strategy to an object of surface -> its "
                "settings object"
            )
    build_database(args.traces, args.surfaces, Path(args.out), args.min_settled, expected)
    print(f"database: {len(args.traces)} trials -> {args.out}", file=sys.stderr)
    if args.tables:
        for path in export_summary(Path(args.out), Path(args.tables)):
            print(f"table: {path}", file=sys.stderr)


def cmd_plot(args: argparse.Namespace) -> None:
    from gpal import plotting
    from gpal.database import connect_read_only

    for out in args.out:
        _check_writable(Path(out))
    with connect_read_only(Path(args.database)) as con:
        if args.kind == "surfaces":
            plotting.plot_surfaces(con, Path(args.out[0]))
        elif args.kind == "learning-curves":
            plotting.plot_learning_curves(con, args.surface, Path(args.out[0]))
        elif args.kind == "boxplots":
            plotting.plot_boxplots(con, args.surface, Path(args.out[0]))
        elif args.kind == "followup-curves":
            from gpal.followup import label

            plotting.plot_mean_nrmse_curves(con, args.surface, Path(args.out[0]), label)
        else:
            if len(args.strategy) != len(args.out):
                _fail("plot examples needs one --out per --strategy")
            for strategy, out in zip(args.strategy, args.out, strict=True):
                plotting.plot_example(con, args.surface, strategy, Path(out))
    print(f"figures: {' '.join(args.out)}", file=sys.stderr)


def cmd_animate(args: argparse.Namespace) -> None:
    """Render trials as GIFs (and, with --html, a page showing each)."""
    from gpal.animate import animate_trial, frame_steps, stderr_line, write_page
    from gpal.database import connect_read_only

    if len(args.strategy) != len(args.out):
        _fail("animate needs one --out per --strategy")
    if args.html and len(args.html) != len(args.out):
        _fail("animate needs one --html per --out, or none")
    if (args.horizon is None) != (args.seed is None):
        _fail("--horizon and --seed go together: give both (one trial) or neither (the best)")
    if args.max_frames < 2:
        _fail(f"--max-frames {args.max_frames} must be at least 2")
    for out in [*args.out, *(args.html or [])]:
        _check_writable(Path(out))
    with connect_read_only(Path(args.database)) as con:
        for k, (strategy, out) in enumerate(zip(args.strategy, args.out, strict=True)):
            horizon, seed, frames = animate_trial(
                con, args.surface, strategy, Path(out), args.horizon, args.seed,
                args.max_frames, args.fps, progress=stderr_line,
            )  # fmt: skip
            print(f"animation: {out} ({frames} frames)", file=sys.stderr)
            if args.html:
                samples = con.execute(
                    "SELECT samples_total FROM metrics WHERE surface = ? AND strategy = ? "
                    "AND horizon = ? AND seed = ?",
                    [args.surface, strategy, horizon, seed],
                ).fetchone()
                total = int(samples[0]) if samples else frames
                shown = (
                    "every sample"
                    if len(frame_steps(total, args.max_frames)) == total
                    else (f"{frames} evenly spaced samples of {total}")
                )
                write_page(
                    Path(out),
                    Path(args.html[k]),
                    f"{args.surface}: {strategy}, horizon {horizon}, seed {seed}",
                    f"One frame per sample ({shown}); maps recomputed from the trace's "
                    "recorded hyperparameters, no refit.",
                )


def cmd_report(args: argparse.Namespace) -> None:
    from gpal.readme_blocks import update_readme
    from gpal.report import write_report

    if args.update_readme:
        update_readme(Path(args.update_readme), Path(args.headline), args.block)
        print(
            f"{args.update_readme}: block {args.block!r} updated from {args.headline}",
            file=sys.stderr,
        )
        return
    extra = {"out_html": args.html, "out_facts": args.facts}
    write_report(
        Path(args.database),
        Path(args.out),
        Path(args.csv),
        Path(args.headline),
        **{key: Path(value) for key, value in extra.items() if value},
    )
    written = [args.out, args.csv, args.headline, *filter(None, extra.values())]
    print(f"report: {', '.join(written)}", file=sys.stderr)


def cmd_followup(args: argparse.Namespace) -> None:
    """The follow-up study's section: findings, tables and figures, from the database."""
    from gpal.followup import write_followup

    outputs = [args.out, args.csv, args.headline, *filter(None, [args.html])]
    for out in outputs:
        _check_writable(Path(out))
    figures = {surface: Path(path) for surface, path in args.figure or []}
    write_followup(
        Path(args.database),
        Path(args.out),
        Path(args.csv),
        Path(args.headline),
        Path(args.html) if args.html else None,
        figures,
    )
    print(f"follow-up: {', '.join(outputs)}", file=sys.stderr)


def cmd_stopping(args: argparse.Namespace) -> None:
    """Evaluate every stopping rule on the database's traces and write the report."""
    from gpal.settings import SettingsError, check_stopping_section
    from gpal.stop_report import write_stopping_report

    outputs = (args.out, args.csv, args.trials_csv, args.figure)
    for out in outputs:
        _check_writable(Path(out))
    try:
        settings = json.loads(args.settings_json) if args.settings_json else {}
    except json.JSONDecodeError as err:
        _fail(f"--settings-json is not valid JSON ({err.msg}): pass the config's stopping section")
    try:
        check_stopping_section(settings)
    except SettingsError as err:
        _fail(str(err))
    write_stopping_report(Path(args.database), settings, *map(Path, outputs))
    print(f"stopping: {', '.join(outputs)}", file=sys.stderr)


def cmd_query(args: argparse.Namespace) -> None:
    """Run SQL (inline or from ``--file``) on the database; print or write the result."""
    from gpal.query import run_query, write_result

    if (args.sql is None) == (args.file is None):
        _fail('give the SQL inline (gpal query "SELECT ...") or with --file FILE, not both')
    if args.file is not None:
        try:
            text = Path(args.file).read_text()
        except OSError as err:
            _fail(f"cannot read SQL file {args.file} ({err.strerror}): pass an existing file")
    else:
        text = args.sql
    fmt = args.format or (
        "table" if args.out is None or not args.out.endswith(".parquet") else "parquet"
    )
    if fmt == "parquet" and not args.out:
        _fail("--format parquet writes a file: pass --out FILE.parquet")
    if args.out:
        _check_writable(Path(args.out))
    table = run_query(Path(args.database), text)
    write_result(table, fmt, Path(args.out) if args.out else None)
    if args.out:
        rows = table.num_rows if table is not None else 0
        print(f"query: {rows} rows -> {args.out}", file=sys.stderr)


def cmd_bench_grid(args: argparse.Namespace) -> None:
    """Time a fresh clone's full pipeline run; write the record (and the README block)."""
    from gpal.benchmarks.grid import GridBenchError, readme_lines, run, write_record
    from gpal.readme_blocks import replace_block

    out = Path(args.out)
    _check_writable(out)
    start = f"<!-- {args.block}:start -->"
    if args.update_readme and start not in Path(args.update_readme).read_text():
        _fail(f"{args.update_readme} has no {start} ... <!-- {args.block}:end --> block")
    extra = args.passed_on
    keep = Path(args.keep) if args.keep else None
    try:
        record = run(Path(args.repo), args.jobs, extra, keep, args.results_dir)
    except GridBenchError as err:
        _fail(str(err))
    write_record(record, out)
    print(f"bench grid: {record['seconds']} s, {record['trials']} trials -> {out}", file=sys.stderr)
    if args.update_readme:
        replace_block(Path(args.update_readme), args.block, readme_lines(record))


def cmd_check_traces(args: argparse.Namespace) -> None:
    """Fail, naming file and column, on a trace that :func:`gpal.storage.trace_problem`
    rejects (every bad file on its own line); write the ``--out`` flag when all pass."""
    from gpal.storage import trace_problem

    if args.out:
        _check_writable(Path(args.out))
    problems = [p for p in map(trace_problem, map(Path, args.traces)) if p is not None]
    for problem in problems[:-1]:
        print(f"gpal: error: {problem}", file=sys.stderr)
    if problems:
        _fail(problems[-1])
    if args.out:
        from gpal.files import write_text

        write_text(
            Path(args.out),
            f"{len(args.traces)} traces: no NaN or infinite value, no null model value\n",
        )
    print(f"check-traces: {len(args.traces)} traces ok", file=sys.stderr)


def _check_writable(path: Path) -> None:
    """Refuse early (before any work) if the output folder cannot be created or written.

    Creates nothing that stays: the nearest existing ancestor folder must be a folder and
    must accept a file (a throw-away temporary file is made and removed), which also
    catches read-only file systems and /proc, where permission bits do not stop root.
    """
    import tempfile

    if path.is_dir():
        _fail(f"output {path} is a folder: give --out a file name")
    parent = path.parent if str(path.parent) else Path(".")
    probe = parent
    while not probe.exists() and probe != probe.parent:
        probe = probe.parent
    if not probe.is_dir():
        _fail(f"output folder {parent} cannot be created: {probe} is a file: choose another --out")
    try:
        with tempfile.TemporaryFile(dir=probe):
            pass
    except OSError as err:
        _fail(f"output folder {parent} is not writable ({err.strerror}): choose another --out")


def _add_surface_args(parser: argparse.ArgumentParser) -> None:
    from gpal.surfaces import NOISE_MODELS

    parser.add_argument(
        "--surface", required=True, help="surface name from the catalog, e.g. parabola, lunar_6km"
    )
    parser.add_argument("--raw-dir", help="folder holding the raw LAMP/DEM rasters (recursive)")
    parser.add_argument("--dem", help="DEM GeoTIFF to use instead of the one found under --raw-dir")
    parser.add_argument(
        "--raster", help="raster of the mapped field, instead of the one found under --raw-dir"
    )
    parser.add_argument(
        "--catalog-json",
        help="JSON object of surface catalog entries merged over the shipped catalog",
    )
    parser.add_argument("--surface-file", help="a gridded surface file from `gpal grid-surface`")
    parser.add_argument(
        "--noise-model",
        choices=[m for m in NOISE_MODELS if m != "none"],
        help="override the noisy benchmark's noise model (default gaussian)",
    )
    parser.add_argument(
        "--noise-variance",
        type=float,
        help="override the noisy benchmark's noise variance (default 0.02; >= 0)",
    )


def build_parser() -> argparse.ArgumentParser:
    from gpal.stopping import RULES
    from gpal.strategies import REGISTRY

    parser = _Parser(prog="gpal", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    trial = sub.add_parser("trial", help="run one (surface, strategy, horizon, seed) trial")
    _add_surface_args(trial)
    trial.add_argument("--strategy", required=True, choices=sorted(REGISTRY))
    trial.add_argument("--horizon", required=True, help="cells (Chebyshev) or 'global'")
    trial.add_argument("--seed", required=True, type=int)
    trial.add_argument("--out", required=True, help="trace Parquet file to write")
    trial.add_argument(
        "--fit",
        choices=("paper", "fast"),
        help="GP fit mode (default: settings' fit.mode, else paper)",
    )
    trial.add_argument(
        "--settings-json", help="JSON: n0, budget_fraction, budget_samples, base_seed, fit, ..."
    )
    trial.add_argument(
        "--plugin", action="append", default=[], help="Python file registering a strategy"
    )
    trial.add_argument(
        "--shadow-every",
        type=int,
        help="fast mode only: also fit the paper way at every N-th sample past the dense "
        "refits, without steering (benchmark; needs --shadow-out)",
    )
    trial.add_argument("--shadow-out", help="Parquet file for the shadow fits")
    trial.add_argument(
        "--stop",
        choices=sorted(RULES),
        help="end the trial early when this stopping rule fires (parameters: the "
        '--settings-json key \'stopping\', e.g. {"stopping": {"mean_change": '
        '{"threshold": 0.01}}}; default: the budget ends it)',
    )
    trial.set_defaults(func=cmd_trial)

    grid = sub.add_parser("grid-surface", help="write one gridded surface to Parquet")
    _add_surface_args(grid)
    grid.add_argument("--out", required=True)
    grid.set_defaults(func=cmd_grid_surface)

    raw = sub.add_parser("obtain-raw", help="copy a raw file from a mirror or URL, sha256-checked")
    raw.add_argument("--name", required=True, help="file name to look for")
    raw.add_argument("--sha256", required=True, help="expected SHA-256 (hex)")
    raw.add_argument("--mirror", help="local folder searched recursively (or GPAL_RAW_MIRROR)")
    raw.add_argument("--url", help="upstream URL used when the mirror lacks the file")
    raw.add_argument("--out", required=True)
    raw.set_defaults(func=cmd_obtain_raw)

    dem = sub.add_parser(
        "derive-dem", help="decode a raw elevation raster into a float32 DEM GeoTIFF (m)"
    )
    dem.add_argument("--source", required=True, help="raw elevation raster (any GDAL format)")
    dem.add_argument(
        "--encoding",
        choices=("band", "red_green"),
        default="band",
        help="stored value: one band, or 256 * red + green (16-bit in an 8-bit image)",
    )
    dem.add_argument("--band", type=int, default=1, help="band of the band encoding")
    dem.add_argument("--scale", type=float, default=1.0, help="metres per stored unit")
    dem.add_argument("--offset", type=float, default=0.0, help="metres at stored value 0")
    dem.add_argument("--nodata", type=float, help="stored nodata value (default: the file's)")
    dem.add_argument("--crs", help="CRS (PROJ string) when the file has none or a wrong one")
    dem.add_argument(
        "--corner-xy-m",
        type=float,
        nargs=2,
        metavar=("X", "Y"),
        help="top-left corner of the image (map metres), for an image without georeferencing",
    )
    dem.add_argument("--cell-m", type=float, help="cell size (metres), with --corner-xy-m")
    dem.add_argument(
        "--window",
        type=int,
        nargs=4,
        metavar=("ROW", "COL", "HEIGHT", "WIDTH"),
        help="keep only this block of the image",
    )
    dem.add_argument("--out", required=True, help="DEM GeoTIFF to write")
    dem.set_defaults(func=cmd_derive_dem)

    db = sub.add_parser("build-db", help="build the DuckDB results database from traces")
    db.add_argument("--traces", nargs="+", required=True, help="trace Parquet files")
    db.add_argument("--surfaces", nargs="+", required=True, help="gridded surface files")
    db.add_argument("--out", required=True, help="database file, e.g. results/gpal.duckdb")
    db.add_argument("--tables", help="also export summary CSV/Markdown into this folder")
    db.add_argument("--min-settled", type=int, default=10, help="models inside the band")
    db.add_argument(
        "--expect-settings",
        help="JSON: strategy -> surface -> the trial settings the run asks for (as "
        "--settings-json of gpal trial, with fit.mode); a trace run otherwise is refused",
    )
    db.set_defaults(func=cmd_build_db)

    plot = sub.add_parser("plot", help="draw one figure from the database")
    plot.add_argument(
        "kind",
        choices=("surfaces", "boxplots", "examples", "learning-curves", "followup-curves"),
    )
    plot.add_argument("--database", required=True)
    plot.add_argument("--surface")
    plot.add_argument("--strategy", nargs="+", default=[], help="examples: one per figure")
    plot.add_argument("--out", nargs="+", required=True, help="figure file(s)")
    plot.set_defaults(func=cmd_plot)

    animate = sub.add_parser(
        "animate",
        help="render trials as GIFs: path, posterior mean and variance, RMSE per sample",
    )
    animate.add_argument("--database", default="results/gpal.duckdb")
    animate.add_argument("--surface", required=True)
    animate.add_argument("--strategy", nargs="+", required=True, help="one GIF per strategy")
    animate.add_argument("--out", nargs="+", required=True, help="GIF file(s), one per strategy")
    animate.add_argument("--html", nargs="+", help="also a page showing each GIF (for reports)")
    animate.add_argument("--horizon", help="with --seed: this trial (default: the best trial)")
    animate.add_argument("--seed", type=int, help="with --horizon: this trial")
    animate.add_argument(
        "--max-frames",
        type=int,
        default=120,
        help="longer trials get this many evenly spaced frames (default 120)",
    )
    animate.add_argument("--fps", type=int, default=8, help="frames per second (default 8)")
    animate.set_defaults(func=cmd_animate)

    report = sub.add_parser("report", help="the reproduction report (claims vs our results)")
    report.add_argument("--database", default="results/gpal.duckdb")
    report.add_argument("--out", default="results/reproduction.md")
    report.add_argument("--csv", default="results/reproduction.csv")
    report.add_argument("--headline", default="results/reproduction_headline.txt")
    report.add_argument("--html", help="also write the report as a self-contained HTML page")
    report.add_argument(
        "--facts", help="also write the run's facts (fit mode, trials, commit, date) as JSON"
    )
    report.add_argument(
        "--update-readme", metavar="README", help="only rewrite README's headline block"
    )
    report.add_argument(
        "--block",
        default="headline",
        help="with --update-readme: the block <!-- BLOCK:start --> ... <!-- BLOCK:end -->",
    )
    report.set_defaults(func=cmd_report)

    followup = sub.add_parser(
        "followup", help="the follow-up study's section (arXiv 2411.00137) from the database"
    )
    followup.add_argument("--database", default="results/gpal.duckdb")
    followup.add_argument("--out", required=True, help="Markdown section to write")
    followup.add_argument("--csv", required=True, help="the findings as CSV")
    followup.add_argument("--headline", required=True, help="its two-line headline")
    followup.add_argument("--html", help="also the section as a self-contained HTML page")
    followup.add_argument(
        "--figure",
        nargs=2,
        action="append",
        metavar=("SURFACE", "PNG"),
        help="a surface's mean-NRMSE figure to show under its table (repeatable)",
    )
    followup.set_defaults(func=cmd_followup)

    stopping = sub.add_parser(
        "stopping", help="every stopping rule on every trace of the database, against the truth"
    )
    stopping.add_argument("--database", default="results/gpal.duckdb")
    stopping.add_argument(
        "--settings-json", help="JSON: the config's stopping section (rules, evaluation)"
    )
    stopping.add_argument("--out", default="results/stopping.md")
    stopping.add_argument("--csv", default="results/stopping.csv", help="per rule and surface")
    stopping.add_argument(
        "--trials-csv", default="results/stopping_trials.csv", help="per rule and trial"
    )
    stopping.add_argument("--figure", default="results/figures/stopping_lag_excess.png")
    stopping.set_defaults(func=cmd_stopping)

    query = sub.add_parser(
        "query",
        help="run SQL on the results database; print a table, or write CSV/Parquet",
        epilog='e.g. gpal query "SELECT * FROM summary" or gpal query --file q.sql '
        "--format csv --out q.csv",
    )
    query.add_argument("sql", nargs="?", help="the SQL (or use --file)")
    query.add_argument("--file", help="file holding the SQL; the last statement's result is shown")
    query.add_argument(
        "--database", default="results/gpal.duckdb", help="default results/gpal.duckdb"
    )
    query.add_argument(
        "--format",
        choices=("table", "csv", "parquet"),
        help="table (aligned text, the default), csv, or parquet (needs --out)",
    )
    query.add_argument("--out", help="write the result to this file instead of printing it")
    query.set_defaults(func=cmd_query)

    bench = sub.add_parser(
        "bench",
        help="benchmarks: `gpal bench grid [-- SNAKEMAKE ARGS]` times the full pipeline",
        epilog="Arguments after -- go to snakemake, e.g. -- --configfile fast.yaml",
    )
    bench.add_argument("kind", choices=("grid",))
    bench.add_argument("--repo", default=".", help="repository whose HEAD is cloned")
    bench.add_argument("--jobs", type=int, default=2, help="snakemake -j (default 2)")
    bench.add_argument("--out", default="results/benchmarks/grid_seconds.txt")
    bench.add_argument("--update-readme", metavar="README", help="rewrite its speed block")
    bench.add_argument(
        "--block", default="speed", help="with --update-readme: the block to rewrite (speed)"
    )
    bench.add_argument(
        "--results-dir",
        default="results",
        help="the run's results folder (its config's results_dir; default results)",
    )
    bench.add_argument("--keep", help="copy the clone's results folder here")
    bench.set_defaults(passed_on=[])  # gpal bench grid [options] -- SNAKEMAKE ARGS
    bench.set_defaults(func=cmd_bench_grid)

    check = sub.add_parser("check-traces", help="fail if a trace holds NaN/infinite values")
    check.add_argument("traces", nargs="+", metavar="FILE", help="trace Parquet files")
    check.add_argument("--out", help="flag file to write when every trace passes")
    check.set_defaults(func=cmd_check_traces)
    return parser


def load_plugins(argv: Sequence[str]) -> None:
    """Import every ``--plugin FILE`` (a strategy module using ``@register``) before the
    parser is built, so the plugin's strategy is among the allowed ``--strategy`` values."""
    import importlib.util

    pre = argparse.ArgumentParser(add_help=False)
    pre.add_argument("--plugin", action="append", default=[])
    known, _ = pre.parse_known_args(argv)
    for path in map(Path, known.plugin):
        if not path.is_file():
            _fail(f"plugin file {path} does not exist: pass the path of a strategy module")
        spec = importlib.util.spec_from_file_location(f"gpal_plugin_{path.stem}", path)
        if spec is None or spec.loader is None:
            _fail(f"plugin file {path} is not a Python module: pass a .py file")
        module = importlib.util.module_from_spec(spec)
        try:
            spec.loader.exec_module(module)
        except SyntaxError as err:
            _fail(f"plugin file {path} has a syntax error (line {err.lineno}: {err.msg}): fix it")
        except ImportError as err:
            missing = f"module {err.name!r}" if err.name else "a module"
            _fail(
                f"plugin file {path} imports {missing}, which cannot be imported "
                f"({str(err).splitlines()[0]}): install it or fix the import"
            )
        except ValueError as err:  # a StrategyError, e.g. a name registered twice
            _fail(f"plugin file {path}: {str(err).splitlines()[0]}")
        except Exception as err:  # any other fault of the user's module, in one line
            reason = str(err).splitlines()[0] if str(err) else ""
            _fail(f"plugin file {path} fails on import ({type(err).__name__}: {reason}): fix it")


def main(argv: Sequence[str] | None = None) -> None:
    argv = list(sys.argv[1:] if argv is None else argv)
    load_plugins(argv)
    # argparse mishandles "--" inside a subcommand: what follows it is passed on verbatim
    cut = argv.index("--") if "--" in argv else len(argv)
    args, passed_on = build_parser().parse_args(argv[:cut]), argv[cut + 1 :]
    if cut < len(argv) and not hasattr(args, "passed_on"):
        _fail(f"`gpal {args.command}` takes no arguments after --")
    args.passed_on = passed_on
    try:
        args.func(args)
    except ValueError as err:  # every gpal error class is a ValueError with a one-line fix
        _fail(str(err).splitlines()[0])
    except OSError as err:  # e.g. a full disk met outside gpal's own writers
        where = f" {err.filename}" if err.filename else ""
        reason = err.strerror or str(err).splitlines()[0]
        _fail(f"cannot read or write{where} ({reason}): free space or fix permissions and rerun")


if __name__ == "__main__":
    main()
