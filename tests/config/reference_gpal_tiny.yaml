# gpal's side of tests/config/reference_tiny.yaml: the follow-up design cut to two short
# trials on the parabola (merged over workflow/config_followup.yaml).
results_dir: results/reference_tiny/gpal
surfaces: [parabola_uniform]
surface_budgets: {parabola_uniform: 14}
strategies:
  gpal_jump: {horizons: ["global"], seeds: 1}
  gpal_norm: {horizons: ["global"], seeds: 1}
