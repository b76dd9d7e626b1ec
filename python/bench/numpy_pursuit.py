"""Pursuit–evasion 1 vs N (the paper's §4.1, configs/pursuit_1v1.toml's game) written in NumPy,
vectorised over environments as gymnax-style NumPy code would be: the yardstick
`step_rate.py` steps beside facl's engine, and the reference the tests check the engine's
batched environments against. Same state, kinematics (unicycle RK2, pure pursuit), reward
(eq. 34), outcome, observation (dx, dy per pursuer, heading) and NEXT_STEP autoreset; libm's
sin/cos/atan2 instead of the engine's polynomials, so values agree to rounding, not bit for bit.
Starts carry no jitter (the task's start_jitter = 0)."""

import numpy as np


class NumpyPursuit:
    def __init__(self, num_envs, evader_start=(0.0, 0.0, 0.0), pursuer_starts=((-5.0, 5.0),),
                 evader_speed=1.2, pursuer_speed=1.0, capture_radius=0.5, escape_radius=15.0,
                 penalty=0.2, dt=0.1, max_steps=1000):
        self.n = num_envs
        self.evader_start = np.array(evader_start, np.float32)
        self.pursuer_starts = np.array(pursuer_starts, np.float32)
        self.ve, self.vp = np.float32(evader_speed), np.float32(pursuer_speed)
        self.capture, self.escape = np.float32(capture_radius), np.float32(escape_radius)
        self.penalty, self.dt, self.max_steps = np.float32(penalty), np.float32(dt), max_steps
        self.reset()

    def _start(self, mask):
        self.ex[mask], self.ey[mask], self.eh[mask] = self.evader_start
        self.px[mask], self.py[mask] = self.pursuer_starts[:, 0], self.pursuer_starts[:, 1]
        self.steps[mask] = 0
        self.ended[mask] = False

    def reset(self):
        n, p = self.n, len(self.pursuer_starts)
        self.ex, self.ey, self.eh = (np.zeros(n, np.float32) for _ in range(3))
        self.px, self.py = np.zeros((n, p), np.float32), np.zeros((n, p), np.float32)
        self.steps = np.zeros(n, np.int64)
        self.ended = np.zeros(n, bool)
        self._start(np.ones(n, bool))
        return self.observe()

    def observe(self):
        dx = self.px - self.ex[:, None]
        dy = self.py - self.ey[:, None]
        columns = np.empty((self.n, 2 * dx.shape[1] + 1), np.float32)
        columns[:, 0:-1:2], columns[:, 1:-1:2], columns[:, -1] = dx, dy, self.eh
        return columns

    def step(self, turn_rate):
        restart = self.ended.copy()
        dt = self.dt
        before = np.hypot(self.px - self.ex[:, None], self.py - self.ey[:, None])
        # Pursuers aim at the evader's position at the start of the step.
        dx, dy = self.ex[:, None] - self.px, self.ey[:, None] - self.py
        d = np.hypot(dx, dy)
        safe = np.where(d > 0, d, 1)
        self.px = self.px + self.vp * dx / safe * dt
        self.py = self.py + self.vp * dy / safe * dt
        mid = self.eh + 0.5 * turn_rate * dt
        self.ex = self.ex + self.ve * np.cos(mid) * dt
        self.ey = self.ey + self.ve * np.sin(mid) * dt
        h = self.eh + turn_rate * dt
        self.eh = (h - 2 * np.pi * np.floor((h + np.pi) / (2 * np.pi))).astype(np.float32)
        after = np.hypot(self.px - self.ex[:, None], self.py - self.ey[:, None])
        reward = (after - before).sum(axis=1) - self.penalty
        nearest = after.min(axis=1)
        self.steps += 1
        terminated = (nearest < self.capture) | (nearest > self.escape)
        truncated = ~terminated & (self.steps >= self.max_steps)
        self.ended = terminated | truncated
        if restart.any():
            self._start(restart)
            reward[restart], terminated[restart], truncated[restart] = 0, False, False
        return self.observe(), reward.astype(np.float32), terminated, truncated
