"""Open-path cost: from the UAV start through every GU once, 3-D Euclidean distance.

Internally every solver works on a *padded* distance matrix over K + 2 nodes:
node 0 is the UAV start, nodes 1..K are the GUs and node K + 1 is a dummy end at
distance 0 from everything. A schedule is then a path ``[0, g_1 + 1, ..., g_K + 1, K + 1]``
with both ends fixed, so every user position has a predecessor and a successor and
the move deltas need no boundary cases.
"""

from __future__ import annotations

import numpy as np


def check_positions(users_m: np.ndarray, start_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Validate and convert the inputs of a scheduling instance.

    Args:
        users_m: (K, 3) GU positions [m], K >= 0.
        start_m: (3,) UAV start position [m].

    Returns:
        ``(users_m, start_m)`` as float arrays of shapes (K, 3) and (3,).

    Raises:
        ValueError: on a wrong shape or a non-finite coordinate.
    """
    users = np.asarray(users_m, dtype=float)
    start = np.asarray(start_m, dtype=float)
    if users.ndim != 2 or users.shape[1] != 3:
        raise ValueError(f"users_m must have shape (K, 3), got {users.shape}")
    if start.shape != (3,):
        raise ValueError(f"start_m must have shape (3,), got {start.shape}")
    if not (np.all(np.isfinite(users)) and np.all(np.isfinite(start))):
        raise ValueError("users_m and start_m must be finite; got a NaN or inf coordinate")
    return users, start


def padded_distances_m(users_m: np.ndarray, start_m: np.ndarray) -> np.ndarray:
    """Distances between start, GUs and the dummy end (see the module docstring).

    Args:
        users_m: (K, 3) GU positions [m].
        start_m: (3,) UAV start position [m].

    Returns:
        (K + 2, K + 2) symmetric matrix [m]; row and column K + 1 are zero.
    """
    points = np.vstack([start_m[None, :], users_m])
    diff = points[:, None, :] - points[None, :, :]
    dist = np.sqrt(np.einsum("ijk,ijk->ij", diff, diff))
    return np.pad(dist, ((0, 1), (0, 1)))


def order_to_path(order: np.ndarray) -> np.ndarray:
    """Padded node path ``[0, order + 1, K + 1]`` of a user order (K,)."""
    k = len(order)
    return np.concatenate([[0], np.asarray(order, dtype=int) + 1, [k + 1]])


def path_to_order(path: list[int] | np.ndarray) -> np.ndarray:
    """User order (K,) of a padded node path (inverse of :func:`order_to_path`)."""
    return np.asarray(path[1:-1], dtype=int) - 1


def padded_path_cost_m(dist_m: np.ndarray, path: list[int] | np.ndarray) -> float:
    """Total length [m] of a padded node path over a padded distance matrix."""
    nodes = np.asarray(path, dtype=int)
    return float(dist_m[nodes[:-1], nodes[1:]].sum())


def check_order(order: np.ndarray, k: int) -> np.ndarray:
    """Return ``order`` as an int array, or raise ValueError unless it permutes range(k)."""
    arr = np.asarray(order)
    if arr.shape != (k,) or not np.array_equal(np.sort(arr), np.arange(k)):
        raise ValueError(f"order must be a permutation of range({k}), got {arr.tolist()}")
    return arr.astype(int)


def path_cost_m(users_m: np.ndarray, start_m: np.ndarray, order: np.ndarray) -> float:
    """Total 3-D open-path length from the start through the GUs in ``order``.

    Args:
        users_m: (K, 3) GU positions [m].
        start_m: (3,) UAV start position [m] (at altitude; GUs are at z = 0).
        order: (K,) permutation of range(K); ``order[0]`` is visited first.

    Returns:
        The path length [m]; 0 for K = 0. The path does not return to the start.
    """
    users, start = check_positions(users_m, start_m)
    nodes = np.vstack([start[None, :], users[check_order(order, len(users))]])
    return float(np.linalg.norm(np.diff(nodes, axis=0), axis=1).sum())
