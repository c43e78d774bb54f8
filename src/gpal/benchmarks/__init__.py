"""Benchmarks of the fit modes: speed (``speed``) and fidelity of fast to paper (``validate``).

Both are command-line modules (``python -m gpal.benchmarks.speed``,
``python -m gpal.benchmarks.validate``) that write Markdown + machine-readable files
into ``results/benchmarks``. They measure; they never invent a number they did not
measure.
"""
