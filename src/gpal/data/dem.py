"""Derive the elevation GeoTIFF the lunar surfaces use from a raw elevation raster.

The lunar crop (docs/algorithm.md, "Lunar crop") reads a float32 GeoTIFF in metres
with nodata -9999. Public elevation products rarely come in that form, so this module
turns one into it, keeping every decoding step explicit and checkable:

* ``encoding="band"``: the stored value is one band of the file (e.g. an int16 DEM
  whose value x 0.5 is metres, nodata 32767);
* ``encoding="red_green"``: the stored value is ``256 * red + green``, a 16-bit height
  packed into the first two bands of an 8-bit image (the public 240 m LOLA rendering
  of the lunar south pole).

Metres are ``stored * scale + offset``, computed in float64 and written as float32;
stored values equal to ``nodata`` (by default the file's own nodata value) become
-9999. The georeferencing is the file's unless ``corner_xy_m`` and ``cell_m`` describe
the full image's north-up grid (for an image that has none); the CRS is the file's
unless ``crs`` is given. An optional ``window`` keeps only part of the image.

Every problem the user can fix raises :class:`gpal.data.lunar.RasterError` with one line
naming it and the fix; the output is written to a temporary file and renamed, so a
failure leaves nothing behind.
"""

from __future__ import annotations

import errno
import os
import shutil
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np
import rasterio
from rasterio.crs import CRS
from rasterio.errors import CRSError, NotGeoreferencedWarning, RasterioError
from rasterio.transform import Affine

from gpal.data.lunar import _READ_ERRORS, RasterError, _has_geotransform, _one_line, _require_file
from gpal.files import atomic_path

Encoding = Literal["band", "red_green"]
ENCODINGS: tuple[str, ...] = ("band", "red_green")
#: Nodata value of the derived GeoTIFF (the value the lunar crop treats as missing).
DERIVED_NODATA = -9999.0


@dataclass(frozen=True)
class Window:
    """Rows ``row .. row + height - 1`` and columns ``col .. col + width - 1`` of the image."""

    row: int
    col: int
    height: int
    width: int


@dataclass(frozen=True)
class DemRecipe:
    """How to turn a raw elevation raster into metres on a georeferenced grid."""

    encoding: Encoding = "band"
    band: int = 1
    scale: float = 1.0
    offset: float = 0.0
    nodata: float | None = None
    crs: str | None = None
    corner_xy_m: tuple[float, float] | None = None
    cell_m: float | None = None
    window: Window | None = None

    def __post_init__(self) -> None:
        if self.encoding not in ENCODINGS:
            raise RasterError(
                f"DEM encoding {self.encoding!r} is unknown: use one of {', '.join(ENCODINGS)}"
            )
        if not (np.isfinite(self.scale) and self.scale != 0 and np.isfinite(self.offset)):
            raise RasterError(
                f"DEM scale {self.scale!r} / offset {self.offset!r} must be finite numbers "
                "and the scale non-zero: metres = stored value * scale + offset"
            )
        if (self.corner_xy_m is None) != (self.cell_m is None):
            raise RasterError(
                "DEM corner_xy_m and cell_m go together: give both (the image's top-left "
                "corner and its cell size in metres) or neither (use the file's own)"
            )
        if self.cell_m is not None and not (np.isfinite(self.cell_m) and self.cell_m > 0):
            raise RasterError(f"DEM cell_m {self.cell_m!r} must be a positive number of metres")
        w = self.window
        if w is not None and (min(w.row, w.col) < 0 or min(w.height, w.width) < 1):
            raise RasterError(
                f"DEM window {w} is empty or starts before the image: "
                "give row, col >= 0 and height, width >= 1"
            )


def derive_dem(source: Path, recipe: DemRecipe, out: Path) -> tuple[int, int]:
    """Write ``source`` decoded by ``recipe`` to ``out`` (float32 GeoTIFF, metres).

    Returns the (height, width) written. Nothing is written if any check fails.
    """
    source, out = Path(source), Path(out)
    stored, transform, crs, nodata = _read_stored(source, recipe)
    stored, transform = _apply_window(source, stored, transform, recipe.window)
    metres = stored * recipe.scale + recipe.offset
    if nodata is not None:
        metres[stored == nodata] = DERIVED_NODATA
    _write_atomic(out, metres.astype(np.float32), transform, crs, source.name)
    return metres.shape


def _read_stored(source: Path, recipe: DemRecipe) -> tuple[np.ndarray, Affine, CRS, float | None]:
    """The stored values (float64), the full image's transform and CRS, and nodata."""
    _require_file(source, "DEM source")
    needed = recipe.band if recipe.encoding == "band" else 2
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", NotGeoreferencedWarning)  # checked below
            ds = rasterio.open(source)
        with ds:
            if needed > ds.count or needed < 1:
                raise RasterError(
                    f"DEM source {source} has {ds.count} band(s), the {recipe.encoding} "
                    f"encoding needs band {needed}: set band to one between 1 and {ds.count}"
                )
            if recipe.encoding == "band":
                stored = ds.read(recipe.band).astype(np.float64)
            else:
                red, green = ds.read(1).astype(np.float64), ds.read(2).astype(np.float64)
                stored = 256.0 * red + green
            file_transform, file_crs, file_nodata = ds.transform, ds.crs, ds.nodata
    except _READ_ERRORS as exc:
        raise RasterError(
            f"DEM source {source} cannot be read ({_one_line(exc)}): "
            "replace it with an intact copy (re-obtain it and check its sha256)"
        ) from exc
    transform = _transform(source, file_transform, recipe)
    crs = _crs(source, file_crs, recipe.crs)
    nodata = recipe.nodata if recipe.nodata is not None else file_nodata
    return stored, transform, crs, nodata


def _transform(source: Path, file_transform: Affine, recipe: DemRecipe) -> Affine:
    """The configured north-up grid if given, else the file's geotransform."""
    if recipe.corner_xy_m is not None and recipe.cell_m is not None:
        x, y = recipe.corner_xy_m
        return Affine(recipe.cell_m, 0.0, x, 0.0, -recipe.cell_m, y)
    if not _has_geotransform(file_transform):
        raise RasterError(
            f"DEM source {source} has no geotransform: give corner_xy_m (top-left corner of "
            "the image, map metres) and cell_m (cell size, metres)"
        )
    return file_transform


def _crs(source: Path, file_crs: CRS | None, configured: str | None) -> CRS:
    """The configured CRS if given, else the file's; an error when there is neither."""
    if configured is None:
        if file_crs is None:
            raise RasterError(
                f"DEM source {source} has no CRS and none is configured: "
                "set the DEM's crs (a PROJ string)"
            )
        return file_crs
    try:
        return CRS.from_user_input(configured)
    except CRSError as exc:
        raise RasterError(
            f"DEM crs {configured!r} is not a valid CRS ({_one_line(exc)}): "
            "set it to a PROJ string such as '+proj=stere +lat_0=-90 ...'"
        ) from exc


def _apply_window(
    source: Path, stored: np.ndarray, transform: Affine, window: Window | None
) -> tuple[np.ndarray, Affine]:
    """Cut the window (which must lie inside the image) and shift the transform to it."""
    if window is None:
        return stored, transform
    height, width = stored.shape
    if window.row + window.height > height or window.col + window.width > width:
        raise RasterError(
            f"DEM window rows {window.row}..{window.row + window.height - 1}, columns "
            f"{window.col}..{window.col + window.width - 1} reaches past {source} "
            f"({height} rows x {width} columns): choose a window inside the image"
        )
    rows = slice(window.row, window.row + window.height)
    cols = slice(window.col, window.col + window.width)
    return stored[rows, cols], transform @ Affine.translation(window.col, window.row)


def _write_atomic(
    out: Path, metres: np.ndarray, transform: Affine, crs: CRS, source_name: str
) -> None:
    """Write the GeoTIFF ``out`` atomically (:func:`gpal.files.atomic_path`)."""
    profile = {
        "driver": "GTiff",
        "height": metres.shape[0],
        "width": metres.shape[1],
        "count": 1,
        "dtype": "float32",
        "nodata": DERIVED_NODATA,
        "crs": crs,
        "transform": transform,
        "tiled": True,
        "blockxsize": 256,
        "blockysize": 256,
        "compress": "deflate",
    }
    with atomic_path(out, suffix=".tif") as tmp:
        with rasterio.open(tmp, "w", **profile) as ds:
            ds.write(metres, 1)
            ds.update_tags(units="m", source=source_name)
        _check_written(tmp, metres)


def _check_written(tmp: Path, metres: np.ndarray) -> None:
    """Raise an :class:`OSError` unless ``tmp`` reads back as ``metres``: GDAL reports a
    failed write (a full disk) only as a message and leaves a short file behind."""
    try:
        with rasterio.open(tmp) as ds:
            same = np.array_equal(ds.read(1), metres, equal_nan=True)
    except RasterioError:
        same = False
    if same:
        return
    if shutil.disk_usage(tmp.parent).free == 0:
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
    raise OSError(errno.EIO, "the written GeoTIFF does not read back")
