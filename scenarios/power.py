#!/usr/bin/env python3
"""Power of the regression gate's paired one-sided McNemar exact test (p < 0.05).

Model: of n paired flights, a regression makes a fraction `delta` newly collide; besides, a fraction
`churn` of flights flips each way by chance of the change (b ~ Bin(n, churn) fixed, c ~ Bin(n, churn +
delta) newly broken, treated as independent). Power = P(one-sided exact McNemar p < 0.05).
Usage: python3 scenarios/power.py [n ...]
"""
import math
import sys


def binom_pmf(n, p):
    return [math.comb(n, k) * p**k * (1 - p) ** (n - k) for k in range(n + 1)]


def p_one_sided(b, c):
    m = b + c
    if m == 0 or c == 0:
        return 1.0
    return sum(math.comb(m, k) for k in range(c, m + 1)) / 2**m


def power(n, delta, churn, kmax=80):
    pb = binom_pmf(n, churn) if churn > 0 else [1.0]
    pc = binom_pmf(n, churn + delta)
    total = 0.0
    for b, wb in enumerate(pb[:kmax]):
        if wb < 1e-12:
            continue
        for c, wc in enumerate(pc[:kmax + 60]):
            if wc < 1e-12:
                continue
            if p_one_sided(b, c) < 0.05:
                total += wb * wc
    return total


def smallest_delta(n, churn, target=0.8):
    d = 0.0005
    while d < 0.5:
        if power(n, d, churn) >= target:
            return d
        d += 0.0005
    return float("nan")


if __name__ == "__main__":
    sizes = [int(a) for a in sys.argv[1:]] or [400, 600, 800]
    print("paired flights  churn  smallest regression (percentage points) detected with 80 % power")
    for n in sizes:
        for churn in [0.0, 0.02, 0.05]:
            print(f"{n:>14}  {churn:>5.2f}  {100 * smallest_delta(n, churn):.2f}")
