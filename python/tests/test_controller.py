"""A learned controller as a function agrees with `facl fis` (which the CLI tests check against
the engine) to 1e-6, fired rules and strengths included."""

import json
import subprocess

import numpy as np
import pytest

import facl


@pytest.fixture(scope="module")
def weights(tmp_path_factory, repo):
    out = tmp_path_factory.mktemp("controller")
    facl.run(repo / "configs/pursuit_1v1.toml", trials=3, episodes=40, backend="cpu").save(out)
    return out / "weights.safetensors"


@pytest.mark.parametrize("trial", [1, "mean"])
def test_evaluate_agrees_with_facl_fis(repo, facl_bin, weights, trial):
    controller = facl.Controller(weights, "evader", trial=trial)
    assert controller.inputs == ["dx_pursuer1", "dy_pursuer1", "heading"]
    rng = np.random.default_rng(5)
    # Inside the ranges and beyond them (clamped as the engines clamp).
    states = np.column_stack([rng.uniform(-50, 50, 40), rng.uniform(-50, 50, 40), rng.uniform(-3.3, 3.3, 40)])
    u, v, rules, strengths = controller.evaluate(states, fired=True)
    assert u.shape == v.shape == (40,) and rules.shape == strengths.shape == (40, 8)
    args = [a for s in states for a in ("--state", ",".join(repr(float(np.float32(x))) for x in s))]
    done = subprocess.run([facl_bin, "fis", "configs/pursuit_1v1.toml", "--agent", "evader", "--weights",
                           str(weights), "--trial", str(trial), *args], cwd=repo, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    report = json.loads(done.stdout)["states"]
    assert np.abs(u - [s["u"] for s in report]).max() <= 1e-6
    assert np.abs(v - [s["V"] for s in report]).max() <= 1e-6
    assert np.abs(u).max() > 0, "the weights learned something"
    for row, s in enumerate(report):
        assert rules[row].tolist() == [f["index"] for f in s["fired"]]
        assert np.abs(strengths[row] - [f["strength"] for f in s["fired"]]).max() <= 1e-6


def test_a_bad_controller_request_names_what_is_allowed(weights):
    with pytest.raises(facl.ArgumentError, match="allowed: evader"):
        facl.Controller(weights, "pursuer1")
    with pytest.raises(facl.ArgumentError, match="give 0 to 2 or `mean`"):
        facl.Controller(weights, "evader", trial=3)
    with pytest.raises(facl.ArgumentError, match="takes 3"):
        facl.Controller(weights, "evader").evaluate(np.zeros((2, 2)))
