# The follow-up study (arXiv 2411.00137): the distance-constrained policy gpal_jump
# on the same surfaces, 6 seeds per horizon it declares (1, 2, 3, 5, 7, 10 dx and
# global). This file is merged over workflow/config.yaml; seeds: 0 switches the paper's
# strategies off.
# Run with: snakemake -j2 --configfile workflow/config_jump.yaml (results in results/jump/)
results_dir: results/jump
strategies:
  spiral: {seeds: 0}
  boustrophedon: {seeds: 0}
  gpal: {seeds: 0}
  gpal_jump: {seeds: 6}
