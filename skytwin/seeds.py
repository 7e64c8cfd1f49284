"""The scenario seed splits: which cities each use flies, disjoint by construction.

A scenario (city and GUs) is ``scene_from_seed(cfg, seed)`` for an integer seed; each
use draws from its own block of 10**6 seeds, so no two uses ever share a city:

==============  =======================  ==========================================
use             seed of scenario ``i``   where
==============  =======================  ==========================================
``evaluation``  ``10**6 + i``            ``skytwin evaluate --seeds A:B``, the sweeps
``mission``     ``2 * 10**6 + i``        ``skytwin mission --seed i``
``validation``  ``3 * 10**6 + i``        training's validation and policy selection
``training``    (none)                   the env's own ``np_random`` stream, seeded
                                         once by the training seed, never
                                         ``scene_from_seed``
==============  =======================  ==========================================

A scenario suite (``skytwin.suites``) other than ``paper`` has its own splits: with
``mission.seed_block = b`` every base above moves by ``3 * b * 10**6`` (block 0 is the
table above), so no two suites share a held-out, mission or validation city.
"""

from __future__ import annotations

SPLIT_SIZE = 10**6
"""Scenarios per split: an index must be below this."""
EVALUATION_SEED_BASE = SPLIT_SIZE
MISSION_SEED_BASE = 2 * SPLIT_SIZE
VALIDATION_SEED_BASE = 3 * SPLIT_SIZE
SPLITS = {
    "evaluation": EVALUATION_SEED_BASE,
    "mission": MISSION_SEED_BASE,
    "validation": VALIDATION_SEED_BASE,
}


BLOCK_SIZE = 3 * SPLIT_SIZE
"""Seeds a suite's block of splits spans."""


def split_base(split: str, seed_block: int = 0) -> int:
    """The seed of scenario 0 of ``split`` in block ``seed_block`` (``mission.seed_block``).

    Raises:
        ValueError: an unknown split.
    """
    if split not in SPLITS:
        raise ValueError(f"split {split!r}; allowed: {', '.join(SPLITS)}")
    return SPLITS[split] + BLOCK_SIZE * int(seed_block)


def scenario_seed(split: str, index: int, seed_block: int = 0) -> int:
    """The seed of scenario ``index`` of ``split`` in block ``seed_block``.

    ``split`` is ``evaluation``, ``mission`` or ``validation``.

    Raises:
        ValueError: an unknown split, or an index outside [0, SPLIT_SIZE).
    """
    if split not in SPLITS:
        raise ValueError(f"split {split!r}; allowed: {', '.join(SPLITS)}")
    if not 0 <= index < SPLIT_SIZE:
        raise ValueError(f"scenario index {index} of {split!r}; allowed 0 <= index < {SPLIT_SIZE}")
    return split_base(split, seed_block) + index
