"""Stand-in for GDAL's Python package, for the authors' scripts only (gpal.reference.harness
puts this folder first on ``sys.path``): the three calls they make, backed by rasterio."""
