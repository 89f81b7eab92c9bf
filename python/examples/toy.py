"""Evaluate a toy monocular estimator on 20 flights of each map and print the table.

    pip install ./python && python3 python/examples/toy.py
"""

import numpy as np

import simrun


def brightness(prev_rgb, rgb):
    """Brighter is farther: the sky is the brightest thing in the picture."""
    return rgb.mean(axis=2, dtype=np.float32)


toy = simrun.evaluate(brightness, map="all", flights=20, output="relative", threads=2)
oracle = simrun.evaluate("depth255-rel", map="all", flights=20, threads=2, progress=False)
print(toy.table())
print(oracle.table())
for m, rate in toy.rates().items():
    print(f"{m:<13} toy {100 * rate:5.1f} %   ideal camera, same normalisation {100 * oracle.rates()[m]:5.1f} %")
