"""A line chart as SVG, shared by the scenario scripts (ladder.py, latency.py): one group of lines
per map (and the pooled rate), each group with its legend entry."""

COLOURS = {"blocks": "#d95f02", "city": "#7570b3", "coastline": "#1b9e77", "neighborhood": "#e7298a", "pooled": "#000"}


def line_chart(path, title, xlabel, xticks, xmax, ymax, groups, right=150, ylabel="collision rate %", yticks=None, colours=COLOURS):
    """Write the chart to `path`. `groups`: `(label, lines)` with each line a dict of `width`,
    `dash` (extra polyline attributes, or "") and `points`, `(x, rate)` or `(x, rate, lo, hi)` with
    rates in %: an interval is drawn as an error bar. A group is coloured by `colours[label]`.
    `yticks` (default: every 10 up to `ymax`) are the labelled grid lines."""
    w, h, l, t, b, r = 640, 380, 60, 40, 50, right
    X = lambda s: l + (w - l - r) * s / xmax
    Y = lambda v: h - b - (h - t - b) * v / ymax
    o = [
        f'<svg xmlns="http://www.w3.org/2000/svg" width="{w}" height="{h}" font-family="sans-serif" font-size="11">',
        f'<rect width="{w}" height="{h}" fill="white"/>',
        f'<text x="{(w - r + l) / 2}" y="20" text-anchor="middle" font-size="13">{title}</text>',
        f'<line x1="{l}" y1="{h - b}" x2="{w - r}" y2="{h - b}" stroke="#000"/>',
        f'<line x1="{l}" y1="{t}" x2="{l}" y2="{h - b}" stroke="#000"/>',
        f'<text x="{(w - r + l) / 2}" y="{h - 12}" text-anchor="middle">{xlabel}</text>',
        f'<text x="16" y="{(h - b + t) / 2}" transform="rotate(-90 16 {(h - b + t) / 2})" text-anchor="middle">{ylabel}</text>',
    ]
    for s in xticks:
        o.append(f'<text x="{X(s):.1f}" y="{h - b + 15}" text-anchor="middle">{s:g}</text>')
    for v in yticks if yticks is not None else range(0, int(ymax) + 1, 10):
        o.append(f'<text x="{l - 6}" y="{Y(v) + 4:.1f}" text-anchor="end">{v:g}</text>')
        o.append(f'<line x1="{l}" y1="{Y(v):.1f}" x2="{w - r}" y2="{Y(v):.1f}" stroke="#eee"/>')
    for i, (label, lines) in enumerate(groups):
        c = colours[label]
        for line in lines:
            pts = line["points"]
            if not pts:
                continue
            o.append(f'<polyline fill="none" stroke="{c}"{line["dash"]} stroke-width="{line["width"]}" points="' + " ".join(f"{X(p[0]):.1f},{Y(p[1]):.1f}" for p in pts) + '"/>')
            for p in pts:
                if len(p) == 4:
                    o.append(f'<line x1="{X(p[0]):.1f}" y1="{Y(p[2]):.1f}" x2="{X(p[0]):.1f}" y2="{Y(p[3]):.1f}" stroke="{c}" opacity="0.5"/>')
                o.append(f'<circle cx="{X(p[0]):.1f}" cy="{Y(p[1]):.1f}" r="2.5" fill="{c}"/>')
        o.append(f'<text x="{w - r + 10}" y="{t + 16 * i + 10}" fill="{c}">{label}</text>')
    o.append("</svg>")
    with open(path, "w") as f:
        f.write("\n".join(o) + "\n")
