"""The games as environments: Gymnasium's and PettingZoo's own checkers, the vector API's
shapes and NEXT_STEP autoreset, and the engine's steps against the same game in NumPy."""

import sys

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from pettingzoo.test import parallel_api_test

import facl
import facl.envs
from facl.registration import ENV_IDS
from facl.parallel import TerritoryBatch, TerritoryParallelEnv


@pytest.mark.parametrize("env_id", list(ENV_IDS))
def test_every_pursuit_game_passes_gymnasiums_checker(env_id):
    env = gymnasium.make(f"facl.envs:{env_id}")
    check_env(env.unwrapped, skip_render_check=True)


def test_the_vector_env_steps_every_game_and_resets_on_the_next_step():
    env = gymnasium.make_vec("facl.envs:facl/PursuitEvasion1v3-v0", num_envs=64)
    assert env.metadata["autoreset_mode"] == gymnasium.vector.AutoresetMode.NEXT_STEP
    observations, _ = env.reset(seed=3)
    assert observations.shape == (64, 7) and observations.dtype == np.float32
    again, _ = env.reset(seed=3)
    np.testing.assert_array_equal(observations, again)
    start = observations.copy()
    ended = np.zeros(64, bool)
    for _ in range(1000):
        # Turning hard makes captures, straight runs escape.
        actions = np.where(np.arange(64) % 2 == 0, 3.0, 0.0).astype(np.float32)[:, None]
        observations, rewards, terminated, truncated, info = env.step(actions)
        assert rewards.shape == terminated.shape == truncated.shape == (64,)
        assert not (terminated & truncated).any()
        np.testing.assert_array_equal(rewards[ended], 0.0)
        np.testing.assert_array_equal(observations[ended], start[ended])  # no jitter: the same start
        ended = terminated | truncated
    outcomes = set(info["outcome"].tolist())
    assert outcomes, "games ended"


def test_the_engine_steps_the_game_the_numpy_version_steps():
    sys.path.insert(0, str(__import__("pathlib").Path(__file__).parents[1] / "bench"))
    from numpy_pursuit import NumpyPursuit

    n = 256
    engine = facl._facl.Environments("pursuit_1v1", n, 1)
    reference = NumpyPursuit(n)
    np.testing.assert_allclose(engine.reset(1), reference.reset(), atol=1e-5)
    rng = np.random.default_rng(2)
    ended = 0
    for _ in range(1100):  # past the step cap: every game truncates or ends before
        actions = rng.uniform(-2, 2, (n, 1)).astype(np.float32)
        o, r, te, tr, _ = engine.step(actions)
        o2, r2, te2, tr2 = reference.step(actions[:, 0])
        np.testing.assert_array_equal(te, te2)
        np.testing.assert_array_equal(tr, tr2)
        np.testing.assert_allclose(r[:, 0], r2, atol=1e-4)
        np.testing.assert_allclose(o, o2, atol=1e-3)
        ended += int((te | tr).sum())
    assert ended >= n


def test_territory_passes_pettingzoos_parallel_checker():
    parallel_api_test(TerritoryParallelEnv(), num_cycles=300)
    parallel_api_test(TerritoryParallelEnv("territory_1v2"), num_cycles=300)


def test_the_territory_batch_steps_many_games_and_a_loaded_policy_plays_its_learner(tmp_path, repo):
    batch = TerritoryBatch(num_envs=32)
    assert batch.agents == ["guard1", "invader"] or set(batch.agents) == {"guard1", "invader"}
    observations, infos = batch.reset(seed=1)
    assert observations["invader"].shape == (32, 3)
    actions = {a: np.zeros(32, np.float32) for a in batch.agents}
    observations, rewards, terminated, truncated, infos = batch.step(actions)
    assert rewards["guard1"].shape == (32,) and terminated["invader"].dtype == bool

    facl.run(repo / "configs/territory_1v1.toml", trials=1, episodes=20, backend="cpu").save(tmp_path)
    guard = facl.Controller(tmp_path / "weights.safetensors", "guard1")
    played = TerritoryBatch(num_envs=32, policies={"guard1": guard})
    assert played.agents == ["invader"]
    played.reset(seed=1)
    _, rewards, _, _, _ = played.step({"invader": np.zeros(32, np.float32)})
    assert set(rewards) == {"invader"}
    with pytest.raises(facl.ArgumentError, match="allowed"):
        TerritoryBatch(num_envs=2, policies={"guard9": guard})


def test_a_bad_action_array_is_refused_with_the_shape_wanted():
    engine = facl._facl.Environments("pursuit_1v1", 8, 1)
    with pytest.raises(facl.ArgumentError, match=r"take \[8, 1\]"):
        engine.step(np.zeros((4, 1), np.float32))
    with pytest.raises(facl.ArgumentError) as caught:
        facl._facl.Environments("pursuit_1v1", 8, 1, ["game.capture_radius=-1"])
    assert caught.value.key == "game.capture_radius"
