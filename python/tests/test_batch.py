"""Issue 37: ``simrun.evaluate(f, batch=B)`` flies up to B flights in lockstep and calls the callable
once a tick with all their frames; the flights and outcomes are those of the unbatched run."""
import numpy as np
import pytest

import simrun
from conftest import CI_SUITE


def strip(result):
    r = dict(result)
    r["runs"] = [{k: v for k, v in run.items() if k != "perf"} for run in result["runs"]]
    return r


class Recorder:
    """A metric estimator that depends on the colour as well as the truth (so that a frame given to
    the wrong flight would show), one frame or a batch alike; it records the shapes it was given."""

    def __init__(self):
        self.shapes = []

    def __call__(self, prev_rgb, rgb, depth):
        self.shapes.append(rgb.shape)
        assert prev_rgb.shape == rgb.shape and depth.shape == rgb.shape[:-1]
        assert not rgb.flags.writeable
        shade = 1.0 + (rgb[..., 0].astype(np.float32) - prev_rgb[..., 1]) / 2550.0
        return np.minimum(depth, 255.0) * shade


FLY = dict(map="coastline", flights=4, progress=False, name="recorder")


@pytest.fixture(scope="module")
def short(tmp_path_factory):
    """The ci suite with short routes (15-30 m), so that the seven runs stay short."""
    text = open(CI_SUITE).read().replace("distance = [40.0, 150.0]", "distance = [15.0, 30.0]")
    path = tmp_path_factory.mktemp("suite") / "ci-short.toml"
    path.write_text(text.replace('name = "ci"', 'name = "ci-short"'))
    return str(path)


def test_batched_callables_fly_the_unbatched_flights_at_any_batch_and_thread_count(short):
    plain = simrun.evaluate(Recorder(), threads=1, suite=short, **FLY)
    for batch in (1, 3, 16):
        for threads in (1, 2):
            rec = Recorder()
            r = simrun.evaluate(rec, batch=batch, threads=threads, suite=short, **FLY)
            assert strip(r) == strip(plain), f"batch {batch}, {threads} threads"
            sizes = [s[0] for s in rec.shapes]
            assert all(len(s) == 4 for s in rec.shapes)
            assert max(sizes) == min(batch, 4) and all(1 <= b <= batch for b in sizes)
            assert r["runs"][0]["perf"]["batch"] == batch


def test_a_wrong_batch_output_is_an_error_naming_the_frame(short):
    fly = dict(FLY, suite=short)
    def wrong_shape(prev_rgb, rgb):
        return np.ones(rgb.shape[1:3], np.float32)

    with pytest.raises(ValueError, match="for a batch of"):
        simrun.evaluate(wrong_shape, batch=2, **fly)

    def nan_in_second(prev_rgb, rgb):
        out = np.ones(rgb.shape[:3], np.float32)
        if len(out) > 1:
            out[1, 2, 3] = np.nan
        return out

    with pytest.raises(ValueError, match=r"pixel \(x 3, y 2\) of frame 1 of the batch"):
        simrun.evaluate(nan_in_second, batch=2, **fly)
    with pytest.raises(ValueError, match="batch must be an integer"):
        simrun.evaluate(nan_in_second, batch=0, **fly)


def test_a_method_name_batches_as_the_command_line_does(short):
    fly = {k: v for k, v in FLY.items() if k != "name"}
    with pytest.raises(ValueError, match="does not run batched"):
        simrun.evaluate("depth255", batch=2, suite=short, **fly)
