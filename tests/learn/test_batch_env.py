"""The batched world and environment against the scalar ones: N of the same model."""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from hil.core.command import (
    CoordinateSystem,
    FlightControl,
    GimbalCommand,
    GimbalMode,
    RollPitchMode,
    VerticalMode,
    YawMode,
)
from hil.learn.batch_env import BatchLandingEnv
from hil.learn.batch_world import BatchWorld
from hil.learn.detection import DetectionModel
from hil.learn.detection_config import load_detection_model
from hil.learn.env import EnvConfig, LandingEnv
from hil.learn.latency_random import LatencyRandomization
from hil.learn.sb3_vec_env import SB3VecEnv
from hil.policy.baseline import BaselinePolicy
from hil.sim.pipeline_params import LatencyDist, PipelineParams
from hil.sim.scenario import builtin_scenarios, load_scenario
from hil.sim.world import World, WorldState

SCENARIOS = builtin_scenarios()
PERIOD_NS = 125_000_000
FPS = 30
NS = 1_000_000_000


@pytest.fixture(scope="module")
def detection() -> DetectionModel:
    return load_detection_model()


# --- the world -------------------------------------------------------------------------


def _command(
    rng: np.random.Generator, k: int, z: float, simple: bool
) -> tuple[FlightControl, GimbalCommand]:
    """A random command; all the modes unless ``simple`` (what the controller sends).

    From decision 4 on it descends fast and below 1.5 m it sets the land flag, so
    that every scenario touches down within the 12 s flown.
    """
    descend = k >= 4
    land = z < 1.5
    if simple:
        flight = FlightControl(
            roll=float(rng.uniform(-1.5, 1.5)),
            pitch=float(rng.uniform(-1.5, 1.5)),
            yaw=float(rng.uniform(-30, 30)),
            vertical_throttle=float(rng.uniform(-4.0, -2.0) if descend else rng.uniform(-1, 1)),
            land=land,
        )
        return flight, GimbalCommand(GimbalMode.ABSOLUTE_ANGLE, float(rng.uniform(-90, 0)))
    angle = rng.random() < 0.25
    position = rng.random() < 0.25 and not descend
    heading = rng.random() < 0.25
    flight = FlightControl(
        roll=float(rng.uniform(-6, 6) if angle else rng.uniform(-2, 2)),
        pitch=float(rng.uniform(-6, 6) if angle else rng.uniform(-2, 2)),
        yaw=float(rng.uniform(-180, 180) if heading else rng.uniform(-60, 60)),
        vertical_throttle=float(
            rng.uniform(0, 6)
            if position
            else rng.uniform(-4, -2)
            if descend
            else rng.uniform(-1, 1)
        ),
        roll_pitch_mode=RollPitchMode.ANGLE if angle else RollPitchMode.VELOCITY,
        yaw_mode=YawMode.ANGLE if heading else YawMode.ANGULAR_VELOCITY,
        vertical_mode=VerticalMode.POSITION if position else VerticalMode.VELOCITY,
        coordinate_system=CoordinateSystem.GROUND if rng.random() < 0.2 else CoordinateSystem.BODY,
        land=land,
    )
    mode = GimbalMode(int(rng.integers(3)))
    pitch = {0: rng.uniform(-90, 0), 1: rng.uniform(-20, 20), 2: rng.uniform(-100, 100)}[int(mode)]
    return flight, GimbalCommand(mode, float(pitch))


def _fields(state: WorldState) -> dict[str, Any]:
    out: dict[str, Any] = {"t_ns": state.t_ns}
    for part in ("uav", "gimbal", "platform", "wind", "touchdown"):
        value = getattr(state, part)
        if value is not None:
            for key, v in dataclasses.asdict(value).items():
                out[f"{part}.{key}"] = v
    return out


def _assert_same(scalar: WorldState, batch: WorldState, where: str) -> None:
    # Bit for bit: a batch's world is the scalar model itself.
    a, b = _fields(scalar), _fields(batch)
    assert a.keys() == b.keys(), where
    for key, x in a.items():
        assert x == b[key], (where, key, x, b[key])


def _fly_both(names: list[str], *, camera: bool, simple: bool) -> list[bool]:
    """Fly scalar Worlds and one BatchWorld side by side under the same commands."""
    n = len(names)
    fps = FPS if camera else None
    batch = BatchWorld(n, camera_fps=fps)
    worlds = []
    for i, name in enumerate(names):
        scenario = load_scenario(name)
        worlds.append(World(scenario, 11 + i))
        batch.reset(i, scenario, 11 + i)
    rngs = [np.random.default_rng(i) for i in range(n)]
    for k in range(96):  # 12 s
        # Off the 10 ms grid on purpose: the sub-steps must split where World's do.
        t_k = k * PERIOD_NS + (k % 3) * 1_234_567
        newest: list[tuple[int, WorldState] | None] = [None] * n
        for i, world in enumerate(worlds):
            if camera:  # stop at every frame, as LandingEnv does
                index = (FPS * (world.t_ns + 1) - 1) // NS + 1
                while index * NS // FPS <= t_k:
                    world.advance_to(index * NS // FPS)
                    newest[i] = (index, world.state)
                    index += 1
            world.advance_to(t_k)
        batch.advance_to(np.full(n, t_k, np.int64))
        for i, world in enumerate(worlds):
            _assert_same(world.state, batch.state(i), f"{names[i]} t={t_k}")
            last = newest[i]
            if last is not None and world.touchdown is None:
                index, st = last
                frame = batch.frames(np.array([i]), np.array([index]))[0]
                expected = [
                    st.uav.x, st.uav.y, st.uav.z, st.uav.yaw_deg, st.uav.vx, st.uav.vy,
                    st.gimbal.pitch_deg, st.platform.x, st.platform.y, st.platform.heading_deg,
                ]  # fmt: skip
                assert frame.tolist() == expected
        commands = [_command(rngs[i], k, worlds[i].state.uav.z, simple) for i in range(n)]
        for world, (flight, gimbal) in zip(worlds, commands, strict=True):
            world.set_flight_command(flight)
            world.set_gimbal_command(gimbal)
        batch.set_flight_commands(list(range(n)), [c[0] for c in commands])
        batch.set_gimbal_commands(list(range(n)), [c[1] for c in commands])
    return [w.touchdown is not None for w in worlds]


@pytest.mark.parametrize("name", SCENARIOS)
def test_batch_of_one_matches_the_scalar_world(name: str) -> None:
    # Every field of the state, every mode of the commands, through a touchdown.
    touched = _fly_both([name], camera=True, simple=False)
    assert touched == [True]


@pytest.mark.parametrize("simple", [False, True], ids=["all-modes", "controller-commands"])
@pytest.mark.parametrize("camera", [False, True], ids=["plain", "frames"])
def test_every_world_of_a_batch_is_the_scalar_world(camera: bool, simple: bool) -> None:
    touched = _fly_both(SCENARIOS, camera=camera, simple=simple)
    assert all(touched)


def test_advance_rejects_a_time_in_the_past() -> None:
    batch = BatchWorld(2)
    for i in range(2):
        batch.reset(i, load_scenario("static"), i)
    batch.advance_to(np.array([50_000_000, 0]))
    with pytest.raises(ValueError, match="world 0"):
        batch.advance_to(np.array([10_000_000, 0]))


# --- the environment -------------------------------------------------------------------


def _baseline(obs: np.ndarray) -> list[int]:
    return list(BaselinePolicy().act(obs.tolist()).as_tuple())


#: ``[pipeline]`` knobs for every episode (issue 32): drawn latencies, drops, 6 FPS.
KNOBS = PipelineParams(
    camera_latency_ms=LatencyDist("normal", 80.0, 30.0),
    process_latency_ms=LatencyDist("lognormal", 60.0, 20.0),
    command_latency_ms=LatencyDist(mean_ms=40.0),
    processed_fps=6,
    frame_drop_rate=0.1,
)


#: Each episode's knobs drawn (issue 32, item 5): the batch draws as the scalar env.
RANDOM = LatencyRandomization((0.0, 400.0), jitter=0.2, processed_fps=(4, 8, 15))


@pytest.mark.parametrize(
    ("episode_end", "reward", "knobs"),
    [
        ("handover", "steady", None),
        ("touchdown", "paper", None),
        ("touchdown", "paper", KNOBS),
        ("handover", "steady", KNOBS),
        ("touchdown", "paper", RANDOM),
    ],
    ids=["handover", "touchdown", "touchdown-knobs", "handover-knobs", "touchdown-random"],
)
def test_batch_lands_as_the_scalar_env_does(
    detection: DetectionModel,
    episode_end: str,
    reward: str,
    knobs: PipelineParams | LatencyRandomization | None,
) -> None:
    # One landing of every built-in scenario, flown by the baseline through obs, in
    # a batch and in seven LandingEnvs seeded as SyncVectorEnv seeds them. The steady
    # reward reads the relative speed at the handover, which both compute.
    latency_s = 0.0 if knobs is None else 0.1  # the old detection age on top of the knobs
    rand = knobs if isinstance(knobs, LatencyRandomization) else None
    fixed = knobs if isinstance(knobs, PipelineParams) else None
    config = EnvConfig(
        episode_end=episode_end,
        reward=reward,
        pipeline=fixed,
        latency_randomization=rand,
        latency_s=latency_s,
    )
    n = len(config.scenarios)
    options = {"scenario": list(range(n)), "seed": [40 + i for i in range(n)]}
    batch = BatchLandingEnv(config, n, detection)
    obs_b, _ = batch.reset(seed=3, options=options)
    envs = [LandingEnv(config, detection) for _ in range(n)]
    obs_s = [
        env.reset(seed=3 + i, options={"scenario": i, "seed": 40 + i})[0]
        for i, env in enumerate(envs)
    ]
    ends_s: list[dict[str, Any] | None] = [None] * n
    ends_b: list[dict[str, Any] | None] = [None] * n
    returns_s, returns_b = np.zeros(n), np.zeros(n)
    while any(e is None for e in ends_b) or any(e is None for e in ends_s):
        actions = np.array([_baseline(o) for o in obs_b])
        obs_b, rewards, terminated, _, infos = batch.step(actions)
        for i in range(n):
            if ends_b[i] is None:
                returns_b[i] += rewards[i]
                if infos.get("_final_info", np.zeros(n, bool))[i]:
                    fi = infos["final_info"]
                    end = {k: fi[k][i] for k in fi if not k.startswith("_") and fi[f"_{k}"][i]}
                    ends_b[i] = {**end, "terminated": bool(terminated[i])}
            if ends_s[i] is None:
                o, r, te, tr, info = envs[i].step(_baseline(obs_s[i]))
                obs_s[i] = o
                returns_s[i] += r
                if te or tr:
                    ends_s[i] = {**info, "terminated": te}
    for i in range(n):
        s, b = ends_s[i], ends_b[i]
        assert s is not None
        assert b is not None
        assert b["terminated"] == s["terminated"], SCENARIOS[i]
        assert b["landed"] == s["landed"]
        assert b["t_s"] == pytest.approx(s["t_s"], abs=1e-6)
        for key in ("deviation_m", "handover_offset_m"):
            assert (key in b) == (key in s)
            if key in s:
                assert b[key] == pytest.approx(s[key], abs=1e-6), (SCENARIOS[i], key)
    np.testing.assert_allclose(returns_b, returns_s, atol=1e-6)
    if episode_end == "touchdown":
        deviations = [e["deviation_m"] for e in ends_s if e is not None and e["landed"]]
        assert len(deviations) >= n - 1  # the baseline lands
        assert float(np.mean(deviations)) < 0.3


@pytest.fixture
def short_scenario(tmp_path: Path) -> str:
    """A landing that times out after 2 s, so that episodes end quickly."""
    path = tmp_path / "short.toml"
    path.write_text(
        'name = "short"\n[uav]\nstart_m = [-3.0, 0.0, 5.0]\n[run]\ntimeout_s = 2.0\n',
        encoding="utf-8",
    )
    return str(path)


def test_spaces_autoreset_and_determinism(detection: DetectionModel, short_scenario: str) -> None:
    config = EnvConfig(scenarios=(short_scenario, "static"))
    n = 4
    env = BatchLandingEnv(config, n, detection)
    assert env.metadata["autoreset_mode"].name == "SAME_STEP"
    assert env.observation_space.shape == (n, 3)
    assert env.observation_space.dtype == np.float32
    assert env.action_space.shape == (n, 4)
    obs, infos = env.reset(seed=7)
    assert obs.shape == (n, 3)
    assert obs.dtype == np.float32
    assert env.observation_space.contains(obs)
    assert infos["_scenario"].all()
    assert infos["_seed"].all()
    env.action_space.seed(1)
    actions = [env.action_space.sample() for _ in range(40)]
    trace = []
    ended = 0
    for a in actions:
        obs, rewards, terminated, truncated, infos = env.step(a)
        assert env.observation_space.contains(obs)
        assert rewards.shape == (n,)
        assert terminated.dtype == np.bool_
        trace.append((obs.copy(), rewards.copy(), terminated.copy(), truncated.copy()))
        done = terminated | truncated
        if done.any():
            ended += int(done.sum())
            np.testing.assert_array_equal(infos["_final_obs"], done)
            np.testing.assert_array_equal(infos["_final_info"], done)
            # SAME_STEP: the ended worlds are reset already.
            np.testing.assert_array_equal(infos["_scenario"], done)
            assert np.all(infos["t_s"][done] < 1.0)
            for i in np.flatnonzero(done):
                assert infos["final_obs"][i].shape == (3,)
                assert infos["final_info"]["scenario"][i] in ("short", "static")
    assert ended >= 2  # the 2 s landings time out within 40 steps
    # Same seed and actions: the same run; another seed: another run.
    again = BatchLandingEnv(config, n, detection)
    again.reset(seed=7)
    for a, (o, r, te, tr) in zip(actions, trace, strict=True):
        o2, r2, te2, tr2, _ = again.step(a)
        np.testing.assert_array_equal(o2, o)
        np.testing.assert_array_equal(r2, r)
        np.testing.assert_array_equal(te2 | tr2, te | tr)
    other = BatchLandingEnv(config, n, detection)
    assert not np.array_equal(other.reset(seed=8)[0], env.reset(seed=7)[0])


def test_a_world_does_not_depend_on_its_neighbours(detection: DetectionModel) -> None:
    config = EnvConfig()
    wide = BatchLandingEnv(config, 5, detection)
    alone = BatchLandingEnv(config, 1, detection)
    obs_w, _ = wide.reset(seed=[None, None, 21, None, None])
    obs_a, _ = alone.reset(seed=21)
    rng = np.random.default_rng(0)
    for _ in range(60):
        actions = rng.integers(0, 3, (5, 4))
        obs_w, r_w, *_ = wide.step(actions)
        obs_a, r_a, *_ = alone.step(actions[2:3])
        np.testing.assert_allclose(obs_w[2], obs_a[0], atol=1e-6)
        assert r_w[2] == pytest.approx(r_a[0], abs=1e-9)


# --- stable-baselines3 -----------------------------------------------------------------


@pytest.mark.parametrize(
    "knobs",
    [{}, {"pipeline": KNOBS}, {"latency_randomization": RANDOM}],
    ids=["plain", "knobs", "random"],
)
def test_sb3_vec_env_matches_dummy_vec_env(
    detection: DetectionModel, short_scenario: str, knobs: dict[str, Any]
) -> None:
    # Autoreset episodes as training flies them, through timeouts: with knobs a
    # decision started before the timeout flies in both; with the randomisation each
    # new episode draws its knobs in the batch as in the scalar env.
    from stable_baselines3.common.vec_env import DummyVecEnv

    config = EnvConfig(scenarios=(short_scenario,), **knobs)
    ours = SB3VecEnv(BatchLandingEnv(config, 2, detection))
    theirs = DummyVecEnv([lambda: LandingEnv(config, detection)] * 2)
    ours.seed(5)
    theirs.seed(5)
    np.testing.assert_allclose(ours.reset(), theirs.reset(), atol=1e-6)
    rng = np.random.default_rng(2)
    done_seen = False
    for _ in range(25):
        actions = rng.integers(0, 3, (2, 4))
        o1, r1, d1, i1 = ours.step(actions)
        o2, r2, d2, i2 = theirs.step(actions)
        np.testing.assert_allclose(o1, o2, atol=1e-6)
        np.testing.assert_allclose(r1, r2, atol=1e-6)
        np.testing.assert_array_equal(d1, d2)
        for k in np.flatnonzero(d1):
            done_seen = True
            for key in ("landed", "TimeLimit.truncated", "t_s"):
                assert i1[k][key] == i2[k][key], key
            np.testing.assert_array_equal(
                i1[k]["terminal_observation"], i2[k]["terminal_observation"]
            )
    assert done_seen


def test_ppo_trains_on_the_sb3_adapter(detection: DetectionModel) -> None:
    import torch
    from stable_baselines3 import PPO

    torch.set_num_threads(1)
    venv = SB3VecEnv(BatchLandingEnv(EnvConfig(), 8, detection))
    venv.seed(0)
    model = PPO("MlpPolicy", venv, n_steps=256, batch_size=512, n_epochs=1, seed=0, device="cpu")
    model.learn(2048)
    assert model.num_timesteps >= 2048
