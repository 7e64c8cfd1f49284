"""The learning layer: a training loop, one method's run, runs over seeds.

:mod:`.loop` is the generic loop (any env), :mod:`.method_run` one method's training run on
generated cities (validation, selection, shipping), :mod:`.seed_runs` one run per training
seed. The agents themselves are in :mod:`skytwin.agents`.
"""
