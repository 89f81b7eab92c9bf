import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

import simrun
from conftest import CI_SUITE, REPO


def strip(result):
    """A result without what legitimately differs between two ways of flying it."""
    r = json.loads(json.dumps(result))
    r.pop("method")
    for run in r["runs"]:
        run.pop("perf")
        run.pop("method", None)
    return r


def test_the_ground_truth_as_a_callable_flies_exactly_as_depth255(tmp_path, simrun_bin):
    cli = tmp_path / "cli.json"
    subprocess.run(
        [simrun_bin, "--map", "blocks", "--method", "depth255", "--suite", CI_SUITE,
         "--flights", "8", "--out", str(cli), "-q"],
        check=True, cwd=REPO,
    )
    out = tmp_path / "py.json"
    r = simrun.evaluate(lambda prev, rgb, depth: depth, map="blocks", flights=8, suite=CI_SUITE,
                        name="truth", out=out)
    assert r["method"] == "python:truth"
    built_in = json.loads(cli.read_text())
    assert strip(r) == strip(built_in)
    # The file written is the result returned, and reads back.
    assert strip(simrun.load_results(out)) == strip(r)


def test_an_onnx_model_flies_through_evaluate():
    model = REPO / "tests" / "onnx" / "mono_unet.onnx"
    r = simrun.evaluate(f"onnx:{model}", map="coastline", flights=2, suite=CI_SUITE,
                        latency_ms=0, progress=False)
    assert r["method"].startswith("onnx:") and len(r["runs"][0]["flights"]) == 2
    assert "mono_unet.onnx#" in r["weights"]


def test_a_latency_profile_is_the_papers_time_and_is_stamped():
    r = simrun.evaluate("ours", map="blocks", flights=1, suite=CI_SUITE, latency_profile="nano",
                        weights=REPO / "results" / "models" / "ours.bin", progress=False)
    assert r["settings"]["latency_profile"] == "nano"
    assert r["settings"]["latency"] == pytest.approx(0.0238)
    with pytest.raises(ValueError, match="unknown latency profile"):
        simrun.evaluate("depth255", map="blocks", flights=1, latency_profile="tx2")


def test_relative_output_of_the_truth_flies_as_depth255_rel():
    truth = simrun.evaluate(lambda p, c, depth: np.minimum(depth, 255.0), output="relative",
                            map="blocks", flights=4, suite=CI_SUITE, progress=False)
    rel = simrun.evaluate("depth255-rel", map="blocks", flights=4, suite=CI_SUITE, progress=False)
    assert truth["runs"][0]["flights"] == rel["runs"][0]["flights"]


class Boom(Exception):
    pass


def wrong_shape(prev, rgb):
    return np.ones((10, 10), np.float32)


def with_nan(prev, rgb):
    d = np.ones(rgb.shape[:2], np.float32)
    d[5, 7] = np.nan
    return d


def raises(prev, rgb):
    raise Boom("inside the estimator")


@pytest.mark.parametrize(
    "estimator,error,message",
    [
        (wrong_shape, ValueError, r"shape \(10, 10\); it must be \(256, 256\)"),
        (with_nan, ValueError, r"nan at pixel \(x 7, y 5\)"),
        (raises, Boom, "inside the estimator"),
        (lambda p, c: np.full(c.shape[:2], "far"), TypeError, "dtype <U3"),
    ],
)
def test_a_bad_estimator_raises_and_writes_no_result(tmp_path, estimator, error, message):
    out = tmp_path / "bad.json"
    with pytest.raises(error, match=message):
        simrun.evaluate(estimator, map="blocks", flights=3, suite=CI_SUITE, threads=2, out=out,
                        progress=False)
    assert not out.exists()


def test_bad_arguments_are_clear_errors():
    with pytest.raises(ValueError, match="unknown method `lidar`"):
        simrun.evaluate("lidar", map="blocks", flights=1)
    with pytest.raises(ValueError, match="unknown map `moon`"):
        simrun.evaluate(lambda p, c: np.ones((256, 256)), map="moon", flights=1)
    with pytest.raises(ValueError, match="unknown output kind"):
        simrun.evaluate(lambda p, c: np.ones((256, 256)), map="blocks", flights=1, output="inverse")
    with pytest.raises(TypeError, match="callable or a method name"):
        simrun.evaluate(42, map="blocks")


SLOW = """
import signal, sys, time, numpy as np, simrun
# Python raises KeyboardInterrupt only where SIGINT was not ignored when it started; a shell's
# background job (nohup, `cmd &`) has it ignored, and the child would inherit that.
signal.signal(signal.SIGINT, signal.default_int_handler)
def slow(prev, rgb):
    time.sleep(0.005)
    return np.full(rgb.shape[:2], 50.0, np.float32)
print("started", flush=True)
try:
    simrun.evaluate(slow, map="blocks", flights=40, suite=sys.argv[1], out=sys.argv[2], threads=2)
except KeyboardInterrupt:
    print("interrupted cleanly", flush=True)
    sys.exit(130)
print("finished", flush=True)
"""


def test_ctrl_c_stops_evaluate_cleanly_and_keeps_the_journal(tmp_path):
    out = tmp_path / "slow.json"
    p = subprocess.Popen([sys.executable, "-c", SLOW, CI_SUITE, str(out)],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    assert p.stdout.readline().strip() == "started"
    journal = out.with_suffix(".jsonl")
    deadline = time.time() + 60
    while time.time() < deadline and not (journal.exists() and len(journal.read_text().splitlines()) >= 2):
        time.sleep(0.1)
    assert journal.exists(), "no flight finished within 60 s"
    at_signal = len(journal.read_text().splitlines()) - 1
    p.send_signal(signal.SIGINT)
    # Only a guard against a hang: how fast it stops is judged by the flights, not the clock.
    stdout, stderr = p.communicate(timeout=180)
    assert p.returncode == 130, (stdout, stderr)
    assert "interrupted cleanly" in stdout
    assert "panicked" not in stderr and "Traceback" not in stderr, stderr
    assert not out.exists()
    # The flights finished before Ctrl-C are kept, and the run resumes from them.
    kept = len(journal.read_text().splitlines()) - 1
    assert kept >= 1
    # Every flight stops at its next tick: none finishes after Ctrl-C, beyond the two (one a
    # thread) that may have been ending as the signal went out; 40 would mean it ran to the end.
    assert kept <= at_signal + 2, (at_signal, kept)
    r = simrun.evaluate(lambda prev, rgb: np.full(rgb.shape[:2], 50.0, np.float32), map="blocks",
                        flights=40, suite=CI_SUITE, out=out, resume=True, name="slow",
                        progress=False)
    assert len(r["runs"][0]["flights"]) == 40


def test_the_measuring_protocol_from_keywords_and_a_metric_callable(tmp_path, simrun_bin):
    protocol = dict(planner="clearance", depth_units="metric", altitude_mode="hold")
    cli = tmp_path / "cli.json"
    subprocess.run(
        [simrun_bin, "--map", "city", "--method", "depth255", "--suite", CI_SUITE,
         "--flights", "3", "--planner", "clearance", "--depth-units", "metric",
         "--altitude-mode", "hold", "--out", str(cli), "-q"],
        check=True, cwd=REPO,
    )
    r = simrun.evaluate(lambda prev, rgb, depth: depth, map="city", flights=3, suite=CI_SUITE,
                        name="truth", progress=False, **protocol)
    assert r["settings"]["depth_units"] == "metric"
    assert r["settings"]["planner"]["rule"]["rule"] == "clearance"
    assert strip(r) == strip(json.loads(cli.read_text()))
    o = r.outcomes()["city"]
    assert o["success"] + o["failure"] == pytest.approx(1.0) and o["completion"] is not None
    # Relative depth is never rescaled into metres: refused before any flight.
    with pytest.raises(ValueError, match="metric"):
        simrun.evaluate(lambda p, c: np.ones((256, 256)), map="city", flights=1, suite=CI_SUITE,
                        output="relative", **protocol)
    with pytest.raises(ValueError, match="metric"):
        simrun.evaluate("depth255-rel", map="city", flights=1, suite=CI_SUITE, **protocol)
    with pytest.raises(ValueError, match="unknown planner"):
        simrun.evaluate("depth255", map="city", flights=1, planner="vfh")


def test_any_run_setting_passes_through_as_a_keyword_and_an_unknown_one_is_named():
    # The keywords become one RunSpec (the command line's settings) in one place: a setting
    # evaluate() does not name, such as the physics rate, reaches the run.
    r = simrun.evaluate("depth255", map="blocks", flights=1, suite=CI_SUITE, physics_hz=400.0,
                        progress=False)
    assert r["settings"]["physics_hz"] == 400.0
    with pytest.raises(ValueError, match="unknown field `warp_speed`"):
        simrun.evaluate("depth255", map="blocks", flights=1, suite=CI_SUITE, warp_speed=9)
    with pytest.raises(ValueError, match="unknown planner `vfh`"):
        simrun.evaluate("depth255", map="blocks", flights=1, suite=CI_SUITE, planner="vfh")
    with pytest.raises(TypeError, match="twice"):
        simrun.evaluate("depth255", map="blocks", flights=1, suite=CI_SUITE, method="depth10")
