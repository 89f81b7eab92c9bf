#!/usr/bin/env python3
"""Speed benchmark: OpenCV's calcOpticalFlowFarneback vs simrun-flow on the
same pair (256x256, or --size N), one thread each, in the same run; prints both times and
the ratio (ours / OpenCV's; below 1 means ours is faster).

Usage (from the repository root):
    pip install opencv-python-headless scikit-image numpy
    python3 crates/flow/tools/bench.py [--repeat 100] [--rounds 3] [--gaussian] [--size 128]

It builds `cargo build --release -p simrun-flow --example flow_bench`
(honouring CARGO_TARGET_DIR) and runs it with `--repeat N`; the Rust side
times each `Farneback::calc` call in-process, exactly as this script times
each `cv2.calcOpticalFlowFarneback` call. Reported: the median per call,
best of the rounds (rounds alternate between the two to share machine noise).
"""
import argparse
import os
import re
import subprocess
import sys
import tempfile
import time

import cv2
import numpy as np
import skimage.data

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from make_reference import PARAMS, epe, make_pair  # noqa: E402

ROOT = os.path.normpath(os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", ".."))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=100)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--gaussian", action="store_true")
    ap.add_argument("--size", type=int, default=256,
                    help="side of the pair: 256, or smaller (the 256 pair area-resized; 128 is what `ours` flies)")
    a = ap.parse_args()

    cv2.setNumThreads(1)
    target = os.environ.get("CARGO_TARGET_DIR", os.path.join(ROOT, "target"))
    subprocess.run(["cargo", "build", "--release", "-q", "-p", "simrun-flow", "--example", "flow_bench"],
                   cwd=ROOT, check=True)
    exe = os.path.join(target, "release", "examples", "flow_bench")

    # The 256x256 pair: camera, rotated 1.2 deg, slightly sheared, shifted.
    cam = skimage.data.camera().astype(np.float64)
    th = np.deg2rad(1.2)
    M = np.array([[np.cos(th), -np.sin(th)], [np.sin(th), np.cos(th)]]) @ np.array([[1.01, 0.01], [0.0, 0.995]])
    prev, nxt, gt = make_pair(cam, (256, 256), M, np.array([1.3, -0.7]), (128, 96))
    if a.size != 256:
        f = a.size / 256
        rs = lambda im: cv2.resize(im, (a.size, a.size), interpolation=cv2.INTER_AREA)
        prev, nxt, gt = rs(prev), rs(nxt), rs(gt) * f
    tmp = tempfile.mkdtemp()
    pp, pn = os.path.join(tmp, "prev.png"), os.path.join(tmp, "next.png")
    cv2.imwrite(pp, prev)
    cv2.imwrite(pn, nxt)
    flags = cv2.OPTFLOW_FARNEBACK_GAUSSIAN if a.gaussian else 0

    def time_cv():
        for _ in range(5):
            cv2.calcOpticalFlowFarneback(prev, nxt, None, *PARAMS, flags)
        ts = []
        for _ in range(a.repeat):
            t = time.perf_counter()
            f = cv2.calcOpticalFlowFarneback(prev, nxt, None, *PARAMS, flags)
            ts.append(time.perf_counter() - t)
        return 1e3 * float(np.median(ts)), f

    def time_ours():
        cmd = [exe, pp, pn, "--repeat", str(a.repeat + 5)] + (["--gaussian"] if a.gaussian else [])
        out = subprocess.run(cmd, check=True, capture_output=True, text=True).stdout
        return float(re.search(r"median_ms=([0-9.]+)", out).group(1))

    cv_ms, ours_ms = [], []
    for _ in range(a.rounds):
        t, fcv = time_cv()
        cv_ms.append(t)
        ours_ms.append(time_ours())
    c, o = min(cv_ms), min(ours_ms)
    print(f"pair {a.size}x{a.size} (camera, affine motion), params {PARAMS}, {'gaussian' if a.gaussian else 'box'} window, 1 thread")
    print(f"OpenCV {cv2.__version__} EPE vs exact motion: {epe(fcv, gt):.4f} px")
    print(f"opencv_ms  median per call, best of {a.rounds} rounds x {a.repeat}: {c:.3f}   (rounds: {', '.join(f'{x:.3f}' for x in cv_ms)})")
    print(f"ours_ms    median per call, best of {a.rounds} rounds x {a.repeat}: {o:.3f}   (rounds: {', '.join(f'{x:.3f}' for x in ours_ms)})")
    print(f"ratio ours/opencv = {o / c:.3f}  (target <= 1, stretch <= 0.5)")


if __name__ == "__main__":
    main()
