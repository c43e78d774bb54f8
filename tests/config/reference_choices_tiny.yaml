# gpal with the scripts' choices in tests/config/reference_tiny.yaml: one short trial of
# each (merged over workflow/config_scripts_choices.yaml).
results_dir: results/reference_tiny/choices
surface_budgets: {parabola: 14}
strategies:
  gpal: {horizons: ["3"], seeds: 1, fit: {mode: paper}}
  gpal_disk: {seeds: 1}
  spiral_thinned: {horizons: ["2"], seeds: 1}
