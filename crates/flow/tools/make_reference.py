#!/usr/bin/env python3
"""Regenerate the OpenCV reference data the Rust tests read.

Builds image pairs with exactly known motion from scikit-image's sample
photographs: the previous frame is a crop of the photograph, the next frame
is the same photograph warped by a known affine map (sub-pixel translation,
rotation, zoom or shear about the crop centre), sampled with a cubic spline
from the surrounding photograph (so no border is invented). Both frames are
rounded to 8 bits and stored as PNG; the motion parameters and OpenCV's
`calcOpticalFlowFarneback` endpoint errors go to `reference.csv`, OpenCV's
flow fields to `.flo` files.

Usage (from the repository root):
    pip install opencv-python-headless scikit-image numpy
    python3 crates/flow/tools/make_reference.py

Ground truth, in pixel-index coordinates p = (col, row) with the crop centre
c = ((W-1)/2, (H-1)/2): the point at p in the previous frame is at
A(p) = c + M (p - c) + t in the next one, so next(q) = prev(A^-1(q)) and the
true flow is A(p) - p (OpenCV's convention: prev(p) ~ next(p + flow(p))).
"""
import csv
import os
import sys

import cv2
import numpy as np
import scipy.ndimage as ndi
import skimage.color
import skimage.data
import skimage.transform

OUT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "tests", "data")
# OpenCV's defaults as the issue gives them: pyr_scale, levels, winsize,
# iterations, poly_n, poly_sigma.
PARAMS = (0.5, 3, 15, 3, 5, 1.2)
IMAGES = ["camera", "astronaut", "coffee", "chelsea", "brick", "coins"]
# Store OpenCV's Gaussian-window field for one pair per class (size budget).
GAUSS_FIELDS = {"translation_camera", "rotation_astronaut", "zoom_coffee", "shear_chelsea"}


def load(name):
    im = getattr(skimage.data, name)()
    if im.ndim == 3:
        im = skimage.color.rgb2gray(im[..., :3]) * 255.0
    im = im.astype(np.float64)
    # Bring larger photographs to ~256 px so a 128 crop holds a scene, not a
    # detail. Area averaging keeps it alias-free.
    f = max(1, min(im.shape) // 256)
    if f > 1:
        h, w = (im.shape[0] // f) * f, (im.shape[1] // f) * f
        im = im[:h, :w].reshape(h // f, f, w // f, f).mean(axis=(1, 3))
    return im


def motions(k):
    """Four classes, parameters varied over the image index k."""
    th = np.deg2rad([1.0, -2.0, 3.0, -1.5, 2.5, -3.5][k])
    s = [1.02, 0.97, 1.04, 0.985, 1.03, 0.96][k]
    sh = [(0.02, 0.0), (0.0, -0.03), (0.03, 0.01), (-0.025, 0.0), (0.0, 0.04), (-0.02, -0.02)][k]
    tr = [(0.37, -0.81), (1.62, 0.45), (-2.31, 1.18), (3.74, -2.93), (-0.55, 2.2), (0.0, -1.43)][k]
    c, sn = np.cos(th), np.sin(th)
    small = [(0.3, 0.2), (-0.4, 0.6), (0.5, -0.3), (-0.2, -0.5), (0.45, 0.35), (-0.6, 0.1)][k]
    return [
        ("translation", np.eye(2), np.array(tr)),
        ("rotation", np.array([[c, -sn], [sn, c]]), np.array(small)),
        ("zoom", np.eye(2) * s, np.array(small)),
        ("shear", np.array([[1.0, sh[0]], [sh[1], 1.0]]), np.array(small)),
    ]


def make_pair(im, size, M, t, origin):
    """prev = im[origin + p], next(q) = spline(im)(origin + A^-1(q))."""
    h, w = size
    c = np.array([(w - 1) / 2.0, (h - 1) / 2.0])
    ys, xs = np.mgrid[0:h, 0:w].astype(np.float64)
    q = np.stack([xs.ravel(), ys.ravel()])  # 2 x N (x, y)
    Minv = np.linalg.inv(M)
    src = c[:, None] + Minv @ (q - c[:, None] - t[:, None])
    ox, oy = origin
    coeffs = ndi.spline_filter(im, order=3)
    nxt = ndi.map_coordinates(coeffs, [src[1] + oy, src[0] + ox], order=3, prefilter=False, mode="reflect")
    prev = im[oy:oy + h, ox:ox + w]
    nxt = nxt.reshape(h, w)
    gt = (c[:, None] + M @ (q - c[:, None]) + t[:, None]) - q
    gt = gt.T.reshape(h, w, 2).astype(np.float32)
    to8 = lambda a: np.clip(np.round(a), 0, 255).astype(np.uint8)
    return to8(prev), to8(nxt), gt


def write_flo(path, flow):
    h, w = flow.shape[:2]
    with open(path, "wb") as f:
        np.array([202021.25], "<f4").tofile(f)
        np.array([w, h], "<i4").tofile(f)
        flow.astype("<f4").tofile(f)


def epe(a, b):
    return float(np.mean(np.linalg.norm(a.astype(np.float64) - b, axis=2)))


def farneback(prev, nxt, gaussian):
    flags = cv2.OPTFLOW_FARNEBACK_GAUSSIAN if gaussian else 0
    return cv2.calcOpticalFlowFarneback(prev, nxt, None, *PARAMS, flags)


def main():
    cv2.setNumThreads(1)
    os.makedirs(OUT, exist_ok=True)
    rows = []
    jobs = []
    for k, name in enumerate(IMAGES):
        im = load(name)
        H, W = im.shape
        origin = ((W - 128) // 2, (H - 128) // 2)
        for cls, M, t in motions(k):
            jobs.append((f"{cls}_{name}", cls, name, im, (128, 128), M, t, origin))
    # One full-size (256x256, four pyramid levels) pair with a general affine motion.
    cam = skimage.data.camera().astype(np.float64)
    th = np.deg2rad(1.2)
    M = np.array([[np.cos(th), -np.sin(th)], [np.sin(th), np.cos(th)]]) @ np.array([[1.01, 0.01], [0.0, 0.995]])
    jobs.append(("affine256_camera", "affine256", "camera", cam, (256, 256), M, np.array([1.3, -0.7]), (128, 96)))

    for pair, cls, name, im, size, M, t, origin in jobs:
        prev, nxt, gt = make_pair(im, size, M, t, origin)
        cv2.imwrite(os.path.join(OUT, f"{pair}_prev.png"), prev)
        cv2.imwrite(os.path.join(OUT, f"{pair}_next.png"), nxt)
        fb = farneback(prev, nxt, False)
        fg = farneback(prev, nxt, True)
        write_flo(os.path.join(OUT, f"{pair}_cv_box.flo"), fb)
        if pair in GAUSS_FIELDS:
            write_flo(os.path.join(OUT, f"{pair}_cv_gauss.flo"), fg)
        rows.append({
            "pair": pair, "class": cls, "image": name, "width": size[1], "height": size[0],
            "m00": repr(float(M[0, 0])), "m01": repr(float(M[0, 1])), "m10": repr(float(M[1, 0])), "m11": repr(float(M[1, 1])),
            "tx": repr(float(t[0])), "ty": repr(float(t[1])),
            "cv_epe_box": f"{epe(fb, gt):.6f}", "cv_epe_gauss": f"{epe(fg, gt):.6f}",
            "gauss_field": int(pair in GAUSS_FIELDS),
        })
        print(f"{pair:24s} EPE box {epe(fb, gt):.4f}  gauss {epe(fg, gt):.4f}  max|gt| {np.abs(gt).max():.2f}")
    with open(os.path.join(OUT, "reference.csv"), "w", newline="") as f:
        wr = csv.DictWriter(f, fieldnames=list(rows[0].keys()))
        wr.writeheader()
        wr.writerows(rows)
    print(f"OpenCV {cv2.__version__}; wrote {len(rows)} pairs to {os.path.normpath(OUT)}", file=sys.stderr)


if __name__ == "__main__":
    main()
