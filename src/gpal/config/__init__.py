"""The study a config asks for: the schema every setting is checked against
(:mod:`.settings`), the trials it plans (:mod:`.plan`), and the record of which study a
results folder holds (:mod:`.study_record`).
"""
