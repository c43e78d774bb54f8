"""Stage 4, the results database: built from the traces (:mod:`.build`, with per-trial
:mod:`.metrics`), written (:mod:`.write`), opened (:mod:`.read`), queried
(:mod:`.query`), combined (:mod:`.combine`) and exported (:mod:`.export`); every column
is described once in :mod:`.columns`.
"""
