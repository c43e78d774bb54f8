# A tiny variant of the follow-up study for the tests, merged over workflow/config.yaml
# and workflow/config_followup.yaml: two surfaces, short budgets, three policies, 2 seeds.
#   snakemake -j2 --configfile workflow/config_followup.yaml tests/config/followup_tiny.yaml
results_dir: results/followup_tiny
surfaces: [parabola_uniform, lunar_6km_uniform]
surface_budgets: {parabola_uniform: 14, lunar_6km_uniform: 14}
trial:
  fit:
    mode: fast
strategies:
  gpal_jump: {horizons: ["1", "2", "global"], seeds: 2}
  gpal_norm: {horizons: ["global"], seeds: 2}
