# The tiny config (tests/config/tiny.yaml, merged first) cut to its noisy parabola, in a
# results folder of its own: the same trial settings, so its traces equal the tiny run's
# parabola traces. For the tests that need a fresh end-to-end run of their own.
results_dir: results/tiny_parabola
surfaces: [parabola_noisy]
