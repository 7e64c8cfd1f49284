"""A mission slot by slot: the one recorder every mission runs, and ``replay.npz``.

The mission job (``skytwin.jobs.mission``) and the fleet mission
(``skytwin.fleet.mission``) pass a :class:`Recorder` to the flight as its ``on_step``
callback. It keeps what the pictures and the viewer need and nothing per slot that a
single number can say: the ``flight.csv`` row of every slot of every UAV, the slot at
which each GU was served, and the slot at which each twin cell became known (not one
map per slot; the GIF's masks only when asked). :class:`Replay` is that record with the
city around it; it is written as ``replay.npz`` in every mission folder, so that
``skytwin view RUN_DIR`` draws the mission again (``skytwin.viewer``) without flying it.

Slots count as the simulator's: 0 is the start (after the reset), slot ``t`` ends with
the ``t``-th move; "known at slot t" means known after slot t's sensing.
"""

from __future__ import annotations

import os
import zipfile
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

import numpy as np

REPLAY_FILE = "replay.npz"
"""The replay's name in a mission folder."""

REPLAY_VERSION = 1
"""The layout of ``replay.npz``; a loader that meets another refuses it."""

FLIGHT_COLUMNS = (
    "slot", "x_m", "y_m", "z_m", "proposed_x_m", "proposed_y_m", "proposed_z_m",
    "speed_mps", "vetoed", "crash", "clamped", "target_gu", "served_gu", "rate_mbps",
    "data_mbit", "revealed_cells", "power_w", "energy_j",
)  # fmt: skip
"""The columns of ``flight.csv`` and of :attr:`Replay.flight` (-1 means no GU); ``power_w``
and ``energy_j``: the slot's mean power and energy (``skytwin.energy``)."""


def flight_row(outcome: Any) -> list:
    """One ``flight.csv`` row of a slot's ``SlotOutcome``."""
    p, q = outcome.position_m, outcome.proposed_m
    return [
        outcome.t, *(round(float(v), 3) for v in (*p, *q)), round(float(outcome.speed_mps), 3),
        int(outcome.averted), int(outcome.crash), int(outcome.clamped), int(outcome.target_user),
        int(outcome.served_user), round(outcome.rate_uk_bps / 1e6, 4), round(outcome.bits / 1e6, 4),
        int(outcome.revealed_cells), round(outcome.power_w, 3), round(outcome.energy_j, 3),
    ]  # fmt: skip


class Recorder:
    """After the reset and after every slot: flight rows, served GUs, twin cells, masks.

    Call it with the env (one UAV: ``fly(..., on_step=recorder)``) or use
    :meth:`fleet_step` with the fleet (``fly_fleet(..., on_step=recorder.fleet_step)``).

    Attributes:
        frames: the twin masks after every slot (only with ``keep_frames``, for the GIF).
        served_slot: (K,) slot at which each GU (scene index) was served, -1 if never.
        known_slot: (m, n) slot at which each cell became known, -1 if never.
        rows: per UAV index, its :data:`FLIGHT_COLUMNS` rows, one per slot it flew.
    """

    def __init__(self, keep_frames: bool = False) -> None:
        self.keep_frames = keep_frames
        self.frames: list[np.ndarray] = []
        self.served_slot: np.ndarray | None = None
        self.known_slot: np.ndarray | None = None
        self.frame = 0
        self.rows: dict[int, list[list]] = {0: []}

    def __call__(self, env: Any) -> None:
        """Record one UAV's env after its reset or a slot."""
        sim = env.unwrapped.sim
        self._record({0: env}, np.asarray(sim.served, dtype=bool), sim.known, sim.t)

    def fleet_step(self, fleet: Any) -> None:
        """The same for a ``skytwin.fleet.core.Fleet`` (GUs in scene indices)."""
        served = np.zeros(fleet.scene.n_users, dtype=bool)
        served[list(fleet.served_slot)] = True
        sims = [env.unwrapped.sim for env in fleet.envs.values()]
        known = np.logical_or.reduce([s.known for s in sims])
        self._record(fleet.envs, served, known, fleet.t)

    def _record(self, envs: dict[int, Any], served: np.ndarray, known: np.ndarray, t: int):
        for k, env in envs.items():
            outcome = env.unwrapped.last_outcome
            if t > 0 and outcome is not None and outcome.t == t:  # the UAV flew this slot
                self.rows.setdefault(k, []).append(flight_row(outcome))
        if self.served_slot is None:
            self.served_slot = np.full(len(served), -1)
            self.known_slot = np.full(np.shape(known), -1, dtype=np.int32)
        self.served_slot[served & (self.served_slot < 0)] = self.frame
        self.known_slot[known & (self.known_slot < 0)] = self.frame
        self.frame += 1
        if self.keep_frames:
            self.frames.append(np.array(known, dtype=bool))

    def flight(self, n_uavs: int, n_slots: int) -> np.ndarray:
        """(U, N, C) every UAV's rows by slot (NaN where it did not fly: done or idle)."""
        out = np.full((n_uavs, n_slots, len(FLIGHT_COLUMNS)), np.nan)
        for k, rows in self.rows.items():
            for row in rows:
                if 1 <= row[0] <= n_slots:
                    out[k, row[0] - 1] = row
        return out


@dataclass(frozen=True)
class Replay:
    """A flown mission, slot by slot: what ``skytwin.viewer`` draws.

    Attributes:
        title: one line: method, city, outcome.
        box_min_m, box_max_m: (B, 3) true building corners [m].
        users_m: (K, 3) GU positions [m].
        gu_uav: (K,) the UAV that serves each GU.
        gu_rank: (K,) each GU's number in its UAV's service order (1 first).
        served_slot: (K,) slot at which each GU was served, -1 if never.
        bs_m: (3,) the base station [m].
        size_m: (3,) the flight box's extent (x, y, height) [m].
        trail_m: (U, N + 1, 3) every UAV's position at slots 0..N [m].
        flight: (U, N, C) the :data:`FLIGHT_COLUMNS` of slots 1..N (NaN: not flown).
        known_slot: (m, n) slot at which each twin cell became known, -1 if never.
        known_height_m: (m, n) the twin's heights at the end [m] (0: empty or unknown).
        true_height_m: (m, n) the true height map [m].
        completed_slot: slot at which the mission completed, -1 if it did not.
    """

    title: str
    box_min_m: np.ndarray
    box_max_m: np.ndarray
    users_m: np.ndarray
    gu_uav: np.ndarray
    gu_rank: np.ndarray
    served_slot: np.ndarray
    bs_m: np.ndarray
    size_m: np.ndarray
    trail_m: np.ndarray
    flight: np.ndarray
    known_slot: np.ndarray
    known_height_m: np.ndarray
    true_height_m: np.ndarray
    completed_slot: int = -1

    @property
    def n_slots(self) -> int:
        """N, the slots flown (the longest UAV's)."""
        return self.trail_m.shape[1] - 1

    @property
    def n_uavs(self) -> int:
        """U, the UAVs (1 for a single mission)."""
        return self.trail_m.shape[0]

    def served_at(self, slot: int) -> np.ndarray:
        """(K,) bool: the GUs served by the end of ``slot``."""
        return (self.served_slot >= 0) & (self.served_slot <= slot)

    def known_at(self, slot: int) -> np.ndarray:
        """(m, n) bool: the twin cells known by the end of ``slot``."""
        return (self.known_slot >= 0) & (self.known_slot <= slot)

    def column(self, name: str) -> np.ndarray:
        """(U, N) one :data:`FLIGHT_COLUMNS` column of every UAV and slot."""
        return self.flight[:, :, FLIGHT_COLUMNS.index(name)]


def mission_record(
    env: Any, metrics: dict, frames: list | None = None, served_slot: np.ndarray | None = None
) -> Any:
    """A :class:`skytwin.plot.MissionRecord` of the env's finished episode."""
    from skytwin.plot import MissionRecord

    sim = env.unwrapped.sim
    area = sim.cfg.area
    return MissionRecord(
        box_min_m=np.asarray(sim.scene.box_min_m),
        box_max_m=np.asarray(sim.scene.box_max_m),
        users_m=np.asarray(sim.scene.users_m),
        schedule=np.asarray(sim.schedule),
        served=np.asarray(sim.served, dtype=bool),
        trail_m=np.asarray(sim.trail_m, dtype=float),
        true_height_m=np.asarray(sim.true_height_m),
        known=np.asarray(sim.known, dtype=bool),
        known_height_m=np.asarray(sim.known_height_m),
        size_m=(area.size_x_m, area.size_y_m, area.height_m),
        completed_slot=int(metrics["slots"]) if metrics.get("completed") else -1,
        known_frames=np.stack(frames) if frames else None,
        served_slot=served_slot,
    )


def mission_replay(env: Any, recorder: Recorder, metrics: dict, title: str) -> Replay:
    """The :class:`Replay` of one UAV's finished mission (``env`` after ``fly``)."""
    sim = env.unwrapped.sim
    trail = np.asarray(sim.trail_m, dtype=float)[None]
    rank = np.empty(sim.scene.n_users, dtype=int)
    rank[np.asarray(sim.schedule)] = np.arange(1, sim.scene.n_users + 1)
    return Replay(
        title=title,
        gu_uav=np.zeros(sim.scene.n_users, dtype=int),
        gu_rank=rank,
        trail_m=trail,
        flight=recorder.flight(1, trail.shape[1] - 1),
        known_height_m=np.asarray(sim.known_height_m, dtype=float),
        **_common(sim.scene, sim.cfg, sim.true_height_m, recorder, metrics),
    )


def fleet_replay(fleet: Any, recorder: Recorder, metrics: dict, title: str) -> Replay:
    """The :class:`Replay` of a finished fleet mission (``fleet`` after ``fly_fleet``)."""
    n_users = fleet.scene.n_users
    gu_uav, rank = np.zeros(n_users, dtype=int), np.zeros(n_users, dtype=int)
    for k, order in enumerate(fleet.orders):
        gu_uav[list(order)] = k
        rank[list(order)] = np.arange(1, len(order) + 1)
    trail = np.asarray([fleet.trails[k] for k in range(fleet.n)], dtype=float)
    sims = [fleet.envs[k].unwrapped.sim for k in sorted(fleet.envs)]
    heights = np.max([np.where(s.known, s.known_height_m, 0.0) for s in sims], axis=0)
    return Replay(
        title=title,
        gu_uav=gu_uav,
        gu_rank=rank,
        trail_m=trail,
        flight=recorder.flight(fleet.n, trail.shape[1] - 1),
        known_height_m=heights,
        **_common(fleet.scene, fleet.cfg, sims[0].true_height_m, recorder, metrics),
    )


def _common(scene: Any, cfg: Any, true_height_m, recorder: Recorder, metrics: dict) -> dict:
    area = cfg.area
    return {
        "box_min_m": np.asarray(scene.box_min_m, dtype=float),
        "box_max_m": np.asarray(scene.box_max_m, dtype=float),
        "users_m": np.asarray(scene.users_m, dtype=float),
        "served_slot": np.asarray(recorder.served_slot, dtype=int),
        "bs_m": np.asarray(cfg.radio.bs_m, dtype=float),
        "size_m": np.array([area.size_x_m, area.size_y_m, area.height_m]),
        "known_slot": np.asarray(recorder.known_slot, dtype=np.int32),
        "true_height_m": np.asarray(true_height_m, dtype=float),
        "completed_slot": int(metrics["slots"]) if metrics.get("completed") else -1,
    }


class ReplayError(ValueError):
    """A ``replay.npz`` that cannot be read; the message names the file and why."""


def save_replay(replay: Replay, path: str | Path) -> Path:
    """Write ``replay`` to ``path`` (compressed ``.npz``, no pickles), atomically."""
    path = Path(path)
    arrays = {f.name: np.asarray(getattr(replay, f.name)) for f in fields(Replay)}
    arrays["flight_columns"] = np.array(FLIGHT_COLUMNS)
    arrays["version"] = np.array(REPLAY_VERSION)
    tmp = path.with_name(f".{path.name}.tmp")
    with tmp.open("wb") as fh:
        np.savez_compressed(fh, **arrays)
    os.replace(tmp, path)
    return path


def _current_columns(flight: np.ndarray, columns: list[str]) -> np.ndarray:
    """A saved flight array in :data:`FLIGHT_COLUMNS` order.

    A column an older file lacks (such as ``energy_j``) is NaN.
    """
    if columns == list(FLIGHT_COLUMNS) or flight.shape[-1] != len(columns):
        return flight
    out = np.full((*flight.shape[:-1], len(FLIGHT_COLUMNS)), np.nan)
    for c, name in enumerate(FLIGHT_COLUMNS):
        if name in columns:
            out[..., c] = flight[..., columns.index(name)]
    return out


def load_replay(path: str | Path) -> Replay:
    """Read a ``replay.npz`` written by :func:`save_replay`.

    Raises:
        ReplayError: a file that is missing, not an ``.npz``, of another version, or
            without one of the fields.
    """
    path = Path(path)
    if not path.is_file():
        raise ReplayError(f"{str(path)!r}: no such file")
    if not zipfile.is_zipfile(path):
        raise ReplayError(f"{str(path)!r} is not a readable replay (not an .npz archive)")
    try:
        with np.load(path, allow_pickle=False) as data:
            version = int(data["version"]) if "version" in data else None
            if version != REPLAY_VERSION:
                raise ReplayError(
                    f"{str(path)!r}: replay version {version}; this skytwin reads {REPLAY_VERSION}"
                )
            values = {f.name: data[f.name] for f in fields(Replay)}
            columns = [str(c) for c in data["flight_columns"]] if "flight_columns" in data else []
    except (OSError, ValueError, KeyError, zipfile.BadZipFile) as err:
        if isinstance(err, ReplayError):
            raise
        raise ReplayError(f"{str(path)!r} is not a readable replay ({err})") from err
    values["flight"] = _current_columns(values["flight"], columns)
    values["title"] = str(values["title"])
    values["completed_slot"] = int(values["completed_slot"])
    return Replay(**values)
