$schema: "https://json-schema.org/draft/2020-12/schema"
description: one entry of the gpal surface catalog (src/gpal/data/catalog.yaml or config catalog)
type: object
additionalProperties: false
required: [kind]
properties:
  kind:
    enum: [parabola, townsend, raster]
    description: an analytic benchmark, or a crop of a georeferenced raster
  noise_model: {enum: [none, gaussian, uniform]}
  noise_variance: {type: number, minimum: 0}
  raster: {type: string, pattern: "^[^/]+$", description: "file of the mapped field"}
  band: {type: integer, minimum: 1, description: "band of the mapped field (default 1)"}
  crs: {type: string, description: "PROJ string, when the raster has no CRS (or a wrong one)"}
  centre:
    description: >-
      mean_3d (the valid cell nearest, in 3-D, to the mean of all valid cells) or the
      map coordinates (metres, in the raster's CRS) of a point inside the centre cell
    oneOf:
      - const: mean_3d
      - type: object
        additionalProperties: false
        required: [x_m, y_m]
        properties:
          x_m: {type: number}
          y_m: {type: number}
  half_width_km: {type: number, exclusiveMinimum: 0}
  dem: {type: ["string", "null"], description: "elevation GeoTIFF resampled onto the raster"}
  dx:
    type: number
    exclusiveMinimum: 0
    description: "grid spacing of an analytic benchmark (default: the paper's 0.1)"
  max_missing_fraction:
    type: number
    minimum: 0
    maximum: 1
    description: "fraction of nodata cells a crop may hold (as gaps); default 0"
allOf:
  - if: {properties: {kind: {const: raster}}}
    then: {required: [raster, half_width_km], not: {required: [dx]}}
    else:
      not:
        anyOf:
          - required: [raster]
          - required: [band]
          - required: [crs]
          - required: [centre]
          - required: [half_width_km]
          - required: [dem]
          - required: [max_missing_fraction]
