"""The seed paper (Akemoto & Zhu): its claims as data (:mod:`.claims`), the values
gpal measured for them (:mod:`.values`) and the reproduction report (:mod:`.report`).
"""
