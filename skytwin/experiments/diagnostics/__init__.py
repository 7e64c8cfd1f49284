"""Diagnostics: what a method does and why (diagnose), every committed evaluation flown
again (recheck), and every committed mission against the reference (unbeaten).
"""
