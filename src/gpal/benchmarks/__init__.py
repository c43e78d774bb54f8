"""Benchmarks of the fit modes and the pipeline: speed (``speed``), whether fast may stand
in for paper (``compare_fit_modes``, the rule in ``fit_rule``), the full grid's wall
time (``grid``, run as ``gpal bench grid``) and the fast fit's closed-form gradient
against autograd (``gradient``, run as ``gpal bench gradient``).

``python -m gpal.benchmarks.speed`` and ``python -m gpal.benchmarks.compare_fit_modes``
write Markdown + machine-readable files into ``results/benchmarks``. They measure; they
never invent a number they did not measure.
"""
