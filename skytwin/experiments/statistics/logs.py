"""The per-episode training logs behind the convergence figures.

A log is ``<folder>/<method>.csv`` as :mod:`skytwin.learning.method_run` writes it (``train.csv``:
one row per episode with ``episode``, ``episode_return`` and every numeric entry of
the final info). Curves are the trailing mean over a window of episodes with a band of
half the standard deviation (:func:`experiments.common.rolling`).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from skytwin.experiments.common import number, read_csv, rolling


def load_training_logs(train_dir: str | Path, methods: Sequence[str]) -> dict[str, dict]:
    """Per-episode training logs ``<train_dir>/<method>.csv`` as numeric columns.

    Each log gets an ``episode`` column (1-based; the log's own if it has one) and
    ``episode_return`` (also read from a column named ``return``). Methods without a
    log are left out.

    Returns:
        method -> {column: (N,) float array}.
    """
    logs: dict[str, dict] = {}
    for method in methods:
        path = Path(train_dir) / f"{method}.csv"
        if not path.exists():
            continue
        rows = read_csv(path)
        cols = {k: np.array([number(r.get(k)) for r in rows]) for k in (rows[0] if rows else {})}
        if "episode_return" not in cols and "return" in cols:
            cols["episode_return"] = cols["return"]
        if "episode" not in cols:
            cols["episode"] = np.arange(1, len(rows) + 1, dtype=float)
        logs[method] = cols
    return logs


def curve_rows(logs: dict[str, dict], keys: Sequence[str], window: int) -> list[dict]:
    """Long-form CSV rows: method, episode, each raw value, its smoothed mean and band."""
    rows = []
    for method, cols in logs.items():
        smooth = {k: rolling(cols[k], window) for k in keys if k in cols}
        for i, episode in enumerate(cols["episode"]):
            row: dict[str, Any] = {"method": method, "episode": int(episode)}
            for k, (mean, std) in smooth.items():
                row.update({k: cols[k][i], f"{k}_smooth": mean[i], f"{k}_halfstd": std[i] / 2})
            rows.append(row)
    return rows


def episodes_to_reach(values: np.ndarray, threshold: float, window: int) -> int | None:
    """First 1-based episode at which the trailing mean reaches ``threshold`` (None: never)."""
    mean, _ = rolling(values, window)
    hits = np.flatnonzero(mean >= threshold)
    return int(hits[0]) + 1 if hits.size else None
