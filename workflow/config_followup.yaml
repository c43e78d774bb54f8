# The follow-up study (Akemoto et al., "Cost-Aware Query Policies in Active Learning for
# Efficient Autonomous Robotic Exploration", arXiv 2411.00137) from its design: three
# surfaces with the scripts' uniform noise U[0, 0.1414), a sample budget per surface, and
# 10 seeds per policy: distance-constrained variance (gpal_jump at 1, 2, 3, 5, 7, 10 dx),
# conventional variance (gpal_jump global) and distance-normalized variance (gpal_norm).
# Everything else is the default design of workflow/config.yaml, over which this file is
# merged (n0 = 10 random-walk samples from a random start cell, the same GP and fit).
# Run with: snakemake -j2 --configfile workflow/config_followup.yaml (results/followup/)
results_dir: results/followup
report_sections: [followup]
surfaces: [parabola_uniform, townsend_coarse_uniform, lunar_6km_uniform]
surface_budgets: {parabola_uniform: 109, townsend_coarse_uniform: 109, lunar_6km_uniform: 155}
strategies:
  spiral: {seeds: 0}
  boustrophedon: {seeds: 0}
  gpal: {seeds: 0}
  gpal_jump: {seeds: 10}
  gpal_norm: {seeds: 10}
