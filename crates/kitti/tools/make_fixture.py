#!/usr/bin/env python3
"""Write the synthetic KITTI fixture of crates/kitti/tests/fixture: KITTI's exact raw on-disk layout
(date folder with calibration files, two drives with image_02 PNGs and velodyne .bin scans, one
annotated depth map) with known geometry, so the tests can check the projection and the metrics
against values computed by hand. Standard library only; deterministic (rerun it and the files are
the same bytes).

Geometry (see crates/kitti/tests/fixture.rs, which checks it):
- rectified camera 2: 64 x 32 pixels, P_rect_02 = [[32, 0, 33, 0], [0, 32, 17, 0], [0, 0, 1, 0]],
  R_rect_00 = I; velodyne to camera 0: R maps (forward, left, up) to (-left, -up, forward), T = 0.
  A scan point (X, Y, Z) lands at u = 33 - 32 Y / X, v = 17 - 32 Z / X with depth X, and the
  development kit's convention puts it at pixel column round(u) - 1, row round(v) - 1.
- drive 0001, frame 1: one point per pixel of the image on a wall 10 m ahead; a second, nearer
  point (5 m) on pixel (40, 20) (the nearer one is kept); a point behind the scanner and one far to
  the side (both dropped).
- drive 0002, frame 1: a wall 20 m ahead, except rows 28 and below at 100 m (beyond the 80 m cap);
  and its annotated depth map (16-bit PNG, metres * 256) with 20 m everywhere but a hole (0) at
  columns 0-9.
- frames 0 and 1 of both drives have images (a gradient shifted by one pixel between frames, so
  optical flow sees motion); split.txt lists frame 1 of both drives.
"""

import os
import struct
import sys
import zlib

W, H = 64, 32
F, CX, CY = 32.0, 33.0, 17.0


def png(path, width, height, rows, color_type, bit_depth):
    """rows: list of bytes, one per image row (without the filter byte)."""
    raw = b"".join(b"\x00" + r for r in rows)

    def chunk(kind, data):
        c = struct.pack(">I", len(data)) + kind + data
        return c + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)

    ihdr = struct.pack(">IIBBBBB", width, height, bit_depth, color_type, 0, 0, 0)
    data = b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + chunk(b"IDAT", zlib.compress(raw, 9))
    data += chunk(b"IEND", b"")
    os.makedirs(os.path.dirname(path), exist_ok=True)
    with open(path, "wb") as f:
        f.write(data)


def image(path, shift):
    rows = []
    for y in range(H):
        r = bytearray()
        for x in range(W):
            xs = x + shift
            r += bytes([(xs * 4) % 256, (y * 8) % 256, ((xs // 8 + y // 8) % 2) * 200 + 30])
        rows.append(bytes(r))
    png(path, W, H, rows, 2, 8)


def point_at(col, row, depth):
    """The scan point that lands on pixel (col, row) at `depth` metres."""
    u, v = col + 1.0, row + 1.0
    return (depth, -(u - CX) * depth / F, -(v - CY) * depth / F, 0.5)


def scan(path, points):
    os.makedirs(os.path.dirname(path), exist_ok=True)
    with open(path, "wb") as f:
        for p in points:
            f.write(struct.pack("<4f", *p))


def main(out):
    date = os.path.join(out, "2011_09_26")
    os.makedirs(date, exist_ok=True)
    with open(os.path.join(date, "calib_cam_to_cam.txt"), "w") as f:
        f.write("calib_time: 09-Jan-2012 13:57:47\n")
        f.write("corner_dist: 9.950000e-02\n")
        f.write("S_rect_00: %e %e\n" % (W, H))
        f.write("R_rect_00: 1 0 0 0 1 0 0 0 1\n")
        f.write("P_rect_00: %e 0 %e 0 0 %e %e 0 0 0 1 0\n" % (F, CX, F, CY))
        f.write("S_rect_02: %e %e\n" % (W, H))
        f.write("P_rect_02: %e 0 %e 0 0 %e %e 0 0 0 1 0\n" % (F, CX, F, CY))
    with open(os.path.join(date, "calib_velo_to_cam.txt"), "w") as f:
        f.write("calib_time: 15-Mar-2012 11:37:16\n")
        f.write("R: 0 -1 0 0 0 -1 1 0 0\n")
        f.write("T: 0 0 0\n")
        f.write("delta_f: 0 0\ndelta_c: 0 0\n")
    for drive in ("0001", "0002"):
        d = os.path.join(date, "2011_09_26_drive_%s_sync" % drive)
        for frame in (0, 1):
            image(os.path.join(d, "image_02", "data", "%010d.png" % frame), frame)
        if drive == "0001":
            pts = [point_at(c, r, 10.0) for r in range(H) for c in range(W)]
            pts.append(point_at(40, 20, 5.0))
            pts.append((-5.0, 0.0, 0.0, 0.5))
            pts.append((10.0, -100.0, 0.0, 0.5))
        else:
            pts = [point_at(c, r, 20.0 if r < 28 else 100.0) for r in range(H) for c in range(W)]
            rows = []
            for r in range(H):
                rows.append(b"".join(struct.pack(">H", 0 if c < 10 else 20 * 256) for c in range(W)))
            png(os.path.join(d, "proj_depth", "groundtruth", "image_02", "0000000001.png"),
                W, H, rows, 0, 16)
        scan(os.path.join(d, "velodyne_points", "data", "0000000001.bin"), pts)
    with open(os.path.join(out, "split.txt"), "w") as f:
        f.write("# the fixture's two test frames\n")
        f.write("2011_09_26/2011_09_26_drive_0001_sync 0000000001 l\n")
        f.write("2011_09_26/2011_09_26_drive_0002_sync 0000000001 l\n")


if __name__ == "__main__":
    here = os.path.dirname(os.path.abspath(__file__))
    main(sys.argv[1] if len(sys.argv) > 1 else os.path.join(here, "..", "tests", "fixture"))
