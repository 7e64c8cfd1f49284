"""The tables: the held-out evaluations, the hard suites, the noisy twin, the study and
the fair trial's claims as Markdown, and the generated blocks of the README and docs.
"""
