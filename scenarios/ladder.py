#!/usr/bin/env python3
"""The harness's resolving power: how much worse must depth be before the collision
rate shows it?

    python3 scenarios/ladder.py [--simrun target/release/simrun] [--suite paper] [--threads N]
                                [--report-only]

Flies each rung of a ladder of known-bad depth (crates/methods/src/ladder.rs) on all four maps of the
suite (the `paper` suite: 400 flights per map, the same flights for every rung) and writes
- `results/ladder/<rung-slug>.json`: simrun's result file of the rung (all four maps);
- `results/ladder.md` and `results/ladder.svg`: rates with 95 % Wilson intervals and timeouts, the
  one-sided paired McNemar exact test of each rung against `depth255-rel` per map and pooled over the
  four maps, the acceptance checks, and a plot of the rate against the noise level per map.

Resumable: a finished rung is kept, an interrupted one continues from its journal.

The acceptance criteria, fixed before any rung was flown:
- pooled over the maps, the rate does not fall as noise grows: each noise rung's pooled rate is at
  least the lower end of the previous rung's 95 % Wilson interval;
- the worst noise rung, `holes`, `constant` and `straight` each collide more than `depth255-rel`
  (one-sided McNemar p < 0.05) on every map where `depth255-rel` collides on less than 50 % of flights;
- the resolving power is the smallest noise level whose pooled one-sided p against `depth255-rel` is
  below 0.05.
"""

import argparse
import json
import math
import os
import subprocess
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from chart import line_chart  # noqa: E402
from power import p_one_sided  # noqa: E402  (McNemar exact, one-sided)

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
MAPS = ["blocks", "city", "coastline", "neighborhood"]
ORACLE = "depth255-rel"
NOISE = [0.25, 0.5, 1.0, 2.0]
RUNGS = [ORACLE] + [f"{ORACLE}:noise={s}" for s in NOISE] + [f"{ORACLE}:holes=0.5", "constant", "straight"]


def slug(m):
    return m.replace(":", "_").replace("=", "-").replace(",", "_")


OUT = "ladder"  # results/<OUT>/, results/<OUT>.md, results/<OUT>.svg; set from --name


def path_of(m):
    return os.path.join(ROOT, "results", OUT, f"{slug(m)}.json")


def complete(path, flights):
    try:
        with open(path) as f:
            r = json.load(f)
    except (OSError, ValueError):
        return False
    return sorted(x["map"] for x in r["runs"]) == MAPS and all(len(x["flights"]) == flights for x in r["runs"])


def wilson(k, n, z=1.959963984540054):
    if n == 0:
        return (0.0, 1.0)
    p, z2 = k / n, z * z
    d = 1 + z2 / n
    c = (p + z2 / (2 * n)) / d
    h = z * math.sqrt(p * (1 - p) / n + z2 / (4 * n * n)) / d
    return (max(0.0, c - h), min(1.0, c + h))


def fly(args, flights):
    os.makedirs(os.path.join(ROOT, "results", OUT), exist_ok=True)
    for m in RUNGS:
        out = path_of(m)
        if complete(out, flights):
            continue
        cmd = [args.simrun, "--suite", args.suite, "--map", "all", "--method", m, "--out", out, "-q"]
        if os.path.exists(out[: -len(".json")] + ".jsonl"):
            cmd.append("--resume")
        if args.threads:
            cmd += ["--threads", str(args.threads)]
        cmd += args.planner
        print(f"[{OUT}] {m}", flush=True)
        subprocess.run(cmd, check=True, cwd=ROOT, stdout=subprocess.DEVNULL)


def collided(run):
    return [f["outcome"] == "collision" for f in run["flights"]]


def discordant(a, b):
    """Flights (paired lists of collided flags) where only `a` collided, and where only `b` did."""
    return sum(1 for x, y in zip(a, b) if x and not y), sum(1 for x, y in zip(a, b) if y and not x)


def report(flights, planner):
    res = {}
    for m in RUNGS:
        if complete(path_of(m), flights):
            with open(path_of(m)) as f:
                r = json.load(f)
            res[m] = {x["map"]: x for x in r["runs"]}
    if ORACLE not in res:
        print("no complete oracle run yet")
        return
    base = {k: collided(res[ORACLE][k]) for k in MAPS}
    rows = []
    for m in RUNGS:
        if m not in res:
            continue
        row = {"method": m, "maps": {}, "pooled": {}}
        pb = pc = pk = pn = 0
        for k in MAPS:
            run = res[m][k]
            c = collided(run)
            b_, c_ = discordant(base[k], c)
            n, kk = len(c), sum(c)
            row["maps"][k] = {
                "rate": 100 * kk / n,
                "ci": [100 * v for v in wilson(kk, n)],
                "timeouts": run["summary"]["timeouts"],
                "only_oracle": b_,
                "only_rung": c_,
                "p_worse": p_one_sided(b_, c_),
            }
            pb, pc, pk, pn = pb + b_, pc + c_, pk + kk, pn + n
        row["pooled"] = {
            "rate": 100 * pk / pn,
            "ci": [100 * v for v in wilson(pk, pn)],
            "only_oracle": pb,
            "only_rung": pc,
            "p_worse": p_one_sided(pb, pc),
        }
        rows.append(row)
    by = {r["method"]: r for r in rows}
    command = "python3 scenarios/ladder.py" + (f" --name {OUT}" if OUT != "ladder" else "")
    if planner:
        command += f" --planner '{' '.join(planner)}'"
    rule = f"`{' '.join(planner)}`" if planner else "the paper's (max-sum)"

    lines = [
        "# Resolving power: the collision rate against known-bad depth",
        "",
        f"Written by `{command}` (see its header), planner {rule}. Each rung flies the same 400 flights per",
        "map of the `paper` suite. `depth255-rel` is the ideal camera through the learned methods' per-frame",
        "relative 0-255 normalisation; `noise=S` multiplies depth by `exp(S z)`, one standard normal `z` per",
        "16 x 16-pixel block and tick; `holes=0.5` sets every non-sky pixel of half of the blocks to far;",
        "`constant` is a uniform image, `straight` ignores the image. p: one-sided paired McNemar exact test",
        "that the rung collides more than `depth255-rel` (only-oracle / only-rung collisions in brackets).",
        "",
        "| rung | " + " | ".join(MAPS) + " | pooled (1600) |",
        "|---|" + "---|" * (len(MAPS) + 1),
    ]
    for r in rows:
        cells = []
        for k in MAPS + ["pooled"]:
            x = r["maps"][k] if k in r["maps"] else r["pooled"]
            t = f", {x['timeouts']} t/o" if "timeouts" in x else ""
            p = "" if r["method"] == ORACLE else f"<br>p {x['p_worse']:.2g} ({x['only_oracle']}/{x['only_rung']})"
            cells.append(f"{x['rate']:.2f} [{x['ci'][0]:.1f}, {x['ci'][1]:.1f}]{t}{p}")
        lines.append(f"| `{r['method']}` | " + " | ".join(cells) + " |")

    # Acceptance, as fixed in the header.
    lines += ["", "## Acceptance", ""]
    chain = [ORACLE] + [f"{ORACLE}:noise={s}" for s in NOISE]
    if all(m in by for m in chain):
        falls = [
            (a, b)
            for a, b in zip(chain, chain[1:])
            if by[b]["pooled"]["rate"] < by[a]["pooled"]["ci"][0]
        ]
        lines.append(
            "- Pooled rate does not fall as noise grows (each rung at least the previous rung's lower 95 % bound): "
            + ("**holds**." if not falls else "**fails** at " + ", ".join(f"`{a}` -> `{b}`" for a, b in falls) + ".")
        )
    worst = [f"{ORACLE}:noise={NOISE[-1]}", f"{ORACLE}:holes=0.5", "constant", "straight"]
    for m in worst:
        if m not in by:
            continue
        fails = [
            k
            for k in MAPS
            if by[ORACLE]["maps"][k]["rate"] < 50 and by[m]["maps"][k]["p_worse"] >= 0.05
        ]
        lines.append(
            f"- `{m}` collides more than `{ORACLE}` (p < 0.05) on every map where the oracle is under 50 %: "
            + ("**holds**." if not fails else "**fails** on " + ", ".join(fails) + ".")
        )
    power = next((s for s in NOISE if f"{ORACLE}:noise={s}" in by and by[f"{ORACLE}:noise={s}"]["pooled"]["p_worse"] < 0.05), None)
    lines.append(
        "- Resolving power (smallest noise level with pooled p < 0.05 against the oracle): "
        + (
            f"**noise = {power}**."
            if power is not None
            else "**none**: no noise rung flown differs from the oracle at p < 0.05."
        )
    )
    lines += ["", f"![rate against noise]({OUT}.svg)", ""]
    with open(os.path.join(ROOT, "results", f"{OUT}.md"), "w") as f:
        f.write("\n".join(lines))
    svg(by, os.path.join(ROOT, "results", f"{OUT}.svg"))
    print("\n".join(lines))


def svg(by, path):
    chain = [(0.0, ORACLE)] + [(s, f"{ORACLE}:noise={s}") for s in NOISE]
    chain = [(s, m) for s, m in chain if m in by]
    if not chain:
        return
    xs = [s for s, _ in chain]
    ymax = max(max(v["rate"] for v in by[m]["maps"].values()) for _, m in chain)
    ymax = max(10.0, math.ceil(ymax / 10) * 10)
    groups = []
    for k in MAPS + ["pooled"]:
        pts = []
        for s, m in chain:
            x = by[m]["maps"][k] if k in by[m]["maps"] else by[m]["pooled"]
            pts.append((s, x["rate"], x["ci"][0], x["ci"][1]))
        groups.append((k, [{"width": 2.5 if k == "pooled" else 1.5, "dash": "", "points": pts}]))
    line_chart(
        path,
        "Collision rate against log-normal depth noise (paper suite)",
        "noise S (depth times exp(S z))",
        xs,
        max(xs) or 1.0,
        ymax,
        groups,
    )


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--simrun", default=os.path.join(ROOT, "target", "release", "simrun"))
    ap.add_argument("--suite", default="paper")
    ap.add_argument("--flights", type=int, default=400, help="flights per map of the suite")
    ap.add_argument("--threads", type=int)
    ap.add_argument("--report-only", action="store_true")
    ap.add_argument("--name", default="ladder", help="results/NAME/ and results/NAME.md")
    ap.add_argument(
        "--planner",
        default="",
        help="extra simrun planner flags, e.g. '--planner perez --threat-distance 10'",
    )
    args = ap.parse_args()
    global OUT
    OUT = args.name
    args.planner = args.planner.split()
    if not args.report_only:
        fly(args, args.flights)
    report(args.flights, args.planner)


if __name__ == "__main__":
    sys.exit(main())
