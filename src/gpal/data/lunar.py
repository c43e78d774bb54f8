"""Raster surface crop: a mapped field (a LAMP raster for the lunar surfaces) plus an
optional DEM, cut to a square around a centre cell.

The mapped field is called "LAMP" throughout, after the paper's surfaces; any
georeferenced single-band raster in a metric projection works. This implements the
lunar crop of docs/algorithm.md (section "Lunar crop"):

1. LAMP nodata (the file's nodata value, -9999 for the published LAMP raster) -> missing.
2. The DEM is resampled onto the LAMP grid with ``rasterio.warp.reproject``
   (bilinear, DEM nodata respected), so rasters on different grids or CRSs align.
3. Cells where LAMP or DEM is missing are dropped; coordinates are km,
   ``x = column * dx``, ``y = row * dx``, ``z = elevation / 1000``.
4. The centre is the valid cell nearest, in 3-D, to the mean (x, y, z) of all
   valid cells (z = 0 without a DEM), or the cell holding given map coordinates;
   the crop keeps ``|x - xc| <= r/2`` and ``|y - yc| <= r/2``.

Every failure the user can fix (a missing or corrupt file, no CRS, no overlap,
a crop that does not fit, gaps in the crop) raises :class:`RasterError` with a
one-line message naming the problem and the fix, so the CLI can print it as is.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
import rasterio
from rasterio._err import CPLE_BaseError  # GDAL errors not wrapped by rasterio (e.g. in warp)
from rasterio.crs import CRS
from rasterio.errors import CRSError, NotGeoreferencedWarning, RasterioError
from rasterio.transform import Affine
from rasterio.warp import Resampling, reproject, transform_bounds

#: Tolerance (km) of the float comparison ``|x - xc| <= r/2``, so that a crop edge
#: lying exactly on a cell centre (3 km / 2 = 6 x 0.25 km) is kept.
EDGE_TOLERANCE_KM = 1e-9
#: Relative size below which a geotransform's rotation terms, or the difference of its
#: pixel width and height, are rounding in the file, not a property of the grid.
ROUNDING = 1e-9

_READ_ERRORS = (RasterioError, CPLE_BaseError, OSError)


class RasterError(ValueError):
    """One-line message naming the problem and the fix."""


@dataclass(frozen=True)
class RasterCrop:
    """A square crop of the LAMP grid with the DEM resampled onto it.

    Arrays are indexed ``[i1, i2]`` with ``i1`` along ``x1`` (LAMP columns) and
    ``i2`` along ``x2`` (LAMP rows), both relative to the centre cell in km.
    Missing cells (tolerated through ``max_missing_fraction``) are NaN in both
    ``truth`` and ``elevation_km``; ``elevation_km`` is None without a DEM.
    """

    x1: np.ndarray
    x2: np.ndarray
    truth: np.ndarray
    elevation_km: np.ndarray | None
    dx_km: float
    centre_col: int
    centre_row: int
    centre_xy_m: tuple[float, float]
    crs_wkt: str


@dataclass(frozen=True)
class _Lamp:
    """LAMP band (NaN = missing) with its grid; internal to this module."""

    path: Path
    values: np.ndarray
    transform: Affine
    crs: CRS


def crop_lunar(
    lamp_path: Path,
    dem_path: Path | None,
    size_km: float,
    lamp_crs: str | None = None,
    max_missing_fraction: float = 0.0,
    band: int = 1,
    centre_xy_m: tuple[float, float] | None = None,
) -> RasterCrop:
    """Build the surface crop of side ``size_km`` from band ``band`` of a raster and a DEM.

    ``lamp_crs`` (a PROJ string) overrides the raster's CRS and is required when the
    file has none (the published LAMP raster carries no CRS tag). ``dem_path`` None
    means no elevation. ``centre_xy_m`` (map metres) picks the cell holding that point
    as the centre instead of the 3-D mean rule. A crop with more than
    ``max_missing_fraction`` missing cells is refused; tolerated ones are NaN.
    """
    _check_options(size_km, max_missing_fraction)
    lamp = _read_lamp(Path(lamp_path), lamp_crs, band)
    dx_km = _cell_size_km(lamp)
    if dem_path is None:
        elevation_m = np.zeros(lamp.values.shape)
    else:
        elevation_m = _dem_on_lamp_grid(Path(dem_path), lamp)
    valid = np.isfinite(lamp.values) & np.isfinite(elevation_m)
    if not valid.any():
        raise RasterError(
            f"LAMP raster {lamp.path} and DEM {dem_path} have no cell valid in both: "
            "check that the DEM covers the LAMP area and that nodata values are set correctly"
        )
    if centre_xy_m is None:
        row, col = _centre_cell(valid, elevation_m, dx_km)
    else:
        row, col = _cell_at(lamp, centre_xy_m)
    rows, cols = _window(lamp, row, col, size_km, dx_km)
    crop = _assemble(
        lamp, elevation_m, valid, rows, cols, row, col, dx_km, max_missing_fraction, dem_path
    )
    return crop if dem_path is not None else replace(crop, elevation_km=None)


def _check_options(size_km: float, max_missing_fraction: float) -> None:
    """Reject a non-positive crop size or a fraction outside [0, 1] before any I/O."""
    if not (np.isfinite(size_km) and size_km > 0):
        raise RasterError(f"crop size {size_km!r} km is not a positive number: set size_km > 0")
    if not (0.0 <= max_missing_fraction <= 1.0):
        raise RasterError(
            f"max_missing_fraction {max_missing_fraction!r} is outside [0, 1]: "
            "set it to a fraction between 0 and 1"
        )


def _one_line(exc: BaseException) -> str:
    """Collapse a GDAL/rasterio message onto one line so our messages stay one line.

    rasterio often says only "See previous exception"; the GDAL cause is the useful part.
    """
    text = str(exc.__cause__) if exc.__cause__ is not None else str(exc)
    return " ".join(text.split())


def _require_file(path: Path, role: str) -> None:
    """Fail early with a clear message when the raster file does not exist."""
    if not path.is_file():
        raise RasterError(
            f"{role} raster {path} does not exist: check the path in the config "
            "(or the raw-data mirror location)"
        )


def _read_band(path: Path, role: str, band: int = 1) -> tuple[np.ndarray, Affine, CRS | None]:
    """Read band ``band`` as float64 with nodata as NaN, plus its transform and CRS.

    Reading the full band inside the ``try`` catches truncated or corrupt files
    whose header opens fine but whose data blocks cannot be decoded.
    """
    _require_file(path, role)
    try:
        with warnings.catch_warnings():
            # A raster without georeferencing is reported by our own checks below.
            warnings.simplefilter("ignore", NotGeoreferencedWarning)
            ds = rasterio.open(path)
        with ds:
            if not 1 <= band <= ds.count:
                raise RasterError(
                    f"{role} raster {path} has {ds.count} band(s), band {band} does not "
                    f"exist: set band to one between 1 and {ds.count}"
                )
            values = ds.read(band, masked=True).astype(np.float64)
            transform, crs = ds.transform, ds.crs
    except _READ_ERRORS as exc:
        raise RasterError(
            f"{role} raster {path} cannot be read ({_one_line(exc)}): "
            "replace it with an intact GeoTIFF (in the pipeline: delete it from data/raw/ and "
            "rerun, so that it is fetched and its sha256 checked again)"
        ) from exc
    filled = values.filled(np.nan)
    filled[~np.isfinite(filled)] = np.nan
    if _has_geotransform(transform):  # without one there is no orientation to read
        filled, transform = _north_up(filled, transform)
    return filled, transform, crs


def _north_up(values: np.ndarray, transform: Affine) -> tuple[np.ndarray, Affine]:
    """The same map with columns running east and rows running south.

    A GeoTIFF may store its rows south-up (positive pixel height) or its columns
    east-to-west (negative pixel width); the crop indexes cells from the north-west
    corner, so such a raster is flipped, with its transform, instead of read mirrored.
    """
    rows, cols = values.shape
    if transform.a < 0:
        values = values[:, ::-1]
        transform = transform @ Affine.translation(cols, 0) @ Affine.scale(-1, 1)
    if transform.e > 0:
        values = values[::-1, :]
        transform = transform @ Affine.translation(0, rows) @ Affine.scale(1, -1)
    return np.ascontiguousarray(values), transform


def _has_geotransform(transform: Affine) -> bool:
    """GDAL reports an identity transform for a raster without georeferencing."""
    return not transform.almost_equals(Affine.identity())


def _read_lamp(path: Path, lamp_crs: str | None, band: int = 1) -> _Lamp:
    """Read the LAMP raster and resolve its CRS (config string first, then the file's)."""
    values, transform, file_crs = _read_band(path, "LAMP", band)
    if not _has_geotransform(transform):
        raise RasterError(
            f"LAMP raster {path} has no geotransform (pixel-to-map coordinates): "
            "use a georeferenced GeoTIFF of the LAMP product"
        )
    crs = _parse_crs(lamp_crs) if lamp_crs is not None else file_crs
    if crs is None:
        raise RasterError(
            f"LAMP raster {path} has no CRS and none is configured: "
            "give its catalog entry a crs (a PROJ string)"
        )
    if not crs.is_projected or crs.linear_units_factor[1] != 1.0:
        raise RasterError(
            f"LAMP CRS of {path} is not a projected CRS in metres: "
            "give its catalog entry a crs in a metric projection (e.g. polar stereographic, "
            "+units=m)"
        )
    return _Lamp(path=path, values=values, transform=transform, crs=crs)


def _parse_crs(text: str) -> CRS:
    """Parse the catalog entry's ``crs``; a malformed string is a config error."""
    try:
        return CRS.from_user_input(text)
    except CRSError as exc:
        raise RasterError(
            f"crs {text!r} is not a valid CRS ({_one_line(exc)}): set the catalog "
            "entry's crs to a PROJ string such as '+proj=stere +lat_0=-90 ...'"
        ) from exc


def _cell_size_km(lamp: _Lamp) -> float:
    """Cell size from the transform; the km coordinates need square, unrotated cells."""
    t = lamp.transform
    noise = ROUNDING * abs(t.a)  # rotation terms this small are rounding, not rotation
    if abs(t.b) > noise or abs(t.d) > noise:
        raise RasterError(
            f"LAMP raster {lamp.path} is rotated (geotransform rotation terms {t.b}, {t.d}): "
            "warp it to a north-up grid first (e.g. gdalwarp -t_srs <its CRS>)"
        )
    if not np.isclose(abs(t.a), abs(t.e), rtol=ROUNDING, atol=0):
        raise RasterError(
            f"LAMP raster {lamp.path} has non-square cells ({abs(t.a)} x {abs(t.e)} m): "
            "warp it to square cells first (e.g. gdalwarp -tr D D)"
        )
    return abs(t.a) / 1000.0


def _dem_on_lamp_grid(path: Path, lamp: _Lamp) -> np.ndarray:
    """Resample the DEM (metres) onto the LAMP grid, bilinear, NaN where it has no data."""
    dem, dem_transform, dem_crs = _read_band(path, "DEM")
    if dem_crs is None or not _has_geotransform(dem_transform):
        raise RasterError(
            f"DEM raster {path} has no georeferencing (CRS and geotransform): "
            "use a DEM GeoTIFF with its CRS and transform set (e.g. gdal_edit -a_srs -a_ullr)"
        )
    _check_overlap(path, dem, dem_transform, dem_crs, lamp)
    out = np.full(lamp.values.shape, np.nan, dtype=np.float64)
    try:
        reproject(
            source=dem,
            destination=out,
            src_transform=dem_transform,
            src_crs=dem_crs,
            src_nodata=np.nan,
            dst_transform=lamp.transform,
            dst_crs=lamp.crs,
            dst_nodata=np.nan,
            resampling=Resampling.bilinear,
        )
    except _READ_ERRORS as exc:
        raise RasterError(
            f"DEM {path} cannot be resampled onto the LAMP grid ({_one_line(exc)}): "
            "check that the DEM's CRS and the LAMP catalog entry's crs describe the same body "
            "and projection"
        ) from exc
    return out


def _check_overlap(path: Path, dem: np.ndarray, transform: Affine, crs: CRS, lamp: _Lamp) -> None:
    """Refuse a DEM whose footprint, in the LAMP CRS, does not intersect the LAMP raster."""
    height, width = dem.shape
    left, top = transform @ (0, 0)
    right, bottom = transform @ (width, height)
    try:
        dl, db, dr, dt = transform_bounds(
            crs, lamp.crs, min(left, right), min(top, bottom), max(left, right), max(top, bottom)
        )
    except _READ_ERRORS as exc:
        raise RasterError(
            f"DEM {path} footprint cannot be transformed to the LAMP CRS ({_one_line(exc)}): "
            "check the DEM's CRS and the LAMP catalog entry's crs"
        ) from exc
    h, w = lamp.values.shape
    ll, lt = lamp.transform @ (0, 0)
    lr, lb = lamp.transform @ (w, h)
    lx0, lx1, ly0, ly1 = min(ll, lr), max(ll, lr), min(lt, lb), max(lt, lb)
    if dr <= lx0 or dl >= lx1 or dt <= ly0 or db >= ly1:
        raise RasterError(
            f"DEM {path} (x {dl:.0f}..{dr:.0f} m, y {db:.0f}..{dt:.0f} m) does not overlap "
            f"LAMP raster {lamp.path} (x {lx0:.0f}..{lx1:.0f} m, y {ly0:.0f}..{ly1:.0f} m): "
            "use a DEM of the same site and check the LAMP catalog entry's crs"
        )


def _centre_cell(valid: np.ndarray, elevation_m: np.ndarray, dx_km: float) -> tuple[int, int]:
    """Valid cell nearest in 3-D (km) to the mean (x, y, z) of all valid cells.

    Ties go to the first cell in row-major order (lowest row, then column).
    """
    rows, cols = np.nonzero(valid)
    xyz = np.column_stack([cols * dx_km, rows * dx_km, elevation_m[rows, cols] / 1000.0])
    d2 = ((xyz - xyz.mean(axis=0)) ** 2).sum(axis=1)
    k = int(np.argmin(d2))
    return int(rows[k]), int(cols[k])


def _cell_at(lamp: _Lamp, xy_m: tuple[float, float]) -> tuple[int, int]:
    """Row and column of the cell holding the map point ``xy_m``; outside is an error."""
    col_f, row_f = ~lamp.transform @ xy_m
    height, width = lamp.values.shape
    if not (0 <= col_f < width and 0 <= row_f < height):
        ll, lt = lamp.transform @ (0, 0)
        lr, lb = lamp.transform @ (width, height)
        raise RasterError(
            f"centre ({xy_m[0]:g}, {xy_m[1]:g}) m lies outside LAMP raster {lamp.path} "
            f"(x {min(ll, lr):.0f}..{max(ll, lr):.0f} m, y {min(lt, lb):.0f}..{max(lt, lb):.0f} m)"
            ": choose a centre inside it, in the raster's CRS"
        )
    return int(np.floor(row_f)), int(np.floor(col_f))


def _window(
    lamp: _Lamp, row: int, col: int, size_km: float, dx_km: float
) -> tuple[np.ndarray, np.ndarray]:
    """Row and column indices with ``|offset| <= size_km/2`` around the centre.

    The square must lie inside the LAMP raster; otherwise the crop would silently
    be smaller than asked, so it is an error that names the largest size that fits.
    """
    half = int(np.floor((size_km / 2.0 + EDGE_TOLERANCE_KM) / dx_km))
    height, width = lamp.values.shape
    room = min(row, col, height - 1 - row, width - 1 - col)
    if half > room:
        raise RasterError(
            f"crop of {size_km:g} km around LAMP cell (col {col}, row {row}) does not fit in "
            f"LAMP raster {lamp.path} ({width} x {height} cells of {dx_km:g} km): "
            f"reduce size_km to at most {2 * room * dx_km:g}"
        )
    offsets = np.arange(-half, half + 1)
    return row + offsets, col + offsets


def _assemble(
    lamp: _Lamp,
    elevation_m: np.ndarray,
    valid: np.ndarray,
    rows: np.ndarray,
    cols: np.ndarray,
    row: int,
    col: int,
    dx_km: float,
    max_missing_fraction: float,
    dem_path: Path | None,
) -> RasterCrop:
    """Cut the window, enforce the missing-cell limit and express it in centre-relative km.

    The raster arrays are (row, col); the crop is transposed to (x1 = col, x2 = row).
    """
    block = np.ix_(rows, cols)
    keep = valid[block].T
    missing = int(keep.size - keep.sum())
    uncovered = int((np.isfinite(lamp.values[block]) & ~np.isfinite(elevation_m[block])).sum())
    if missing > max_missing_fraction * keep.size and uncovered == missing:
        raise RasterError(
            f"DEM {dem_path} does not cover {uncovered} of {keep.size} cells of the crop around "
            f"LAMP cell (col {col}, row {row}) (outside it or nodata): use a DEM that covers "
            "the crop, move or shrink the crop, or raise max_missing_fraction"
        )
    if missing > max_missing_fraction * keep.size:
        raise RasterError(
            f"crop around LAMP cell (col {col}, row {row}) has {missing} of {keep.size} cells "
            f"missing (LAMP or DEM nodata), more than max_missing_fraction={max_missing_fraction:g}"
            ": raise max_missing_fraction or choose a smaller size_km"
        )
    truth = np.where(keep, lamp.values[block].T, np.nan)
    elevation_km = np.where(keep, (elevation_m[block].T - elevation_m[row, col]) / 1000.0, np.nan)
    cx, cy = lamp.transform @ (col + 0.5, row + 0.5)
    return RasterCrop(
        x1=(cols - col) * dx_km,
        x2=(rows - row) * dx_km,
        truth=truth,
        elevation_km=elevation_km,
        dx_km=dx_km,
        centre_col=col,
        centre_row=row,
        centre_xy_m=(float(cx), float(cy)),
        crs_wkt=lamp.crs.to_wkt(),
    )


def dem_on_lamp_grid(
    lamp_path: Path, dem_path: Path, lamp_crs: str | None, band: int = 1
) -> tuple[np.ndarray, Affine, np.ndarray]:
    """The DEM (metres, NaN = missing) resampled onto the LAMP raster's grid as the crop
    sees it, with the LAMP grid's transform and its values (NaN = missing)."""
    lamp = _read_lamp(Path(lamp_path), lamp_crs, band)
    return _dem_on_lamp_grid(Path(dem_path), lamp), lamp.transform, lamp.values
