"""Tests of gpal.data.lunar: the paper's crop on the shared rasters, and every RasterError.

The shared rasters are read in place from the raw-data mirror (env var
GPAL_RAW_MIRROR, default ``<repo>/../shared/data``) and never copied into the repo;
bad rasters are written to ``tmp_path`` with rasterio.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
import rasterio
from rasterio.transform import Affine
from rasters import MOON_CRS, write_geotiff

from gpal.data.lunar import RasterCrop, RasterError, crop_lunar

RAW_MIRROR = Path(
    os.environ.get("GPAL_RAW_MIRROR", Path(__file__).resolve().parents[2] / "shared" / "data")
)
LAMP = RAW_MIRROR / "lamp" / "Shoemaker_250mLAMP-OnOffRatio.tif"
DEM = RAW_MIRROR / "dem" / "Shoemaker_LOLA_240m_DEM.tif"

shared = pytest.mark.skipif(
    not (LAMP.is_file() and DEM.is_file()),
    reason=f"shared rasters not found under {RAW_MIRROR} (set GPAL_RAW_MIRROR)",
)


def _read(path: Path) -> tuple[np.ndarray, Affine, float | None]:
    """Band 1, transform and nodata of a raster (to derive bad copies of it)."""
    with rasterio.open(path) as ds:
        return ds.read(1), ds.transform, ds.nodata


def _assert_one_line(exc: pytest.ExceptionInfo[RasterError], *needles: str) -> None:
    """The message is a single line and names the problem (all needles present)."""
    msg = str(exc.value)
    assert "\n" not in msg
    for needle in needles:
        assert needle in msg, msg


def _shared_crop(size_km: float, **kwargs: object) -> RasterCrop:
    return crop_lunar(LAMP, DEM, size_km, lamp_crs=MOON_CRS, **kwargs)


# --- the paper's crop on the shared rasters -------------------------------------------


@shared
@pytest.mark.parametrize(
    ("size_km", "n_side", "lamp_max"),
    [(3.0, 13, 1.0780), (6.0, 25, 1.1330)],
)
def test_shared_crop_figures(size_km: float, n_side: int, lamp_max: float) -> None:
    crop = _shared_crop(size_km)
    assert crop.truth.shape == crop.elevation_km.shape == (n_side, n_side)
    assert crop.truth.size == n_side**2  # 169 and 625
    assert np.isfinite(crop.truth).all() and np.isfinite(crop.elevation_km).all()
    assert crop.truth.min() == pytest.approx(0.6288, abs=1e-4)
    assert crop.truth.max() == pytest.approx(lamp_max, abs=1e-4)
    assert (crop.centre_col, crop.centre_row) == (105, 106)
    assert crop.dx_km == pytest.approx(0.25)
    assert crop.centre_xy_m == pytest.approx((15875 + 105.5 * 250, 67375 - 106.5 * 250))
    i1, i2 = np.unravel_index(np.argmin(crop.truth), crop.truth.shape)
    assert (crop.x1[i1], crop.x2[i2]) == pytest.approx((1.0, 0.5))
    assert crop.elevation_km[i1, i2] == pytest.approx(0.04, abs=0.01)


@shared
def test_shared_crop_axes_and_orientation() -> None:
    crop = _shared_crop(3.0)
    expected = np.arange(-6, 7) * 0.25
    np.testing.assert_allclose(crop.x1, expected)
    np.testing.assert_allclose(crop.x2, expected)
    c1, c2 = int(np.argmin(np.abs(crop.x1))), int(np.argmin(np.abs(crop.x2)))
    assert crop.elevation_km[c1, c2] == 0.0
    lamp, _, _ = _read(LAMP)
    # truth[i1, i2] is (x1 = column offset, x2 = row offset): transposed raster block.
    np.testing.assert_array_equal(crop.truth, lamp[100:113, 99:112].T.astype(np.float64))
    assert "1737400" in crop.crs_wkt


# --- small synthetic rasters (own grid, CRS in the file) ------------------------------


def _synthetic_pair(tmp_path: Path, lamp_crs_in_file: str | None = MOON_CRS) -> tuple[Path, Path]:
    """A 41 x 41 LAMP grid (250 m) and a covering DEM on a 240 m grid, tilted plane.

    DEM z (m) = 0.01 * easting - 0.02 * northing, so any linear resampling reproduces
    it exactly while picking the nearest 240 m pixel (striding) would not.
    """
    lamp_t = Affine(250, 0, 20_000, 0, -250, 60_000)
    rows, cols = np.mgrid[0:41, 0:41]
    lamp = write_geotiff(
        tmp_path / "lamp.tif", 1.0 + 0.001 * cols + 0.002 * rows, lamp_t, lamp_crs_in_file
    )
    dem_t = Affine(240, 0, 19_040, 0, -240, 60_960)
    r, c = np.mgrid[0:52, 0:52]
    east, north = dem_t @ (c + 0.5, r + 0.5)
    dem = write_geotiff(tmp_path / "dem.tif", 0.01 * east - 0.02 * north, dem_t, MOON_CRS)
    return lamp, dem


def test_file_crs_used_and_dem_resampled(tmp_path: Path) -> None:
    lamp, dem = _synthetic_pair(tmp_path)
    crop = crop_lunar(lamp, dem, 2.0)
    assert (crop.centre_col, crop.centre_row) == (20, 20)
    assert crop.truth.shape == (9, 9)
    x1, x2 = np.meshgrid(crop.x1, crop.x2, indexing="ij")
    # east = xc + 1000 x1, north = yc - 1000 x2 (rows go south): z_rel = 10 x1 + 20 x2 (m).
    np.testing.assert_allclose(crop.elevation_km * 1000, 10 * x1 + 20 * x2, atol=0.05)
    np.testing.assert_allclose(crop.truth, 1.0 + 0.001 * (20 + 4 * x1) + 0.002 * (20 + 4 * x2))


def test_lamp_crs_overrides_file_crs(tmp_path: Path) -> None:
    lamp, dem = _synthetic_pair(tmp_path)
    crop = crop_lunar(lamp, dem, 1.0, lamp_crs=MOON_CRS.replace("1737400", "1737500"))
    assert "1737500" in crop.crs_wkt


def test_missing_cells_refused_or_nan(tmp_path: Path) -> None:
    lamp, dem = _synthetic_pair(tmp_path)
    data, transform, _ = _read(lamp)
    data[21, 22] = data[18, 20] = data[20, 23] = -9999.0  # inside the 2 km crop, not the centre
    holey = write_geotiff(tmp_path / "holey.tif", data, transform, MOON_CRS)
    with pytest.raises(RasterError) as exc:
        crop_lunar(holey, dem, 2.0)
    _assert_one_line(exc, "3 of 81 cells missing", "max_missing_fraction")
    crop = crop_lunar(holey, dem, 2.0, max_missing_fraction=0.05)
    assert np.isnan(crop.truth).sum() == 3
    assert np.isnan(crop.truth[4 + 2, 4 + 1])  # (col 22, row 21) -> (x1 +0.5, x2 +0.25)
    assert np.array_equal(np.isnan(crop.truth), np.isnan(crop.elevation_km))


def test_dem_nodata_respected(tmp_path: Path) -> None:
    """A DEM nodata block leaves crop cells missing instead of blending in -9999."""
    lamp, dem = _synthetic_pair(tmp_path)
    data, transform, _ = _read(dem)
    data[10:16, 10:16] = -9999.0  # DEM pixels under LAMP rows/cols ~6-12, away from the centre
    holey = write_geotiff(tmp_path / "dem_holey.tif", data, transform, MOON_CRS)
    with pytest.raises(RasterError) as exc:
        crop_lunar(lamp, holey, 8.0)
    _assert_one_line(exc, "does not cover 36 of 1089 cells", "max_missing_fraction")
    crop = crop_lunar(lamp, holey, 8.0, max_missing_fraction=0.5)
    assert np.isnan(crop.elevation_km).any()
    assert np.nanmin(crop.elevation_km) > -1.0  # no -9999 m leaked into the bilinear mix


# --- errors -----------------------------------------------------------------------------


def test_missing_lamp_file(tmp_path: Path) -> None:
    _, dem = _synthetic_pair(tmp_path)
    with pytest.raises(RasterError) as exc:
        crop_lunar(tmp_path / "nope.tif", dem, 3.0, lamp_crs=MOON_CRS)
    _assert_one_line(exc, "LAMP", "nope.tif", "does not exist")


def test_missing_dem_file(tmp_path: Path) -> None:
    lamp, _ = _synthetic_pair(tmp_path)
    with pytest.raises(RasterError) as exc:
        crop_lunar(lamp, tmp_path / "nodem.tif", 1.0)
    _assert_one_line(exc, "DEM", "nodem.tif", "does not exist")


@shared
def test_truncated_lamp(tmp_path: Path) -> None:
    bad = tmp_path / "truncated.tif"
    bad.write_bytes(LAMP.read_bytes()[: LAMP.stat().st_size // 2])
    with pytest.raises(RasterError) as exc:
        crop_lunar(bad, DEM, 3.0, lamp_crs=MOON_CRS)
    _assert_one_line(exc, "LAMP", "truncated.tif", "cannot be read")


@shared
def test_corrupt_lamp_blocks(tmp_path: Path) -> None:
    """Header intact, data tiles overwritten: the error surfaces on reading, not opening."""
    raw = bytearray(LAMP.read_bytes())
    raw[2000:60000] = b"\xff" * 58000
    bad = tmp_path / "corrupt.tif"
    bad.write_bytes(bytes(raw))
    with pytest.raises(RasterError) as exc:
        crop_lunar(bad, DEM, 3.0, lamp_crs=MOON_CRS)
    _assert_one_line(exc, "LAMP", "corrupt.tif", "cannot be read")


def test_corrupt_dem(tmp_path: Path) -> None:
    lamp, _ = _synthetic_pair(tmp_path)
    bad = tmp_path / "garbage.tif"
    bad.write_bytes(b"II*\x00" + b"\x17" * 500)
    with pytest.raises(RasterError) as exc:
        crop_lunar(lamp, bad, 1.0)
    _assert_one_line(exc, "DEM", "garbage.tif", "cannot be read")


@shared
def test_lamp_without_crs_and_no_config() -> None:
    with pytest.raises(RasterError) as exc:
        crop_lunar(LAMP, DEM, 3.0)
    _assert_one_line(exc, "no CRS", "catalog entry a crs")


def test_invalid_lamp_crs(tmp_path: Path) -> None:
    lamp, dem = _synthetic_pair(tmp_path, lamp_crs_in_file=None)
    with pytest.raises(RasterError) as exc:
        crop_lunar(lamp, dem, 1.0, lamp_crs="+proj=nonsense")
    _assert_one_line(exc, "not a valid CRS", "catalog entry's crs")


@pytest.mark.filterwarnings("ignore::rasterio.errors.NotGeoreferencedWarning")
def test_lamp_without_transform(tmp_path: Path) -> None:
    _, dem = _synthetic_pair(tmp_path)
    bare = write_geotiff(tmp_path / "bare.tif", np.ones((20, 20)))
    with pytest.raises(RasterError) as exc:
        crop_lunar(bare, dem, 1.0, lamp_crs=MOON_CRS)
    _assert_one_line(exc, "LAMP", "no geotransform")


@pytest.mark.filterwarnings("ignore::rasterio.errors.NotGeoreferencedWarning")
def test_dem_without_georeferencing(tmp_path: Path) -> None:
    lamp, _ = _synthetic_pair(tmp_path)
    bare = write_geotiff(tmp_path / "bare_dem.tif", np.zeros((50, 50)))
    with pytest.raises(RasterError) as exc:
        crop_lunar(lamp, bare, 1.0)
    _assert_one_line(exc, "DEM", "no georeferencing")


def test_dem_not_overlapping(tmp_path: Path) -> None:
    lamp, dem = _synthetic_pair(tmp_path)
    data, transform, _ = _read(dem)
    far = write_geotiff(
        tmp_path / "far.tif", data, transform @ Affine.translation(5000, 0), MOON_CRS
    )
    with pytest.raises(RasterError) as exc:
        crop_lunar(lamp, far, 1.0)
    _assert_one_line(exc, "does not overlap", "far.tif")


@shared
def test_crop_too_large() -> None:
    with pytest.raises(RasterError) as exc:
        _shared_crop(100.0)
    _assert_one_line(exc, "does not fit", "reduce size_km to at most 51")


@pytest.mark.parametrize("size_km", [0.0, -3.0, float("nan")])
def test_bad_size(size_km: float) -> None:
    with pytest.raises(RasterError) as exc:
        crop_lunar(Path("unused.tif"), Path("unused.tif"), size_km)
    _assert_one_line(exc, "size_km")


def test_bad_missing_fraction() -> None:
    with pytest.raises(RasterError) as exc:
        crop_lunar(Path("unused.tif"), Path("unused.tif"), 3.0, max_missing_fraction=1.5)
    _assert_one_line(exc, "max_missing_fraction")


# --- the LAMP raster's orientation and rounding in its geotransform ---------------------


def _lamp_copy(tmp_path: Path, layout: Callable[[np.ndarray, Affine], tuple]) -> Path:
    """The shared LAMP map written with another layout: ``layout(values, transform)``
    gives the values and transform to store (same CRS and nodata)."""
    values, transform, nodata = _read(LAMP)
    values, transform = layout(values, transform)
    return write_geotiff(tmp_path / "lamp_copy.tif", values, transform, MOON_CRS, nodata)


def _flipped(axis: int) -> Callable[[np.ndarray, Affine], tuple[np.ndarray, Affine]]:
    """A layout that stores the map south-up (axis 0) or east-to-west (axis 1)."""

    def flip(values: np.ndarray, t: Affine) -> tuple[np.ndarray, Affine]:
        rows, cols = values.shape
        if axis == 0:
            return values[::-1, :], t @ Affine.translation(0, rows) @ Affine.scale(1, -1)
        return values[:, ::-1], t @ Affine.translation(cols, 0) @ Affine.scale(-1, 1)

    return flip


def _with_terms(**terms: float) -> Callable[[np.ndarray, Affine], tuple[np.ndarray, Affine]]:
    """A layout that keeps the values and changes the named geotransform terms."""

    def change(values: np.ndarray, t: Affine) -> tuple[np.ndarray, Affine]:
        old = {"a": t.a, "b": t.b, "c": t.c, "d": t.d, "e": t.e, "f": t.f}
        return values, Affine(**(old | terms))

    return change


@shared
@pytest.mark.parametrize("axis", [0, 1], ids=["south-up", "east-to-west"])
def test_a_flipped_lamp_file_gives_the_same_crop(tmp_path: Path, axis: int) -> None:
    path = _lamp_copy(tmp_path, _flipped(axis))
    with rasterio.open(path) as ds:
        assert (ds.transform.e > 0) if axis == 0 else (ds.transform.a < 0)
    crop = crop_lunar(path, DEM, 3.0, lamp_crs=MOON_CRS)
    north_up = _shared_crop(3.0)
    np.testing.assert_array_equal(crop.truth, north_up.truth)
    np.testing.assert_allclose(crop.elevation_km, north_up.elevation_km, atol=1e-12)
    assert crop.centre_xy_m == pytest.approx(north_up.centre_xy_m)


@shared
def test_rounding_in_the_rotation_terms_is_tolerated(tmp_path: Path) -> None:
    path = _lamp_copy(tmp_path, _with_terms(b=1e-9, d=-1e-9))
    crop = crop_lunar(path, DEM, 3.0, lamp_crs=MOON_CRS)
    np.testing.assert_array_equal(crop.truth, _shared_crop(3.0).truth)


@shared
@pytest.mark.parametrize(
    ("change", "needles"),
    [
        ({"b": 5.0}, ("is rotated", "rotation terms 5.0", "gdalwarp")),
        ({"e": -240.0}, ("non-square cells (250.0 x 240.0 m)", "gdalwarp -tr")),
    ],
    ids=["rotated", "non-square"],
)
def test_a_rotated_or_non_square_lamp_grid_is_one_line(
    tmp_path: Path, change: dict[str, float], needles: tuple[str, ...]
) -> None:
    path = _lamp_copy(tmp_path, _with_terms(**change))
    with pytest.raises(RasterError) as exc:
        crop_lunar(path, DEM, 3.0, lamp_crs=MOON_CRS)
    _assert_one_line(exc, *needles)
