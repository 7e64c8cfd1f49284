"""The scene: a city of axis-aligned buildings and K ground users (GUs)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True, eq=False)
class Scene:
    """One mission's ground truth. Only the channel and the crash test read buildings.

    Attributes:
        box_min_m: (B, 3) lower corners of the buildings [m]; z is always 0.
        box_max_m: (B, 3) upper corners [m]; z is the building height.
        users_m: (K, 3) GU positions [m]; z is always 0.
        seed: the seed the scene was generated from, or None for a hand-made scene.
    """

    box_min_m: np.ndarray
    box_max_m: np.ndarray
    users_m: np.ndarray
    seed: int | None = None

    def __post_init__(self) -> None:
        for name in ("box_min_m", "box_max_m", "users_m"):
            arr = np.asarray(getattr(self, name), dtype=float).reshape(-1, 3)
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)
        if self.box_min_m.shape != self.box_max_m.shape:
            raise ValueError("box_min_m and box_max_m must have the same shape (B, 3)")
        if np.any(self.box_max_m < self.box_min_m):
            raise ValueError("every box needs box_max_m >= box_min_m")

    @property
    def n_buildings(self) -> int:
        """Number of buildings B."""
        return len(self.box_min_m)

    @property
    def n_users(self) -> int:
        """Number of GUs K."""
        return len(self.users_m)

    def building_volume_m3(self) -> float:
        """Total building volume [m^3] (footprints never overlap by construction)."""
        return float(np.prod(self.box_max_m - self.box_min_m, axis=1).sum())
