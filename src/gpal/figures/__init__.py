"""Stage 5, the figures, drawn from the results database only: the shared style
(:mod:`.style`), the study's plots (:mod:`.plots`) and trial animations
(:mod:`.animate`).
"""
