import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import simrun
from conftest import CI_SUITE


@pytest.mark.parametrize("action", ["section", "velocity"])
def test_check_env_passes(action):
    check_env(simrun.Env(map="blocks", suite=CI_SUITE, action=action), skip_render_check=True)


def test_registered_with_gymnasium():
    env = gymnasium.make("simrun/Flight-v0", map="coastline", suite=CI_SUITE)
    obs, info = env.reset(options={"flight": 3})
    assert info["flight"] == 3
    assert obs["rgb"].shape == (256, 256, 3)
    env.close()


def test_a_flight_is_the_suites_flight_and_ends_with_its_record():
    env = simrun.Env(map="blocks", suite=CI_SUITE)
    obs, info = env.reset(options={"flight": 0})
    assert info == {"flight": 0, "time": 0.0, "status": "flying"}
    assert obs["rgb"].dtype == np.uint8 and obs["depth"].dtype == np.float32
    assert np.isinf(obs["depth"]).any(), "the sky reads inf"
    assert np.linalg.norm(obs["pose"][3:]) == pytest.approx(1.0, abs=1e-5)
    # The reward measures the body's centre (the pose is the camera's, at the nose).
    start = np.array(env._raw["position"])
    goal = obs["goal"]
    total, steps = 0.0, 0
    while True:
        # Always the centre section: fly at the goal, as the pilot does with nothing in the way.
        obs, reward, terminated, truncated, info = env.step(144)
        total += reward
        steps += 1
        if terminated or truncated:
            break
    rec = info["record"]
    assert rec["index"] == 0 and rec["outcome"] == info["status"]
    assert rec["decisions"] == steps and rec["avoidance_decisions"] == 0
    end = np.array(env._raw["position"])
    gone = np.hypot(*(goal[:2] - start[:2])) - np.hypot(*(goal[:2] - end[:2]))
    penalty = 10.0 if rec["outcome"] == "collision" else 0.0
    assert total == pytest.approx(gone - penalty, abs=1e-3)
    with pytest.raises(ValueError, match="call reset"):
        env.step(144)
    # The same flight again is the same flight.
    env.reset(options={"flight": 0})
    for _ in range(steps):
        obs2, _, terminated, truncated, info2 = env.step(144)
    assert info2["record"] == rec and np.array_equal(obs2["pose"], obs["pose"])


def test_depth_through_the_documented_pose_and_intrinsics_lands_on_the_ground_plane():
    # The ground is the plane z = 0. Accelerating tilts the drone, and the camera sits 0.15 m ahead
    # of the body's centre, so the body's pose would put the ground points off the plane by
    # 0.15 m x sin(pitch): the documented pose is the camera's own.
    env = simrun.Env(map="blocks", suite=CI_SUITE, action="velocity")
    obs, _ = env.reset(options={"flight": 0})
    fx, fy, cx, cy = env.intrinsics
    assert (fx, fy, cx, cy) == pytest.approx((128.0, 128.0, 128.0, 128.0))
    checked = 0
    for _ in range(8):
        g = obs["goal"] - obs["pose"][:3]
        v = 5.0 * g[:2] / np.hypot(*g[:2])
        obs, _, terminated, truncated, _ = env.step([v[0], v[1], 0.0, 0.0])
        assert not (terminated or truncated)
        q = obs["pose"][3:]
        tilt = 2 * np.arcsin(min(1.0, float(np.hypot(q[0], q[1]))))
        pts = env.points(obs)
        # The bottom rows look 40-45 degrees down, at the ground a few metres ahead.
        z = pts[-20:, :, 2]
        z = z[np.isfinite(z)]
        ground = np.abs(z) < 1e-3
        if tilt > np.radians(2):
            checked += 1
            assert ground.mean() > 0.5, (tilt, np.median(np.abs(z)))
            body = np.array(env._raw["position"], dtype=np.float64)
            shift = body - obs["pose"][:3].astype(np.float64)
            assert np.mean(np.abs(z + shift[2]) < 1e-3) < 0.1, "the body's pose would pass too"
    assert checked > 0, "the drone never tilted"
    env.close()
    assert env._session.closed
    with pytest.raises(ValueError, match="closed"):
        env._session.reset(0)


def test_bad_arguments_are_clear_errors():
    with pytest.raises(ValueError, match="unknown map `moon`"):
        simrun.Env(map="moon")
    with pytest.raises(ValueError, match="action"):
        simrun.Env(map="blocks", action="teleport")
    env = simrun.Env(map="blocks", suite=CI_SUITE)
    with pytest.raises(ValueError, match="flights 0 to 149"):
        env.reset(options={"flight": 150})
    with pytest.raises(RuntimeError, match="reset"):
        env.step(0)
    env.reset(options={"flight": 1})
    with pytest.raises(ValueError, match="289 sections"):
        env.step(289)


@pytest.mark.parametrize("vector", ["sync", "async"])
def test_gymnasiums_vector_envs_run_through_episode_ends(vector, tmp_path):
    # Short routes, so that episodes end within a few dozen steps. Every episode end carries the
    # record, whose 64-bit world seed Gymnasium's info batching must hold.
    suite = tmp_path / "short.toml"
    suite.write_text('name = "short"\nseed = 3\nflights = 8\nmaps = ["blocks"]\ndistance = [6.0, 9.0]\n')
    make = lambda: gymnasium.make("simrun/Flight-v0", map="blocks", suite=str(suite))  # noqa: E731
    cls = gymnasium.vector.SyncVectorEnv if vector == "sync" else gymnasium.vector.AsyncVectorEnv
    envs = cls([make, make])
    envs.reset(seed=1)
    ends, seeds = 0, []
    for _ in range(2000):
        _, _, terminated, truncated, info = envs.step(np.array([144, 144]))
        done = terminated | truncated
        ends += int(done.sum())
        if done.any():
            seeds += [int(s) for s, d in zip(info["record"]["world_seed"], info["_record"]) if d]
        if ends >= 4:
            break
    envs.close()
    assert ends >= 4
    assert seeds and all(0 <= s < 2**64 for s in seeds)
