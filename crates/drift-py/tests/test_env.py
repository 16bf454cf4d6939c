"""drift_rc.env: the Gymnasium environments and their vector env in Rust."""

import math

import numpy as np
import pytest

gym = pytest.importorskip("gymnasium")

from gymnasium.utils.env_checker import check_env  # noqa: E402

from drift_rc import (  # noqa: E402
    Controller,
    EnvBatch,
    ParameterError,
    ScenarioError,
    builtin_scenario,
)
from drift_rc.env import ENV_IDS, DriftEnv, DriftVectorEnv  # noqa: E402

FIXED = "drift_rc/FixedCircle-v0"


@pytest.mark.parametrize("mode", ["direct", "residual"])
def test_check_env_passes(mode):
    check_env(gym.make(FIXED, mode=mode, render_mode="rgb_array").unwrapped)


@pytest.mark.parametrize("env_id", sorted(ENV_IDS))
def test_every_registered_env_makes_and_steps(env_id):
    env = gym.make(env_id)
    obs, info = env.reset(seed=0)
    assert env.observation_space.contains(obs) and info["steps"] == 0
    obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
    assert obs.shape == (9,) and 0.0 <= reward <= 1.0
    assert not terminated and not truncated and info["steps"] == 1
    assert info["t"] == pytest.approx(0.01)


def test_reset_is_seeded_and_continues_the_stream():
    env = DriftEnv()
    a, _ = env.reset(seed=7)
    b, _ = env.reset(seed=7)
    c, _ = env.reset(seed=8)
    assert np.array_equal(a, b) and not np.array_equal(a, c)
    env.reset(seed=7)
    d, _ = env.reset()
    e, _ = env.reset()
    assert not np.array_equal(d, a) and not np.array_equal(d, e)
    other = DriftEnv()
    other.reset(seed=7)
    assert np.array_equal(other.reset()[0], d)


def test_the_controller_holds_the_drift_in_both_modes():
    """Residual mode with a zero action is the controller; direct mode driven by the same
    controller from Python (its command normalised to the action) holds the same drift."""
    residual = DriftEnv(mode="residual", max_steps=4000)
    residual.reset(seed=1)
    rewards = [residual.step([0.0, 0.0])[1] for _ in range(4000)]
    assert np.mean(rewards[-500:]) > 0.99

    direct = DriftEnv(max_steps=4000)
    direct.reset(seed=1)
    (d_lo, w_lo), (d_hi, w_hi) = direct.command_low, direct.command_high
    ctl = Controller()
    rewards = []
    for k in range(4000):
        steering, wheel_speed = ctl.step_with_state(k * direct.dt, direct.state)
        action = [steering / d_hi, 2.0 * (wheel_speed - w_lo) / (w_hi - w_lo) - 1.0]
        obs, reward, terminated, truncated, _ = direct.step(action)
        assert not terminated
        rewards.append(reward)
    assert truncated
    assert np.mean(rewards[-500:]) > 0.99
    assert obs[3] == pytest.approx(-3 * math.pi / 8, abs=0.03)
    # The controller's steering range, and so the action's: the full-size car's, 0.55 rad.
    assert d_lo == -d_hi == pytest.approx(-0.55)


def test_truncation_spin_out_and_leaving_the_area(repo_root):
    env = DriftEnv(max_steps=5)
    env.reset(seed=0)
    assert [env.step([0.0, 0.0])[3] for _ in range(5)] == [False] * 4 + [True]

    # Full lock and full wheel speed spin the car out.
    env = DriftEnv()
    env.reset(seed=0)
    for _ in range(2000):
        obs, _, terminated, truncated, _ = env.step([1.0, 1.0])
        if terminated:
            break
    assert terminated and not truncated
    assert abs(obs[3]) > 1.75 and math.hypot(obs[0], obs[1]) > 1.0

    text = (repo_root / "scenarios/fixed_circle_ideal.toml").read_text()
    far = DriftEnv(text.replace("x = -1.0", "x = 27.0"), max_distance_ratio=3.0)
    far.reset(seed=0)
    assert not far.step([0.0, 0.0])[2]  # 29.2 m from the centre: inside 3 R
    far = DriftEnv(text.replace("x = -1.0", "x = 27.0"), max_distance_ratio=2.0)
    far.reset(seed=0)
    assert far.step([0.0, 0.0])[2]


def test_render_draws_the_car_where_it_is():
    env = DriftEnv(render_mode="rgb_array", initial_noise=0.0)
    env.reset(seed=0)
    image = env.render()
    assert image.shape == (128, 128, 3) and image.dtype == np.uint8
    red = np.argwhere((image[..., 0] > 200) & (image[..., 1] < 100))
    # The car starts at (-1, -11): left of the centre column, below the centre row, and
    # 11 m / (40 m / 128 px) = 35 px below it.
    row, col = red.mean(axis=0)
    assert row == pytest.approx(64 + 11 / (40 / 128), abs=1.5)
    assert col == pytest.approx(64 - 1 / (40 / 128), abs=1.5)
    assert DriftEnv().render() is None


def test_bad_values_are_named():
    with pytest.raises(ParameterError) as e:
        DriftEnv(max_distance_ratio=0.5)
    assert e.value.field == "max_distance_ratio" and e.value.value == 0.5
    with pytest.raises(ParameterError) as e:
        DriftEnv(mode="both")
    assert e.value.field == "mode"
    with pytest.raises(ParameterError) as e:
        DriftEnv(wheel_speed_limits=(30.0, 20.0))
    assert e.value.field == "wheel_speed_limits"
    with pytest.raises(ParameterError) as e:
        DriftVectorEnv(0)
    assert e.value.field == "num_envs"
    with pytest.raises(ScenarioError):
        DriftEnv("seed = 'one'\n")
    with pytest.raises(TypeError):
        DriftEnv(unknown_keyword=1.0)


def test_arrays_of_the_wrong_shape_are_rejected():
    batch = EnvBatch(builtin_scenario("fixed_circle"), 3)
    obs, rewards = np.zeros((3, 9)), np.zeros(3)
    flags = np.zeros(3, dtype=bool), np.zeros(3, dtype=bool)
    batch.reset(obs, [1, 2, 3])
    with pytest.raises(ValueError, match="actions"):
        batch.step(np.zeros((2, 2)), obs, rewards, *flags)
    with pytest.raises(ValueError, match="obs"):
        batch.step(np.zeros((3, 2)), np.zeros((3, 8)), rewards, *flags)
    with pytest.raises(ValueError, match="obs"):
        batch.step(np.zeros((3, 2)), np.zeros((3, 18))[:, ::2], rewards, *flags)  # strided
    with pytest.raises(ValueError, match="rewards"):
        batch.step(np.zeros((3, 2)), obs, np.zeros(4), *flags)
    with pytest.raises(ValueError, match="seeds"):
        batch.reset(obs, [1, 2])
    read_only = np.zeros(3)
    read_only.flags.writeable = False
    with pytest.raises(ValueError, match="rewards"):
        batch.step(np.zeros((3, 2)), obs, read_only, *flags)


def test_make_vec_gives_the_rust_vector_env():
    envs = gym.make_vec(FIXED, num_envs=4, vectorization_mode="vector_entry_point")
    assert isinstance(envs, gym.vector.VectorEnv) and isinstance(envs.unwrapped, DriftVectorEnv)
    assert envs.metadata["autoreset_mode"] == gym.vector.AutoresetMode.NEXT_STEP
    obs, _ = envs.reset(seed=0)
    assert obs.shape == (4, 9) and envs.observation_space.contains(obs)
    obs, rewards, terminated, truncated, infos = envs.step(envs.action_space.sample())
    assert rewards.shape == terminated.shape == truncated.shape == (4,)
    assert terminated.dtype == truncated.dtype == np.bool_


@pytest.mark.parametrize("mode", ["direct", "residual"])
def test_the_vector_env_is_single_envs_bit_for_bit(mode):
    """200 cars (over the threshold where the worker pool shares them) against 200 DriftEnvs
    with the same seeds and actions, through episode ends and next-step autoresets."""
    n, steps, seed = 200, 80, 11
    envs = DriftVectorEnv(n, mode=mode, max_steps=30)
    singles = [DriftEnv(mode=mode, max_steps=30) for _ in range(n)]
    obs, _ = envs.reset(seed=seed)
    for i, env in enumerate(singles):
        assert np.array_equal(env.reset(seed=seed + i)[0], obs[i])
    rng = np.random.default_rng(0)
    done = np.zeros(n, dtype=bool)
    ended = 0
    for _ in range(steps):
        actions = rng.uniform(-1.0, 1.0, size=(n, 2))
        obs, rewards, terminated, truncated, _ = envs.step(actions)
        for i, env in enumerate(singles):
            if done[i]:
                o, r, te, tr = env.reset()[0], 0.0, False, False
            else:
                o, r, te, tr, _ = env.step(actions[i])
            assert obs[i].tobytes() == o.tobytes()
            assert (rewards[i], terminated[i], truncated[i]) == (r, te, tr)
        done = terminated | truncated
        ended += int(done.sum())
    assert ended >= n  # every car's episode ended at least once


@pytest.mark.parametrize("mode", ["direct", "residual"])
def test_the_same_step_autoreset_is_sync_vector_env_bit_for_bit(mode):
    """200 cars in the same-step mode against SyncVectorEnv over DriftEnvs in that mode: the
    new episode's first observation at once, the last one in infos["final_obs"]."""
    n, steps, seed, same = 200, 70, 5, gym.vector.AutoresetMode.SAME_STEP
    envs = gym.make_vec(
        FIXED, num_envs=n, vectorization_mode="vector_entry_point", mode=mode, max_steps=25,
        autoreset_mode=same,
    )
    assert envs.metadata["autoreset_mode"] == same
    sync = gym.vector.SyncVectorEnv(
        [lambda: DriftEnv(mode=mode, max_steps=25) for _ in range(n)], autoreset_mode=same
    )
    a, _ = envs.reset(seed=seed)
    b, _ = sync.reset(seed=seed)
    assert a.tobytes() == b.tobytes()
    rng = np.random.default_rng(1)
    ended = 0
    for _ in range(steps):
        actions = rng.uniform(-1.0, 1.0, size=(n, 2))
        got, want = envs.step(actions), sync.step(actions)
        for x, y in zip(got[:4], want[:4], strict=True):
            assert x.tobytes() == y.tobytes()
        if "final_obs" in want[4]:
            mask = want[4]["_final_obs"]
            assert np.array_equal(got[4]["_final_obs"], mask)
            assert np.array_equal(np.stack(got[4]["final_obs"][mask]), np.stack(want[4]["final_obs"][mask]))
            assert all(o is None for o in got[4]["final_obs"][~mask])
            ended += int(mask.sum())
        else:
            assert got[4] == {}
    assert ended >= 2 * n  # every car's episode ended at least twice
    with pytest.raises(ValueError, match="final_obs"):
        EnvBatch(builtin_scenario("fixed_circle"), 2, autoreset="same_step").step(
            np.zeros((2, 2)), np.zeros((2, 9)), np.zeros(2), np.zeros(2, bool), np.zeros(2, bool)
        )
    with pytest.raises(ParameterError, match="autoreset"):
        EnvBatch(builtin_scenario("fixed_circle"), 2, autoreset="sometimes")


def test_copy_false_returns_the_preallocated_arrays():
    envs = DriftVectorEnv(2, copy=False)
    first, _ = envs.reset(seed=0)
    second, *_ = envs.step(np.zeros((2, 2)))
    assert second is first
    copied = DriftVectorEnv(2)
    a, _ = copied.reset(seed=0)
    b, *_ = copied.step(np.zeros((2, 2)))
    assert a is not b


def test_vector_wrappers_with_a_random_policy():
    from gymnasium.wrappers.vector import ClipAction, NormalizeObservation, RecordEpisodeStatistics

    envs = gym.make_vec(
        FIXED, num_envs=8, vectorization_mode="vector_entry_point", max_steps=20
    )
    envs = RecordEpisodeStatistics(NormalizeObservation(ClipAction(envs)))
    envs.action_space.seed(0)
    envs.reset(seed=0)
    episodes = 0
    for _ in range(45):
        _, _, terminated, truncated, infos = envs.step(envs.action_space.sample())
        if "episode" in infos:
            ended = infos["_episode"]
            episodes += int(ended.sum())
            assert np.all(infos["episode"]["l"][ended] <= 20)
            assert np.all(infos["episode"]["r"][ended] >= 0.0)
    assert episodes >= 16  # two rounds of 20-step episodes


def test_a_figure_eight_is_an_env():
    """A path task: check_env passes, the controller's drift on the first lobe earns reward,
    and the drawn circle is the lobe the car is on."""
    env = gym.make("drift_rc/FigureEight-v0", mode="residual", render_mode="rgb_array")
    check_env(env.unwrapped)
    env.reset(seed=1)
    rewards = [env.step([0.0, 0.0])[1] for _ in range(800)]
    assert np.mean(rewards) > 0.5
    image = env.render()
    batch = EnvBatch(builtin_scenario("figure_eight"), 1)
    batch.reset(np.zeros((1, 9)), seeds=[1])
    x, y, radius = batch.circles()[0]
    # The start, 1 m outside the first lobe: counter-clockwise about (0, 10), R 10 m.
    assert radius == pytest.approx(10.0, rel=1e-6)
    assert (x, y) == (pytest.approx(0.0, abs=1e-6), pytest.approx(10.0, abs=1e-6))
    assert image.shape == (128, 128, 3) and image.dtype == np.uint8
