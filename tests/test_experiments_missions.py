"""The figures that fly missions, at a tiny budget: a few scenarios, a short episode
limit, freshly initialised compact policies and the real planners."""

import numpy as np
import pytest

from skytwin.config import Config
from skytwin.experiments.common import _FLOWN, Budget, number, read_csv, with_budget
from skytwin.experiments.figures import fig_state, fig_trajectory
from skytwin.experiments.registry import make_figure

CFG = Config().override({"slot.max_slots": 60})


@pytest.fixture(scope="module")
def policies(tmp_path_factory):
    from skytwin.agents import save_policy
    from skytwin.agents.td3 import TD3Agent
    from skytwin.env.factory import make_env
    from skytwin.methods import get_method

    folder = tmp_path_factory.mktemp("models")
    env = make_env(get_method("dt-td3"), CFG)
    agent = TD3Agent(env.observation_space, env.action_space, preset="compact", seed=0)
    return {"dt-td3": str(save_policy(agent, folder / "dt-td3.pt", {"note": "untrained"}))}


def _untimed(rows):
    """Sweep rows without the measured cost per mission (the one thing that may differ)."""
    return [{k: v for k, v in r.items() if k != "fly_s_mean"} for r in rows]


def _budget(policies, **kw):
    base = dict(scenarios=3, points=2, methods=("dt-td3", "planner-twin"), workers=1, chunk=2)
    return Budget(policies=policies, **{**base, **kw})


def test_sweep_writes_png_and_csv_with_counts_and_intervals(tmp_path, policies):
    made = make_figure("datasize", cfg=CFG, out=tmp_path, budget=_budget(policies))
    assert made["png"].stat().st_size > 10_000
    rows = read_csv(tmp_path / "fig_datasize.csv")
    assert {(r["data_mbit"], r["method"]) for r in rows} == {
        (p, m) for p in ("10", "25") for m in ("dt-td3", "planner-twin")
    }
    for r in rows:
        missions, done, failed = (int(r[k]) for k in ("missions", "completed", "failed"))
        assert missions == 3 and done + failed == missions
        capped = number(r["mission_time_capped_s_mean"])
        # failures count at the limit T * delta_s = 60 * 1.2 s, never below a completed time
        assert capped <= 72.0 + 1e-9
        if done:
            assert capped >= number(r["mission_time_s_mean"]) - 1e-9
    # an untrained policy completes nothing in 60 slots: every mission is at the limit
    untrained = [r for r in rows if r["method"] == "dt-td3"]
    assert all(number(r["mission_time_capped_s_mean"]) == pytest.approx(72.0) for r in untrained)


def test_local_pool_and_serial_sweeps_agree(tmp_path, policies):
    budget = _budget(policies, methods=("planner-twin",), points=1, scenarios=2, chunk=1)
    serial = make_figure("users", cfg=CFG, out=tmp_path / "a", budget=budget)["results"]
    _FLOWN.clear()  # fly again, now in two processes
    pool = make_figure("users", cfg=CFG, out=tmp_path / "b", budget=with_budget(budget, workers=2))[
        "results"
    ]
    assert _untimed(serial) == _untimed(pool)


@pytest.fixture(scope="module")
def local_ray():
    """One local Ray instance (num_cpus=2) for the Ray tests; the task runner uses it."""
    import ray

    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    yield ray
    ray.shutdown()


def test_ray_backend_writes_the_same_csv_on_a_local_two_cpu_instance(tmp_path, policies, local_ray):
    """The distributed path, run for real (ray is in the test extra): on a local Ray
    instance with num_cpus=2 a sweep writes the same CSV as the serial local backend,
    and ``evaluate`` gives the same rows."""
    from skytwin.evaluate import evaluate

    budget = _budget(policies, methods=("planner-twin",), points=1, scenarios=2, chunk=1)
    make_figure("obstacles", cfg=CFG, out=tmp_path / "a", budget=budget)
    _FLOWN.clear()
    on_ray = with_budget(budget, backend="ray", workers=2)
    make_figure("obstacles", cfg=CFG, out=tmp_path / "b", budget=on_ray)
    local, flown = (read_csv(tmp_path / d / "fig_obstacles.csv") for d in ("a", "b"))
    assert len(local) == 1 and _untimed(flown) == _untimed(local)
    here = evaluate("scripted-ego-safe", CFG, range(3), workers=1)
    there = evaluate("scripted-ego-safe", CFG, range(3), workers=2, backend="ray")
    assert there["scenarios"] == here["scenarios"] and there["aggregate"] == here["aggregate"]


def test_state_figure_keeps_the_slot_and_the_channels(tmp_path, policies):
    budget = _budget(policies)
    made = make_figure("state", cfg=CFG, out=tmp_path, budget=budget)
    assert made["png"].exists() and made["results"]["slot"] == fig_state.SLOT
    rows = read_csv(tmp_path / "fig_state.csv")
    assert len(rows) == CFG.area.grid_m * CFG.area.grid_n
    s1 = np.array([number(r["s1"]) for r in rows])
    s2 = np.array([number(r["s2"]) for r in rows])
    assert np.all(np.abs(s1) <= 1) and np.all((s2 >= 0) & (s2 <= 1))
    assert s1.min() < 0 < s2.max()  # APF wells of the GUs; the sensing disk or buildings


def test_trajectory_draws_the_first_completed_mission(tmp_path, policies):
    budget = _budget(policies, showcase="planner-twin")
    made = make_figure("trajectory", cfg=CFG, out=tmp_path, budget=budget)
    res = made["results"]
    assert res["metrics"]["completed"] and res["tried"] == res["scenario"] + 1
    trail = read_csv(tmp_path / "fig_trajectory.csv")
    assert len(trail) == res["metrics"]["slots"] + 1
    scene = read_csv(tmp_path / "fig_trajectory_scene.csv")
    ranks = sorted(int(r["rank"]) for r in scene if r["kind"] == "gu")
    assert ranks == list(range(1, CFG.mission.n_users + 1))
    for name in ("fig_trajectory.png", "fig_trajectory_2d.png", "fig_trajectory_3d.png"):
        assert (tmp_path / name).stat().st_size > 10_000


def test_trajectory_says_when_no_mission_completes(tmp_path, policies, monkeypatch):
    monkeypatch.setattr(fig_trajectory, "TRIES", 2)
    short = CFG.override({"slot.max_slots": 5})
    made = make_figure("trajectory", cfg=short, out=tmp_path, budget=_budget(policies))
    assert made["results"]["tried"] == 2 and not made["results"]["metrics"]["completed"]


def test_reproduce_plans_the_sweep_points_from_a_measured_probe(policies):
    from skytwin.experiments.registry import POINTS_RANGE, plan_points

    budget = _budget(policies, methods=("planner-twin",), scenarios=4, chunk=2, points=None)
    sweeps = ["datasize", "users", "obstacles"]
    _FLOWN.clear()  # the first probe flies; the second reuses its missions
    tight = plan_points(CFG, budget, seconds_left=0.0, sweeps=sweeps)
    roomy = plan_points(CFG, budget, seconds_left=1e6, sweeps=sweeps)
    assert (tight["points"], roomy["points"]) == POINTS_RANGE
    # a point: 1.2 x cost per mission x scenarios / workers (one worker here)
    assert roomy["point_s"] == pytest.approx(1.2 * roomy["mission_s"]["planner-twin"] * 4)
    assert 0 < tight["mission_s"]["planner-twin"] < tight["probe_s"]  # 2 missions in the probe
    # 5 data sizes + 4 GU counts + 5 ratios, the default scenario (10 Mbit, 10 GUs) shared
    assert roomy["scenario_points"] == 13 and tight["scenario_points"] == 5


def test_a_missing_policy_stops_the_sweep_with_a_clear_error(tmp_path):
    from skytwin.methods import MethodError

    budget = _budget({"dt-td3": str(tmp_path / "missing.pt")}, methods=("dt-td3",), points=1)
    with pytest.raises(MethodError, match="missing.pt"):
        make_figure("datasize", cfg=CFG, out=tmp_path, budget=budget)


def test_the_channels_figure_flies_each_model_on_the_same_cities(tmp_path, policies):
    """One row per channel model and method; the same cities each time (issue 40)."""
    from skytwin.config import FORMULA_MODELS

    budget = _budget(policies, scenarios=2, methods=("scripted-ego-glide-safe",))
    made = make_figure("channels", cfg=CFG, out=tmp_path, budget=budget)
    assert made["png"].stat().st_size > 10_000
    rows = read_csv(tmp_path / "fig_channels.csv")
    assert [r["radio_model"] for r in rows] == list(FORMULA_MODELS)
    assert {r["missions"] for r in rows} == {"2"}


def test_the_energy_figure_draws_time_against_energy_on_shared_cities(tmp_path, policies):
    """Panel (a) averages the cities every method completed; panel (b) one row a point."""
    methods = ("scripted-ego-glide-safe", "planner-free")
    budget = _budget(policies, scenarios=2, methods=methods)
    made = make_figure("energy", cfg=CFG, out=tmp_path, budget=budget)
    assert made["png"].stat().st_size > 10_000
    rows = read_csv(tmp_path / "fig_energy.csv")
    assert [r["method"] for r in rows] == list(methods)
    assert len({r["cities_all_completed"] for r in rows}) == 1
    assert all(float(r["energy_kj_mean"]) > 0 for r in rows)
    data = read_csv(tmp_path / "fig_energy_data.csv")
    assert {(r["data_mbit"], r["method"]) for r in data} == {
        (d, m) for d in ("10", "25", "50") for m in methods
    }


def test_the_pareto_front_keeps_the_non_dominated_points():
    from skytwin.experiments.figures.fig_energy import pareto

    points = [(3.0, 1.0), (1.0, 3.0), (2.0, 2.0), (3.0, 3.0), (2.5, 2.5), (1.0, 4.0)]
    assert pareto(points) == [1, 2, 0]  # (3, 3), (2.5, 2.5) and (1, 4) are dominated
