"""Env-steps per second of pursuit 1 vs 1 stepped from Python with random actions: facl's
batched environments (the engine's SIMD CPU path, all cores) beside the same game in NumPy
(numpy_pursuit.py), in the same process, in alternating rounds (so that a machine whose load
changes meets both alike); the median round of each, and the fastest.

    python python/bench/step_rate.py [--envs 4096] [--rounds 10] [--seconds 0.5]
"""

import argparse
import os
import platform
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from numpy_pursuit import NumpyPursuit  # noqa: E402

import facl  # noqa: E402,F401
from facl import _facl  # noqa: E402


def rate(step, envs, seconds, rng):
    """Env-steps per second of wall time and per second of this process's CPU time (every
    thread's) of `step(actions)`, with fresh uniform random turn rates in [-3, 3] each step
    (drawing them counts: a learner makes its actions too)."""
    steps, started, cpu = 0, time.perf_counter(), time.process_time()
    while (elapsed := time.perf_counter() - started) < seconds:
        step(rng.uniform(-3.0, 3.0, (envs, 1)).astype(np.float32))
        steps += 1
    return steps * envs / elapsed, steps * envs / (time.process_time() - cpu)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--envs", type=int, default=4096)
    parser.add_argument("--rounds", type=int, default=10)
    parser.add_argument("--seconds", type=float, default=0.5, help="per round and stepper")
    args = parser.parse_args()
    rng = np.random.default_rng(0)
    engine = _facl.Environments("pursuit_1v1", args.envs, 1)
    reference = NumpyPursuit(args.envs)
    steppers = {
        "facl (engine::vector, SIMD, all cores)": engine.step,
        "NumPy, vectorised over environments": lambda a: reference.step(a[:, 0]),
    }
    rounds = {name: [] for name in steppers}
    for _ in range(args.rounds):
        for name, step in steppers.items():
            rounds[name].append(rate(step, args.envs, args.seconds, rng))
    print(f"pursuit 1v1, {args.envs:,} environments, random actions, {args.rounds} alternating rounds"
          f" of {args.seconds:g} s; {os.cpu_count()} CPUs, {platform.machine()}, NumPy {np.__version__}")
    print("| stepper | env-steps/s (median round) | fastest round | per CPU-second (median) |")
    print("| --- | ---: | ---: | ---: |")
    medians = []
    for name, values in rounds.items():
        wall, cpu = np.array(values).T
        medians.append(np.median(wall))
        print(f"| {name} | {np.median(wall) / 1e6:.1f} M | {wall.max() / 1e6:.1f} M |"
              f" {np.median(cpu) / 1e6:.1f} M |")
    print(f"facl / NumPy (median rounds): {medians[0] / medians[1]:.1f}×")


if __name__ == "__main__":
    main()
