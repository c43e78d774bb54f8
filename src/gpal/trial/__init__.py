"""Stage 2, one trial: the loop that walks, samples and refits (:mod:`.simulate`), its
random streams (:mod:`.seeding`) and the truth-free signals it records
(:mod:`.signals`).
"""
