# A tiny end-to-end run of the real Snakefile: every strategy, a noisy benchmark and a
# lunar crop, short budgets, in results/tiny/. Merged over workflow/config.yaml; used by
# the tests with
#   snakemake -j2 --configfile tests/config/tiny.yaml --config raw_mirror=<shared/data>
results_dir: results/tiny
surfaces: [parabola_noisy, lunar_3km]
trial:
  budget_fraction: 0.12
  fit:
    mode: fast
strategies:
  spiral: {horizons: ["2"], seeds: 1}
  boustrophedon: {horizons: ["5"], seeds: 1}
  gpal: {horizons: ["1", "global"], seeds: 2}
  gpal_jump: {horizons: ["3"], seeds: 1}
