"""The clairvoyant reference (skytwin.planning.portfolio): no scripted method beats it.

Properties that can fail: on sample held-out cities the reference completes wherever a
scripted method completes and in no more slots; what it flies is exactly the replay it
chose; a simulator's fork flown with the same actions ends where the original does.
"""

import numpy as np
import pytest

from skytwin.agents.policies import load_policy
from skytwin.config import Config
from skytwin.env.factory import make_env
from skytwin.evaluate import heldout_seed
from skytwin.methods import MODELS_DIR, SCRIPTED, get_method, with_shield
from skytwin.planning.onthemove import OnTheMovePolicy
from skytwin.planning.policy import OwnPlan
from skytwin.planning.portfolio import fly_candidate, portfolio, replay
from skytwin.rollout import fly
from skytwin.suites import load_suite
from skytwin.world.city import scene_from_seed

CITIES = [("paper", 9), ("paper", 4), ("regulated-heavy", 3)]
"""Paper city 9: the old oracle took 100.8 s, the glide 58.8 s (issue 35)."""


def _city(suite: str, index: int):
    cfg = load_suite(suite).config
    seed = heldout_seed(cfg, index)
    return cfg, scene_from_seed(cfg, seed), seed


def _flown(name: str, cfg: Config, scene, seed: int):
    """(metrics, env, policy) of ``name`` flown as an evaluation flies it."""
    method = get_method(name)
    env, policy = make_env(method, cfg), load_policy(method, cfg)
    return fly(env, policy, scene, seed=seed), env, policy


@pytest.fixture(scope="module", params=CITIES, ids=lambda c: f"{c[0]}-{c[1]}")
def reference(request):
    cfg, scene, seed = _city(*request.param)
    metrics, env, policy = _flown("planner-oracle", cfg, scene, seed)
    return cfg, scene, seed, metrics, env, policy


@pytest.mark.parametrize("name", SCRIPTED)
def test_no_scripted_method_beats_the_reference(reference, name):
    cfg, scene, seed, ref, _, _ = reference
    theirs, _, _ = _flown(name, cfg, scene, seed)
    if theirs["completed"]:
        assert ref["completed"], f"{name} completes a city the reference fails"
        assert ref["slots"] <= theirs["slots"], (name, ref["slots"], theirs["slots"])


def test_the_reference_is_never_slower_than_its_own_plan(reference):
    cfg, scene, seed, ref, _, _ = reference
    env = make_env(get_method("planner-oracle"), cfg)  # its own: the fixture's env is kept
    theirs = fly(env, OwnPlan(cfg), scene, seed=seed)
    if theirs["completed"]:
        assert ref["completed"] and ref["slots"] <= theirs["slots"]


def test_serving_on_the_move_keeps_the_served_gu_in_its_cone():
    cfg = Config()
    rule = OnTheMovePolicy(margin_m=5.0)
    reach = 1.0 / np.cos(cfg.radio.beta_com_rad)
    rng = np.random.default_rng(3)
    for _ in range(200):
        user = np.r_[rng.uniform(0, 1000, 2), 0.0]
        aim = np.r_[rng.uniform(0, 1000, 2), rng.uniform(20, 140)]
        kept = rule._inside_cone(aim, user, cfg, 5.0)
        assert kept[2] == aim[2]
        if np.linalg.norm(aim - user) <= aim[2] * reach - 5.0:
            assert np.array_equal(kept, aim)  # already inside: unchanged
        else:
            assert np.linalg.norm(kept - user) <= aim[2] * reach - 5.0 + 1e-9


def test_the_reference_flies_exactly_the_flight_it_chose(reference):
    _, _, _, ref, env, policy = reference
    sim = env.unwrapped.sim
    assert ref["slots"] == policy.flight.slots == sim.t
    assert ref["completed"] == policy.flight.completed
    assert np.array_equal(np.array(sim.trail_m), policy.flight.positions_m)


def test_a_fork_flown_alike_ends_alike():
    cfg, scene, seed = _city("paper", 2)
    env = make_env(get_method("planner-oracle"), cfg)
    env.reset(seed=seed, options={"scene": scene})
    sim = env.unwrapped.sim
    fork = sim.fork()
    plan = OwnPlan(cfg)
    plan.reset(env)
    while not np.all(sim.served):
        action = plan.act(None, env)
        a, b = sim.step(action), fork.step(action)
        assert np.array_equal(a.position_m, b.position_m)
        assert (a.averted, a.served_user, a.bits) == (b.averted, b.served_user, b.bits)
    assert np.all(fork.served) and fork.t == sim.t
    assert sim._rng.bit_generator.state == fork._rng.bit_generator.state
    assert fork.fork("clamp").cfg.uav.boundary == "clamp" and sim.cfg.uav.boundary == "veto"


def test_a_clamped_flight_replays_in_the_cancelling_band():
    """scripted-ego-link flies level at the ceiling through the clamp; the reference's env
    cancels such moves, so its replay aims at the clamped points instead."""
    cfg, scene, seed = _city("paper", 5)
    env = make_env(get_method("planner-oracle"), cfg)
    env.reset(seed=seed, options={"scene": scene})
    cand = next(c for c in portfolio(None, "twin") if c.label == "scripted-ego-link")
    flown = fly_candidate(cand, env)
    assert flown.completed and flown.clamped.any()
    again = replay(flown, env, env.unwrapped.sim)
    assert again.completed and again.slots == flown.slots
    assert np.abs(again.positions_m - flown.positions_m).max() < 1e-5
    theirs, _, _ = _flown("scripted-ego-link", cfg, scene, seed)
    assert theirs["slots"] == flown.slots  # the candidate is the method as it flies


def test_where_the_episode_departs_from_the_look_ahead_the_own_plan_flies_on():
    cfg, scene, seed = _city("paper", 9)
    env = make_env(get_method("planner-oracle"), cfg)
    obs, _ = env.reset(seed=seed, options={"scene": scene})
    policy = load_policy(get_method("planner-oracle"), cfg)
    policy.reset(env)
    env.step(np.array([1.0, -1.0, 0.0]))  # a slot the look-ahead did not fly
    done = False
    while not done:
        obs, _, terminated, truncated, info = env.step(policy.act(obs, env))
        done = terminated or truncated
    assert policy.live is not None and info["completed"]


def test_the_reference_flies_every_shipped_learned_policy_as_a_candidate():
    """Dense city 20: dt-ddpg-map-narrow took 45 slots where the reference's rules took 46
    (issue 35); flown as a candidate (the same twin shield), it is the method as it flies."""
    cfg = Config().override({"city.obstacle_ratio": 0.1})  # the dense evaluations' city
    seed = heldout_seed(cfg, 20)
    scene = scene_from_seed(cfg, seed)
    theirs, _, _ = _flown("dt-ddpg-map-narrow", cfg, scene, seed)
    ref, _, policy = _flown("planner-oracle", cfg, scene, seed)
    assert theirs["completed"] and ref["completed"] and ref["slots"] <= theirs["slots"]
    env = make_env(get_method("planner-oracle"), cfg)
    env.reset(seed=seed, options={"scene": scene})
    cand = next(c for c in policy.candidates(env.unwrapped.sim) if c.label == "dt-ddpg-map-narrow")
    assert fly_candidate(cand, env).slots == theirs["slots"]


def test_an_env_starts_on_a_given_simulator_only_at_its_first_slot():
    cfg, scene, seed = _city("paper", 2)
    env = make_env(get_method("planner-oracle"), cfg)
    env.reset(seed=seed, options={"scene": scene})
    sim = env.unwrapped.sim
    other = make_env(get_method("scripted"), cfg)
    fork = sim.fork()
    obs, _ = other.reset(options={"simulator": fork})
    assert other.unwrapped.sim is fork and obs.shape == other.observation_space.shape
    fork.step(np.array([1.0, 0.0, 0.0]))
    with pytest.raises(ValueError, match="slot 0"):
        other.reset(options={"simulator": fork})
    with pytest.raises(ValueError, match="alone"):
        other.reset(options={"simulator": sim.fork(), "scene": scene})


def test_closing_in_on_a_slowly_served_gu_beats_waiting_at_the_cone_edge():
    """Dense city 49: at the cone's edge the link to one GU is weak; the plain rule waits
    there for about 150 slots, the one whose margin grows each slot closes in."""
    cfg = Config().override({"city.obstacle_ratio": 0.1})
    seed = heldout_seed(cfg, 49)
    env = make_env(get_method("planner-oracle"), cfg)
    env.reset(seed=seed, options={"scene": scene_from_seed(cfg, seed)})
    flights = {
        c.label: fly_candidate(c, env)
        for c in portfolio(None, "twin")
        if c.label in ("on-the-move+map", "on-the-move-close+map")
    }
    waits, closes = flights["on-the-move+map"], flights["on-the-move-close+map"]
    assert closes.completed and closes.slots < waits.slots - 100, (closes.slots, waits.slots)


def test_under_noisy_sensing_the_reference_flies_the_noise_trained_runs_in_their_own_mode():
    """Noisy paper city 7: the noise-trained td3-ego-link seed 0 (a snapshot-shield policy)
    completes in 61 slots; the reference used to take 62, flying it with the twin shield's
    false alarms. Now it flies each learned policy in its own mode and vetoes no obstacle
    of its noisy twin on its own flight (it knows the city): no slower, and never averted."""
    cfg = Config().override({"sensing.model": "isac"})
    seed = heldout_seed(cfg, 7)
    scene = scene_from_seed(cfg, seed)
    method = get_method("td3-ego-link")
    run = MODELS_DIR / "noisy" / "td3-ego-link" / "seed-0.pt"
    with pytest.warns(UserWarning, match="other dynamics"):  # trained at a 120 m ceiling
        theirs = fly(make_env(method, cfg), load_policy(method, cfg, run), scene, seed=seed)
    ref, env, policy = _flown("planner-oracle", cfg, scene, seed)
    assert theirs["completed"] and ref["completed"] and ref["slots"] <= theirs["slots"]
    assert ref["averted_collisions"] == 0 and not env.unwrapped.sim.obstacle_vetoes
    labels = {f.label for f in policy.replays}
    assert {"td3-ego-link@noisy-seed-0", "td3-ego-link@noisy-seed-1"} <= labels


def test_a_fork_in_another_shield_mode_flies_as_a_mission_made_in_that_mode():
    cfg, scene, seed = _city("paper", 2)
    made = {}
    for mode in ("twin", "snapshot"):
        env = make_env(with_shield(get_method("scripted"), mode), cfg)
        env.reset(seed=seed, options={"scene": scene})
        made[mode] = env.unwrapped.sim
    fork = made["twin"].fork(shield_mode="snapshot")
    plan = np.random.default_rng(0).uniform(-1, 1, (60, 3))  # random moves: some averted
    averted = 0
    for action in plan:
        a, b = fork.step(action), made["snapshot"].step(action)
        assert np.array_equal(a.position_m, b.position_m) and a.averted == b.averted
        averted += a.averted
        np.testing.assert_array_equal(fork.state_height_m(), made["snapshot"].state_height_m())
    assert fork.shield_mode == "snapshot" and made["twin"].shield_mode == "twin"
    assert averted > 0  # the check met the shield
    snapshot_env = make_env(with_shield(get_method("scripted"), "snapshot"), cfg)
    with pytest.raises(ValueError, match="shield mode 'twin'"):
        snapshot_env.reset(options={"simulator": made["twin"].fork()})  # a twin-mode slot 0


def test_the_race_runs_join_the_portfolio_by_the_method_their_record_names(tmp_path):
    import json
    import shutil

    from skytwin.planning.portfolio import RACE_RUNS, _race_files

    folder = tmp_path / RACE_RUNS / "regulated-heavy" / "ppo-64"
    folder.mkdir(parents=True)
    shutil.copyfile(MODELS_DIR / "dt-ppo-ego-link.pt", folder / "seed-3.pt")
    (folder / "seed-3.json").write_text(json.dumps({"method": "dt-ppo-ego-link"}))
    shutil.copyfile(MODELS_DIR / "dt-ppo-ego-link.pt", folder / "seed-4.pt")  # no record
    files = _race_files(tmp_path)
    assert files == {
        "dt-ppo-ego-link@race-regulated-heavy-ppo-64-seed-3": (
            "dt-ppo-ego-link",
            folder / "seed-3.pt",
        )
    }
