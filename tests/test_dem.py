"""Tests of gpal.data.dem: the 240 m DEM derived from its public image, other encodings, errors.

The public image ``height_rg.png`` and the GeoTIFF decoded from it are read in place
from the raw-data mirror (GPAL_RAW_MIRROR, default ``<repo>/../shared/data``); the
other rasters are small files written to ``tmp_path``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import rasterio
from rasterio.transform import Affine
from rasters import MOON_CRS, write_geotiff
from workflow_runs import shared_mirror

from gpal.data.dem import DERIVED_NODATA, DemRecipe, Window, derive_dem
from gpal.data.lunar import RasterError

MIRROR = shared_mirror()
PNG = MIRROR / "dem" / "height_rg.png"
SHARED_DEM = MIRROR / "dem" / "Shoemaker_LOLA_240m_DEM.tif"

#: The decoding of workflow/config.yaml's default derived DEM (data/README.md).
HEIGHT_RG = DemRecipe(
    encoding="red_green",
    scale=12524 / 65535,
    offset=-5499.0,
    crs=MOON_CRS,
    corner_xy_m=(-184320.0, 184320.0),
    cell_m=240.0,
    window=Window(row=484, col=831, height=228, width=223),
)

shared = pytest.mark.skipif(
    not (PNG.is_file() and SHARED_DEM.is_file()),
    reason=f"height_rg.png or the shared DEM not found under {MIRROR} (set GPAL_RAW_MIRROR)",
)


def test_config_scale_is_the_documented_fraction() -> None:
    """The config writes the scale as a decimal; it must be the float 12524 / 65535."""
    import yaml

    config = yaml.safe_load((Path(__file__).parents[1] / "workflow" / "config.yaml").read_text())
    entry = config["derived_dems"][SHARED_DEM.name]
    assert entry["scale"] == 12524 / 65535
    assert (entry["offset"], entry["cell_m"], tuple(entry["corner_xy_m"])) == (
        HEIGHT_RG.offset,
        HEIGHT_RG.cell_m,
        HEIGHT_RG.corner_xy_m,
    )
    assert Window(**entry["window"]) == HEIGHT_RG.window
    assert entry["crs"] == HEIGHT_RG.crs


@shared
def test_height_rg_decodes_to_the_shared_dem_bit_for_bit(tmp_path: Path) -> None:
    out = tmp_path / "derived" / "dem.tif"
    assert derive_dem(PNG, HEIGHT_RG, out) == (228, 223)
    with rasterio.open(out) as got, rasterio.open(SHARED_DEM) as want:
        assert got.read(1).tobytes() == want.read(1).tobytes()
        assert got.dtypes == want.dtypes == ("float32",)
        assert got.transform == want.transform
        assert got.crs.to_wkt() == want.crs.to_wkt()
        assert got.nodata == want.nodata == DERIVED_NODATA
    assert [p.name for p in out.parent.iterdir()] == ["dem.tif"]  # no temporary file left


def test_band_encoding_scale_offset_nodata_on_an_int16_dem(tmp_path: Path) -> None:
    """An int16 DEM, value x 0.5 = metres, nodata 32767 (the paper's 5 m product's form)."""
    stored = np.array([[0, 2, 4], [-6, 32767, 10]], dtype=np.int16)
    source = tmp_path / "dem5m.tif"
    transform = Affine(5.0, 0.0, 1000.0, 0.0, -5.0, 2000.0)
    with rasterio.open(
        source, "w", driver="GTiff", height=2, width=3, count=1, dtype="int16",
        crs=MOON_CRS, transform=transform, nodata=32767,
    ) as ds:  # fmt: skip
        ds.write(stored, 1)
    out = tmp_path / "dem.tif"
    derive_dem(source, DemRecipe(scale=0.5, offset=-1.0), out)
    with rasterio.open(out) as ds, rasterio.open(source) as src:
        np.testing.assert_array_equal(
            ds.read(1), np.array([[-1, 0, 1], [-4, DERIVED_NODATA, 4]], dtype=np.float32)
        )
        assert ds.transform == transform
        assert ds.crs.to_wkt() == src.crs.to_wkt()


def test_window_shifts_the_georeferencing(tmp_path: Path) -> None:
    data = np.arange(20, dtype=np.float32).reshape(4, 5)
    source = write_geotiff(tmp_path / "s.tif", data, Affine(10, 0, 0, 0, -10, 100), MOON_CRS)
    out = tmp_path / "dem.tif"
    derive_dem(source, DemRecipe(window=Window(row=1, col=2, height=2, width=3)), out)
    with rasterio.open(out) as ds:
        np.testing.assert_array_equal(ds.read(1), data[1:3, 2:5])
        assert ds.transform == Affine(10, 0, 20, 0, -10, 90)


def _georeferenced(path: Path) -> Path:
    return write_geotiff(path, np.zeros((4, 5)), Affine(10, 0, 0, 0, -10, 100), MOON_CRS)


@pytest.mark.parametrize(
    ("make", "recipe", "needles"),
    [
        (_georeferenced, DemRecipe(band=2), ("has 1 band(s)", "needs band 2", "set band")),
        (_georeferenced, DemRecipe(encoding="red_green"), ("has 1 band(s)", "red_green")),
        (
            _georeferenced,
            DemRecipe(window=Window(row=2, col=0, height=3, width=5)),
            ("rows 2..4", "reaches past", "4 rows x 5 columns", "inside the image"),
        ),
        (
            lambda p: write_geotiff(p, np.zeros((4, 5))),
            DemRecipe(crs=MOON_CRS),
            ("has no geotransform", "corner_xy_m", "cell_m"),
        ),
        (
            lambda p: write_geotiff(p, np.zeros((4, 5)), Affine(10, 0, 0, 0, -10, 100)),
            DemRecipe(),
            ("has no CRS and none is configured", "set the DEM's crs"),
        ),
        (_georeferenced, DemRecipe(crs="+proj=nonsense"), ("is not a valid CRS", "PROJ string")),
        (lambda p: p, DemRecipe(), ("does not exist",)),
    ],
    ids=["band", "red_green one band", "window", "no transform", "no crs", "bad crs", "missing"],
)
def test_bad_source_is_one_line_and_writes_nothing(
    tmp_path: Path, make, recipe: DemRecipe, needles: tuple[str, ...]
) -> None:
    source = make(tmp_path / "source.tif")
    out = tmp_path / "out" / "dem.tif"
    with pytest.raises(RasterError) as exc:
        derive_dem(source, recipe, out)
    assert "\n" not in str(exc.value)
    for needle in needles:
        assert needle in str(exc.value), str(exc.value)
    assert not out.parent.exists()


@pytest.mark.parametrize(
    ("kwargs", "needle"),
    [
        ({"scale": 0.0}, "scale non-zero"),
        ({"corner_xy_m": (0.0, 0.0)}, "go together"),
        ({"corner_xy_m": (0.0, 0.0), "cell_m": -1.0}, "positive number"),
        ({"window": Window(row=-1, col=0, height=1, width=1)}, "row, col >= 0"),
        ({"encoding": "rgb"}, "use one of band, red_green"),
    ],
)
def test_bad_recipe_is_refused_before_any_io(kwargs: dict[str, object], needle: str) -> None:
    with pytest.raises(RasterError, match=needle):
        DemRecipe(**kwargs)  # type: ignore[arg-type]


@pytest.mark.pipeline
def test_the_config_points_the_pipeline_at_a_user_int16_dem(tmp_path: Path) -> None:
    """A raw_files entry and a derived_dems entry (scale, offset, nodata) are all it takes:
    rule derive_dem decodes an int16 DEM whose value x 0.5 is metres and whose nodata
    32767 the file itself does not declare (so only the configured nodata can mask it)."""
    import hashlib

    import yaml
    from workflow_runs import copy_workflow, snakemake

    stored = np.array([[0, 2, 4], [-6, 32767, 10]], dtype=np.int16)
    mirror = tmp_path / "mirror"
    mirror.mkdir()
    source = mirror / "dem5m.tif"
    transform = Affine(5.0, 0.0, 1000.0, 0.0, -5.0, 2000.0)
    with rasterio.open(
        source, "w", driver="GTiff", height=2, width=3, count=1, dtype="int16",
        crs=MOON_CRS, transform=transform,
    ) as ds:  # fmt: skip
        ds.write(stored, 1)
    workdir = copy_workflow(tmp_path / "run")
    config = {
        "raw_files": {source.name: {"sha256": hashlib.sha256(source.read_bytes()).hexdigest()}},
        "derived_dems": {
            "dem5m_m.tif": {"source": source.name, "scale": 0.5, "offset": -1.0, "nodata": 32767}
        },
    }
    (workdir / "user_dem.yaml").write_text(yaml.safe_dump(config))
    snakemake(workdir, "-j1", "data/derived/dem5m_m.tif", configfile="user_dem.yaml", mirror=mirror)
    with rasterio.open(workdir / "data" / "derived" / "dem5m_m.tif") as ds:
        np.testing.assert_array_equal(
            ds.read(1), np.array([[-1, 0, 1], [-4, DERIVED_NODATA, 4]], dtype=np.float32)
        )
        assert ds.transform == transform and ds.nodata == DERIVED_NODATA
