# The surface catalog: every surface gpal can build, by name. `gpal trial`,
# `gpal grid-surface` and the pipeline read this file; the pipeline config's `catalog:`
# adds entries or overrides keys of these. Entries follow catalog.schema.yaml.
#
# Raster entries name their files; in the pipeline each name is a `raw_files` entry
# (data/raw/) or a `derived_dems` entry (data/derived/). The crop is the square of
# half width half_width_km around the centre cell (docs/algorithm.md "Lunar crop").

parabola: {kind: parabola}
parabola_noisy: {kind: parabola, noise_model: gaussian, noise_variance: 0.02}
townsend: {kind: townsend}
townsend_noisy: {kind: townsend, noise_model: gaussian, noise_variance: 0.02}

lunar_3km:
  kind: raster
  raster: Shoemaker_250mLAMP-OnOffRatio.tif
  band: 1
  # the LAMP file carries no CRS tag: south polar stereographic on the lunar sphere
  crs: &moon_south_polar_stereo "+proj=stere +lat_0=-90 +lon_0=0 +k=1 +x_0=0 +y_0=0 +R=1737400 +units=m +no_defs"
  centre: mean_3d
  half_width_km: 1.5
  dem: Shoemaker_LOLA_240m_DEM.tif

lunar_6km:
  kind: raster
  raster: Shoemaker_250mLAMP-OnOffRatio.tif
  band: 1
  crs: *moon_south_polar_stereo
  centre: mean_3d
  half_width_km: 3.0
  dem: Shoemaker_LOLA_240m_DEM.tif

# The follow-up study's surfaces (arXiv 2411.00137; workflow/config_followup.yaml), all
# with the scripts' uniform noise U[0, sqrt(0.02)) (docs/algorithm.md D1): the parabola
# on its own grid, Townsend on [-2.5:0.25:2.5]^2 (21 x 21), and the 6 km crater crop
# with that noise added to the LAMP values (the seed paper's lunar runs are noiseless, and
# so are the follow-up scripts' own: docs/algorithm.md D20).
parabola_uniform: {kind: parabola, noise_model: uniform, noise_variance: 0.02}
townsend_coarse_uniform: {kind: townsend, dx: 0.25, noise_model: uniform, noise_variance: 0.02}

lunar_6km_uniform:
  kind: raster
  raster: Shoemaker_250mLAMP-OnOffRatio.tif
  band: 1
  crs: *moon_south_polar_stereo
  centre: mean_3d
  half_width_km: 3.0
  dem: Shoemaker_LOLA_240m_DEM.tif
  noise_model: uniform
  noise_variance: 0.02
