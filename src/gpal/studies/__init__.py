"""Stage 5, the studies reproduced: each paper's claims checked against the database
(:mod:`.paper` for the seed paper, :mod:`.followup` for the follow-up), with the verdict
rules (:mod:`.verdicts`), the causes of a miss (:mod:`.causes`) and the report pages
they share (:mod:`.pages`).
"""
