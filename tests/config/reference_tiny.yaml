# The reference target on one surface and seed with the scripts' loop cut to three
# iterations (tests/test_reference.py); its own results folder.
results_dir: results/reference_tiny
reference:
  surfaces: [parabola_uniform]
  seeds: 1
  stall_seconds: 20
  plotting: false
  max_iterations: 3
  gpal_results: results/reference_tiny/gpal
