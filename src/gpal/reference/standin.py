"""The stand-in for ``Shoemaker_5mDEM.tif``, the 5 m DEM the authors' lunar scripts open.

Its content is not public (upstream it is a Git LFS pointer). The scripts read it as
int16 half-metres (value / 2 = metres, 32767 = no data) on a grid 50 times finer than
the 250 m LAMP raster with the same corner, and use only its pixels at every 50th row
and column, ``A[::50, ::50]``: the elevation at each LAMP cell, which decides which
cells are valid and where the crop is centred (the 280 m ice grid's ``A[::56, ::56]``
feeds nothing a trial uses). The stand-in holds, at those pixels, gpal's own DEM on the
LAMP grid (the public LOLA DEM, bilinear, :func:`gpal.data.lunar.dem_on_lamp_grid`) rounded
to the half metre, and no data elsewhere; so a script's lunar crop is gpal's crop, which
:func:`gpal.reference.reader.cell_map` checks cell by cell (docs/reference.md).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import rasterio
from affine import Affine

from gpal.files import atomic_path

#: Fine pixels per LAMP cell along each axis (250 m / 5 m), the scripts' ``[::50, ::50]``.
FACTOR = 50
NODATA = 32767


def standin_values(elevation_m: np.ndarray) -> np.ndarray:
    """The int16 raster: elevation x 2 at every FACTOR-th pixel, NODATA elsewhere."""
    rows, cols = elevation_m.shape
    out = np.full((rows * FACTOR, cols * FACTOR), NODATA, dtype=np.int16)
    half_metres = np.where(np.isfinite(elevation_m), np.rint(elevation_m * 2), NODATA)
    out[::FACTOR, ::FACTOR] = half_metres.astype(np.int16)
    return out


def write_standin_dem(lamp: Path, dem: Path, crs: str, out: Path) -> tuple[int, int]:
    """Write the stand-in DEM for the LAMP raster ``lamp`` from gpal's DEM ``dem``."""
    from gpal.data.lunar import dem_on_lamp_grid

    elevation, transform, _ = dem_on_lamp_grid(lamp, dem, crs)
    values = standin_values(elevation)
    fine = transform * Affine.scale(1 / FACTOR)
    profile = {
        "driver": "GTiff", "height": values.shape[0], "width": values.shape[1], "count": 1,
        "dtype": "int16", "nodata": NODATA, "crs": crs, "transform": fine,
        "compress": "deflate", "tiled": True, "blockxsize": 512, "blockysize": 512,
    }  # fmt: skip
    with atomic_path(Path(out), suffix=".tif") as tmp, rasterio.open(tmp, "w", **profile) as dst:
        dst.write(values, 1)
    return values.shape
