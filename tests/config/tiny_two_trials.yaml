# The tiny config (tests/config/tiny.yaml, merged first) cut to two trials on its lunar
# crop, in a results folder of its own: every rule of a study still runs, raw inputs
# included, and each trial's settings equal the tiny run's. For the tests that need a
# whole study and no more (the Slurm run, the bench-grid record).
results_dir: results/tiny_two_trials
surfaces: [lunar_3km]
strategies:
  spiral: {horizons: ["2"], seeds: 1}
  boustrophedon: {seeds: 0}
  gpal: {horizons: ["1"], seeds: 1}
  gpal_jump: {seeds: 0}
