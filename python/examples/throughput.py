"""How fast Python estimators and agents fly: control ticks per second of wall time.

    python3 python/examples/throughput.py           # one thread, batch 1, and the Env
    python3 python/examples/throughput.py --batch   # batched estimators (issue 37), two threads

The second table flies batched estimators (``evaluate(f, batch=B)``) for B in 1, 4, 16, 64: a numpy
callable returning a constant, a heavier one that costs about 50 ms a call whatever the batch (as
a network on a GPU costs much the same for 1 or 64 frames), and the committed ONNX test model with
a dynamic batch dimension through tract.
"""

import sys
import time
from pathlib import Path

import numpy as np

import simrun

FLIGHTS = 10


def ticks(result):
    return sum(f["decisions"] for r in result["runs"] for f in r["flights"])


def rate(label, run):
    t = time.perf_counter()
    result = run()
    wall = time.perf_counter() - t
    perf = result["runs"][0]["perf"]
    mean = f"  (mean batch {perf['mean_batch']:.1f})" if perf.get("batch") else ""
    print(f"{label:<58} {ticks(result) / wall:7.0f} ticks/s{mean}")


def constant(prev_rgb, rgb):
    return np.full(rgb.shape[:-1], 50.0, np.float32)


def brightness(prev_rgb, rgb):
    return rgb.mean(axis=2, dtype=np.float32)


def batched():
    repo = Path(__file__).resolve().parents[2]
    onnx = f"onnx:{repo / 'tests' / 'onnx' / 'mono_unet_batch.onnx'}"
    # A matrix product sized so that one call takes about 50 ms on this machine.
    n = 200
    while True:
        a = np.random.default_rng(0).random((n, n))
        t = time.perf_counter()
        a @ a
        if time.perf_counter() - t > 0.05 or n > 4000:
            break
        n = int(n * 1.15)

    def heavy(prev_rgb, rgb):
        a @ a
        return np.full(rgb.shape[:-1], 50.0, np.float32)

    t = time.perf_counter()
    for _ in range(5):
        heavy(None, np.zeros((1, 4, 4, 3), np.uint8))
    print(f"heavy callable: {1e3 * (time.perf_counter() - t) / 5:.1f} ms a call ({n}x{n} product)")
    for b in (1, 4, 16, 64):
        # Enough flights to fill the batch; the heavy callable's batch-1 run is kept short.
        common = dict(map="blocks", flights=max(b, 8), threads=2, progress=False, batch=b)
        rate(f"batch {b:>2}: a callable returning a constant",
             lambda: simrun.evaluate(constant, output="relative", **common))
        rate(f"batch {b:>2}: a callable of about 50 ms a call",
             lambda: simrun.evaluate(heavy, output="relative", **common))
        rate(f"batch {b:>2}: onnx mono_unet_batch (tract)",
             lambda: simrun.evaluate(onnx, latency_ms=0, **common))


if "--batch" in sys.argv:
    batched()
    sys.exit()

common = dict(map="blocks", flights=FLIGHTS, threads=1, progress=False)
rate("built-in depth255-rel (no Python in the loop)", lambda: simrun.evaluate("depth255-rel", **common))
rate("evaluate, a callable returning a constant", lambda: simrun.evaluate(constant, output="relative", **common))
rate("evaluate, the toy estimator (mean over colour)", lambda: simrun.evaluate(brightness, output="relative", **common))

env = simrun.Env(map="blocks")
n, t = 0, time.perf_counter()
for i in range(FLIGHTS):
    env.reset(options={"flight": i})
    done = False
    while not done:
        _, _, term, trunc, _ = env.step(144)
        n += 1
        done = term or trunc
print(f"{'Env.step, always the centre section':<58} {n / (time.perf_counter() - t):7.0f} ticks/s")
