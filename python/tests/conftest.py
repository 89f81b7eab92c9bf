import os
import pathlib

import pytest

REPO = pathlib.Path(__file__).resolve().parents[2]
CI_SUITE = str(REPO / "scenarios" / "ci.toml")


@pytest.fixture
def repo():
    return REPO


@pytest.fixture
def simrun_bin():
    """The command line built from this checkout (the README's test command builds it)."""
    path = pathlib.Path(os.environ.get("SIMRUN_BIN", REPO / "target" / "release" / "simrun"))
    if not path.exists():
        pytest.fail(f"{path} is missing: build it with `cargo build --release` (or set SIMRUN_BIN)")
    return str(path)
