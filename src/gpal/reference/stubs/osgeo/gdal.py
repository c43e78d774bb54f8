"""``gdal.Open(path)`` -> ``GetRasterBand(1).ReadAsArray()`` and ``GetGeoTransform()``,
the only GDAL calls the authors' scripts make, read through rasterio (same dtype and
values as GDAL: the file's first band, unmasked)."""

from __future__ import annotations

import numpy as np
import rasterio


class _Band:
    def __init__(self, path: str, index: int) -> None:
        self._path, self._index = path, index

    def ReadAsArray(self) -> np.ndarray:  # noqa: N802 - GDAL's name
        with rasterio.open(self._path) as src:
            return src.read(self._index)


class _Dataset:
    def __init__(self, path: str) -> None:
        self._path = path
        with rasterio.open(path) as src:
            self._transform = src.transform.to_gdal()
            self.RasterXSize, self.RasterYSize = src.width, src.height

    def GetRasterBand(self, index: int) -> _Band:  # noqa: N802 - GDAL's name
        return _Band(self._path, index)

    def GetGeoTransform(self) -> tuple[float, ...]:  # noqa: N802 - GDAL's name
        return tuple(self._transform)


def Open(path: str) -> _Dataset:  # noqa: N802 - GDAL's name
    """Open a raster as GDAL would (a missing file raises, as GDAL's exceptions mode does)."""
    return _Dataset(str(path))
