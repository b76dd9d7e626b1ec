"""The engine in-process: the same bytes as the command line, its errors as exceptions naming
the key, Ctrl-C and the progress callback."""

import os
import signal
import subprocess
import threading
import time

import numpy as np
import pytest

import facl


def cli(facl_bin, *args, cwd):
    return subprocess.run([facl_bin, *args], cwd=cwd, capture_output=True, text=True)


@pytest.mark.parametrize(
    "config, overrides",
    [
        ("configs/pursuit_1v1.toml", ["game.penalty=0.3", "game.start_jitter=1.0"]),
        ("configs/territory_1v2.toml", ["learning.sigma0=2.0"]),
    ],
)
def test_a_run_writes_the_clis_bytes(tmp_path, repo, facl_bin, config, overrides):
    sets = [a for o in overrides for a in ("--set", o)]
    done = cli(facl_bin, "run", config, "--trials", "3", "--episodes", "25", "--seed", "7",
               "--backend", "cpu", "-q", *sets, "--out", str(tmp_path / "cli"), cwd=repo)
    assert done.returncode == 0, done.stderr
    result = facl.run(repo / config, trials=3, episodes=25, seed=7, set=overrides, backend="cpu")
    result.save(tmp_path / "python")
    for name in ["episodes.csv", "weights.safetensors"]:
        assert (tmp_path / "cli" / name).read_bytes() == (tmp_path / "python" / name).read_bytes(), name
    episodes = result.episodes
    assert len(episodes["trial"]) == 3 * 25
    assert episodes["trial"].dtype == np.uint32 and episodes["return"].dtype == np.float32
    assert set(episodes["outcome"]) <= {"escape", "capture", "reach", "cap"}
    for learner in result.learners:
        actor = result.weights[learner]["actor"]
        assert actor.shape[0] == 3 and actor.dtype == np.float32
        assert np.abs(actor).max() > 0, f"{learner} learned something"
    assert result.info["backend"] == "cpu" and result.info["agent_steps"] > 0
    frame = result.dataframe()
    assert list(frame.columns) == list(episodes)


def test_a_kept_directory_is_the_clis_directory(tmp_path, repo):
    out = tmp_path / "kept"
    result = facl.run(repo / "configs/pursuit_1v1.toml", trials=1, episodes=5, backend="cpu", out=out)
    assert result.info["dir"] == str(out)
    assert result.info["run"]["seed"] == 1
    assert {"episodes.csv", "weights.safetensors", "run.json", "status.json"} <= set(os.listdir(out))
    with pytest.raises(facl.FaclError, match="--force"):
        facl.run(repo / "configs/pursuit_1v1.toml", trials=1, episodes=5, backend="cpu", out=out)


def test_errors_are_the_clis_and_name_the_key(tmp_path, repo, facl_bin):
    config = tmp_path / "bad.toml"
    text = (repo / "configs/pursuit_1v1.toml").read_text()
    config.write_text(text.replace("gamma = 0.25", "gamma = 1.5"))
    with pytest.raises(facl.ConfigError) as caught:
        facl.run(config)
    assert caught.value.key == "learning.gamma" and caught.value.file == str(config)
    assert isinstance(caught.value, ValueError)
    done = cli(facl_bin, "run", str(config), "--out", str(tmp_path / "x"), cwd=repo)
    assert done.returncode == 2
    assert done.stderr.strip() == f"error: {caught.value}"

    # A `set=` entry is named as the command line names a --set, with its key.
    with pytest.raises(facl.ArgumentError) as caught:
        facl.run(repo / "configs/pursuit_1v1.toml", set=["learning.gamma=1.5"])
    assert caught.value.key == "learning.gamma" and "must be in [0, 1)" in caught.value.message
    done = cli(facl_bin, "run", "configs/pursuit_1v1.toml", "--set", "learning.gamma=1.5", cwd=repo)
    assert done.returncode == 2 and str(caught.value) in done.stderr

    with pytest.raises(facl.ArgumentError) as caught:
        facl.run(repo / "configs/pursuit_1v1.toml", set=["game.penalt=0.3"])
    assert caught.value.key == "game.penalt" and "penalty" in caught.value.message

    with pytest.raises(facl.ArgumentError, match="allowed: auto, cpu, gpu"):
        facl.run(repo / "configs/pursuit_1v1.toml", backend="tpu")
    with pytest.raises(facl.ConfigError, match="cannot read: No such file") as caught:
        facl.run(tmp_path / "missing.toml")
    assert caught.value.key == "CONFIG"


def test_a_progress_callback_hears_every_episode_and_can_stop_the_run(repo):
    heard = []
    facl.run(repo / "configs/pursuit_1v1.toml", trials=2, episodes=30, backend="cpu",
             progress=lambda done, total: heard.append((done, total)))
    assert heard[-1] == (60, 60)

    class Enough(Exception):
        pass

    def stop(done, total):
        raise Enough

    started = time.monotonic()
    with pytest.raises(Enough):
        facl.run(repo / "configs/pursuit_1v1.toml", trials=64, episodes=100000, backend="cpu", progress=stop)
    assert time.monotonic() - started < 2


def test_ctrl_c_stops_a_run_within_a_second(repo):
    # At its trials' episode ends, after its checkpoint (small here: 490 rules a trial).
    timer = threading.Timer(1.0, os.kill, (os.getpid(), signal.SIGINT))
    timer.start()
    started = time.monotonic()
    with pytest.raises(KeyboardInterrupt):
        facl.run(repo / "configs/pursuit_1v1.toml", trials=64, episodes=100000, backend="cpu")
    stopped = time.monotonic() - started
    timer.join()
    assert 1.0 <= stopped < 2.0, stopped


def test_transfer_then_run_from_it(tmp_path, repo):
    source = facl.run(repo / "configs/pursuit_1v1.toml", trials=2, episodes=20, backend="cpu")
    source.save(tmp_path / "source")
    lines = facl.transfer(tmp_path / "source/weights.safetensors", repo / "configs/pursuit_1v3.toml",
                          tmp_path / "init.safetensors")
    assert lines[0].startswith("evader: 490 → ")
    target = facl.run(repo / "configs/pursuit_1v3.toml", trials=2, episodes=5, backend="cpu",
                      init=tmp_path / "init.safetensors")
    assert target.episodes["episode"].max() == 4
    with pytest.raises(facl.FaclError, match="--force"):
        facl.transfer(tmp_path / "source/weights.safetensors", repo / "configs/pursuit_1v3.toml",
                      tmp_path / "init.safetensors")


def test_an_experiment_returns_every_condition_and_its_metrics(repo):
    result = facl.experiment(repo / "configs/experiment_pursuit.toml", trials=2, episodes=20,
                             backend="cpu", set=["metrics.resamples=200"])
    assert {"source", "frt", "scratch"} <= set(result.conditions)
    assert len(result.conditions["frt"].episodes["trial"]) == 2 * 20
    assert isinstance(result.metrics, dict) and result.metrics
    assert result.report.startswith("#")


def test_a_sweep_returns_its_points_and_episodes_as_columns(repo):
    result = facl.sweep(repo / "configs/sweep_penalty.toml", trials=2, episodes=20, backend="cpu",
                        set=["metrics.resamples=200"])
    penalties = result.points["game.penalty"]
    np.testing.assert_allclose(penalties, np.arange(11) / 10)
    assert (result.points["trials"] == 2).all()
    assert len(result.episodes["trial"]) == 11 * 2 * 20
    assert result.report.startswith("# Sweep")
    assert list(result.dataframe().columns) == list(result.points)
