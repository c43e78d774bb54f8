"""The surface catalog as data: the shipped entries, extending it, raster surfaces from
any georeferenced GeoTIFF, and every bad raster entry as one line.

The shipped lunar entries are checked against digests of the surfaces the hard-coded
definitions built (cells, truth, elevation), from the rasters of the raw-data mirror;
the other rasters are small GeoTIFFs written here, holding a known analytic field on a
polar stereographic grid.
"""

from __future__ import annotations

import hashlib
import json
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import rasterio
from rasterio.transform import Affine
from rasters import MOON_CRS, write_geotiff
from workflow_runs import shared_mirror

from gpal.data.dem import DemRecipe, Window, derive_dem
from gpal.data.lunar import RasterError
from gpal.data.surfaces import (
    CATALOG,
    DEM_FILE,
    LAMP_FILE,
    CatalogError,
    build_surface,
    load_catalog,
)

MIRROR = shared_mirror()
PNG = MIRROR / "dem" / "height_rg.png"
LAMP = MIRROR / "lamp" / LAMP_FILE

#: SHA-256 of (x1, x2, truth, elevation) as float64 of the lunar surfaces as built by the
#: hard-coded surface definitions these catalog entries replace.
LUNAR_DIGESTS = {
    "lunar_3km": "058ce98e133956b7c641b9778d112fa5630f6d7ab9b81cb2fbe0e1d2e9cecc69",
    "lunar_6km": "8bd9a658786178d1ee839d48d3f61364020e97a9963b364ca3874b3f4751fa99",
}

#: A 40 x 30-cell field of 100 m cells, top-left corner (10 km, 20 km), in the lunar
#: polar stereographic CRS: f(x, y) = x / 1000 + 2 y / 1000 (km) at each cell centre.
CELL_M, X0, Y0, ROWS, COLS = 100.0, 10_000.0, 20_000.0, 30, 40


def _field(path: Path, crs: object = MOON_CRS) -> Path:
    cols, rows = np.meshgrid(np.arange(COLS), np.arange(ROWS))
    x, y = X0 + (cols + 0.5) * CELL_M, Y0 - (rows + 0.5) * CELL_M
    transform = Affine(CELL_M, 0, X0, 0, -CELL_M, Y0)
    return write_geotiff(path, x / 1000 + 2 * y / 1000, transform, crs)


def _entry(**keys: object) -> dict[str, object]:
    return {"kind": "raster", "raster": "field.tif", "half_width_km": 0.5, **keys}


def _digest(surface) -> str:
    h = hashlib.sha256()
    for a in (surface.grid.x1, surface.grid.x2, surface.truth, surface.elevation):
        h.update(np.ascontiguousarray(a, dtype=np.float64).tobytes())
    return h.hexdigest()


def test_shipped_catalog_has_the_papers_six_surfaces_then_the_followups_three() -> None:
    assert list(CATALOG) == [
        "parabola",
        "parabola_noisy",
        "townsend",
        "townsend_noisy",
        "lunar_3km",
        "lunar_6km",
        "parabola_uniform",
        "townsend_coarse_uniform",
        "lunar_6km_uniform",
    ]
    assert CATALOG["townsend_noisy"].noise_variance == 0.02
    lunar = CATALOG["lunar_6km"]
    assert (lunar.raster_file, lunar.dem_file, lunar.size_km) == (LAMP_FILE, DEM_FILE, 6.0)
    assert lunar.raster_crs == MOON_CRS and lunar.centre_xy_m is None


@pytest.mark.skipif(not (PNG.is_file() and LAMP.is_file()), reason=f"no rasters in {MIRROR}")
@pytest.mark.parametrize("name", sorted(LUNAR_DIGESTS))
def test_lunar_entries_equal_the_hard_coded_surfaces(name: str, tmp_path: Path) -> None:
    """Built from the LAMP raster and the DEM derived from its public image."""
    dem = tmp_path / DEM_FILE
    recipe = DemRecipe(
        encoding="red_green",
        scale=12524 / 65535,
        offset=-5499.0,
        crs=MOON_CRS,
        corner_xy_m=(-184320.0, 184320.0),
        cell_m=240.0,
        window=Window(484, 831, 228, 223),
    )
    derive_dem(PNG, recipe, dem)
    surface = build_surface(CATALOG[name], {"lamp": LAMP, "dem": dem})
    assert _digest(surface) == LUNAR_DIGESTS[name]


def test_a_raster_entry_maps_a_known_field(tmp_path: Path) -> None:
    field = _field(tmp_path / "field.tif")
    centre = {"x_m": X0 + 20.5 * CELL_M, "y_m": Y0 - 10.5 * CELL_M}  # cell (col 20, row 10)
    spec = load_catalog({"plane": _entry(centre=centre)})["plane"]
    surface = build_surface(spec, {"lamp": field})
    assert surface.grid.shape == (11, 11) and surface.elevation is None
    np.testing.assert_allclose(surface.grid.x1, np.arange(-5, 6) * 0.1)
    assert surface.describe()["centre_pixel"] == {"col": 20, "row": 10}
    # x1 runs east with the columns, x2 south with the rows (LAMP row * dx)
    x_km = (X0 + 20.5 * CELL_M) / 1000 + surface.grid.coords[:, 0]
    y_km = (Y0 - 10.5 * CELL_M) / 1000 - surface.grid.coords[:, 1]
    np.testing.assert_allclose(surface.truth, x_km + 2 * y_km, rtol=0, atol=1e-5)


def test_followup_surfaces_are_the_followups_grids_with_the_scripts_noise() -> None:
    """Parabola [-1:0.1:1]^2, Townsend [-2.5:0.25:2.5]^2, the 6 km crop; U[0, sqrt(0.02))."""
    parabola = build_surface(CATALOG["parabola_uniform"])
    townsend = build_surface(CATALOG["townsend_coarse_uniform"])
    for surface, side, dx in ((parabola, 1.0, 0.1), (townsend, 2.5, 0.25)):
        assert surface.grid.shape == (21, 21) and surface.grid.dx == pytest.approx(dx)
        assert (surface.grid.x1[0], surface.grid.x1[-1]) == (-side, side)
        noise = surface.observed(np.random.default_rng(0)) - surface.truth
        assert noise.min() >= 0 and noise.max() < np.sqrt(0.02)
    x1, x2 = townsend.grid.coords[:, 0], townsend.grid.coords[:, 1]
    np.testing.assert_allclose(
        townsend.truth, -(np.cos((x1 - 0.1) * x2) ** 2) - x1 * np.sin(3 * x1 + x2)
    )
    lunar = CATALOG["lunar_6km_uniform"]
    assert (lunar.noise_model, lunar.noise_variance) == ("uniform", 0.02)
    assert (
        replace(lunar, name="lunar_6km", noise_model="none", noise_variance=0.0)
        == CATALOG["lunar_6km"]
    )


def test_an_analytic_entry_may_choose_its_spacing_but_not_a_broken_one() -> None:
    catalog = load_catalog({"bowl": {"kind": "parabola", "dx": 0.5}})
    assert build_surface(catalog["bowl"]).grid.shape == (5, 5)
    with pytest.raises(CatalogError, match=r"dx 0\.3 does not divide the side 2 "):
        load_catalog({"bowl": {"kind": "parabola", "dx": 0.3}})
    with pytest.raises(CatalogError, match="surface 'crop'"):
        load_catalog({"crop": _entry(dx=0.25)})


def test_extending_and_overriding_the_catalog() -> None:
    catalog = load_catalog({"plane": _entry(), "lunar_3km": {"half_width_km": 1.0}})
    assert set(catalog) == {*CATALOG, "plane"}
    assert catalog["lunar_3km"].size_km == 2.0 and catalog["lunar_3km"].dem_file == DEM_FILE
    assert CATALOG["lunar_3km"].size_km == 3.0  # the shipped catalog is untouched


@pytest.mark.parametrize(
    ("extra", "needles"),
    [
        ({"plane": _entry(radius=3)}, ("surface 'plane'", "radius", "catalog.schema.yaml")),
        ({"plane": {"kind": "raster"}}, ("'raster' is a required property",)),
        ({"plane": _entry(centre="middle")}, ("centre", "is not valid")),
        ({"plane": _entry(half_width_km=0)}, ("half_width_km",)),
        ({"Plane!": _entry()}, ("surface name 'Plane!' is not valid",)),
        ({"parabola": {"dem": "x.tif"}}, ("surface 'parabola'", "should not be valid")),
    ],
    ids=["unknown key", "no raster", "bad centre", "zero half width", "bad name", "dem on formula"],
)
def test_bad_catalog_entry_is_one_line(extra: dict, needles: tuple[str, ...]) -> None:
    with pytest.raises(CatalogError) as exc:
        load_catalog(extra)
    assert "\n" not in str(exc.value)
    for needle in needles:
        assert needle in str(exc.value), str(exc.value)


def _dem_west_half(path: Path) -> Path:
    """A DEM covering only the western half of the field raster."""
    transform = Affine(CELL_M, 0, X0, 0, -CELL_M, Y0)
    return write_geotiff(path, np.zeros((ROWS, COLS // 2)), transform, MOON_CRS, nodata=None)


def _holes(path: Path) -> Path:
    """The field with two nodata cells inside the default crop."""
    field = _field(path)
    with rasterio.open(field, "r+") as ds:
        data = ds.read(1)
        data[14:16, 20] = -9999.0
        ds.write(data, 1)
    return field


@pytest.mark.parametrize(
    ("entry", "make", "needles"),
    [
        (
            _entry(centre={"x_m": 0.0, "y_m": 0.0}),
            _field,
            ("centre (0, 0) m lies outside", "x 10000..14000 m", "choose a centre inside it"),
        ),
        (
            _entry(half_width_km=1.6),
            _field,
            ("does not fit", "reduce size_km to at most"),
        ),
        (_entry(), _holes, ("2 of 121 cells missing", "max_missing_fraction")),
        (_entry(), lambda p: _field(p, crs=None), ("has no CRS and none is configured",)),
        (_entry(band=2), _field, ("has 1 band(s), band 2 does not exist", "set band")),
        (
            _entry(dem="dem.tif", centre={"x_m": X0 + 1950.0, "y_m": Y0 - 1500.0}),
            _field,
            ("does not cover 55 of 121 cells of the crop", "use a DEM that covers"),
        ),
    ],
    ids=["centre outside", "crop past the edge", "nodata", "no crs", "no such band", "dem short"],
)
def test_bad_raster_entry_is_one_line(tmp_path: Path, entry, make, needles) -> None:
    field = make(tmp_path / "field.tif")
    spec = load_catalog({"plane": entry})["plane"]
    files = {"lamp": field, "dem": _dem_west_half(tmp_path / "dem.tif")}
    with pytest.raises(RasterError) as exc:
        build_surface(spec, files)
    assert "\n" not in str(exc.value)
    for needle in needles:
        assert needle in str(exc.value), str(exc.value)


def test_gpal_trial_on_a_surface_added_by_one_entry(tmp_path: Path) -> None:
    field = _field(tmp_path / "field.tif")
    out = tmp_path / "trace.parquet"
    entry = {"plane": _entry(noise_model="gaussian", noise_variance=0.01)}
    args = ["trial", "--surface", "plane", "--catalog-json", json.dumps(entry)]
    args += ["--raster", str(field), "--strategy", "gpal", "--horizon", "1", "--seed", "0"]
    args += ["--fit", "fast", "--settings-json", '{"n0": 5, "budget_fraction": 0.2}']
    result = subprocess.run(
        [sys.executable, "-m", "gpal.cli", *args, "--out", str(out)],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert result.returncode == 0, result.stderr
    trace = pd.read_parquet(out)
    assert len(trace) == 25  # ceil(0.2 * 121)
    assert trace["rmse_true"].notna().sum() == 21  # a model from n0 = 5 samples on


#: Two surfaces the default grid does not have, each one config entry: the crater's
#: elevation itself (the derived DEM as the mapped field) and a LAMP crop centred
#: about 4 km north-west of the default centre, still on the crater floor.
NEW_SURFACES = {
    "crater_elevation_6km": {
        "kind": "raster",
        "raster": DEM_FILE,
        "half_width_km": 3.0,
        "dem": DEM_FILE,
    },
    "lamp_floor_3km": {
        "kind": "raster",
        "raster": LAMP_FILE,
        "crs": MOON_CRS,
        "centre": {"x_m": 38000.0, "y_m": 44000.0},
        "half_width_km": 1.5,
        "dem": DEM_FILE,
    },
}


@pytest.mark.pipeline
@pytest.mark.skipif(not (PNG.is_file() and LAMP.is_file()), reason=f"no rasters in {MIRROR}")
def test_pipeline_runs_trials_on_surfaces_added_in_the_config(tmp_path: Path) -> None:
    """From a mirror holding only the LAMP raster and height_rg.png (no DEM GeoTIFF)."""
    import yaml
    from workflow_runs import copy_workflow, snakemake

    mirror = tmp_path / "mirror"
    mirror.mkdir()
    for source in (LAMP, PNG):
        (mirror / source.name).symlink_to(source)
    workdir = copy_workflow(tmp_path / "run")
    config = {
        "catalog": NEW_SURFACES,
        "surfaces": sorted(NEW_SURFACES),
        "trial": {"budget_fraction": 0.12, "fit": {"mode": "fast"}},
    }
    (workdir / "new_surfaces.yaml").write_text(yaml.safe_dump(config))
    traces = [
        f"results/traces/surface={name}/strategy=gpal/horizon=1/seed=0.parquet"
        for name in sorted(NEW_SURFACES)
    ]
    snakemake(workdir, "-j2", *traces, configfile="new_surfaces.yaml", mirror=mirror)
    for path, cells in zip(traces, (625, 169), strict=True):
        trace = pd.read_parquet(workdir / path)
        assert len(trace) == int(np.ceil(0.12 * cells))
        assert trace["rmse_true"].notna().any()
    assert not (workdir / "data" / "raw" / DEM_FILE).exists()  # derived, not obtained
    assert (workdir / "data" / "derived" / DEM_FILE).is_file()
