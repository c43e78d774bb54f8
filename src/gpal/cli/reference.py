"""The reference subcommands: `gpal reference-trial` (one run of an authors' script, kept
as a run record), `gpal reference-read` (a run record into gpal traces) and
`gpal reference-dem` (the stand-in for the 5 m DEM the lunar scripts open)."""

from __future__ import annotations

import argparse
import shutil
import sys
import tempfile
from pathlib import Path

from gpal.cli.common import Subcommands, check_writable, fail
from gpal.reference.scripts import SCRIPTS


def _policy_outputs(pairs: list[str], suffixes: list[str]) -> dict[str, Path]:
    outputs: dict[str, Path] = {}
    for pair in pairs:
        suffix, sep, path = pair.partition("=")
        if not sep or suffix not in suffixes:
            fail(f"--trace {pair!r}: give SUFFIX=PATH with SUFFIX one of {suffixes}")
        outputs[suffix] = Path(path)
    missing = sorted(set(suffixes) - set(outputs))
    if missing:
        fail(f"no --trace for the script's policies {missing}: give one SUFFIX=PATH each")
    return outputs


def cmd_reference_trial(args: argparse.Namespace) -> None:
    from gpal.data.raw import sha256_of
    from gpal.reference.harness import apply_patch, run_script, save_run
    from gpal.reference.scripts import LUNAR_INPUTS, PATCHES, script
    from gpal.traces.storage import read_surface
    from gpal.trial.seeding import stream

    spec = script(args.script)
    check_writable(Path(args.record))
    surface = read_surface(Path(args.surface_file))
    if surface.name not in spec.surfaces:
        fail(
            f"surface {surface.name!r} has no twin in {spec.file}: use one of "
            f"{sorted(spec.surfaces)}"
        )
    argv = spec.argv(surface.name, args.seed)
    inputs = dict(pair.partition("=")[::2] for pair in args.input)
    if spec.is_lunar(surface.name):
        missing = sorted(set(LUNAR_INPUTS.values()) - set(inputs))
        if missing:
            fail(f"a lunar run needs --input {' '.join(f'{m}=PATH' for m in missing)}")
    script_file = Path(args.script_file)
    if not script_file.is_file():
        fail(f"script {script_file} is missing: obtain it with `gpal obtain-raw`")
    seed_int = int(stream(args.base_seed, surface.name, args.seed, "authors").integers(2**31))

    def say(message: str) -> None:
        print(
            f"{args.script} {surface.name} seed {args.seed}: {message}", file=sys.stderr, flush=True
        )

    patches = spec.patches(surface.name)
    patched = f", patched: {', '.join(patches)}" if patches else ""
    say(f"running {' '.join(argv)} (plotting {'on' if args.plotting else 'off'}{patched})")
    scratch = Path(tempfile.mkdtemp(prefix="gpal-reference-", dir=args.scratch))
    try:
        workdir = scratch / "run"
        workdir.mkdir()
        (scratch / "GPAL").mkdir()
        for name, role in LUNAR_INPUTS.items():
            if role in inputs:
                (workdir / name).symlink_to(Path(inputs[role]).resolve())
        to_run = script_file
        for k, name in enumerate(patches):  # each onto the last one's output
            out_dir = scratch / f"patched{k}"
            out_dir.mkdir()
            to_run = apply_patch(to_run, PATCHES / name, out_dir)
        run = run_script(
            to_run,
            argv,
            workdir,
            [p.suffix for p in spec.policies],
            seed=seed_int,
            stall_seconds=args.stall_seconds,
            plotting=args.plotting,
            progress=say,
            max_iterations=args.max_iterations,
            order_variable=spec.order_variable,
            targets_variable=spec.targets_variable,
            blind=spec.blind,
        )
        logs = list((scratch / "GPAL").glob("*/log.txt"))
        if args.script_log and logs:
            shutil.copyfile(logs[0], args.script_log)
    finally:
        shutil.rmtree(scratch, ignore_errors=True)
    about = {
        "script": args.script,
        "file": spec.file,
        "repository": spec.repository,
        "sha256": sha256_of(script_file),
        "argv": argv,
        "patches": {name: sha256_of(PATCHES / name) for name in patches},
        "surface": surface.name,
        "seed": args.seed,
        "base_seed": args.base_seed,
        "python_seed": seed_int,
        "stall_seconds": args.stall_seconds,
        "plotting": args.plotting,
        "max_iterations": args.max_iterations,
    }
    save_run(run, Path(args.record), about)
    for policy in spec.policies:
        done = run.policies[policy.suffix]
        say(
            f"{policy.label} ({policy.strategy} {policy.horizon}): {len(done.order)} samples, "
            f"{done.end}, {done.cpu_seconds:.1f} CPU s"
        )


def cmd_reference_read(args: argparse.Namespace) -> None:
    from gpal.reference.harness import load_run
    from gpal.reference.reader import reference_traces
    from gpal.reference.scripts import script
    from gpal.traces.storage import read_surface, write_trace

    run, about = load_run(Path(args.record))
    spec = script(str(about["script"]))
    outputs = _policy_outputs(args.trace, [p.suffix for p in spec.policies])
    for path in outputs.values():
        check_writable(path)
    surface = read_surface(Path(args.surface_file))
    for suffix, (trace, config) in reference_traces(run, about, spec, surface).items():
        done = run.policies[suffix]
        timing = {"cpu_seconds": done.cpu_seconds, "wall_seconds": done.wall_seconds}
        write_trace(trace, outputs[suffix], config, timing=timing)
    print(f"{args.record}: {len(outputs)} trace(s) of {spec.file}", file=sys.stderr)


def cmd_reference_dem(args: argparse.Namespace) -> None:
    from gpal.reference.standin import write_standin_dem

    check_writable(Path(args.out))
    shape = write_standin_dem(Path(args.lamp), Path(args.dem), args.crs, Path(args.out))
    print(f"stand-in 5 m DEM {shape[0]} x {shape[1]} px -> {args.out}", file=sys.stderr)


def add_reference_trial(sub: Subcommands) -> None:
    """`gpal reference-trial`."""
    ref = sub.add_parser(
        "reference-trial",
        help="run one of the authors' scripts (unchanged) and read it into gpal traces",
    )
    ref.add_argument("--script", required=True, choices=sorted(SCRIPTS), help="which script runs")
    ref.add_argument("--script-file", required=True, help="the verified script (obtain-raw)")
    ref.add_argument("--surface-file", required=True, help="gpal's surface of the same grid")
    ref.add_argument("--seed", type=int, required=True, help="trial seed")
    ref.add_argument("--base-seed", type=int, default=0, help="study base seed")
    ref.add_argument(
        "--input", action="append", default=[], help="ROLE=PATH of a lunar raster (lamp, ice, dem)"
    )
    ref.add_argument("--record", required=True, help="where the run record (.npz) goes")
    ref.add_argument(
        "--stall-seconds", type=float, default=20.0,
        help="end a policy after this long without a new model (D6; default 20)",
    )  # fmt: skip
    ref.add_argument("--plotting", action="store_true", help="keep the per-step figures (D14)")
    ref.add_argument(
        "--max-iterations", type=int, help="cap the script's loop (short test runs only)"
    )
    ref.add_argument("--script-log", help="copy the script's own log.txt here")
    ref.add_argument("--scratch", help="folder for the run's working folder (default: system tmp)")
    ref.set_defaults(func=cmd_reference_trial)


def add_reference_read(sub: Subcommands) -> None:
    """`gpal reference-read`."""
    read = sub.add_parser(
        "reference-read", help="turn a run record of an authors' script into gpal traces"
    )
    read.add_argument("--record", required=True, help="run record of `gpal reference-trial`")
    read.add_argument("--surface-file", required=True, help="gpal's surface of the same grid")
    read.add_argument(
        "--trace", action="append", default=[], required=True,
        help="SUFFIX=PATH: where the trace of the script's policy SUFFIX goes (one per policy)",
    )  # fmt: skip
    read.set_defaults(func=cmd_reference_read)


def add_reference_dem(sub: Subcommands) -> None:
    """`gpal reference-dem`."""
    dem = sub.add_parser(
        "reference-dem", help="make the stand-in for the 5 m DEM the authors' lunar scripts open"
    )
    dem.add_argument("--lamp", required=True, help="the LAMP raster")
    dem.add_argument("--dem", required=True, help="gpal's DEM GeoTIFF (metres)")
    dem.add_argument("--crs", required=True, help="the LAMP raster's CRS (PROJ string)")
    dem.add_argument("--out", required=True)
    dem.set_defaults(func=cmd_reference_dem)
