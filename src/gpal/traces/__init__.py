"""Stage 3, a trial's output: the trace schema (:mod:`.schema`), its Parquet files
(:mod:`.storage`) and the checks a trace file must pass (:mod:`.checks`).
"""
