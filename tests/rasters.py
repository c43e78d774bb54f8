"""Small GeoTIFF writer shared by the raster tests (bad copies of the shared rasters)."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import rasterio
from rasterio.errors import NotGeoreferencedWarning
from rasterio.transform import Affine

from gpal.data.surfaces import load_catalog

#: The lunar crops' CRS, as the surface catalog gives it (south polar stereographic).
MOON_CRS = load_catalog()["lunar_3km"].raster_crs


def write_geotiff(
    path: Path,
    data: np.ndarray,
    transform: Affine | None = None,
    crs: object = None,
    nodata: float | None = -9999.0,
) -> Path:
    """Write a single-band float32 GeoTIFF (no CRS / no transform when left None)."""
    profile = {
        "driver": "GTiff",
        "height": data.shape[0],
        "width": data.shape[1],
        "count": 1,
        "dtype": "float32",
        "nodata": nodata,
    }
    if transform is not None:
        profile["transform"] = transform
    if crs is not None:
        profile["crs"] = crs
    with warnings.catch_warnings():  # a bare raster is the point of some cases
        warnings.simplefilter("ignore", NotGeoreferencedWarning)
        with rasterio.open(path, "w", **profile) as ds:
            ds.write(data.astype(np.float32), 1)
    return path
