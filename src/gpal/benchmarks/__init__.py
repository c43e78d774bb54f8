"""Benchmarks of the fit modes and the pipeline, each a ``gpal bench`` subcommand: speed
(``gpal bench speed``: :mod:`speed_run` runs the trials, :mod:`speed_analysis` makes the
numbers, :mod:`speed_report` the Markdown), whether fast may stand in for paper
(``gpal bench compare-fit-modes``, the rule in :mod:`fit_rule`), the full grid's wall
time (``gpal bench grid``), the fast fit's closed-form gradient against autograd
(``gpal bench gradient``) and the CPU of one animation (``gpal bench animation``).

They write Markdown + machine-readable files into ``results/benchmarks``. They measure;
they never invent a number they did not measure.
"""
