#!/usr/bin/env python3
"""Learning curves of the learned methods' long training runs (issue 19, section 4).

    python3 results/models/curves.py

Reads `results/models/runs/<network>/log.jsonl` (written by `simrun train`, one line per epoch; a warm
start's first line holds its starting weights' metrics) for `ours`, `pix2pix`, `pix2pix-flow` and
`cyclegan-ngf16` (CycleGAN retrained at ngf 16, issue 34), whichever exist, and writes beside this script
- `curves-rmse.svg` and `curves-delta1.svg`: validation RMSE (m) and delta1 against epoch;
- `curves.md`: the same numbers as a table, and where each run stands.

Standard library only; the output depends on the logs alone, so it is the same on every machine.
"""

import json
import os
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, "..", "..", "scenarios"))
from chart import line_chart  # noqa: E402

NETWORKS = ["ours", "pix2pix", "pix2pix-flow", "cyclegan-ngf16"]
COLOURS = {"ours": "#000", "pix2pix": "#d95f02", "pix2pix-flow": "#7570b3", "cyclegan-ngf16": "#1b9e77"}


def read_log(path):
    rows = []
    with open(path) as f:
        for i, line in enumerate(f):
            if not line.strip():
                continue
            try:
                v = json.loads(line)
            except json.JSONDecodeError as e:
                sys.exit(f"{path} line {i + 1}: not JSON ({e})")
            if v.get("val"):
                rows.append(v)
    return rows


def main():
    runs = {}
    for n in NETWORKS:
        p = os.path.join(HERE, "runs", n, "log.jsonl")
        if os.path.exists(p):
            runs[n] = read_log(p)
    if not runs:
        sys.exit(f"no runs/<network>/log.jsonl under {HERE}")
    last = max(r["epoch"] for rows in runs.values() for r in rows)
    xmax = max(24, last)
    xticks = [e for e in range(0, xmax + 1, 2)]
    # The RMSE axis reaches the largest validation RMSE (at least 16 m), in steps of 2 m (4 m past 20).
    top = max(16, max(r["val"]["rmse"] for rows in runs.values() for r in rows))
    step = 2 if top <= 20 else 4
    rmax = step * -(-int(top + 0.999) // step)
    for metric, label, ymax, yticks, name in (
        ("rmse", "Validation RMSE (m)", rmax, range(0, rmax + 1, step), "curves-rmse.svg"),
        ("delta1", "Validation delta1 x 100", 100, range(0, 101, 10), "curves-delta1.svg"),
    ):
        scale = 100 if metric == "delta1" else 1
        groups = [
            (n, [{"width": 1.5, "dash": "", "points": [(r["epoch"], scale * r["val"][metric]) for r in rows]}])
            for n, rows in runs.items()
        ]
        line_chart(
            os.path.join(HERE, name),
            f"{label} by epoch, 1000 validation samples",
            "epoch",
            xticks,
            xmax,
            ymax,
            groups,
            ylabel=label,
            yticks=yticks,
            colours=COLOURS,
        )
    md = [
        "# Learning curves",
        "",
        "Made by `python3 results/models/curves.py` from `runs/<network>/log.jsonl`. Validation: all 1000",
        "samples of the validation split. The first point of a warm-started run is its starting weights",
        "(`init`). Plots: `curves-rmse.svg`, `curves-delta1.svg`.",
        "",
        "![validation RMSE against epoch](curves-rmse.svg)",
        "![validation delta1 against epoch](curves-delta1.svg)",
        "",
        "| network | epochs | best RMSE (epoch) | last RMSE | last delta1 | hours trained in this run |",
        "|---|---:|---:|---:|---:|---:|",
    ]
    for n, rows in runs.items():
        best = min(rows, key=lambda r: r["val"]["rmse"])
        trained = sum(r.get("epoch_s", 0.0) for r in rows) / 3600
        md.append(
            f"| {n} | {rows[-1]['epoch']} | {best['val']['rmse']:.3f} ({best['epoch']}) | "
            f"{rows[-1]['val']['rmse']:.3f} | {rows[-1]['val']['delta1']:.3f} | {trained:.2f} |"
        )
    md += ["", "| epoch | " + " | ".join(f"{n} RMSE / delta1" for n in runs) + " |", "|---:|" + "---:|" * len(runs)]
    for e in range(0, last + 1):
        cells = []
        for n, rows in runs.items():
            r = next((r for r in rows if r["epoch"] == e), None)
            cells.append(f"{r['val']['rmse']:.3f} / {r['val']['delta1']:.3f}" + (" (init)" if "init" in r else "") if r else "")
        if any(cells):
            md.append(f"| {e} | " + " | ".join(cells) + " |")
    with open(os.path.join(HERE, "curves.md"), "w") as f:
        f.write("\n".join(md) + "\n")


if __name__ == "__main__":
    main()
