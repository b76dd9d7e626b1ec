"""Draws a run's learning curves (mean return and escape rate per episode over its trials) with
matplotlib: from a run's directory, or from a small run trained here in-process.

    python examples/learning_curves.py runs/pursuit_1v1 --out curves.png
    python examples/learning_curves.py --out curves.png      # trains pursuit_1v1, 8 × 200 episodes
"""

import argparse
import pathlib

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

import facl  # noqa: E402


def episodes(run_dir):
    """The run's episodes: its episodes.csv, or a run trained now."""
    if run_dir is not None:
        return pd.read_csv(pathlib.Path(run_dir) / "episodes.csv")
    return facl.run("pursuit_1v1", trials=8, episodes=200, backend="cpu").dataframe()


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run", nargs="?", help="a run's output directory (facl run … --out DIR)")
    parser.add_argument("--out", default="curves.png")
    parser.add_argument("--window", type=int, default=20, help="episodes per moving average")
    args = parser.parse_args()
    frame = episodes(args.run)
    by_episode = frame.groupby("episode")
    mean_return = by_episode["return"].mean()
    # The runner's goal: the invader reaches the territory, the evader escapes.
    outcome = "reach" if "distance_territory" in frame else "escape"
    rate = by_episode["outcome"].apply(lambda o: np.mean(o == outcome))
    smooth = lambda s: s.rolling(args.window, min_periods=1).mean()  # noqa: E731
    figure, (top, bottom) = plt.subplots(2, 1, sharex=True, figsize=(7, 6))
    top.plot(mean_return.index, mean_return, color="0.8", label="mean over trials")
    top.plot(mean_return.index, smooth(mean_return), label=f"{args.window}-episode average")
    top.set_ylabel("return")
    top.legend()
    bottom.plot(rate.index, smooth(rate))
    bottom.set_ylabel(f"{outcome} rate")
    bottom.set_xlabel("episode")
    bottom.set_ylim(-0.02, 1.02)
    trials = frame["trial"].nunique()
    figure.suptitle(f"{trials} trials × {frame['episode'].nunique()} episodes")
    figure.savefig(args.out, dpi=100)
    print(f"{args.out}: {trials} trials, last-{args.window} {outcome} rate {smooth(rate).iloc[-1]:.2f}")


if __name__ == "__main__":
    main()
