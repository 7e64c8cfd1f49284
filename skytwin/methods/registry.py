"""The registry: every method of the comparison, our variants and the planners, as data.

A method is a point on named axes (:class:`Method`); :data:`METHODS` maps each name to
its entry, with the tags its axes imply (:data:`TAGS`). Queries on it live in
``skytwin.methods.queries``; both are read through ``skytwin.methods``.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from skytwin.config import Config
from skytwin.paths import models_dir

MODELS_DIR = models_dir()
"""The shipped policies (:func:`models_dir`)."""


class MethodError(ValueError):
    """An unknown method name, or a policy file that is missing or unusable."""


@dataclass(frozen=True)
class Method:
    """One entry of the registry: a point on named axes.

    Attributes:
        name: the method's name on the command line.
        kind: ``"learned"``, ``"planner"`` or ``"scripted"`` (a fixed action, no
            learning: the yardstick each learned method is measured against).
        shield: the env's shield mode: ``twin``, ``snapshot`` or ``strict``.
        description: one line for help texts.
        algo: ``"td3"`` or ``"ddpg"`` for learned methods (``"ppo"``: on-policy, trained
            on the batched env, ``skytwin.agents.ppo``), else None.
        planner: the planner's name for ``skytwin.planning.make_planner``, else None.
        state: ``"maps"`` (the paper's (2, m, n) state) or ``"ego"`` (the egocentric
            vector of :mod:`skytwin.env.ego_state`, our change for the CPU budget), with
            link entries (``"ego-link"``), near-field entries (``"ego-near"``) and unseen
            cells read as walls (``"ego-seen"``).
        preset: the network preset it trains with by default.
        substitute: train and fly through :class:`skytwin.env.substitute.SafeSubstitution`
            (a shield that replaces a vetoed move by a safe one; ours).
        frame: the heading the action commands: ``"absolute"`` (the paper's psi_hor),
            ``"target"`` (relative to the bearing of the target GU, +-pi; ours) or
            ``"cone"`` (the same, +-pi/4; ours) or ``"narrow"`` (+-pi/12; ours), see
            :mod:`skytwin.env.frame`. The ego
            state always flies in the target frame (:class:`skytwin.env.ego_state.EgoWrapper`).
        boundary: ``uav.boundary`` the method flies with: ``"veto"`` (the paper) or
            ``"clamp"`` (moves kept inside the flight box; ours).
        footprint: ``radio.footprint`` the method flies with: ``"cone"`` (z tan(beta),
            our default reading) or ``"disk"`` (the paper's z / cos(beta) as a
            horizontal radius; docs/design.md section 2).
        action: the fixed action of a scripted method, in its frame.
        train_obstacle_ratio: (low, high): each training city's obstacle ratio is
            drawn uniformly from it (ours); None trains on the config's cities.
            Training only: evaluation and missions fly the config's cities.
        rule: a scripted method's rule (a key of :data:`RULES`) instead of a fixed action.
        teacher: a learned method's teacher (a key of :data:`RULES`): its first
            ``td3.learning_starts`` steps fly the rule plus exploration noise instead of
            uniform random actions (ours; :class:`skytwin.learning.learner.Learner`).
        reward: what the agent is trained on: ``"paper"`` (the squashed g(r1..r6) + r7)
            or ``"progress"`` / ``"progress-time"`` (:mod:`skytwin.env.progress_reward`,
            ours: linear in data delivered, distance closed and slots spent, with 0.05 or
            0.2 a slot). Evaluations report the paper's return either way.
        residual: a learned method's base rule (a key of :data:`RULES`): the policy's
            action corrects the rule's (:class:`skytwin.env.residual.ResidualRule`,
            residual RL; ours), and its first ``td3.learning_starts`` steps fly the rule
            itself plus exploration noise
            (:func:`skytwin.agents.policies.teacher_policy`).
        one_change: for the fair trial's variants, what they change from the faithful
            method of the same algorithm and shield (None for every other method).
        tags: what the method is for, for lists (``skytwin methods --tag``; the keys of
            :data:`TAGS`, in that order). Not an axis. Given by hand only where no axis
            says it (``superseded``); the registry adds the others from the axes
            (:func:`_with_tags`).
    """

    name: str
    kind: str
    shield: str
    description: str
    algo: str | None = None
    planner: str | None = None
    state: str = "maps"
    preset: str = "compact"
    substitute: bool = False
    frame: str = "absolute"
    boundary: str = "veto"
    action: tuple[float, float, float] | None = None
    train_obstacle_ratio: tuple[float, float] | None = None
    rule: str | None = None
    teacher: str | None = None
    reward: str = "paper"
    residual: str | None = None
    footprint: str = "cone"
    one_change: str | None = None
    tags: tuple[str, ...] = ()

    @property
    def learned(self) -> bool:
        """True for a trained agent (needs a policy file)."""
        return self.kind == "learned"

    @property
    def taught(self) -> bool:
        """True when training starts from a rule (a teacher, or the base of a residual)."""
        return bool(self.teacher or self.residual)

    @property
    def default_policy_path(self) -> Path:
        """``models/<name>.pt`` at the repository root (learned methods only)."""
        return MODELS_DIR / f"{self.name}.pt"

    def config(self, cfg: Config) -> Config:
        """The config the method flies with: ``cfg`` with its ``uav.boundary`` and footprint."""
        changes = {
            key: value
            for key, value, now in (
                ("uav.boundary", self.boundary, cfg.uav.boundary),
                ("radio.footprint", self.footprint, cfg.radio.footprint),
            )
            if value != now
        }
        return cfg.override(changes) if changes else cfg

    @property
    def faithful(self) -> bool:
        """True for the paper's four methods (the paper's state, frame, shield and band)."""
        return (
            self.learned
            and self.state == "maps"
            and not self.substitute
            and self.frame == "absolute"
            and self.boundary == "veto"
            and self.reward == "paper"
            and self.footprint == "cone"
        )


FULL_AHEAD = (1.0, -1.0, 0.0)
"""Full speed straight up, heading 0 in the frame: at the target in the target frame."""

RULES = ("glide", "glide-safe")
"""The named rules of scripted methods and teachers
(:func:`skytwin.agents.policies.rule_policy`)."""


def _learned(name: str, algo: str, shield: str, description: str, **axes: Any) -> Method:
    return Method(name, "learned", shield, description, algo=algo, **axes)


_EGO = {"state": "ego", "preset": "mlp", "frame": "target"}
_EGO_SAFE = _EGO | {"substitute": True}
_MAP_SAFE = {"frame": "target", "substitute": True, "boundary": "clamp", "preset": "compact-loc"}
"""The map-state variant that flies: the paper's state read by conv nets that can
localise (``compact-loc``: ``compact`` with spatial soft-argmax keypoints), the heading
relative to the target, the substituting shield and the clamped band."""

_MAP_CONE = _MAP_SAFE | {"frame": "cone"}
"""As ``_MAP_SAFE`` with the heading limited to +-45 degrees around the target bearing."""

_MAP_NARROW = _MAP_SAFE | {"frame": "narrow"}
"""As ``_MAP_CONE`` with the heading limited to +-15 degrees: measured, the cone's actor
saturates its heading at the cone's edge (paths 35 % longer than straight at the target)."""

_EGO_MIX = _EGO_SAFE | {"train_obstacle_ratio": (0.01, 0.12)}
"""As ``_EGO_SAFE``, trained on cities of obstacle ratio drawn from 0.01..0.12 (the
default cities have about 0.025, the dense setting 0.10)."""

_EGO_LINK = _EGO_MIX | {"state": "ego-link", "boundary": "clamp", "reward": "progress"}
"""For the hard suites (heavy data, a 120 m ceiling): the ego state with the link entries
(data left, last rate), the full +-180 degree target frame (a building above the ceiling
must be flown around), substitution, the clamped band, the ``progress`` reward and mixed
obstacle densities in training."""

_EGO_TIME = _EGO_LINK | {"reward": "progress-time"}
"""As ``_EGO_LINK`` with the ``progress-time`` reward (0.2 a slot, 30 a crash): where a
GU's data takes many slots, the slots a descent saves must show in the return. Trained
alone (and behind the strict shield, or with the glide teacher but no near-field
entries) it stayed at the ceiling; those runs are ablations in results/REPORT.md, not
registered methods."""

_EGO_NEAR = _EGO_TIME | {"state": "ego-near", "teacher": "glide"}
"""As ``_EGO_TIME`` with the near-field entries (the last 100 m to the target at full
scale) and the glide teacher (:mod:`skytwin.planning.glide`): its first steps fly the
rule plus exploration noise, the actor is cloned from them, then TD3+BC."""

_EGO_SEEN = _EGO_NEAR | {"state": "ego-seen", "teacher": "glide-safe"}
"""As ``_EGO_NEAR`` with the unseen cells of the local map read as walls (``ego-seen``)
and taught by the safe glide rule, which climbs straight up where the twin is blind."""

_EGO_RES = _EGO_SEEN | {"teacher": None, "residual": "glide-safe"}
"""As ``_EGO_SEEN`` with residual actions on the safe glide
(:class:`skytwin.env.residual.ResidualRule`): the policy corrects the rule instead of
replacing it, and starts from a zero correction (the rule itself)."""

ONE_CHANGES: dict[str, tuple[str, dict[str, Any]]] = {
    "clamp": ("the ceiling clamped instead of cancelled", {"boundary": "clamp"}),
    "disk": ("the footprint read as the paper's disk z / cos(beta)", {"footprint": "disk"}),
    "veto": ("a cancelled move shown in the state", {"state": "maps-veto"}),
    "target": ("the heading relative to the target, full range", {"frame": "target"}),
    "approach": ("the progress approach term in place of r5", {"reward": "paper-approach"}),
}
"""The fair trial's one-change variants (issue 35): suffix -> (what changes, the axes).
Each is registered for the faithful TD3 pair, ``dt-td3-<suffix>`` and ``td3-<suffix>``."""


def _one_change(base: str, algo: str, shield: str, suffix: str) -> Method:
    what, axes = ONE_CHANGES[suffix]
    return _learned(
        f"{base}-{suffix}", algo, shield, f"{base} with one change: {what}", one_change=what, **axes
    )


DEFAULT_MISSION_METHOD = "dt-td3-ego-mix"
"""What ``skytwin mission`` flies by default: the best shipped DT-assisted method on the
held-out cities (the paper's own ``dt-td3`` completes none; see docs/results.md)."""

TAGS = {
    "paper": "the paper's four methods, as it specifies them (Method.faithful)",
    "one-change": "the fair trial's variants: a paper method with one change (ONE_CHANGES)",
    "recommended": "what the project recommends flying (DEFAULT_MISSION_METHOD)",
    "yardstick": "a fixed action in a learned method's env, what learning must beat",
    "planner": "a classical planner",
    "reference": "clairvoyant: reads the true city; the yardstick of every ratio (planner-oracle*)",
    "baseline": "a hand rule that comes down to serve (the glides): what learning must beat",
    "superseded": "a learned recipe that a later one replaced (results/REPORT.md)",
    "energy": "minimises energy, not time (not in the time figures; may await training)",
}
"""Tag -> what it says (:attr:`Method.tags`, ``skytwin methods --tag``)."""

_SUPERSEDED = ("superseded",)
"""The ``ego-link`` learners, "superseded" in results/REPORT.md's hard-suite figure; the
steps between (``*-ego-near``, ``*-ego-seen``) are not called so there: untagged."""


def _with_tags(method: Method) -> Method:
    """``method`` with the tags its axes imply added to those it was given, in TAGS order.

    Raises:
        ValueError: a given tag that is not in :data:`TAGS`.
    """
    unknown = sorted(set(method.tags) - set(TAGS))
    if unknown:
        raise ValueError(f"method {method.name!r}: unknown tags {unknown}; known: {list(TAGS)}")
    implied = {
        "paper": method.faithful,
        "one-change": method.one_change is not None,
        "recommended": method.name == DEFAULT_MISSION_METHOD,
        "yardstick": method.kind == "scripted" and method.rule is None,  # as yardstick()
        "planner": method.kind == "planner",
        "reference": method.kind == "planner" and method.name.startswith("planner-oracle"),
        "baseline": method.kind == "scripted" and method.rule is not None,
    }
    tags = tuple(tag for tag in TAGS if tag in method.tags or implied.get(tag))
    return dataclasses.replace(method, tags=tags)


METHODS: dict[str, Method] = {
    m.name: _with_tags(m)
    for m in (
        _learned("dt-td3", "td3", "twin", "DT-assisted TD3 (the paper's proposal)"),
        _learned("td3", "td3", "snapshot", "TD3 without DT (snapshot shield)"),
        _learned("dt-ddpg", "ddpg", "twin", "DT-assisted DDPG"),
        _learned("ddpg", "ddpg", "snapshot", "DDPG without DT (snapshot shield)"),
        *(
            _one_change(base, "td3", shield, suffix)
            for suffix in ONE_CHANGES
            for base, shield in (("dt-td3", "twin"), ("td3", "snapshot"))
        ),
        Method("planner-oracle", "planner", "twin", "full-knowledge planner",
               planner="planner-oracle"),
        Method("planner-oracle-energy", "planner", "twin", "full-knowledge planner, least energy",
               planner="planner-oracle-energy", tags=("energy",)),
        Method("planner-twin", "planner", "twin", "twin-map replanner", planner="planner-twin"),
        Method("planner-free", "planner", "twin",
               "free-space replanner on the twin (unknown = free), oracle's altitude choice",
               planner="planner-free"),
        Method("planner-free-strict", "planner", "strict",
               "planner-free that never enters an unsensed cell (strict shield)",
               planner="planner-free"),
        _learned("dt-td3-ego", "td3", "twin",
                 "dt-td3 on the egocentric vector state (our change)", **_EGO),
        _learned("td3-ego", "td3", "snapshot",
                 "td3 on the egocentric vector state (our change)", **_EGO),
        _learned("dt-td3-ego-safe", "td3", "twin",
                 "dt-td3 on the ego state, trained and flown with substitution (our change)",
                 **_EGO_SAFE),
        _learned("td3-ego-safe", "td3", "snapshot",
                 "td3 on the ego state, trained and flown with substitution (our change)",
                 **_EGO_SAFE),
        _learned("dt-ddpg-ego-safe", "ddpg", "twin",
                 "dt-ddpg on the ego state, trained and flown with substitution (our change)",
                 **_EGO_SAFE),
        _learned("ddpg-ego-safe", "ddpg", "snapshot",
                 "ddpg on the ego state, trained and flown with substitution (our change)",
                 **_EGO_SAFE),
        _learned("dt-td3-map-safe", "td3", "twin",
                 "dt-td3 on the paper's maps: target frame, substitution, clamp (our change)",
                 **_MAP_SAFE),
        _learned("dt-td3-map-cone", "td3", "twin",
                 "dt-td3 on the paper's maps: +-45 degree target cone, substitution, clamp",
                 **_MAP_CONE),
        _learned("td3-map-cone", "td3", "snapshot",
                 "td3 on the paper's maps: +-45 degree target cone, substitution, clamp",
                 **_MAP_CONE),
        _learned("dt-td3-map-narrow", "td3", "twin",
                 "dt-td3 on the paper's maps: +-15 degree target cone, substitution, clamp",
                 **_MAP_NARROW),
        _learned("td3-map-narrow", "td3", "snapshot",
                 "td3 on the paper's maps: +-15 degree target cone, substitution, clamp",
                 **_MAP_NARROW),
        _learned("dt-ddpg-map-narrow", "ddpg", "twin",
                 "dt-ddpg on the paper's maps: +-15 degree target cone, substitution, clamp",
                 **_MAP_NARROW),
        _learned("ddpg-map-narrow", "ddpg", "snapshot",
                 "ddpg on the paper's maps: +-15 degree target cone, substitution, clamp",
                 **_MAP_NARROW),
        _learned("dt-td3-ego-mix", "td3", "twin",
                 "dt-td3-ego-safe trained on cities of mixed obstacle density (our change)",
                 **_EGO_MIX),
        _learned("dt-td3-ego-link", "td3", "twin",
                 "dt-td3 for heavy data: ego state with link entries, progress reward, clamp",
                 tags=_SUPERSEDED, **_EGO_LINK),
        _learned("td3-ego-link", "td3", "snapshot",
                 "td3 for heavy data: ego state with link entries, progress reward, clamp",
                 tags=_SUPERSEDED, **_EGO_LINK),
        _learned("dt-ddpg-ego-link", "ddpg", "twin",
                 "dt-ddpg for heavy data: ego state with link entries, progress reward, clamp",
                 tags=_SUPERSEDED, **_EGO_LINK),
        _learned("ddpg-ego-link", "ddpg", "snapshot",
                 "ddpg for heavy data: ego state with link entries, progress reward, clamp",
                 tags=_SUPERSEDED, **_EGO_LINK),
        _learned("dt-ppo-ego-link", "ppo", "twin",
                 "PPO in the dt-td3-ego-link env, trained on the batched env (--envs N)",
                 **_EGO_LINK),
        _learned("dt-td3-ego-near", "td3", "twin",
                 "dt-td3-ego-link taught by the glide rule, progress-time reward, near-field state",
                 **_EGO_NEAR),
        _learned("td3-ego-near", "td3", "snapshot",
                 "td3-ego-link taught by the glide rule, progress-time reward, near-field state",
                 **_EGO_NEAR),
        _learned("dt-td3-ego-seen", "td3", "twin",
                 "dt-td3-ego-near reading unseen cells as walls, taught by the safe glide",
                 **_EGO_SEEN),
        _learned("td3-ego-seen", "td3", "snapshot",
                 "td3-ego-near reading unseen cells as walls, taught by the safe glide",
                 **_EGO_SEEN),
        _learned("dt-td3-ego-res", "td3", "twin",
                 "dt-td3-ego-seen correcting the safe glide (residual actions)",
                 **_EGO_RES),
        _learned("td3-ego-res", "td3", "snapshot",
                 "td3-ego-seen correcting the safe glide (residual actions)",
                 **_EGO_RES),
        _learned("dt-ddpg-ego-res", "ddpg", "twin",
                 "dt-td3-ego-res with DDPG (residual actions on the safe glide)",
                 **_EGO_RES),
        _learned("ddpg-ego-res", "ddpg", "snapshot",
                 "td3-ego-res with DDPG (residual actions on the safe glide)",
                 **_EGO_RES),
        _learned("dt-td3-ego-res-energy", "td3", "twin", "dt-td3-ego-res paying for its "
                 "energy (progress-energy; train on --suite endurance)",
                 **_EGO_RES | {"reward": "progress-energy", "tags": ("energy",)}),
        Method("scripted", "scripted", "twin",
               "fixed action (1, -1, 0), paper's frame, shield and band (no learning)",
               action=FULL_AHEAD),
        Method("scripted-ego-safe", "scripted", "twin",
               "fixed action (1, -1, 0) in the *-ego-safe env (no learning)",
               action=FULL_AHEAD, **_EGO_SAFE),
        Method("scripted-map-safe", "scripted", "twin",
               "fixed action (1, -1, 0) in the *-map-safe env (no learning)",
               action=FULL_AHEAD, **_MAP_SAFE),
        Method("scripted-map-cone", "scripted", "twin",
               "fixed action (1, -1, 0) in the *-map-cone env (no learning)",
               action=FULL_AHEAD, **_MAP_CONE),
        Method("scripted-map-narrow", "scripted", "twin",
               "fixed action (1, -1, 0) in the *-map-narrow env (no learning)",
               action=FULL_AHEAD, **_MAP_NARROW),
        Method("scripted-ego-link", "scripted", "twin",
               "fixed action (1, -1, 0) in the *-ego-link env (no learning)",
               action=FULL_AHEAD, **_EGO_LINK),
        Method("scripted-ego-glide", "scripted", "twin",
               "the glide rule in the *-ego-link env: down to 60 m over the last 60 m",
               rule="glide", **_EGO_LINK),
        Method("scripted-ego-glide-safe", "scripted", "twin",
               "the glide rule that climbs straight up where the twin is blind and detours",
               rule="glide-safe", **_EGO_LINK),
    )
}  # fmt: skip
LEARNED = tuple(name for name, m in METHODS.items() if m.learned)
SCRIPTED = tuple(name for name, m in METHODS.items() if m.kind == "scripted")

ENV_AXES = ("state", "frame", "substitute", "boundary")
"""What makes two methods fly the same env (a fixed action reads no state)."""
