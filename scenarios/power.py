#!/usr/bin/env python3
"""McNemar's one-sided exact test, for scenarios/study.py, ladder.py and latency.py only.

The gate's power analysis is `simrun power` (crates/harness/src/stats.rs). This copy of the test goes
when those three scripts become grid files for `simrun sweep` (issue 33, part 4).
"""
import math


def p_one_sided(b, c):
    m = b + c
    if m == 0 or c == 0:
        return 1.0
    return sum(math.comb(m, k) for k in range(c, m + 1)) / 2**m
