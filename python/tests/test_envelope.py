import numpy as np
import pytest

import simrun
from conftest import CI_SUITE


def test_a_callable_that_returns_the_truth_is_safe_wherever_the_ideal_camera_is(tmp_path, simrun_bin):
    out = tmp_path / "env"
    md = simrun.envelope([lambda prev, rgb, depth: depth, "constant"], speeds=(5, 3), suite=CI_SUITE,
                         flights=1, out=out, name="truth", progress=False, simrun_bin=simrun_bin)
    # The reference once per speed, beside each method; the callable's cells flown here.
    for v in ("v3", "v5"):
        for m in ("depth255", "constant", "python_truth"):
            assert (out / v / f"{m}.json").exists(), (v, m)
    # The ground truth flies exactly as depth255: no discordant flight at any speed.
    assert "| `python:truth` | **5 m/s** (every speed flown passes) | 3: passes, 5: passes |" in md
    assert md.count("| 0 | 0 | 1.00e0 | passes |") >= 2
    assert (out / "envelope.svg").exists() and (out / "envelope.png").exists()
    # Again: refused unless resuming; resumed, nothing new is flown and the report is the same.
    with pytest.raises(ValueError, match="--resume"):
        simrun.envelope(lambda prev, rgb, depth: depth, speeds=(3, 5), suite=CI_SUITE, flights=1,
                        out=out, name="truth", progress=False, simrun_bin=simrun_bin)
    again = simrun.envelope([lambda prev, rgb, depth: depth, "constant"], speeds=(3, 5),
                            suite=CI_SUITE, flights=1, out=out, name="truth", resume=True,
                            progress=False, simrun_bin=simrun_bin)
    assert again == md


def test_bad_envelopes_are_clear_errors(tmp_path, simrun_bin):
    with pytest.raises(ValueError, match="speeds must be a finite number > 0"):
        simrun.envelope("constant", speeds=(0,), out=tmp_path, simrun_bin=simrun_bin)
    with pytest.raises(ValueError, match="exceeds the velocity controller"):
        simrun.envelope("constant", speeds=(12,), out=tmp_path / "e", progress=False,
                        simrun_bin=simrun_bin)
    with pytest.raises(ValueError, match="lidar"):
        simrun.envelope(["lidar"], speeds=(3,), out=tmp_path / "e", progress=False,
                        simrun_bin=simrun_bin)
    with pytest.raises(ValueError, match="methods is empty"):
        simrun.envelope([], simrun_bin=simrun_bin)
