"""The data subcommands: `gpal obtain-raw`, `gpal derive-dem` and `gpal check-traces`."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from gpal.cli.common import Subcommands, check_writable, fail


def cmd_obtain_raw(args: argparse.Namespace) -> None:
    from gpal.data.raw import mirror_dir, obtain

    check_writable(Path(args.out))
    origin = obtain(args.name, args.sha256, Path(args.out), mirror_dir(args.mirror), args.url)
    print(f"{args.name}: sha256 ok, from {origin}", file=sys.stderr)


def cmd_derive_dem(args: argparse.Namespace) -> None:
    from gpal.data.dem import DemRecipe, Window, derive_dem

    check_writable(Path(args.out))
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


def cmd_check_traces(args: argparse.Namespace) -> None:
    """Fail, naming file and column, on a trace that :func:`gpal.traces.checks.trace_problem`
    rejects (every bad file on its own line); write the ``--out`` flag when all pass."""
    from gpal.traces.checks import trace_problem

    if args.out:
        check_writable(Path(args.out))
    problems = [p for p in map(trace_problem, map(Path, args.traces)) if p is not None]
    for problem in problems[:-1]:
        print(f"gpal: error: {problem}", file=sys.stderr)
    if problems:
        fail(problems[-1])
    if args.out:
        from gpal.files import write_text

        write_text(
            Path(args.out),
            f"{len(args.traces)} traces: no NaN or infinite value, no null model value\n",
        )
    print(f"check-traces: {len(args.traces)} traces ok", file=sys.stderr)


def add_obtain_raw(sub: Subcommands) -> None:
    """`gpal obtain-raw`."""
    raw = sub.add_parser("obtain-raw", help="copy a raw file from a mirror or URL, sha256-checked")
    raw.add_argument("--name", required=True, help="file name to look for")
    raw.add_argument("--sha256", required=True, help="expected SHA-256 (hex)")
    raw.add_argument("--mirror", help="local folder searched recursively (or GPAL_RAW_MIRROR)")
    raw.add_argument("--url", help="upstream URL used when the mirror lacks the file")
    raw.add_argument("--out", required=True)
    raw.set_defaults(func=cmd_obtain_raw)


def add_derive_dem(sub: Subcommands) -> None:
    """`gpal derive-dem`."""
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


def add_check_traces(sub: Subcommands) -> None:
    """`gpal check-traces`."""
    check = sub.add_parser("check-traces", help="fail if a trace holds NaN/infinite values")
    check.add_argument("traces", nargs="+", metavar="FILE", help="trace Parquet files")
    check.add_argument("--out", help="flag file to write when every trace passes")
    check.set_defaults(func=cmd_check_traces)
