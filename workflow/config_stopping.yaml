# The stopping rules' evaluation grid (docs/stopping.md): gpal trials only, fast fit
# mode, 24 seeds per surface and horizon; seeds of even rank (0, 2, ..., 22) choose the
# rules' parameters, those of odd rank (1, 3, ..., 23) are held out. 6 surfaces x 3
# horizons x 24 seeds = 432 trials. Merged over workflow/config.yaml; its results go to
# results/stopping/, beside the default study's. Run with:
#   snakemake -j2 --configfile workflow/config_stopping.yaml stopping
results_dir: results/stopping
trial:
  fit:
    mode: fast
strategies:
  spiral: {seeds: 0}
  boustrophedon: {seeds: 0}
  gpal: {seeds: 24}
