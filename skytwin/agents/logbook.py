"""The one run-folder layout and logger every training in skytwin writes.

A run folder (``skytwin.learning.loop.train`` on any env,
``skytwin.learning.method_run`` for a method) holds:

    ``train.csv``: one row per training episode: episode, step (env steps so far),
        return, length, updates and every numeric entry of the episode's final
        ``info``, nested dicts flattened with dotted names (``reward_terms.r1``);
    ``eval.csv``: one row per evaluation (the episode it followed, its numbers);
    ``tb/``: TensorBoard scalars, tagged ``train/*`` and ``eval/*`` as the CSVs;
    ``checkpoint.pt``: the whole run state, written atomically;
    ``policy.pt``: the trained actor (``TD3Agent.save_policy``; ``skytwin.agents.
        policies.load_agent_policy`` flies it);
    ``.lock``: while a training runs, its process id (:class:`RunLock`): a second
        training into the same folder refuses instead of interleaving the files.

On resume every CSV keeps its rows up to the checkpoint's episode and drops the later
ones (the resumed run writes them again), and TensorBoard purges the later events, so
a resumed folder reads like one run straight through.
"""

from __future__ import annotations

import csv
import math
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

TRAIN_CSV, EVAL_CSV, TB_DIR = "train.csv", "eval.csv", "tb"
CHECKPOINT, POLICY = "checkpoint.pt", "policy.pt"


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


def episode_row(
    episode: int, step: int, ret: float, length: int, updates: int, info: Mapping[str, Any]
) -> dict[str, Any]:
    """The ``train.csv`` row of one episode (non-finite numbers as blanks)."""
    row: dict[str, Any] = {
        "episode": episode,
        "step": step,
        "return": ret,
        "length": length,
        "updates": updates,
    }
    for key, value in flatten_numeric(info).items():
        row.setdefault(key, value if math.isfinite(value) else "")
    return row


class EpisodeCsv:
    """A per-episode CSV (first column ``episode``) whose header grows with new keys.

    Args:
        path: the CSV file (rewritten at once).
        keep_until: when resuming, keep the existing rows with ``episode <= keep_until``
            (and drop later ones); None or 0 starts an empty file.
    """

    def __init__(self, path: Path, keep_until: int | None) -> None:
        self.path, self.rows = path, self._read(path, keep_until) if keep_until else []
        self.header: list[str] = []
        for row in self.rows:
            self.header += [k for k in row if k not in self.header]
        self._rewrite()

    @staticmethod
    def _read(path: Path, keep_until: int) -> list[dict[str, Any]]:
        if not path.is_file():
            return []
        with path.open(newline="", encoding="utf-8") as f:
            return [r for r in csv.DictReader(f) if int(float(r["episode"])) <= keep_until]

    def _rewrite(self) -> None:
        with self.path.open("w", newline="", encoding="utf-8") as f:
            writer = csv.DictWriter(f, self.header)
            if self.header:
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
        with self.path.open("a", newline="", encoding="utf-8") as f:
            csv.DictWriter(f, self.header).writerow(row)


class RunLog:
    """``train.csv``, ``eval.csv`` and ``tb/`` of one run folder.

    Args:
        out: the run folder.
        keep_until: resuming after this many episodes (None: a fresh run).
        purge_step: TensorBoard events from this x value on are dropped (resume).
    """

    def __init__(self, out: Path, keep_until: int | None, purge_step: int | None) -> None:
        from torch.utils.tensorboard import SummaryWriter

        self.csvs = {name: EpisodeCsv(out / name, keep_until) for name in (TRAIN_CSV, EVAL_CSV)}
        self.tb = SummaryWriter(str(out / TB_DIR), purge_step=purge_step)

    def write(self, name: str, row: dict[str, Any], x: int) -> None:
        """Append ``row`` to the CSV ``name`` and its numbers to TensorBoard at ``x``."""
        self.csvs[name].append(row)
        tag = Path(name).stem
        for key, value in row.items():
            if key not in ("episode", "step") and isinstance(value, (int, float)):
                self.tb.add_scalar(f"{tag}/{key}", value, x)

    def scalar(self, tag: str, value: float, x: int) -> None:
        """One TensorBoard scalar outside the CSVs (training losses)."""
        self.tb.add_scalar(tag, value, x)

    def close(self) -> None:
        """Flush TensorBoard."""
        self.tb.close()


LOCK = ".lock"
"""The run folder's lock file: the process id of the training that holds it."""


class RunLockedError(RuntimeError):
    """The run folder is in use by another training."""


class RunLock:
    """One training at a time in a run folder: ``out/.lock`` holds the owner's process id.

    A second training into the same folder refuses, naming the first's process; a lock
    left by a process that no longer runs (killed) is taken over.
    """

    def __init__(self, out: Path) -> None:
        self.path = Path(out) / LOCK

    def __enter__(self) -> RunLock:
        for _ in range(2):
            try:
                fd = os.open(self.path, os.O_CREAT | os.O_EXCL | os.O_WRONLY)
            except FileExistsError:
                owner = _lock_owner(self.path)
                if owner is not None and _alive(owner):
                    raise RunLockedError(
                        f"{self.path.parent} is in use by another training (process {owner}); "
                        f"wait for it or choose another --out"
                    ) from None
                self.path.unlink(missing_ok=True)  # stale: its process is gone
                continue
            with os.fdopen(fd, "w") as f:
                f.write(f"{os.getpid()}\n")
            return self
        raise RunLockedError(f"cannot lock {self.path.parent}")

    def __exit__(self, *exc: object) -> None:
        if _lock_owner(self.path) == os.getpid():
            self.path.unlink(missing_ok=True)


def _lock_owner(path: Path) -> int | None:
    try:
        return int(path.read_text().strip())
    except (OSError, ValueError):
        return None


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True
