#!/usr/bin/env python3
"""Latency as the paper means it: the collision rate against the time between a frame and its command.

    python3 scenarios/latency.py [--simrun target/release/simrun] [--threads N] [--with-rel]
                                 [--report-only]

Flies `depth255` (and with `--with-rel` its relative twin `depth255-rel`, which under max-sum has
`depth255`'s outcome on all 1600 flights of the paper suite) on all four maps of the `ci` suite (150 flights per map, the same
flights at every latency) with `--latency-ms` 0, 25, 50, 100, 200 and 400, and writes
- `results/latency/<method>_<L>ms.json`: simrun's result file of each point (all four maps);
- `results/latency.md` and `results/latency.svg`: rates with 95 % Wilson intervals and timeouts, the
  one-sided paired McNemar exact test of each latency against 0 ms (per map and pooled), a plot of
  the rate against latency, and what latency alone would explain of Table 6.

Resumable: a finished point is kept, an interrupted one continues from its journal.

How much of Table 6's gaps latency alone explains, fixed before any point was flown: for each
learned method m with modelled latency L_m (its registry latency), the latency-only effect E_m is
`depth255`'s pooled rate at L_m, linearly interpolated between the sweep's neighbouring points,
minus its pooled rate at 0 ms; the gap G_m is m's pooled Table 6 rate (paper suite, 1600 flights)
minus `depth255`'s. E_m is reported beside G_m. (The sweep flies the `ci` suite and Table 6 the
`paper` suite, so E_m is an estimate of the effect, not a paired difference.)
"""

import argparse
import json
import os
import subprocess
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from chart import line_chart  # noqa: E402
from ladder import collided, complete, discordant, wilson  # noqa: E402
from power import p_one_sided  # noqa: E402

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
MAPS = ["blocks", "city", "coastline", "neighborhood"]
METHODS = ["depth255"]
LATENCIES = [0, 25, 50, 100, 200, 400]
FLIGHTS = 150
# The learned methods' modelled latencies (ms; crates/methods/src/registry.rs) and Table 6's files.
LEARNED = {"pix2pix": 8, "pix2pix-flow": 10, "ours": 12, "cyclegan": 20}


def path_of(m, lat):
    return os.path.join(ROOT, "results", "latency", f"{m}_{lat}ms.json")


def fly(args):
    os.makedirs(os.path.join(ROOT, "results", "latency"), exist_ok=True)
    for m in METHODS:
        for lat in LATENCIES:
            out = path_of(m, lat)
            if complete(out, FLIGHTS):
                continue
            cmd = [args.simrun, "--suite", "ci", "--map", "all", "--method", m,
                   "--latency-ms", str(lat), "--out", out, "-q"]
            if os.path.exists(out[: -len(".json")] + ".jsonl"):
                cmd.append("--resume")
            if args.threads:
                cmd += ["--threads", str(args.threads)]
            print(f"[latency] {m} {lat} ms", flush=True)
            subprocess.run(cmd, check=True, cwd=ROOT, stdout=subprocess.DEVNULL)


def load(path):
    with open(path) as f:
        return {x["map"]: x for x in json.load(f)["runs"]}


def pooled_table6(method):
    """Pooled Table 6 rate (%) of a method over the four maps, or None if a cell is missing."""
    k = n = 0
    for m in MAPS:
        name = "depth255.json" if method == "depth255" else f"{method}_{m}.json"
        p = os.path.join(ROOT, "results", "table6", name)
        if not os.path.exists(p):
            return None
        run = load(p)[m]
        k += run["summary"]["collisions"]
        n += run["summary"]["flights"]
    return 100 * k / n


def report():
    res = {}
    for m in METHODS:
        for lat in LATENCIES:
            if complete(path_of(m, lat), FLIGHTS):
                res[(m, lat)] = load(path_of(m, lat))
    lines = [
        "# Latency: the collision rate against the time from frame to command",
        "",
        "Written by `python3 scenarios/latency.py` (see its header). Each point flies the same 150",
        "flights per map of the `ci` suite with `--latency-ms L`; the command computed from a frame takes",
        "effect L ms of simulated time after it. p: one-sided paired McNemar exact test that the point",
        "collides more than the same method at 0 ms (only-0-ms / only-this-point collisions in brackets).",
        "",
        "| method | latency | " + " | ".join(MAPS) + " | pooled (600) |",
        "|---|---|" + "---|" * (len(MAPS) + 1),
    ]
    pooled = {}
    for m in METHODS:
        if (m, 0) not in res:
            continue
        base = {k: collided(res[(m, 0)][k]) for k in MAPS}
        for lat in LATENCIES:
            if (m, lat) not in res:
                continue
            cells = []
            pb = pc = pk = pn = 0
            for k in MAPS:
                run = res[(m, lat)][k]
                c = collided(run)
                b_, c_ = discordant(base[k], c)
                n, kk = len(c), sum(c)
                lo, hi = wilson(kk, n)
                p = "" if lat == 0 else f"<br>p {p_one_sided(b_, c_):.2g} ({b_}/{c_})"
                cells.append(f"{100 * kk / n:.2f} [{100 * lo:.1f}, {100 * hi:.1f}], {run['summary']['timeouts']} t/o{p}")
                pb, pc, pk, pn = pb + b_, pc + c_, pk + kk, pn + n
            lo, hi = wilson(pk, pn)
            p = "" if lat == 0 else f"<br>p {p_one_sided(pb, pc):.2g} ({pb}/{pc})"
            cells.append(f"{100 * pk / pn:.2f} [{100 * lo:.1f}, {100 * hi:.1f}]{p}")
            pooled[(m, lat)] = (100 * pk / pn, 100 * lo, 100 * hi)
            lines.append(f"| `{m}` | {lat} ms | " + " | ".join(cells) + " |")

    lines += ["", "## What latency alone would explain of Table 6", ""]
    have = [lat for lat in LATENCIES if ("depth255", lat) in pooled]
    t6_cam = pooled_table6("depth255")
    if 0 in have and 25 in have and t6_cam is not None:
        lines += [
            "| method | modelled latency | latency-only effect E (pp, `depth255` on `ci`) | Table 6 gap G to `depth255` (pp, pooled over 1600) |",
            "|---|---|---|---|",
        ]
        r0, r25 = pooled[("depth255", 0)][0], pooled[("depth255", 25)][0]
        for m, lat in LEARNED.items():
            e = (r25 - r0) * lat / 25
            g = pooled_table6(m)
            gs = "not flown" if g is None else f"{g - t6_cam:+.2f}"
            lines.append(f"| `{m}` | {lat} ms | {e:+.2f} | {gs} |")
    else:
        lines.append("Not yet: the 0 and 25 ms points of `depth255` and Table 6 are needed.")
    lines += ["", "![rate against latency](latency.svg)", ""]
    with open(os.path.join(ROOT, "results", "latency.md"), "w") as f:
        f.write("\n".join(lines))
    svg(res, pooled, os.path.join(ROOT, "results", "latency.svg"))
    print("\n".join(lines))


def svg(res, pooled, path):
    if not any(("depth255", lat) in res for lat in LATENCIES):
        return
    ymax = 10.0
    for (m, lat), runs in res.items():
        for k in MAPS:
            s = runs[k]["summary"]
            ymax = max(ymax, 100 * s["collisions"] / s["flights"])
    ymax = (int(ymax / 10) + 1) * 10
    groups = []
    for k in MAPS + ["pooled"]:
        lines = []
        for m, dash in (("depth255", ""), ("depth255-rel", ' stroke-dasharray="4 3"')):
            pts = []
            for lat in LATENCIES:
                if (m, lat) not in res:
                    continue
                if k == "pooled":
                    v = pooled[(m, lat)][0]
                else:
                    s = res[(m, lat)][k]["summary"]
                    v = 100 * s["collisions"] / s["flights"]
                pts.append((lat, v))
            lines.append({"width": 2.5 if k == "pooled" else 1.5, "dash": dash, "points": pts})
        groups.append((k, lines))
    line_chart(
        path,
        "Collision rate against latency (ci suite; solid depth255, dashed depth255-rel)",
        "latency (ms of simulated time)",
        LATENCIES,
        LATENCIES[-1],
        ymax,
        groups,
        right=170,
    )


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--simrun", default=os.path.join(ROOT, "target", "release", "simrun"))
    ap.add_argument("--threads", type=int)
    ap.add_argument("--report-only", action="store_true")
    ap.add_argument("--with-rel", action="store_true", help="also fly depth255-rel")
    args = ap.parse_args()
    if args.with_rel:
        METHODS.append("depth255-rel")
    if not args.report_only:
        fly(args)
    report()


if __name__ == "__main__":
    sys.exit(main())
