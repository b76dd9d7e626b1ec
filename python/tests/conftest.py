"""Where the tests find the repository (its configs) and the command line they compare with:
``FACL_BIN``, else the workspace's release build."""

import os
import pathlib

import pytest

REPO = pathlib.Path(__file__).resolve().parents[2]


@pytest.fixture(scope="session")
def repo():
    return REPO


@pytest.fixture(scope="session")
def facl_bin():
    path = pathlib.Path(os.environ.get("FACL_BIN", REPO / "target" / "release" / "facl"))
    assert path.is_file(), f"{path}: build the CLI first (cargo build --release) or set FACL_BIN"
    return str(path)
