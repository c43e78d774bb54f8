"""`gpal trial` and `gpal grid-surface`: one trial, one gridded surface, and the surface
and settings flags they share."""

from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import replace
from pathlib import Path

from gpal.cli.common import Subcommands, check_writable, fail
from gpal.gp.schedule import DEFAULT_MODE, DEFAULT_PRECISION, MODES, FitSettings


def _settings_from_json(text: str | None) -> dict[str, object]:
    """Trial settings given as JSON, checked against the config's schema
    (:func:`gpal.config.settings.check_trial_settings`: keys and values, one line)."""
    from gpal.config.settings import check_trial_settings

    if not text:
        return {}
    try:
        settings = json.loads(text)
    except json.JSONDecodeError as err:
        fail(f"--settings-json is not valid JSON ({err.msg}): pass a JSON object")
    if not isinstance(settings, dict):
        fail("--settings-json must be a JSON object")
    check_trial_settings(settings)
    return settings


def _catalog_from_json(text: str | None):  # -> dict[str, SurfaceSpec]
    """The surface catalog, with the ``--catalog-json`` entries merged over it."""
    from gpal.data.surfaces import load_catalog

    if not text:
        return load_catalog()
    try:
        extra = json.loads(text)
    except json.JSONDecodeError as err:
        fail(f"--catalog-json is not valid JSON ({err.msg}): pass a JSON object of entries")
    return load_catalog(extra)


def _load_surface(args: argparse.Namespace):  # -> Surface
    from gpal.data.raw import mirror_dir
    from gpal.data.surfaces import build_surface, find_raw_files
    from gpal.traces.storage import read_surface

    noise_variance = getattr(args, "noise_variance", None)
    if args.surface_file:
        if noise_variance is not None:
            fail(
                "--noise-variance cannot change a --surface-file: "
                "rebuild the file with `gpal grid-surface --noise-variance V`"
            )
        surface = read_surface(Path(args.surface_file))
        if surface.name != args.surface:
            fail(f"{args.surface_file} holds surface {surface.name!r}, not {args.surface!r}")
        return surface
    catalog = _catalog_from_json(args.catalog_json)
    if args.surface not in catalog:
        fail(f"unknown surface {args.surface!r}: use one of {', '.join(catalog)}")
    spec = catalog[args.surface]
    if getattr(args, "noise_model", None):
        spec = replace(spec, noise_model=args.noise_model)
    if noise_variance is not None:
        if spec.noise_model == "none":
            noisy = [name for name, s in catalog.items() if s.noise_model != "none"]
            fail(f"--noise-variance applies to the noisy surfaces ({', '.join(noisy)}) only")
        spec = replace(spec, noise_variance=noise_variance)  # SurfaceSpec validates it
    raw_files = None
    if spec.is_raster:
        raw_dir = mirror_dir(args.raw_dir)
        explicit = args.raster and (args.dem or not spec.dem_file)
        if not raw_dir and not explicit:
            fail(f"surface {args.surface} is built from rasters: pass --raw-dir DIR")
        raw_files = find_raw_files(
            raw_dir,
            spec,
            dem=Path(args.dem) if args.dem else None,
            raster=Path(args.raster) if args.raster else None,
        )
    return build_surface(spec, raw_files)


class _ProgressLine:
    """One stderr line per 10 % of the budget; the first also names the fit mode (and its
    precision, where it is not the default)."""

    def __init__(self, label: str, fit: FitSettings) -> None:
        self.label = label
        precision = f" {fit.precision}" if fit.precision != DEFAULT_PRECISION else ""
        self.first_suffix = f", fit mode {fit.mode}{precision}"
        self.started = time.perf_counter()
        self.next_decile = 1

    def __call__(self, done: int, total: int) -> None:
        while done * 10 >= self.next_decile * total and self.next_decile <= 10:
            elapsed = time.perf_counter() - self.started
            suffix = self.first_suffix if self.next_decile == 1 else ""
            print(
                f"{self.label}: {done}/{total} samples ({self.next_decile * 10}%), "
                f"{elapsed:.1f} s{suffix}",
                file=sys.stderr,
                flush=True,
            )
            self.next_decile += 1


def cmd_trial(args: argparse.Namespace) -> None:
    import torch

    from gpal.strategies.plugins import check_step_seconds
    from gpal.trial.simulate import TrialConfig, run_trial

    torch.set_num_threads(1)  # one core per job; Snakemake runs jobs side by side
    from gpal.traces.storage import write_trace

    check_step_seconds(args.step_seconds, "--step-seconds")
    check_writable(Path(args.out))
    settings = _settings_from_json(args.settings_json)
    fit_settings = dict(settings.pop("fit", {}))  # type: ignore[call-overload]
    if args.fit and fit_settings.get("mode", args.fit) != args.fit:
        fail(f"--fit {args.fit} contradicts fit.mode {fit_settings['mode']!r} in --settings-json")
    if args.stop and settings.get("stop", args.stop) != args.stop:
        fail(f"--stop {args.stop} contradicts stop {settings['stop']!r} in --settings-json")
    if args.stop:
        settings["stop"] = args.stop
    fit = FitSettings(
        **{**fit_settings, "mode": args.fit or fit_settings.get("mode", DEFAULT_MODE)}
    )
    config = TrialConfig(
        surface=args.surface,
        strategy=args.strategy,
        horizon=args.horizon,
        seed=args.seed,
        fit=fit,
        **settings,  # type: ignore[arg-type]
    )
    if (args.shadow_every is None) != (args.shadow_out is None):
        fail("--shadow-every and --shadow-out go together: give both or neither")
    if args.shadow_every is not None:
        if args.shadow_every < 1:
            fail(f"--shadow-every {args.shadow_every} must be a positive number of samples")
        if fit.mode != "fast":
            fail("--shadow-every compares fast fits with paper fits: use --fit fast")
        check_writable(Path(args.shadow_out))
    surface = _load_surface(args)
    label = f"{args.surface}/{args.strategy}/h={args.horizon}/seed={args.seed}"
    shadow = None
    if args.shadow_every is not None:
        from gpal.validation.shadow import ShadowFits

        def said(row: dict[str, object]) -> None:
            print(
                f"{label}: shadow paper fit at n = {row['n']}: RMSE fast {row['rmse_fast']:.4g}, "
                f"paper {row['rmse_paper']:.4g} ({row['paper_fit_seconds']:.1f} s)",
                file=sys.stderr,
                flush=True,
            )

        shadow = ShadowFits(surface, fit, args.shadow_every, progress=said)
    cpu, wall = time.process_time(), time.perf_counter()
    trace = run_trial(
        surface,
        config,
        progress=_ProgressLine(label, fit),
        observer=shadow,
        step_seconds=args.step_seconds,
    )
    timing = {"cpu_seconds": time.process_time() - cpu, "wall_seconds": time.perf_counter() - wall}
    if shadow is not None:
        from gpal.traces.storage import write_table

        keys = {"surface": args.surface, "horizon": config.horizon, "seed": args.seed}
        write_table(shadow.frame().assign(**keys), Path(args.shadow_out), config.as_dict())
    write_trace(
        trace,
        Path(args.out),
        {**config.as_dict(), "surface_info": surface.describe()},
        final_posterior=trace.attrs.get("final_posterior"),
        timing=timing,
    )
    print(f"{label}: wrote {len(trace)} rows to {args.out}", file=sys.stderr)


def cmd_grid_surface(args: argparse.Namespace) -> None:
    from gpal.traces.storage import write_surface

    check_writable(Path(args.out))
    surface = _load_surface(args)
    write_surface(surface, Path(args.out))
    print(f"{surface.name}: {surface.size} cells -> {args.out}", file=sys.stderr)


def _add_surface_args(parser: argparse.ArgumentParser) -> None:
    from gpal.data.surfaces import NOISE_MODELS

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


def add_trial(sub: Subcommands) -> None:
    """`gpal trial`: one (surface, strategy, horizon, seed) trial."""
    from gpal.stopping import RULES
    from gpal.strategies import REGISTRY
    from gpal.strategies.plugins import MAX_STEP_SECONDS, STEP_SECONDS

    trial = sub.add_parser("trial", help="run one (surface, strategy, horizon, seed) trial")
    _add_surface_args(trial)
    trial.add_argument("--strategy", required=True, choices=sorted(REGISTRY))
    trial.add_argument("--horizon", required=True, help="cells (Chebyshev) or 'global'")
    trial.add_argument("--seed", required=True, type=int)
    trial.add_argument("--out", required=True, help="trace Parquet file to write")
    trial.add_argument(
        "--fit",
        choices=MODES,
        help=f"GP fit mode (default: settings' fit.mode, else {DEFAULT_MODE})",
    )
    trial.add_argument(
        "--settings-json", help="JSON: n0, budget_fraction, budget_samples, base_seed, fit, ..."
    )
    trial.add_argument(
        "--plugin", action="append", default=[], help="Python file registering a strategy"
    )
    trial.add_argument(
        "--step-seconds",
        type=float,
        default=STEP_SECONDS,
        help=f"seconds a plugin strategy may take to choose a cell (default {STEP_SECONDS:g}; "
        f"0: no limit; at most {MAX_STEP_SECONDS:g})",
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


def add_grid_surface(sub: Subcommands) -> None:
    """`gpal grid-surface`."""
    grid = sub.add_parser("grid-surface", help="write one gridded surface to Parquet")
    _add_surface_args(grid)
    grid.add_argument("--out", required=True)
    grid.set_defaults(func=cmd_grid_surface)
