"""The follow-up study: its findings as data (:mod:`.claims`), its figure
(:mod:`.figures`) and its report section (:mod:`.report`).
"""
