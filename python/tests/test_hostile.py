"""Hostile arguments to the Python package: each is refused before any flight, with an error that
names the argument and what it accepts (never a bare OverflowError, never silently rounded)."""
import numpy as np
import pytest

import simrun
from conftest import CI_SUITE


def truth(prev_rgb, rgb, depth):
    return depth


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"flights": -1}, "flights"),
        ({"flights": 0}, "flights"),
        ({"flights": 2.5}, "flights"),
        ({"flights": 2**70}, "flights"),
        ({"threads": -2}, "threads"),
        ({"threads": 0}, "threads"),
        ({"seed": -1}, "seed"),
        ({"seed": 2**64}, "seed"),
        ({"latency_ms": -5.0}, "latency_ms"),
        ({"latency_ms": float("nan")}, "latency_ms"),
        ({"cruise_speed": 0.0}, "cruise_speed"),
        ({"cruise_speed": float("inf")}, "cruise_speed"),
        ({"threat_distance": -1.0}, "threat_distance"),
        ({"canopy": "yes"}, "canopy"),
    ],
)
def test_bad_numbers_name_the_argument(kwargs, message):
    with pytest.raises(ValueError, match=message):
        simrun.evaluate(truth, map="blocks", suite=CI_SUITE, **{"flights": 1, **kwargs})


def test_an_output_path_that_is_a_directory_fails_before_any_flight(tmp_path):
    flown = []

    def counting(prev_rgb, rgb, depth):
        flown.append(1)
        return depth

    with pytest.raises(ValueError, match="directory"):
        simrun.evaluate(counting, map="blocks", suite=CI_SUITE, flights=2, out=tmp_path)
    assert not flown, "no flight before the output path is checked"
    assert not list(tmp_path.iterdir()), "no journal left behind"


def test_the_env_takes_only_what_its_spaces_hold():
    env = simrun.Env(map="blocks", suite=CI_SUITE)
    with pytest.raises(ValueError, match="flight"):
        env.reset(options={"flight": 2.9})
    with pytest.raises(ValueError, match="flight"):
        env.reset(options={"flight": -1})
    env.reset(options={"flight": 2})
    for bad in (3.7, -1, 289, "3", None):
        with pytest.raises(ValueError, match="action"):
            env.step(bad)
    obs, *_ = env.step(np.int64(144))
    assert obs["rgb"].shape == (256, 256, 3)
    v = simrun.Env(map="blocks", suite=CI_SUITE, action="velocity")
    v.reset(options={"flight": 0})
    for bad in ([1.0, 0.0, 0.0], [float("nan"), 0, 0, 0], "fast"):
        with pytest.raises(ValueError, match="action"):
            v.step(bad)


def test_a_result_file_that_cannot_be_simruns_is_refused_by_load_results(tmp_path):
    import json

    out = tmp_path / "r.json"
    simrun.evaluate("depth255", map="blocks", suite=CI_SUITE, flights=2, out=out, progress=False)
    v = json.loads(out.read_text())
    v["runs"][0]["flights"][1]["index"] = 0
    bad = tmp_path / "dup.json"
    bad.write_text(json.dumps(v))
    with pytest.raises(ValueError, match="dup.json.*flight 0 appears twice"):
        simrun.load_results(bad)
    assert simrun.load_results(out)["method"] == "depth255"
