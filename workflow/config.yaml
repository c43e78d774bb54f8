# gpal default experiment: the paper's grid (Akemoto & Zhu), 192 trials.
# Every key is validated against src/gpal/config/config.schema.yaml.

# Local folder searched recursively for the raw files by name (skipped if absent;
# ../shared holds data/ and the authors' scripts in reference/);
# files it lacks are downloaded from their upstream URL. Relative to the repository.
# Override with --config raw_mirror=DIR or the GPAL_RAW_MIRROR
# environment variable (e.g. GPAL_RAW_MIRROR=../shared/data).
raw_mirror: "../shared"

raw_files:
  Shoemaker_250mLAMP-OnOffRatio.tif:
    sha256: 93a02847357ebda5b1caa08d7c47e7155ad7947111b00bb8fef3ab83e623d4c5
    url: https://raw.githubusercontent.com/xfyna/AL-BNN-GP/71c274bca437f0e573a5f891dfc980d2ed31e388/Shoemaker_250mLAMP-OnOffRatio.tif
  height_rg.png:
    sha256: 3b72f67c0a35832604eb79583709dd4ad46ebf7765282762ce0c410d88b6fb8f
    url: https://raw.githubusercontent.com/Official-MoonDao/MoonDAO/8e4a3d7decae971ebc5ab2c897358010e246a990/ui/public/moonbase/southpole/height_rg.png
  # The authors' follow-up scripts, run unchanged by target `reference` (docs/reference.md;
  # their code, not gpal's), and the ice raster their lunar runs open.
  conventional_unconstrained_AL.py:
    sha256: 414ae447beccac35cd77e79be2f6a431e2aecf863437fc93ac15b221194018be
    url: https://raw.githubusercontent.com/xfyna/Action_Cost_AL/dfe0d0a5731b5ede750d0bcf4f65e879e600ad2d/conventional_unconstrained_AL.py
  distance-constrained_AL.py:
    sha256: f5390d5acbf77f2f01f3dc9226bacd3e38324331cb36e9ed2892a38a0033451c
    url: https://raw.githubusercontent.com/xfyna/Action_Cost_AL/dfe0d0a5731b5ede750d0bcf4f65e879e600ad2d/distance-constrained_AL.py
  distance-normalized_AL.py:
    sha256: 501f8460a74b7c74299a458d4693152ec11af24a37cc4d7d7ac7a30fe5cee996
    url: https://raw.githubusercontent.com/xfyna/Action_Cost_AL/dfe0d0a5731b5ede750d0bcf4f65e879e600ad2d/distance-normalized_AL.py
  # The seed paper's GP scripts, active learning and science-blind (their BNN half cut by
  # a patch kept in gpal, docs/reference.md).
  LBNN_GP_compare_activelearning.py:
    sha256: 1586fc21efd89bb20856d153c1c223366c652239c3bf537c8ce42e834dde1694
    url: https://raw.githubusercontent.com/xfyna/AL-BNN-GP/5e0a1b459ede6e115b4a8233b09062aa5a49a0ef/LBNN_GP_compare_activelearning.py
  IL_BNN_GP_compare_incremental.py:
    sha256: 6980abae08e59a1b9dc26c3e4530767b6cd9830299d964eada0f8a884b00a7f1
    url: https://raw.githubusercontent.com/xfyna/AL-BNN-GP/5e0a1b459ede6e115b4a8233b09062aa5a49a0ef/IL_BNN_GP_compare_incremental.py
  Shoemaker_280mIceExposures.tif:
    sha256: b351cdfe120baefea8f91cd1707833662033e36c541972a9f57d08f2426428e1
    url: https://raw.githubusercontent.com/xfyna/AL-BNN-GP/71c274bca437f0e573a5f891dfc980d2ed31e388/Shoemaker_280mIceExposures.tif

# DEMs decoded from raw files by rule derive_dem into data/derived/<key>, float32 metres
# (nodata -9999): metres = stored * scale + offset. Surfaces name them by key.
derived_dems:
  # LOLA LDEM_75S_120M resampled to 240 m, 16-bit heights as 256 * red + green in a PNG
  # without georeferencing (data/README.md): h = -5499 + stored / 65535 * 12524 m,
  # cropped to the Shoemaker crater with a 3-cell margin around the LAMP raster.
  Shoemaker_LOLA_240m_DEM.tif:
    source: height_rg.png
    encoding: red_green
    scale: 0.19110399023422597  # 12524 / 65535
    offset: -5499.0
    crs: "+proj=stere +lat_0=-90 +lon_0=0 +k=1 +x_0=0 +y_0=0 +R=1737400 +units=m +no_defs"
    corner_xy_m: [-184320.0, 184320.0]
    cell_m: 240.0
    window: {row: 484, col: 831, height: 228, width: 223}
  # Another DEM, e.g. the paper's 5 m one (int16, value x 0.5 = metres, nodata 32767),
  # listed under raw_files with its sha256:
  #   Shoemaker_5mDEM_m.tif: {source: Shoemaker_5mDEM.tif, scale: 0.5, nodata: 32767}
  # and used by the lunar surfaces through the catalog:
  #   catalog: {lunar_3km: {dem: Shoemaker_5mDEM_m.tif}, lunar_6km: {dem: Shoemaker_5mDEM_m.tif}}

# Surface catalog entries added to (or overriding keys of) the one shipped with gpal,
# src/gpal/data/catalog.yaml; keys and values: src/gpal/data/catalog.schema.yaml. A raster entry
# names a raw_files or derived_dems file, e.g. a LAMP crop centred elsewhere:
#   catalog:
#     lamp_floor_3km: {kind: raster, raster: Shoemaker_250mLAMP-OnOffRatio.tif,
#                      crs: "+proj=stere ...", centre: {x_m: 40000, y_m: 42000},
#                      half_width_km: 1.5, dem: Shoemaker_LOLA_240m_DEM.tif}
catalog: {}

# Folder (relative to the repository) that every rule's outputs and logs go to; each
# study config names its own, so that no study overwrites another's results.
results_dir: results

# Report sections `all` builds: reproduction (the seed paper's claims) and/or followup
# (the follow-up study's findings, workflow/config_followup.yaml).
report_sections: [reproduction]

# The file format of every figure the workflow writes: png (200 dpi), pdf or svg (vector
# graphics); animations stay GIF. The HTML report pages show a PNG or SVG figure inline
# and embed a PDF with a download link (README "Configuration").
figures:
  format: png

# Outputs outside `all` that `snakemake --report ... report_contents` builds and shows:
# benchmarks (fast_vs_paper, speed) and/or animations.
report_extras: []

# The full-grid wall time `gpal bench grid` recorded, which `snakemake speed` prints in
# its section (b), e.g. results/benchmarks/grid_seconds.txt ("": not measured).
grid_seconds: ""

# Surfaces to run (names from the surface catalog).
surfaces: [parabola, parabola_noisy, townsend, townsend_noisy, lunar_3km, lunar_6km]

# Noise model of the noisy benchmarks: gaussian (the paper's stated model) or
# uniform (what the authors' scripts did, docs/algorithm.md D1).
noise_model: gaussian

trial:
  base_seed: 0
  n0: 10
  budget_fraction: 0.5
  variance_stop: null
  # fit.mode, unset here: gpal's default (gpal.gp.schedule.DEFAULT_MODE, fast: the paper's
  # fit on a schedule, gpal.gp.schedule.FitSettings, the exact posterior in between;
  # allowed as the default by the calibrated rule of `snakemake -j2 fast_vs_paper`,
  # docs/fit_modes.md). paper: a fresh fit at every
  # sample, as the paper did (the grid then needs CPU-days, Townsend most of it): pass a
  # file holding `trial: {fit: {mode: paper}}` and a results_dir of its own with --configfile.
  fit: {}

# Strategy -> number of seeds (0..seeds-1) and horizons (cells, or "global"; unset: every
# horizon the strategy declares in its @register, e.g. gpal 1, 3, global).
strategies:
  spiral: {seeds: 2}
  boustrophedon: {seeds: 2}
  gpal: {seeds: 6}

# metrics: {min_settled: N}: how many models a converged trial's RMSE must stay settled
# for (default gpal.database.metrics.MIN_SETTLED).

# The authors' scripts run beside gpal (target `reference`, not part of `all`;
# docs/reference.md): each script of a study once per surface and seed, seeded, plotting
# off. Per study: the surfaces and seeds, and gpal's run of the same design (gpal_configs,
# results in gpal_results), which the target builds first if it is missing. A study left
# out (or null) is not run.
reference:
  stall_seconds: 20
  plotting: false
  max_iterations: null
  # the follow-up's three scripts (xfyna/Action_Cost_AL) on its design
  followup:
    surfaces: [parabola_uniform, townsend_coarse_uniform, lunar_6km_uniform]
    seeds: 10
    gpal_configs: [workflow/config_followup.yaml]
    gpal_results: results/followup
  # the seed paper's scripts (xfyna/AL-BNN-GP): GPAL NN, local and global, and the
  # science-blind spiral and snake paths, each on the surfaces whose grid it has (their
  # Townsend grid is not the paper's, D13; the science-blind script crops 6 km only);
  # science-blind paths on as many seeds as gpal's design gives them; gpal's side is this
  # default study
  paper:
    surfaces: [parabola, parabola_noisy, lunar_3km, lunar_6km]
    seeds: 3
    blind_seeds: 2
    gpal_configs: [workflow/config.yaml]
    gpal_results: results
    # gpal with the scripts' choices, on the claims only the scripts reproduce
    # (docs/reference.md "Traced differences: the seed paper")
    choices:
      configs: [workflow/config_scripts_choices.yaml]
      results: results/scripts_choices

# Stopping rules: when a rover could stop, from what it measured alone (never the truth).
# `snakemake -j2 stopping` applies every rule to every trace of the run and writes
# results/stopping.md (docs/stopping.md). `stop` names a rule that ends every trial
# early (null: the budget ends them, as in the paper, so the study stays comparable).
stopping:
  stop: null
  # Parameters of the rules (the defaults in src/gpal/stopping/<rule>.py, not tuned),
  # e.g. mean_change: {threshold: 0.01, window: 5}; all_of: {rules: [...]}.
  rules: {}
  # The evaluation: parameters are chosen on half of the seeds of `strategies` (even
  # ranks) among these candidate values, and the report is measured on the other half.
  # all_of without candidates of its own tries every pair of its members' candidates.
  # The ranges were set after looking at fast gpal trials of seeds 0 and 2 (choosing
  # half) on parabola and parabola_noisy: the noiseless parabola's relative mean change
  # and variance ratio reach 1e-4 before its RMSE settles.
  evaluation:
    strategies: [gpal]
    candidates:
      loo_settle: {band_fraction: [0.005, 0.01, 0.02, 0.05, 0.1, 0.2], window: [5, 10, 20, 40]}
      mean_change:
        threshold: [1.0e-5, 3.0e-5, 1.0e-4, 3.0e-4, 1.0e-3, 3.0e-3, 1.0e-2, 3.0e-2]
        window: [1, 3, 10, 30]
      variance_ratio:
        threshold: [1.0e-4, 3.0e-4, 1.0e-3, 3.0e-3, 1.0e-2, 3.0e-2, 0.1]
        window: [1, 3, 10, 30]
      all_of: {}

# Validation of the fast fit mode against paper mode (target `fast_vs_paper`): the same
# gpal trials in both modes, paired by seed, judged by the rule in docs/fit_modes.md.
# Seeds 0-11 were looked at while the fast mode was developed; the verdict uses 12-23.
validation:
  surfaces: [parabola, parabola_noisy, lunar_3km, lunar_6km]
  horizons: ["1", "3", "global"]
  first_seed: 12
  seeds: 12
  # Townsend has no affordable paper-mode run: fast gpal trials there also make the
  # paper fit on the same data at every `every`-th sample past the dense refits.
  shadow:
    surfaces: [townsend, townsend_noisy]
    horizons: ["1", "3", "global"]
    seeds: [12, 13]
    every: 50
