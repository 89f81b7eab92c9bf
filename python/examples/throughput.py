"""How fast Python estimators and agents fly: control ticks per second of wall time, one thread.

    python3 python/examples/throughput.py
"""

import time

import numpy as np

import simrun

FLIGHTS = 10


def ticks(result):
    return sum(f["decisions"] for r in result["runs"] for f in r["flights"])


def rate(label, run):
    t = time.perf_counter()
    result = run()
    wall = time.perf_counter() - t
    print(f"{label:<58} {ticks(result) / wall:7.0f} ticks/s")


def constant(prev_rgb, rgb):
    return np.full(rgb.shape[:2], 50.0, np.float32)


def brightness(prev_rgb, rgb):
    return rgb.mean(axis=2, dtype=np.float32)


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
