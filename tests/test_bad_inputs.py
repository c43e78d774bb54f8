"""Bad inputs through the user-facing commands: one line naming the problem and the fix,
a non-zero exit, and no file written (issue "Robustness").

Every case builds its inputs under ``tmp_path``, runs one real command (`gpal obtain-raw`,
`gpal grid-surface` or `gpal trial` in this process, through ``gpal.cli.main``, or
`snakemake -n` on a copy of the workflow as a subprocess) and then checks the contract:
exit status != 0, exactly one stderr line, which holds every expected fragment (the
problem and the fix), no traceback, and not one file more under ``tmp_path`` than before
the command ran (so no output, no temporary file).
The raster cases mirror tests/test_lunar.py, here end to end through the command line.
Argument errors already covered by tests/test_cli.py are not repeated.
"""

from __future__ import annotations

import functools
import json
import os
import shutil
import subprocess
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pytest
import rasterio
from folders import unwritable
from rasterio.transform import Affine
from rasters import MOON_CRS, write_geotiff
from workflow_runs import (
    PARABOLA,
    PARABOLA_RESULTS,
    PARABOLA_SURFACE,
    copy_workflow,
    gpal_in_process,
    shared_mirror,
    snakemake,
    stderr_lines,
)

from gpal.data.surfaces import DEM_FILE, LAMP_FILE

LAMP_SHA256 = "93a02847357ebda5b1caa08d7c47e7155ad7947111b00bb8fef3ab83e623d4c5"
MIRROR = shared_mirror()
SHARED_LAMP = MIRROR / "lamp" / LAMP_FILE
SHARED_DEM = MIRROR / "dem" / DEM_FILE
HAVE_RASTERS = SHARED_LAMP.is_file() and SHARED_DEM.is_file()
TRIAL = ["trial", "--strategy", "gpal", "--horizon", "1", "--seed", "0"]

#: Builds a case's inputs in the given folder and returns the command's arguments.
Build = Callable[[Path], list[str]]
#: Writes one raster file at the given path.
Writer = Callable[[Path], None]


@dataclass(frozen=True)
class Case:
    """One bad input: how to provoke it and what the one-line message must say."""

    build: Build
    needles: tuple[str, ...]
    tool: str = "gpal"  # or "snakemake" (a dry run of a workflow copy in the folder)
    leaves_empty_folder: bool = False  # obtain-raw makes --out's folder for its temp file
    needs_rasters: bool = False
    marks: tuple[pytest.MarkDecorator, ...] = field(default=())


# --- rasters ------------------------------------------------------------------------------


@functools.cache
def _shared_band(path: Path) -> tuple[np.ndarray, Affine, object]:
    """Band 1, transform and CRS of a shared raster (read once)."""
    with rasterio.open(path) as ds:
        return ds.read(1), ds.transform, ds.crs


def _raw_dir(
    root: Path, lamp: Writer | bool | None = None, dem: Writer | bool | None = None
) -> Path:
    """``root/raw`` holding the LAMP and DEM: copies of the shared rasters unless a writer
    is given for one of them (``False`` leaves that file out)."""
    raw = root / "raw"
    raw.mkdir()
    for name, source, writer in ((LAMP_FILE, SHARED_LAMP, lamp), (DEM_FILE, SHARED_DEM, dem)):
        if writer is None:
            shutil.copyfile(source, raw / name)
        elif callable(writer):
            writer(raw / name)
    return raw


def _grid(surface: str, **raw: Writer | bool) -> Build:
    """`gpal grid-surface` of a lunar surface on a raw folder with the given rasters."""

    def build(root: Path) -> list[str]:
        raw_dir = _raw_dir(root, **raw)
        out = root / "out" / f"{surface}.parquet"
        return ["grid-surface", "--surface", surface, "--raw-dir", str(raw_dir), "--out", str(out)]

    return build


def _truncated(path: Path) -> None:
    data = SHARED_LAMP.read_bytes()
    path.write_bytes(data[: len(data) // 2])


def _garbage(path: Path) -> None:
    path.write_bytes(b"II*\x00" + b"\x17" * 500)  # a TIFF magic number, then nonsense


def _lamp_bare(path: Path) -> None:
    """The LAMP values without any georeferencing (no transform, no CRS)."""
    write_geotiff(path, _shared_band(SHARED_LAMP)[0])


def _dem_bare(path: Path) -> None:
    write_geotiff(path, _shared_band(SHARED_DEM)[0])


def _dem_far(path: Path) -> None:
    """The DEM moved 100 km east: same CRS, no overlap with the LAMP raster."""
    data, transform, crs = _shared_band(SHARED_DEM)
    write_geotiff(path, data, Affine.translation(100_000, 0) @ transform, crs)


def _lamp_small(path: Path) -> None:
    """A 21 x 21-cell (5.25 km) window of the LAMP raster: too small for a 6 km crop."""
    data, transform, _ = _shared_band(SHARED_LAMP)
    write_geotiff(path, data[95:116, 95:116], transform @ Affine.translation(95, 95))


def _lamp_holes(path: Path) -> None:
    """Four nodata cells around the crater centre (col 105, row 106), symmetric, so the
    centre stays put and the 3 km crop has 4 of 169 cells missing."""
    data, transform, _ = _shared_band(SHARED_LAMP)
    data = data.copy()
    for row, col in ((106, 104), (106, 106), (105, 105), (107, 105)):
        data[row, col] = -9999.0
    write_geotiff(path, data, transform)


#: The small projected field of the catalog-entry cases: 40 x 30 cells of 100 m, top-left
#: corner (10 km, 20 km), f = x + 2 y (km) at each cell centre.
FIELD_CELL_M, FIELD_X0, FIELD_Y0, FIELD_ROWS, FIELD_COLS = 100.0, 10_000.0, 20_000.0, 30, 40
FIELD_TRANSFORM = Affine(FIELD_CELL_M, 0, FIELD_X0, 0, -FIELD_CELL_M, FIELD_Y0)


def _plane(path: Path, crs: object = MOON_CRS) -> None:
    cols, rows = np.meshgrid(np.arange(FIELD_COLS), np.arange(FIELD_ROWS))
    x_km = (FIELD_X0 + (cols + 0.5) * FIELD_CELL_M) / 1000
    y_km = (FIELD_Y0 - (rows + 0.5) * FIELD_CELL_M) / 1000
    write_geotiff(path, x_km + 2 * y_km, FIELD_TRANSFORM, crs)


def _plane_without_crs(path: Path) -> None:
    _plane(path, crs=None)


def _dem_west_half(path: Path) -> None:
    """Zero elevation under the western half of the field only."""
    write_geotiff(path, np.zeros((FIELD_ROWS, FIELD_COLS // 2)), FIELD_TRANSFORM, MOON_CRS)


def _entry_grid(
    entry: dict[str, object], field: Writer = _plane, dem: Writer | None = None
) -> Build:
    """`gpal grid-surface` of a surface ``plane`` added by one catalog entry (``entry``
    over a 1 km crop of the field raster), on the rasters the writers make."""

    def build(root: Path) -> list[str]:
        field(root / "field.tif")
        spec = {"kind": "raster", "raster": "field.tif", "half_width_km": 0.5, **entry}
        args = ["grid-surface", "--surface", "plane", "--catalog-json", json.dumps({"plane": spec})]
        args += ["--raster", str(root / "field.tif")]
        if dem is not None:
            dem(root / "dem.tif")
            args += ["--dem", str(root / "dem.tif")]
        return [*args, "--out", str(root / "out" / "plane.parquet")]

    return build


# --- other inputs ---------------------------------------------------------------------


def _out(root: Path, name: str, below_a_file: bool = False) -> Path:
    """Where a command writes: ``root/out/name``, or below a regular file ``root/file.txt``
    (an unwritable folder even for root, whom permission bits do not stop)."""
    if not below_a_file:
        return root / "out" / name
    blocker = root / "file.txt"
    blocker.write_text("not a folder\n")
    return blocker / "out" / name


def _obtain(mirror_files: dict[str, bytes], url: str | None = None, **out: bool) -> Build:
    """`gpal obtain-raw` of the LAMP file from a mirror holding ``mirror_files``."""

    def build(root: Path) -> list[str]:
        mirror = root / "mirror"
        mirror.mkdir()
        for relative, data in mirror_files.items():
            (mirror / relative).parent.mkdir(parents=True, exist_ok=True)
            (mirror / relative).write_bytes(data)
        args = ["obtain-raw", "--name", LAMP_FILE, "--sha256", LAMP_SHA256]
        args += ["--mirror", str(mirror), "--out", str(_out(root, LAMP_FILE, **out))]
        return args + (["--url", url] if url else [])

    return build


def _trial(
    *extra: str, surface: str = "parabola", lamp: Writer | None = None, **out: bool
) -> Build:
    """`gpal trial` of one gpal trial, ``extra`` arguments overriding the defaults; with
    ``lamp``, a lunar trial on a raw folder whose LAMP raster that writer makes."""

    def build(root: Path) -> list[str]:
        args = [*TRIAL, "--surface", surface, *extra]
        if lamp is not None:
            args += ["--raw-dir", str(_raw_dir(root, lamp=lamp))]
        return [*args, "--out", str(_out(root, "trace.parquet", **out))]

    return build


def _config(edit: Callable[[str], str]) -> Build:
    """A copy of the workflow whose config.yaml is edited; run as `snakemake -n`."""

    def build(root: Path) -> list[str]:
        workdir = copy_workflow(root / "workflow_copy")
        config = workdir / "workflow" / "config.yaml"
        text = config.read_text()
        edited = edit(text)
        assert edited != text, "the edit must change the config"
        config.write_text(edited)
        return [str(workdir)]

    return build


def _override(value: str) -> Build:
    """A copy of the workflow run with ``--config value``."""
    return lambda root: [str(copy_workflow(root / "workflow_copy")), "--config", value]


def _sub(old: str, new: str) -> Callable[[str], str]:
    return lambda text: text.replace(old, new, 1)


LUNAR = {"needs_rasters": True}
SNAKEMAKE = {"tool": "snakemake", "marks": (pytest.mark.pipeline,)}

CASES: dict[str, Case] = {
    # raw inputs (`gpal obtain-raw`, what rule obtain_raw runs)
    "raw file missing, no URL": Case(
        _obtain({"other/readme.txt": b"x"}),
        (LAMP_FILE, "not found", "no upstream URL", "raw_mirror", "GPAL_RAW_MIRROR"),
    ),
    "raw file checksum mismatch": Case(
        _obtain({f"lamp/{LAMP_FILE}": b"II*\x00 a corrupted copy"}),
        ("checksum mismatch", LAMP_FILE, f"expected {LAMP_SHA256}", "replace the file"),
        leaves_empty_folder=True,
    ),
    "raw file URL unreachable": Case(
        _obtain({}, url="http://127.0.0.1:9/lamp.tif"),
        ("cannot download http://127.0.0.1:9/lamp.tif", "set raw_mirror"),
        leaves_empty_folder=True,
    ),
    # rasters (`gpal grid-surface --raw-dir`, what rule grid_surface runs)
    "raw dir lacks the DEM": Case(
        _grid("lunar_3km", dem=False), (DEM_FILE, "not found under", "--raw-dir"), **LUNAR
    ),
    "truncated LAMP GeoTIFF": Case(
        _grid("lunar_3km", lamp=_truncated),
        ("LAMP raster", LAMP_FILE, "cannot be read", "replace it with an intact GeoTIFF"),
        **LUNAR,
    ),
    "corrupt DEM GeoTIFF": Case(
        _grid("lunar_6km", dem=_garbage),
        ("DEM raster", DEM_FILE, "cannot be read", "intact GeoTIFF"),
        **LUNAR,
    ),
    "LAMP without georeferencing": Case(
        _grid("lunar_3km", lamp=_lamp_bare),
        ("LAMP raster", "no geotransform", "use a georeferenced GeoTIFF"),
        **LUNAR,
    ),
    "DEM without georeferencing": Case(
        _grid("lunar_3km", dem=_dem_bare),
        ("DEM raster", "no georeferencing", "CRS and geotransform", "gdal_edit"),
        **LUNAR,
    ),
    "DEM and LAMP do not overlap": Case(
        _grid("lunar_3km", dem=_dem_far),
        ("does not overlap", DEM_FILE, LAMP_FILE, "use a DEM of the same site"),
        **LUNAR,
    ),
    "crop window outside the raster": Case(
        _grid("lunar_6km", lamp=_lamp_small),
        ("crop of 6 km", "does not fit", "21 x 21 cells", "reduce size_km to at most 5"),
        **LUNAR,
    ),
    "crop with missing cells": Case(
        _grid("lunar_3km", lamp=_lamp_holes),
        ("4 of 169 cells missing", "max_missing_fraction=0", "raise max_missing_fraction"),
        **LUNAR,
    ),
    "catalog entry: centre outside the raster": Case(
        _entry_grid({"centre": {"x_m": 0.0, "y_m": 0.0}}),
        ("centre (0, 0) m lies outside", "field.tif", "choose a centre inside it"),
    ),
    "catalog entry: raster without a CRS and none given": Case(
        _entry_grid({}, field=_plane_without_crs),
        ("field.tif has no CRS and none is configured", "give its catalog entry a crs"),
    ),
    "catalog entry: a band that does not exist": Case(
        _entry_grid({"band": 2}),
        ("has 1 band(s), band 2 does not exist", "set band to one between 1 and 1"),
    ),
    "catalog entry: DEM not covering the crop": Case(
        _entry_grid(
            {"dem": "dem.tif", "centre": {"x_m": 11_950.0, "y_m": 18_500.0}}, dem=_dem_west_half
        ),
        ("dem.tif does not cover 55 of 121 cells of the crop", "use a DEM that covers"),
    ),
    "DEM source without a CRS (derive-dem)": Case(
        lambda root: [
            *("derive-dem", "--source", str(write_geotiff(root / "s.tif", np.zeros((3, 3))))),
            *("--corner-xy-m", "0", "0", "--cell-m", "10", "--out", str(root / "out" / "d.tif")),
        ],
        ("DEM source", "s.tif", "has no CRS and none is configured", "set the DEM's crs"),
    ),
    "corrupt LAMP in a lunar trial": Case(
        _trial(surface="lunar_3km", lamp=_truncated),
        ("LAMP raster", "cannot be read", "intact GeoTIFF"),
        **LUNAR,
    ),
    # surfaces
    "unknown surface (grid-surface)": Case(
        lambda root: ["grid-surface", "--surface", "moon", "--out", str(root / "out" / "m.pq")],
        ("unknown surface 'moon'", "use one of parabola", "townsend_noisy", "lunar_6km"),
    ),
    "negative noise variance (grid-surface)": Case(
        lambda root: [
            *("grid-surface", "--surface", "parabola_noisy", "--noise-variance", "-0.1"),
            *("--out", str(root / "out" / "p.parquet")),
        ],
        ("parabola_noisy", "noise variance -0.1 is negative", "use a variance >= 0"),
    ),
    "negative noise variance (trial)": Case(
        _trial("--noise-variance", "-0.5", surface="townsend_noisy"),
        ("townsend_noisy", "noise variance -0.5 is negative", ">= 0"),
    ),
    "noise variance on a noiseless surface": Case(
        _trial("--noise-variance", "0.1"),
        ("--noise-variance applies to the noisy surfaces", "parabola_noisy"),
    ),
    # trial settings (test_cli.py covers horizon 0, global spiral, seed -1, budget 1.5)
    "horizon negative": Case(
        _trial("--horizon=-2"), ("horizon -2 is not valid for gpal", "positive integer")
    ),
    "horizon not an integer": Case(
        _trial("--horizon", "1.5"), ("horizon '1.5' is not valid for gpal", "positive integer")
    ),
    "horizon global for boustrophedon": Case(
        _trial("--strategy", "boustrophedon", "--horizon", "global"),
        ("horizon 'global' is not valid for boustrophedon", "use a positive integer"),
    ),
    "negative base seed": Case(
        _trial("--settings-json", '{"base_seed": -3}'),
        ("--settings-json: base_seed: -3 is less than the minimum of 0", "use an integer >= 0"),
    ),
    "budget fraction 0": Case(
        _trial("--settings-json", '{"budget_fraction": 0}'),
        ("--settings-json: budget_fraction: 0 is less than or equal", "in (0, 1], e.g. 0.5"),
    ),
    "budget fraction negative": Case(
        _trial("--settings-json", '{"budget_fraction": -0.25}'),
        ("budget_fraction: -0.25 is less than or equal", "in (0, 1], e.g. 0.5"),
    ),
    "n0 larger than the budget": Case(
        _trial("--settings-json", '{"n0": 50, "budget_fraction": 0.1}'),
        ("n0 = 50 is not below the budget of 45 samples on parabola", "lower n0"),
    ),
    "plugin step limit not a number": Case(
        _trial("--step-seconds", "nan"),
        ("--step-seconds nan is not a number of seconds in [0, 86400]", "or 0 for no limit"),
    ),
    "plugin step limit infinite": Case(
        _trial("--step-seconds", "inf"),
        ("--step-seconds inf is not a number of seconds in [0, 86400]", "or 0 for no limit"),
    ),
    "plugin step limit beyond a day": Case(
        _trial("--step-seconds", "1e10"),
        ("--step-seconds 1e+10 is not a number of seconds in [0, 86400]", "or 0 for no limit"),
    ),
    "plugin step limit negative": Case(
        _trial("--step-seconds=-1"),
        ("--step-seconds -1 is not a number of seconds in [0, 86400]", "or 0 for no limit"),
    ),
    # unwritable outputs
    "trial --out below a regular file": Case(
        _trial(below_a_file=True),
        ("output folder", "cannot be created", "file.txt is a file", "choose another --out"),
    ),
    "obtain-raw --out below a regular file": Case(
        _obtain({f"lamp/{LAMP_FILE}": b"x"}, below_a_file=True),
        ("output folder", "cannot be created", "file.txt is a file", "choose another --out"),
    ),
    "grid-surface --out in /proc": Case(
        lambda root: ["grid-surface", "--surface", "parabola", "--out", "/proc/gpal/p.parquet"],
        ("output folder /proc/gpal is not writable", "choose another --out"),
    ),
    # the workflow config (validated against src/gpal/config/config.schema.yaml)
    "config key typo under a strategy": Case(
        _config(_sub("gpal: {seeds: 6}", "gpal: {seedz: 6}")),
        ("config: unknown key 'seedz' under strategies.gpal", "allowed are fit, horizons, seeds"),
        **SNAKEMAKE,
    ),
    "config that is not valid YAML": Case(
        _config(_sub("\nnoise_model: gaussian", "\nnoise_model: [gaussian")),
        ("config: workflow/config.yaml line", "not valid YAML", "fix the syntax there"),
        **SNAKEMAKE,
    ),
    "config key typo at the top level": Case(
        _config(_sub("\nsurfaces:", "\nsurfacez:")),
        ("unknown key 'surfacez' at the top level", "allowed are", "surfaces"),
        **SNAKEMAKE,
    ),
    "config horizon 0": Case(
        _config(_sub("gpal: {seeds: 6}", 'gpal: {horizons: ["0", "3", "global"], seeds: 6}')),
        (
            "config: strategies.gpal.horizons.0",
            "'0' does not match",
            "config.schema.yaml",
        ),
        **SNAKEMAKE,
    ),
    "nested --config value (arrives as text)": Case(
        _override("trial={n0: 12}"),
        ("config: trial.n0: '12' is text, not integer", "--config", "--configfile"),
        **SNAKEMAKE,
    ),
    "config catalog entry with an unknown key": Case(
        _config(_sub("\ncatalog: {}", "\ncatalog: {moon: {kind: raster, radius: 3}}")),
        ("config: catalog: surface 'moon'", "radius", "catalog.schema.yaml"),
        **SNAKEMAKE,
    ),
    "config surface naming a file the config does not list": Case(
        _config(
            _sub(
                "\ncatalog: {}",
                "\ncatalog: {lunar_3km: {dem: other.tif}}",
            )
        ),
        ("surface 'lunar_3km' names dem 'other.tif'", "raw_files", "derived_dems"),
        **SNAKEMAKE,
    ),
    "config surface not in the catalog": Case(
        _config(_sub("\nsurfaces: [parabola,", "\nsurfaces: [moon, parabola,")),
        ("config: surfaces.0: 'moon' is not one of", "lunar_3km"),
        **SNAKEMAKE,
    ),
    "config strategy without a rule": Case(
        _config(_sub("\nstrategies:\n", '\nstrategies:\n  zigzag: {horizons: ["1"], seeds: 1}\n')),
        ("strategy 'zigzag' has no trial rule", "workflow/rules/strategies/zigzag.smk"),
        **SNAKEMAKE,
    ),
}


def _paths(root: Path) -> set[Path]:
    """Every file and folder under ``root`` except Snakemake's own bookkeeping folder."""
    return {p for p in root.rglob("*") if ".snakemake" not in p.relative_to(root).parts}


def _run(case: Case, args: list[str], root: Path) -> subprocess.CompletedProcess[str]:
    """Run the case's command (its inputs already built) in ``root``."""
    if case.tool == "snakemake":
        workdir, *extra = args
        return snakemake(Path(workdir), "-n", *extra, configfile=None, check=False, timeout=120)
    env = {k: v for k, v in os.environ.items() if k != "GPAL_RAW_MIRROR"}
    return gpal_in_process(*args, cwd=root, env=env)


def _params() -> list[object]:
    params = []
    for name, case in CASES.items():
        marks = list(case.marks)
        if case.needs_rasters:
            marks.append(pytest.mark.skipif(not HAVE_RASTERS, reason=f"no rasters in {MIRROR}"))
        params.append(pytest.param(case, id=name, marks=marks))
    return params


def test_there_are_enough_cases() -> None:
    assert len(CASES) >= 16


@pytest.mark.parametrize("case", _params())
def test_bad_input_fails_with_one_line_and_writes_nothing(case: Case, tmp_path: Path) -> None:
    args = case.build(tmp_path)
    before = _paths(tmp_path)
    result = _run(case, args, tmp_path)
    assert result.returncode != 0, result.stderr
    lines = stderr_lines(result.stderr)
    assert len(lines) == 1, result.stderr
    for needle in case.needles:
        assert needle in lines[0], (needle, lines[0])
    assert "Traceback" not in result.stderr
    new = _paths(tmp_path) - before  # no output, no temporary file, nothing else
    if case.leaves_empty_folder:
        new = {p for p in new if p.is_file() or any(q.is_file() for q in p.rglob("*"))}
    assert new == set(), new
    assert not any(Path(arg).exists() for arg in args if arg.startswith("/proc/gpal"))


@pytest.mark.pipeline
def test_an_unwritable_surfaces_folder_names_the_folder_and_a_pipeline_fix(
    tmp_path: Path,
) -> None:
    """Rule grid_surface on a data/surfaces/ that takes no new file (made immutable, which
    stops root too): its log holds one line naming the folder and a fix a Snakemake user
    can apply (the rule, not the user, chooses --out)."""
    workdir = copy_workflow(tmp_path / "run")
    surfaces = workdir / "data" / "surfaces"
    surfaces.mkdir(parents=True)
    target = f"data/surfaces/{PARABOLA_SURFACE}.parquet"
    with unwritable(surfaces, "the unwritable-folder tests"):
        result = snakemake(workdir, "-c1", target, configfile=PARABOLA, check=False)
    assert result.returncode != 0
    assert list(surfaces.iterdir()) == []
    log = workdir / PARABOLA_RESULTS / "logs" / "grid_surface" / f"{PARABOLA_SURFACE}.log"
    assert log.read_text().splitlines() == [
        "gpal: error: output folder data/surfaces is not writable (Operation not permitted): "
        "make data/surfaces writable and rerun (or, running gpal by hand, choose another --out)"
    ]
