"""Guarding a territory with PettingZoo's parallel API, stepped by the engine's batched SIMD
path (``facl::engine::vector``): ``TerritoryParallelEnv`` (a ``ParallelEnv``, one game) and
``TerritoryBatch`` (the same API over many games at once, each agent's values an array over
games; an ended game starts again on the next step, ``NEXT_STEP``). Every learner of the task is
an agent, unless ``policies`` gives it a ``Controller`` to play (its actor, no noise).
"""

import numpy as np
from pettingzoo import ParallelEnv

from .envs import _Game, _seed
from .errors import ArgumentError


class TerritoryBatch:
    """``num_envs`` games of guarding a territory with PettingZoo's parallel API, batched:
    ``reset`` and ``step`` take and give ``{agent: array over games}``; an ended game starts
    again on the next step (``NEXT_STEP``). ``policies={"guard1": Controller}`` lets a loaded
    controller play that learner."""

    metadata = {"name": "facl_territory_batch_v0", "render_modes": [], "is_parallelizable": True}

    def __init__(self, num_envs=1, config="territory_1v1", set=(), policies=None):
        self._game = _Game(config, num_envs, None, set)
        self.num_envs = num_envs
        self.possible_agents = [l["name"] for l in self._game.learners]
        self.policies = dict(policies or {})
        unknown = sorted(name for name in self.policies if name not in self.possible_agents)
        if unknown:
            argument = f"policies={unknown}"
            message = f"no learner of that name; allowed: {', '.join(self.possible_agents)}"
            raise ArgumentError(f"{argument}: {message}", argument, message)
        self.agents = [a for a in self.possible_agents if a not in self.policies]
        self._spaces = {a: self._game.spaces(a) for a in self.possible_agents}
        self._observations = None
        self._rng = np.random.default_rng()

    def observation_space(self, agent):
        return self._spaces[agent][0]

    def action_space(self, agent):
        return self._spaces[agent][1]

    def _split(self, observations):
        return {a: observations[:, self._game.columns[a]] for a in self.possible_agents}

    def reset(self, seed=None, options=None):
        if seed is not None:
            self._rng = np.random.default_rng(seed)
        self._observations = self._split(self._game.engine.reset(_seed(self._rng, seed)))
        return {a: self._observations[a] for a in self.agents}, {a: {} for a in self.agents}

    def step(self, actions):
        columns = []
        for agent in self.possible_agents:
            if agent in self.policies:
                u, _ = self.policies[agent].evaluate(self._observations[agent])
                columns.append(u)
            else:
                columns.append(np.asarray(actions[agent], dtype=np.float32).reshape(self.num_envs))
        stacked = np.ascontiguousarray(np.stack(columns, axis=1), dtype=np.float32)
        observations, rewards, terminated, truncated, outcome = self._game.engine.step(stacked)
        self._observations = self._split(observations)
        index = {a: i for i, a in enumerate(self.possible_agents)}
        return (
            {a: self._observations[a] for a in self.agents},
            {a: rewards[:, index[a]] for a in self.agents},
            {a: terminated for a in self.agents},
            {a: truncated for a in self.agents},
            {a: {"outcome": outcome} for a in self.agents},
        )


class TerritoryParallelEnv(ParallelEnv):
    """One game of guarding a territory as a PettingZoo ``ParallelEnv``: every learner of the
    task is an agent, unless ``policies`` gives it a ``Controller`` to play."""

    metadata = {"name": "facl_territory_v0", "render_modes": [], "is_parallelizable": True}

    def __init__(self, config="territory_1v1", set=(), policies=None):
        self._batch = TerritoryBatch(1, config, set, policies)
        self.possible_agents = list(self._batch.agents)
        self.agents = []

    def observation_space(self, agent):
        return self._batch.observation_space(agent)

    def action_space(self, agent):
        return self._batch.action_space(agent)

    def reset(self, seed=None, options=None):
        observations, infos = self._batch.reset(seed, options)
        self.agents = list(self.possible_agents)
        return {a: o[0] for a, o in observations.items()}, infos

    def step(self, actions):
        batched = {a: np.asarray([actions[a]], dtype=np.float32).reshape(1) for a in self.agents}
        observations, rewards, terminated, truncated, infos = self._batch.step(batched)
        done = bool(terminated[self.agents[0]][0] or truncated[self.agents[0]][0])
        out = (
            {a: observations[a][0] for a in self.agents},
            {a: float(rewards[a][0]) for a in self.agents},
            {a: bool(terminated[a][0]) for a in self.agents},
            {a: bool(truncated[a][0]) for a in self.agents},
            {a: {"outcome": int(infos[a]["outcome"][0])} for a in self.agents},
        )
        if done:
            self.agents = []
        return out
