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


SIDECAR = """[input]
size = [32, 32]
layout = "nchw"
channels = "rgb"
scale = "unit"
mean = [0.0, 0.0, 0.0]
std = [1.0, 1.0, 1.0]
order = ["image"]

[output]
kind = "metric"
scale = {scale}
"""


def onnx_model(path, nodes, inits, out_shape):
    """A model of `nodes` on a 1x3x32x32 input named `input`, its output `y` (the onnx package)."""
    import onnx
    from onnx import TensorProto, helper

    graph = helper.make_graph(
        nodes, path.stem,
        [helper.make_tensor_value_info("input", TensorProto.FLOAT, [1, 3, 32, 32])],
        [helper.make_tensor_value_info("y", TensorProto.FLOAT, out_shape)],
        inits)
    m = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 13)])
    m.ir_version = 8
    onnx.save(m, str(path))
    path.with_suffix(".toml").write_text(SIDECAR.format(scale=1.0))
    return f"onnx:{path}"


def test_a_tiling_bomb_is_refused_at_load_by_its_tensor_size(tmp_path):
    from onnx import helper, numpy_helper

    mean = helper.make_node("ReduceMean", ["input"], ["m"], axes=[1], keepdims=1)
    reps = numpy_helper.from_array(np.array([1, 1, 4096, 4096], dtype=np.int64), "reps")
    tile = helper.make_node("Tile", ["m", "reps"], ["y"])
    model = onnx_model(tmp_path / "bomb.onnx", [mean, tile], [reps], [1, 1, 131072, 131072])
    with pytest.raises(ValueError, match="over simrun's budget"):
        simrun.evaluate(model, map="blocks", suite=CI_SUITE, flights=1, latency_ms=0, progress=False)


def test_an_output_whose_shape_follows_the_pixels_is_refused_by_name(tmp_path):
    from onnx import TensorProto, helper, numpy_helper

    # Tile rows by 2 - (brightest pixel > 0.5): 64 rows on the all-zero input of the load, 32 on a
    # lit frame. tract refuses the computed repeats at load; a model tract does run with a shape
    # that changes between frames is caught on the frame it changes (OnnxModel::infer).
    nodes = [
        helper.make_node("ReduceMean", ["input"], ["m"], axes=[1], keepdims=1),
        helper.make_node("ReduceMax", ["input"], ["peak"], keepdims=0),
        helper.make_node("Greater", ["peak", "half"], ["lit"]),
        helper.make_node("Cast", ["lit"], ["lit64"], to=TensorProto.INT64),
        helper.make_node("Sub", ["two", "lit64"], ["rows"]),
        helper.make_node("Unsqueeze", ["rows", "axis0"], ["rows1"]),
        helper.make_node("Concat", ["ones2", "rows1", "one1"], ["reps"], axis=0),
        helper.make_node("Tile", ["m", "reps"], ["y"]),
    ]
    inits = [
        numpy_helper.from_array(np.array(0.5, dtype=np.float32), "half"),
        numpy_helper.from_array(np.array(2, dtype=np.int64), "two"),
        numpy_helper.from_array(np.array([0], dtype=np.int64), "axis0"),
        numpy_helper.from_array(np.array([1, 1], dtype=np.int64), "ones2"),
        numpy_helper.from_array(np.array([1], dtype=np.int64), "one1"),
    ]
    model = onnx_model(tmp_path / "grows.onnx", nodes, inits, [1, 1, "h", 32])
    with pytest.raises(ValueError, match="grows.onnx.*shape input is variable") as e:
        simrun.evaluate(model, map="blocks", suite=CI_SUITE, flights=1, latency_ms=0, progress=False)
    assert "panicked" not in str(e.value)


def test_an_output_whose_shape_changes_on_a_later_frame_is_an_error_not_a_panic(tmp_path):
    from onnx import TensorProto, helper, numpy_helper

    # NonZero of the dark pixels: tract runs it, and its output is [4, n] with n the number of
    # pixels darker than 0.5, 1024 on the all-zero input of the load and fewer on a rendered frame.
    # Checked on every inference (OnnxModel::infer); read as a [4, 1024] map, it would index
    # past the output's end.
    nodes = [
        helper.make_node("ReduceMean", ["input"], ["m"], axes=[1], keepdims=1),
        helper.make_node("Less", ["m", "half"], ["dark"]),
        helper.make_node("NonZero", ["dark"], ["idx"]),
        helper.make_node("Cast", ["idx"], ["y"], to=TensorProto.FLOAT),
    ]
    inits = [numpy_helper.from_array(np.array(0.5, dtype=np.float32), "half")]
    model = onnx_model(tmp_path / "nonzero.onnx", nodes, inits, [4, "n"])
    with pytest.raises(Exception, match="output on this frame has shape") as e:
        simrun.evaluate(model, map="blocks", suite=CI_SUITE, flights=1, latency_ms=0, progress=False)
    assert "panicked" not in str(e.value)


def test_an_output_scale_that_overflows_is_an_error(tmp_path, repo):
    import shutil

    model = tmp_path / "m.onnx"
    shutil.copy(repo / "tests" / "onnx" / "mono_unet.onnx", model)
    model.with_suffix(".toml").write_text(SIDECAR.format(scale=3e38))
    with pytest.raises(Exception, match="not a finite number"):
        simrun.evaluate(f"onnx:{model}", map="blocks", suite=CI_SUITE, flights=1, latency_ms=0,
                        progress=False)
