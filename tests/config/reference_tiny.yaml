# The reference target on one surface and seed per study with the scripts' loop cut to
# three iterations, beside short gpal runs of each design (tests/test_reference.py); its
# own results folders.
results_dir: results/reference_tiny
reference:
  stall_seconds: 20
  plotting: false
  max_iterations: 3
  followup:
    surfaces: [parabola_uniform]
    seeds: 1
    gpal_configs: [workflow/config_followup.yaml, tests/config/reference_gpal_tiny.yaml]
    gpal_results: results/reference_tiny/gpal
  paper:
    surfaces: [parabola]
    seeds: 1
    blind_seeds: 0  # the science-blind script is run by a unit test (tests/test_reference.py)
    gpal_configs: [workflow/config.yaml, tests/config/reference_paper_gpal_tiny.yaml]
    gpal_results: results/reference_tiny/paper_gpal
    choices:
      configs: [workflow/config_scripts_choices.yaml, tests/config/reference_choices_tiny.yaml]
      results: results/reference_tiny/choices
