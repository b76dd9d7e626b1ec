"""The games as environments for other learners, stepped by the engine's batched SIMD path
(``facl::engine::vector``), one call per batch.

- Pursuit–evasion: ``gymnasium.make_vec("facl.envs:facl/PursuitEvasion1v3-v0", num_envs=4096)``
  (a ``VectorEnv``) and ``gymnasium.make("facl.envs:facl/PursuitEvasion1v3-v0")`` (one game);
  also 1v1, 1v2 (importing this module registers them).
  Observation: the evader's inputs as the task defines them; action: its control (turn rate or
  heading); reward: the paper's (eqs. 34/35); escape and capture terminate, ``run.max_steps``
  truncates. The pursuers play pure pursuit.
- Guarding a territory: ``facl.parallel`` (PettingZoo).

Vector forms reset an ended game on the next step (``AutoresetMode.NEXT_STEP``): that step's
actions are ignored, its reward is 0 and it returns the new start observation.
"""

import gymnasium
import numpy as np
from gymnasium.vector import AutoresetMode
from gymnasium.vector.utils import batch_space

from . import _facl
from .registration import register

def _seed(rng, seed):
    """The engine's seed for a reset: ``seed`` itself, else the next draw of ``rng``."""
    return int(seed) if seed is not None else int(rng.integers(2**63))


class _Game:
    """A task's learners as spaces over the engine's environments."""

    def __init__(self, config, num_envs, seed, set):
        self.engine = _facl.Environments(str(config), num_envs, 0 if seed is None else seed, list(set))
        self.learners = self.engine.learners()
        self.columns = {}
        at = 0
        for learner in self.learners:
            width = len(learner["inputs"])
            self.columns[learner["name"]] = slice(at, at + width)
            at += width

    def spaces(self, name):
        spaces = gymnasium.spaces
        learner = next(l for l in self.learners if l["name"] == name)
        width = len(learner["inputs"])
        observation = spaces.Box(-np.inf, np.inf, (width,), np.float32)
        bound = learner["bound"]
        action = spaces.Box(-bound, bound, (1,), np.float32)
        return observation, action


class PursuitEvasionVectorEnv(gymnasium.vector.VectorEnv):
    """``num_envs`` pursuit–evasion games of a task (``config``: a task file or a built-in
    task's name, ``set``: ``--set`` overrides) as one Gymnasium ``VectorEnv``."""

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": []}

    def __init__(self, num_envs=1, config="pursuit_1v3", set=(), render_mode=None):
        self._game = _Game(config, num_envs, None, set)
        (runner,) = [l["name"] for l in self._game.learners]
        self.num_envs = num_envs
        self.single_observation_space, self.single_action_space = self._game.spaces(runner)
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.action_space = batch_space(self.single_action_space, num_envs)
        self.render_mode = render_mode
        self._rng = np.random.default_rng()

    def reset(self, *, seed=None, options=None):
        if seed is not None:
            self._rng = np.random.default_rng(seed)
            self.action_space.seed(seed)
        return self._game.engine.reset(_seed(self._rng, seed)), {}

    def step(self, actions):
        actions = np.ascontiguousarray(np.asarray(actions, dtype=np.float32).reshape(self.num_envs, 1))
        observations, rewards, terminated, truncated, outcome = self._game.engine.step(actions)
        return observations, rewards[:, 0], terminated, truncated, {"outcome": outcome}


class PursuitEvasionEnv(gymnasium.Env):
    """One pursuit–evasion game as a Gymnasium ``Env`` (what ``gymnasium.make`` gives)."""

    metadata = {"render_modes": []}

    def __init__(self, config="pursuit_1v3", set=(), render_mode=None):
        self._game = _Game(config, 1, None, set)
        (runner,) = [l["name"] for l in self._game.learners]
        self.observation_space, self.action_space = self._game.spaces(runner)
        self.render_mode = render_mode

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        return self._game.engine.reset(_seed(self.np_random, None if seed is None else seed))[0], {}

    def step(self, action):
        action = np.asarray(action, dtype=np.float32).reshape(1, 1)
        observations, rewards, terminated, truncated, outcome = self._game.engine.step(action)
        return (observations[0], float(rewards[0, 0]), bool(terminated[0]), bool(truncated[0]),
                {"outcome": int(outcome[0])})


register()
