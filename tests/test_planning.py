"""Planners and the mission-time lower bound (issue 7): properties that can fail."""

import itertools
import math

import gymnasium
import numpy as np
import pytest

import skytwin.env  # noqa: F401  (registers skytwin/Lawn-v0)
from skytwin.config import Config
from skytwin.planning import make_planner, mission_time_lower_bound_s
from skytwin.planning.bound import service_floor_slots, touch_path_floor_m
from skytwin.planning.paths import VisibilityGraph, height_boxes
from skytwin.planning.tour import best_chain, held_karp_order
from skytwin.world.city import height_map_m, scene_from_seed
from skytwin.world.kinematics import displacement_to_action, propose_move
from skytwin.world.kinematics import slot_displacement_m as action_displacement_m
from skytwin.world.scene import Scene

EMPTY = np.zeros((0, 3))


def _fly(cfg, scene, policy, mode="twin", seed=0):
    """Fly one episode; (slots until all served or None, crashes, averted)."""
    cfg = cfg.override({"mission.n_users": scene.n_users})
    env = gymnasium.make("skytwin/Lawn-v0", shield=mode, config=cfg)
    obs, _ = env.reset(seed=seed, options={"scene": scene})
    policy.reset(env.unwrapped)
    sim, done = env.unwrapped.sim, False
    while not done:
        obs, _, terminated, truncated, _ = env.step(policy.act(obs, env.unwrapped))
        done = terminated or truncated
    slots = sim.t if bool(np.all(sim.served)) else None
    return slots, sim.crashes_total, sim.averted_total


def test_displacement_to_action_inverts_the_kinematics():
    rng = np.random.default_rng(0)
    cfg = Config()
    step = cfg.uav.v_max_mps * cfg.slot.slot_s
    for _ in range(200):
        d = rng.normal(size=3)
        d *= rng.uniform(0, step) / np.linalg.norm(d)
        a = displacement_to_action(d, cfg.uav.v_max_mps, cfg.slot.slot_s)
        assert a.dtype == np.float32 and np.all(np.abs(a) <= 1)
        q, _ = propose_move(np.zeros(3), a, cfg.uav.v_max_mps, cfg.slot.slot_s)
        assert np.allclose(q, d, atol=1e-4)
        assert np.allclose(action_displacement_m(a, cfg.uav.v_max_mps, cfg.slot.slot_s), q)
    far = displacement_to_action(np.array([300.0, 0, 0]), 40.0, 1.2)
    assert np.allclose(action_displacement_m(far, 40.0, 1.2), [48.0, 0, 0], atol=1e-4)


def test_single_disk_bound_is_the_closed_form():
    # One disk: the shortest touching path is the straight line, |p0 - w| - rho.
    floor = touch_path_floor_m(np.zeros(2), np.array([[600.0, 800.0]]), 140.0, 160)
    assert 1000.0 - 140.0 - 1.0 <= floor <= 1000.0 - 140.0


def test_touch_bound_is_below_a_brute_force_tour():
    # Brute force over orders and 720 points per circle: an upper estimate of P*.
    rng = np.random.default_rng(3)
    users = rng.uniform(0, 1000, (3, 2))
    ang = 2 * np.pi * np.arange(720) / 720
    rings = [u + 140.0 * np.column_stack((np.cos(ang), np.sin(ang))) for u in users]
    best = math.inf
    for order in itertools.permutations(range(3)):
        value = np.linalg.norm(rings[order[0]], axis=1)  # from the start at the origin
        for a, b in zip(order, order[1:], strict=False):
            gap = np.linalg.norm(rings[a][:, None] - rings[b][None], axis=2)
            value = (value[:, None] + gap).min(axis=0)
        best = min(best, value.min())
    floor = touch_path_floor_m(np.zeros(2), users, 140.0, 128)
    assert floor <= best + 1e-6
    assert floor >= 0.98 * best  # and tight


def test_service_floor_without_fading_counts_slots():
    cfg = Config().override({"radio.fading": False, "mission.data_mbit": 200.0})
    n = service_floor_slots(cfg)
    assert n >= 2
    scene = Scene(EMPTY, EMPTY, np.array([[15.0, 15.0, 0.0], [20.0, 15.0, 0.0]]))
    assert mission_time_lower_bound_s(scene, cfg) == pytest.approx(2 * n * cfg.slot.slot_s)
    assert service_floor_slots(Config()) == 1  # fading: unbounded per-slot data


def test_visibility_graph_matches_the_detour_around_one_box():
    # The path hugs the grown box over its top corners (grown by 10 m + 0.5 m pad).
    graph = VisibilityGraph(np.array([[400.0, 0.0, 600.0, 600.0]]), 10.0, (1000, 1000), 0.5)
    d = graph.distances(np.array([[300.0, 300.0]]), np.array([[700.0, 300.0]]))[0, 0]
    left, right = np.array([389.5, 610.5]), np.array([610.5, 610.5])
    expected = np.linalg.norm(left - [300, 300]) + 221.0 + np.linalg.norm(right - [700, 300])
    assert d == pytest.approx(expected)


def test_held_karp_order_and_chain_match_brute_force():
    rng = np.random.default_rng(1)
    pts = rng.uniform(0, 100, (12, 2))
    group = np.repeat(np.arange(4), 3)
    first = np.linalg.norm(pts, axis=1)
    pair = np.linalg.norm(pts[:, None] - pts[None], axis=2)
    seq = held_karp_order(first, pair, group)
    value = first[seq[0]] + sum(pair[a, b] for a, b in zip(seq, seq[1:], strict=False))
    brute = min(
        first[s[0]] + sum(pair[a, b] for a, b in zip(s, s[1:], strict=False))
        for perm in itertools.permutations(range(4))
        for s in itertools.product(*[np.flatnonzero(group == g) for g in perm])
    )
    assert value == pytest.approx(brute)
    stages = [np.flatnonzero(group == g) for g in range(4)]
    idx, total = best_chain(
        first[stages[0]], [pair[np.ix_(a, b)] for a, b in zip(stages, stages[1:], strict=False)]
    )
    assert total == pytest.approx(
        min(
            first[s[0]] + sum(pair[a, b] for a, b in zip(s, s[1:], strict=False))
            for s in itertools.product(*stages)
        )
    )


def test_height_boxes_cover_exactly_the_height_map():
    cfg = Config()
    h = height_map_m(scene_from_seed(cfg, 5), cfg.area)
    lo, hi = height_boxes(h, cfg.area)
    rebuilt = np.zeros_like(h)
    c = cfg.area.cell_x_m
    for a, b in zip(lo, hi, strict=False):
        rebuilt[int(a[0] / c) : int(b[0] / c), int(a[1] / c) : int(b[1] / c)] = b[2]
    assert np.array_equal(rebuilt, h)


@pytest.mark.parametrize("mode", ["twin", "snapshot", "strict"])
def test_oracle_never_crashes_and_respects_the_bound(mode):
    cfg = Config()
    for seed in (10**6, 10**6 + 1):
        scene = scene_from_seed(cfg, seed)
        slots, crashes, _ = _fly(cfg, scene, make_planner("planner-oracle", cfg), mode)
        assert crashes == 0
        assert slots is not None
        assert slots * cfg.slot.slot_s >= mission_time_lower_bound_s(scene, cfg)


@pytest.mark.parametrize("mode", ["strict", "twin"])
def test_twin_planner_never_crashes_and_respects_the_bound(mode):
    cfg = Config()
    for seed in (10**6 + 2, 10**6 + 3):
        scene = scene_from_seed(cfg, seed)
        slots, crashes, _ = _fly(cfg, scene, make_planner("planner-twin", cfg), mode)
        assert crashes == 0
        assert slots is not None
        assert slots * cfg.slot.slot_s >= mission_time_lower_bound_s(scene, cfg)


def test_oracle_is_within_five_percent_of_the_bound_in_an_empty_city():
    # No buildings, no fading, 2 Mbit: the whole cone serves a GU in one slot, so the
    # bound's relaxation (disks of radius z_max tan beta) is nearly attainable.
    cfg = Config().override(
        {"city.n_buildings": 0, "radio.fading": False, "mission.data_mbit": 2.0}
    )
    users = [
        [[900.0, 150.0, 0], [850.0, 880.0, 0], [120.0, 900.0, 0]],
        [[500.0, 950.0, 0], [950.0, 500.0, 0]],
        [[300.0, 700.0, 0], [700.0, 300.0, 0], [900.0, 900.0, 0]],
    ]
    for u in users:
        scene = Scene(EMPTY, EMPTY, np.array(u))
        slots, crashes, _ = _fly(cfg, scene, make_planner("planner-oracle", cfg))
        bound = mission_time_lower_bound_s(scene, cfg.override({"mission.n_users": len(u)}))
        assert crashes == 0 and slots is not None
        assert bound <= slots * cfg.slot.slot_s <= 1.05 * bound


class _Random:
    name = "random"

    def __init__(self, seed):
        self.rng = np.random.default_rng(seed)

    def reset(self, env):
        pass

    def act(self, obs, env):
        return self.rng.uniform(-1, 1, 3).astype(np.float32)


class _Scripted:
    name = "climb-and-go"

    def reset(self, env):
        from scripted_policies import ClimbAndGo

        self.inner = ClimbAndGo()

    def act(self, obs, env):
        return self.inner(env)


def test_no_policy_beats_the_bound():
    # A GU beside the start with a small demand, so even a random walk completes.
    cfg = Config().override({"mission.data_mbit": 1.0, "mission.n_users": 2})
    scene = Scene(EMPTY, EMPTY, np.array([[30.0, 40.0, 0.0], [60.0, 20.0, 0.0]]))
    bound = mission_time_lower_bound_s(scene, cfg)
    done = 0
    for seed in range(6):
        slots, _, _ = _fly(cfg, scene, _Random(seed), seed=seed)
        if slots is not None:
            done += 1
            assert slots * cfg.slot.slot_s >= bound
    assert done >= 1
    for seed in (10**6 + 4, 10**6 + 5):
        scene = scene_from_seed(Config(), seed)
        slots, _, _ = _fly(Config(), scene, _Scripted(), "strict")
        assert slots is not None
        assert slots * cfg.slot.slot_s >= mission_time_lower_bound_s(scene, Config())
    _no_shipped_policy_beats_the_bound()


def _no_shipped_policy_beats_the_bound():
    """Shipped learned policies (models/*.pt) on held-out cities of their suites: every
    completed mission takes at least its lower bound (as evaluated, ``lower_bound_s``)."""
    from skytwin.evaluate import evaluate
    from skytwin.suites import load_suite

    for method, suite, cities in (("dt-td3-ego-mix", "paper", 3),
                                  ("dt-td3-ego-res", "regulated-heavy", 2)):  # fmt: skip
        result = evaluate(method, load_suite(suite).config, range(cities), workers=1,
                          lower_bound=True)  # fmt: skip
        done = [r for r in result["scenarios"] if r["completed"]]
        assert done, f"{method} completed none of {cities} cities"  # the committed: all
        for row in done:
            assert row["mission_time_s"] >= row["lower_bound_s"] > 0, (method, row)


def test_make_planner_rejects_unknown_names():
    with pytest.raises(ValueError, match="planner-oracle"):
        make_planner("planner-magic", Config())


def test_walker_checks_a_step_that_ends_past_the_last_bend():
    """A step longer than the rest of the polyline ends on its last waypoint; when that
    chord cuts a bend it must be checked like any other (it once grazed a corner)."""
    from skytwin.planning.control import PolylineWalker

    corner = np.array([10.0, 0.0, 20.0])
    goal = np.array([10.0, 10.0, 20.0])
    checked = []

    def chord_ok(p, q):
        checked.append((tuple(p), tuple(q)))
        return False

    walker = PolylineWalker([corner, goal], chord_ok)
    point = walker.next_point(np.array([0.0, 0.0, 20.0]), step_m=48.0)
    assert checked and np.allclose(checked[0][1], goal)
    assert np.allclose(point, corner)  # the unsafe chord is not taken


@pytest.mark.parametrize(
    ("changes", "index"),
    [({"mission.data_mbit": 25.0}, 0), ({"city.obstacle_ratio": 0.1}, 13)],
)
def test_oracle_completes_the_sweep_scenarios_it_once_failed(changes, index):
    """Held-out sweep scenarios where the oracle crashed on a corner (25 Mbit) and found
    no single cruise altitude (obstacle ratio 0.10): it now completes both, crash-free."""
    cfg = Config().override(changes)
    scene = scene_from_seed(cfg, 10**6 + index)
    slots, crashes, _ = _fly(cfg, scene, make_planner("planner-oracle", cfg), "twin", 10**6 + index)
    assert crashes == 0 and slots is not None
    assert slots * cfg.slot.slot_s >= mission_time_lower_bound_s(scene, cfg)


class _TwinStub:
    """What the free-space replanner reads of a simulator: where the UAV is, its target
    and schedule, and the twin's heights (edited by the test)."""

    def __init__(self, cfg: Config, n_users: int, position_m) -> None:
        self.position_m = np.asarray(position_m, dtype=float)
        self.known_height_m = np.zeros((cfg.area.grid_m, cfg.area.grid_n))
        self.schedule = np.arange(n_users)
        self.served = np.zeros(n_users, dtype=bool)
        self.delivered_bit = np.zeros(n_users)

    def target_user(self) -> int:
        return 0


def _cell_of(cfg: Config, xy) -> tuple[int, int]:
    return int(xy[0] // cfg.area.cell_x_m), int(xy[1] // cfg.area.cell_y_m)


def test_planner_free_replans_only_when_a_new_cell_meets_the_plan():
    """D* Lite's rule: a building cell learnt off the plan leaves it valid; one on the
    path left, or on the service point's line of sight to the GU, makes a new plan, and
    the new path keeps the clearance from it. At the end of a plan it plans once anew."""
    from skytwin.planning.freespace import FreeSpaceReplanner
    from skytwin.world.geometry import segments_hit_boxes

    cfg = Config()
    users = np.array([[800.0, 500.0, 0.0]])
    core = FreeSpaceReplanner(cfg, users)
    sim = _TwinStub(cfg, 1, (100.0, 500.0, min(core.altitudes_m)))
    core.target_point(sim)
    assert core.replans == 1
    sim.known_height_m[50, 90] = 140.0  # x 500-510 m, y 900-910 m: far off the path
    core.target_point(sim)
    assert core.replans == 1
    on_path = _cell_of(cfg, (450.0, 500.0))
    sim.known_height_m[on_path] = 140.0
    core.target_point(sim)
    assert core.replans == 2
    path = np.array([sim.position_m, *core.walker.waypoints])
    i, j = on_path
    lo, hi = [[10.0 * i, 10.0 * j, 0.0]], [[10.0 * (i + 1), 10.0 * (j + 1), 140.0]]
    assert not segments_hit_boxes(path[:-1], path[1:], lo, hi, cfg.uav.clearance_m).any()
    point, user = core._link
    middle = 0.5 * (point + user)
    sim.known_height_m[_cell_of(cfg, middle)] = middle[2] + 10.0  # hides the GU
    core.target_point(sim)
    assert core.replans == 3
    sim.position_m = core.walker.waypoints[-1].copy()  # at the end of the plan: once more
    core.target_point(sim)
    core.target_point(sim)
    assert core.replans == 4


def test_planner_free_under_noise_replans_far_less_for_the_same_missions(monkeypatch):
    """Under noisy echoes a false alarm is a new cell almost every slot: replanning on
    every new cell (the old rule, ``planner-twin``'s) against replanning on news that
    meets the plan, on the same city and echoes: at most half the plans, both missions
    completed without a crash, mission times within 10 %."""
    from skytwin.agents.policies import load_policy
    from skytwin.env.factory import make_env
    from skytwin.methods import get_method
    from skytwin.planning.freespace import FreeSpaceReplanner
    from skytwin.planning.twin import TwinReplanner
    from skytwin.rollout import fly

    cfg = Config().override({"sensing.model": "isac"})
    method = get_method("planner-free")
    scene = scene_from_seed(cfg, 10**6 + 3)
    runs = {}
    for rule in ("every new cell", "on the plan"):
        env, policy = make_env(method, cfg), load_policy(method, cfg)
        with monkeypatch.context() as patch:
            if rule == "every new cell":
                patch.setattr(FreeSpaceReplanner, "_stale", TwinReplanner._stale)
            metrics = fly(env, policy, scene, seed=3)
        runs[rule] = (policy.core.replans, metrics)
    (old, m_old), (new, m_new) = runs["every new cell"], runs["on the plan"]
    assert new <= old / 2, (new, old)
    assert m_old["completed"] and m_new["completed"] and m_old["crashes"] == m_new["crashes"] == 0
    assert m_new["mission_time_s"] == pytest.approx(m_old["mission_time_s"], rel=0.10)


def _numpy_segments_hit_rects(p, q, rects):
    """The numpy slab test the compiled one replaced (every segment against every rect)."""
    hit = np.zeros(len(p), dtype=bool)
    d = q - p
    d[d == 0.0] = 1e-12
    inv = 1.0 / d
    for x0, y0, x1, y1 in rects:
        tx1, tx2 = (x0 - p[:, 0]) * inv[:, 0], (x1 - p[:, 0]) * inv[:, 0]
        ty1, ty2 = (y0 - p[:, 1]) * inv[:, 1], (y1 - p[:, 1]) * inv[:, 1]
        enter = np.maximum(np.maximum(np.minimum(tx1, tx2), np.minimum(ty1, ty2)), 0.0)
        leave = np.minimum(np.minimum(np.maximum(tx1, tx2), np.maximum(ty1, ty2)), 1.0)
        hit |= enter <= leave
    return hit


def _numpy_floyd_warshall(dist, nxt):
    """The numpy Floyd-Warshall the compiled one replaced."""
    for k in range(len(dist)):
        via = dist[:, k : k + 1] + dist[k : k + 1, :]
        better = via < dist
        dist = np.where(better, via, dist)
        nxt = np.where(better, nxt[:, k : k + 1], nxt)
    return dist, nxt


def test_compiled_segment_test_and_floyd_warshall_equal_their_numpy_forms():
    """Same answers on random input built to hit the edge cases: segments on a grid of
    10 m (axis-parallel, zero-length, touching rectangle edges and corners) and
    integer path lengths (ties between routes)."""
    from skytwin.planning.paths import _floyd_warshall, segments_hit_rects

    rng = np.random.default_rng(3)
    lo = rng.integers(0, 90, (60, 2)) * 10.0
    rects = np.column_stack((lo, lo + rng.integers(1, 6, (60, 2)) * 10.0))
    p = rng.integers(0, 100, (4000, 2)) * 10.0
    q = np.where(rng.random((4000, 1)) < 0.3, p, rng.integers(0, 100, (4000, 2)) * 10.0)
    q[::7, 0] = p[::7, 0]  # vertical segments
    got = segments_hit_rects(p, q, rects)
    assert np.array_equal(got, _numpy_segments_hit_rects(p, q, rects))
    assert 0.1 < got.mean() < 0.9
    v = 40
    dist = rng.integers(1, 6, (v, v)).astype(float)
    dist[rng.random((v, v)) < 0.7] = np.inf
    np.fill_diagonal(dist, 0.0)
    want_d, want_n = _numpy_floyd_warshall(dist.copy(), np.tile(np.arange(v), (v, 1)))
    nxt = np.tile(np.arange(v), (v, 1))
    _floyd_warshall(dist, nxt)
    assert np.array_equal(dist, want_d) and np.array_equal(nxt, want_n)
