# gpal's side of the seed paper's study in tests/config/reference_tiny.yaml: the paper's
# design cut to its three GPAL policies on the parabola, one seed, short trials (merged
# over workflow/config.yaml).
results_dir: results/reference_tiny/paper_gpal
surfaces: [parabola]
surface_budgets: {parabola: 14}
strategies:
  gpal: {horizons: ["1", "3", "global"], seeds: 1}
  spiral: {horizons: ["1"], seeds: 1}
  boustrophedon: {horizons: ["1"], seeds: 1}
