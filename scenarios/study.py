#!/usr/bin/env python3
"""The calibration study: which setting of the paper's unstated choices brings the
depth-camera rows of Table 6 closest to the paper's, with the learned methods taking no part.

    python3 scenarios/study.py [--simrun target/release/simrun] [--threads N] [--report-only]

For every configuration of the grid below it flies the `ci` suite (150 flights per map, seed 7) with
`depth255`, `depth10` (no return beyond 10 m) and `depth10-clamp`, and writes
- `results/study/runs/<config>/{suite.toml,<method>.json}`: the suite flown and simrun's result files;
- `results/study/<config>_<out_of_range>.json`: one file per scored configuration (the flown
  configuration with the 10 m camera's out-of-range behaviour: `zero` scores `depth10`, `clamp` scores
  `depth10-clamp`; both are flown, so this dimension costs no flights);
- `results/study.md` and `results/study.svg`: the table sorted by distance, and its plot.

Resumable: a finished result file is kept, and an interrupted one continues from its journal
(`simrun --resume`).

The criterion, fixed before any configuration was flown (do not change it after seeing numbers): over
the 8 cells of the paper's `depth255` and 10 m rows, the mean absolute difference of the collision rate
in percentage points. The smallest distance wins; ties go to the earlier configuration in grid order.
The shape facts are reported, not used for the choice:
- the 10 m camera collides more than the 255 m one on every map (one-sided McNemar exact p < 0.05);
- City is the hardest map and Coastline the easiest, for `depth255` (the paper's 10 m row has neither:
  Neighborhood is its hardest map, Blocks its easiest).
"""

import argparse
import itertools
import json
import math
import os
import subprocess
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from power import p_one_sided  # noqa: E402  (McNemar exact, one-sided)

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
MAPS = ["blocks", "city", "coastline", "neighborhood"]
PAPER = {  # Table 6 of the paper, collision rate %.
    "depth255": [7.00, 26.00, 0.25, 7.00],
    "depth10": [58.75, 73.50, 70.50, 82.00],
}
METHODS = ["depth255", "depth10", "depth10-clamp"]
TEN = {"zero": "depth10", "clamp": "depth10-clamp"}

# The grid, fixed in advance. Every dimension is a suite key (README, "The experiment's settings").
ALTITUDE_MODES = ["hold", "ceiling", "free"]
CANOPY = [True, False]
# `world`: each world file's own range (Blocks 2-6 m, City 3-10, Coastline 3-8, Neighborhood 3-8);
# `low`: 2-4 m on every map, under most roofs and crowns.
ALTITUDES = {"world": None, "low": [2.0, 4.0]}

CI_SUITE = """name = "{name}"
seed = 7
flights = 150
maps = ["blocks", "city", "coastline", "neighborhood"]
distance = [40.0, 150.0]
cruise_speed = 5.0
timeout_factor = 3.0
reach_radius = 2.0
start_clearance = 3.0
altitude_mode = "{mode}"
canopy = {canopy}
"""


def grid():
    for mode, canopy, alt in itertools.product(ALTITUDE_MODES, CANOPY, ALTITUDES):
        slug = f"{mode}_canopy-{'on' if canopy else 'off'}_alt-{alt}"
        yield slug, {"altitude_mode": mode, "canopy": canopy, "altitude": ALTITUDES[alt]}


def suite_text(slug, cfg):
    text = CI_SUITE.format(
        name=f"study-{slug}", mode=cfg["altitude_mode"], canopy=str(cfg["canopy"]).lower()
    )
    if cfg["altitude"]:
        text += f"altitude = [{cfg['altitude'][0]}, {cfg['altitude'][1]}]\n"
    return text


def complete(path):
    try:
        with open(path) as f:
            r = json.load(f)
    except (OSError, ValueError):
        return False
    return sorted(x["map"] for x in r["runs"]) == MAPS and all(
        len(x["flights"]) == 150 for x in r["runs"]
    )


def fly(args, slug, cfg):
    d = os.path.join(ROOT, "results", "study", "runs", slug)
    os.makedirs(d, exist_ok=True)
    suite = os.path.join(d, "suite.toml")
    with open(suite, "w") as f:
        f.write(suite_text(slug, cfg))
    for m in METHODS:
        out = os.path.join(d, f"{m}.json")
        if complete(out):
            continue
        cmd = [args.simrun, "--suite", suite, "--map", "all", "--method", m, "--out", out, "-q"]
        if os.path.exists(out[: -len(".json")] + ".jsonl"):
            cmd.append("--resume")
        if args.threads:
            cmd += ["--threads", str(args.threads)]
        print(f"[study] {slug} {m}", flush=True)
        subprocess.run(cmd, check=True, cwd=ROOT, stdout=subprocess.DEVNULL)


def load(slug, m):
    with open(os.path.join(ROOT, "results", "study", "runs", slug, f"{m}.json")) as f:
        r = json.load(f)
    return {x["map"]: x for x in r["runs"]}, r


def score(slug, cfg, oor):
    runs = {m: load(slug, m)[0] for m in ("depth255", TEN[oor])}
    rates, cis, timeouts = {}, {}, {}
    for m, by_map in runs.items():
        rates[m] = [100.0 * by_map[k]["summary"]["collision_rate"] for k in MAPS]
        cis[m] = [[100.0 * v for v in by_map[k]["summary"]["collision_rate_ci95"]] for k in MAPS]
        timeouts[m] = [by_map[k]["summary"]["timeouts"] for k in MAPS]
    ten = TEN[oor]
    cells = [abs(a - b) for a, b in zip(rates["depth255"], PAPER["depth255"])]
    cells += [abs(a - b) for a, b in zip(rates[ten], PAPER["depth10"])]
    distance = sum(cells) / len(cells)
    worse = []
    for k in MAPS:
        a = runs["depth255"][k]["flights"]
        t = runs[ten][k]["flights"]
        b = sum(1 for x, y in zip(a, t) if x["outcome"] == "collision" and y["outcome"] != "collision")
        c = sum(1 for x, y in zip(a, t) if x["outcome"] != "collision" and y["outcome"] == "collision")
        worse.append(p_one_sided(b, c))
    r255 = rates["depth255"]
    facts = {
        "ten_worse_on_every_map": all(p < 0.05 for p in worse),
        "city_hardest": r255[1] == max(r255) and r255.count(max(r255)) == 1,
        "coastline_easiest": r255[2] == min(r255) and r255.count(min(r255)) == 1,
    }
    # The other 10 m variant, flown too, for the record.
    other = "depth10-clamp" if ten == "depth10" else "depth10"
    other_runs = load(slug, other)[0]
    return {
        "config": f"{slug}_{oor}",
        "settings": dict(cfg, out_of_range=oor),
        "suite": "ci (150 flights per map, seed 7)",
        "rates": {"depth255": r255, "ten": rates[ten], other: [100.0 * other_runs[k]["summary"]["collision_rate"] for k in MAPS]},
        "ci95": {"depth255": cis["depth255"], "ten": cis[ten]},
        "timeouts": {"depth255": timeouts["depth255"], "ten": timeouts[ten]},
        "ten_method": ten,
        "p_ten_worse": worse,
        "distance_pp": distance,
        "facts": facts,
        "fingerprint": load(slug, "depth255")[1]["fingerprint"],
        "git_revision": load(slug, "depth255")[1]["git_revision"],
    }


def fmt(v):
    return "/".join(f"{x:.1f}" for x in v)


def svg(rows, path):
    w, bar, top = 760, 18, 40
    h = top + bar * len(rows) + 40
    mx = max(r["distance_pp"] for r in rows) * 1.1
    left = 330
    out = [
        f'<svg xmlns="http://www.w3.org/2000/svg" width="{w}" height="{h}" font-family="sans-serif" font-size="11">',
        f'<rect width="{w}" height="{h}" fill="white"/>',
        f'<text x="{w / 2}" y="18" text-anchor="middle" font-size="13">Calibration study: distance to the paper\'s depth-camera rows (pp, smaller is closer)</text>',
    ]
    for i, r in enumerate(rows):
        y = top + i * bar
        bw = (w - left - 40) * r["distance_pp"] / mx
        colour = "#2b6cb0" if i == 0 else "#90a4c0"
        out.append(f'<text x="{left - 6}" y="{y + 12}" text-anchor="end">{r["config"]}</text>')
        out.append(f'<rect x="{left}" y="{y + 2}" width="{bw:.1f}" height="{bar - 5}" fill="{colour}"/>')
        out.append(f'<text x="{left + bw + 4:.1f}" y="{y + 12}">{r["distance_pp"]:.2f}</text>')
    out.append("</svg>")
    with open(path, "w") as f:
        f.write("\n".join(out) + "\n")


def report():
    rows = []
    for slug, cfg in grid():
        if not all(complete(os.path.join(ROOT, "results", "study", "runs", slug, f"{m}.json")) for m in METHODS):
            continue
        for oor in TEN:
            r = score(slug, cfg, oor)
            with open(os.path.join(ROOT, "results", "study", f"{r['config']}.json"), "w") as f:
                json.dump(r, f, indent=1)
                f.write("\n")
            rows.append(r)
    order = {f"{s}_{o}": i for i, (s, o) in enumerate((s, o) for s, _ in grid() for o in TEN)}
    rows.sort(key=lambda r: (r["distance_pp"], order[r["config"]]))
    total = 2 * len(list(grid()))
    lines = [
        "# Calibration study: the paper's unstated choices, on the depth cameras only",
        "",
        "Written by `python3 scenarios/study.py` (see its header and the README, \"The experiment's settings\").",
        "Each configuration flies the `ci` suite (150 flights per map, seed 7) with `depth255`, `depth10` (no return",
        "beyond 10 m) and `depth10-clamp`; `out_of_range` says which 10 m camera is scored as the paper's 10 m row.",
        "**Distance** (the criterion, fixed before any configuration was flown): the mean absolute difference, in",
        "percentage points, over the 8 cells of the paper's `depth255` and 10 m rows. Rates are B/C/Co/N, in %.",
        "Facts: *10m worse*: the 10 m camera collides more than `depth255` on every map (one-sided McNemar p < 0.05);",
        "*City hardest*, *Coastline easiest*: for `depth255`. The learned methods take no part.",
        "",
        f"{len(rows)} of {total} configurations scored.",
        "",
        "| # | configuration | distance pp | depth255 | 10 m | other 10 m | 10m worse | City hardest | Coastline easiest |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    yes = lambda b: "yes" if b else "no"
    for i, r in enumerate(rows, 1):
        other = [k for k in r["rates"] if k not in ("depth255", "ten")][0]
        lines.append(
            f"| {i} | `{r['config']}` | {r['distance_pp']:.2f} | {fmt(r['rates']['depth255'])} | "
            f"{fmt(r['rates']['ten'])} ({r['ten_method']}) | {fmt(r['rates'][other])} ({other}) | "
            f"{yes(r['facts']['ten_worse_on_every_map'])} | {yes(r['facts']['city_hardest'])} | "
            f"{yes(r['facts']['coastline_easiest'])} |"
        )
    lines += [
        f"| | *paper (AirSim, 400 flights)* | | *{fmt(PAPER['depth255'])}* | *{fmt(PAPER['depth10'])}* | | | | |",
        "",
        "![distance of each configuration](study.svg)",
        "",
    ]
    with open(os.path.join(ROOT, "results", "study.md"), "w") as f:
        f.write("\n".join(lines))
    if rows:
        svg(rows, os.path.join(ROOT, "results", "study.svg"))
        print(f"closest: {rows[0]['config']} ({rows[0]['distance_pp']:.2f} pp)")


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--simrun", default=os.path.join(ROOT, "target", "release", "simrun"))
    ap.add_argument("--threads", type=int)
    ap.add_argument("--report-only", action="store_true")
    args = ap.parse_args()
    if not args.report_only:
        for slug, cfg in grid():
            fly(args, slug, cfg)
    report()


if __name__ == "__main__":
    sys.exit(main())
