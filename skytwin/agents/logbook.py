"""Episode logs: numeric entries of an env's ``info`` and a per-episode CSV."""

from __future__ import annotations

import csv
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np


def flatten_numeric(info: Mapping[str, Any], prefix: str = "") -> dict[str, float]:
    """Every numeric entry of ``info`` (bools as 0/1), nested dicts as dotted names."""
    out: dict[str, float] = {}
    for key, value in info.items():
        name = f"{prefix}{key}"
        if isinstance(value, Mapping):
            out.update(flatten_numeric(value, f"{name}."))
        elif isinstance(value, (bool, int, float, np.number)) or (
            isinstance(value, np.ndarray) and value.ndim == 0 and value.dtype.kind in "biuf"
        ):
            out[name] = float(value)
    return out


class EpisodeCsv:
    """A per-episode CSV whose header grows when a row brings new keys.

    Args:
        path: the CSV file (rewritten at once).
        keep_until: when resuming, keep the existing rows with ``episode <= keep_until``
            (and drop later ones, which the resumed run will write again); None starts
            an empty file.
    """

    def __init__(self, path: Path, keep_until: int | None) -> None:
        self.path, self.rows = path, self._read(path, keep_until) if keep_until else []
        self.header = ["episode", "steps", "return", "length"]
        for row in self.rows:
            self.header += [k for k in row if k not in self.header]
        self._rewrite()

    @staticmethod
    def _read(path: Path, keep_until: int) -> list[dict[str, Any]]:
        if not path.is_file():
            return []
        with path.open(newline="") as f:
            return [r for r in csv.DictReader(f) if int(r["episode"]) <= keep_until]

    def _rewrite(self) -> None:
        with self.path.open("w", newline="") as f:
            writer = csv.DictWriter(f, self.header)
            writer.writeheader()
            writer.writerows(self.rows)

    def append(self, row: dict[str, Any]) -> None:
        """Add one row; the file is rewritten only when the header grows."""
        self.rows.append(row)
        new = [k for k in row if k not in self.header]
        if new:
            self.header += new
            self._rewrite()
            return
        with self.path.open("a", newline="") as f:
            csv.DictWriter(f, self.header).writerow(row)
