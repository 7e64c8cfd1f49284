"""What a user starts: the command line and the jobs behind it.

:mod:`.cli` (its shared options in :mod:`.options`) and the mission job (:mod:`.mission`).
Nothing below this layer imports it.
"""
