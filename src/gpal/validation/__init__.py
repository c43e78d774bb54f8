"""Whether the fast fit mode may stand in for the paper's (``snakemake -j2
fast_vs_paper``): paired traces (:mod:`.traces`), the rule (:mod:`.rule`), the Townsend
shadow fits (:mod:`.shadow`), the report (:mod:`.report`, :mod:`.figures`) and the run
that ties them together (:mod:`.compare`).
"""
