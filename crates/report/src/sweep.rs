//! The report of a grid of runs (`simrun sweep GRID.toml`, `simrun_experiment::sweep`): per design
//! and method success, collision and timeout with 95 % Wilson intervals (maps pooled, and success
//! per map), McNemar's exact test of each method against the reference with its z, and the grid's
//! own sections: the selection rule's verdict (`[select]`), the calibration rule (`[closest]`), the
//! pre-registered claims (`[acceptance]`), the ladder's noise-equivalent sigmas and resolving power
//! (`[ladder]`), the smallest magnitude detected per error type (`[[detection]]`); and its plot.
//!
//! The grid, its running and its statistics are `simrun_experiment::sweep`'s ([`read`] gives the
//! per-design statistics this module writes out); this module only writes Markdown and the plot. It
//! must not fly.

use anyhow::{Context, Result};
use simrun_experiment::sweep::*;
use simrun_harness::{Summary, stats};
use std::path::{Path, PathBuf};

fn pct(x: f64) -> String {
    format!("{:.1}", 100.0 * x)
}

fn pct_ci(k: f64, ci: [f64; 2]) -> String {
    format!("{} [{}, {}]", pct(k), pct(ci[0]), pct(ci[1]))
}

/// The grid's report (Markdown) and the rows of its plot (pooled failure rate per design and
/// method).
pub fn report(grid: &Grid, grid_path: &Path) -> Result<(String, Vec<simrun_record::RateRow>)> {
    let designs = read(grid)?;
    let total = designs.len() * grid.methods.len();
    let done = designs
        .iter()
        .map(|d| d.cells.iter().flatten().count())
        .sum::<usize>();
    let mut md = format!("# {}\n\n", grid.name);
    if !grid.description.is_empty() {
        md += &format!("{}\n\n", grid.description);
    }
    let (noun, verb) = (grid.outcome.noun(), grid.outcome.verb());
    md += &format!(
        "Written by `simrun sweep {}` from the result files under `{}/` ({done} of {total} cells \
         finished); suite `{}`{}. Success: reached the goal; failure: a collision or a timeout. \
         Rates in %, with 95 % Wilson intervals. z and p: McNemar's exact test on {noun}s \
         against {} on the same flights, maps pooled (z > 0: {verb} more).\n\n",
        grid_path.display(),
        grid.out.display(),
        grid.suite,
        grid.flights
            .map_or(String::new(), |n| format!(", {n} flights per map")),
        against_words(grid),
    );
    let selection = grid.select.as_ref().map(|s| (s, select(grid, s, &designs)));
    if let Some((s, sel)) = &selection {
        let wins = match (&s.target, &s.tie) {
            (Some(t), Some(k)) => {
                format!("the largest z of `{t}` wins, ties broken by the z of `{k}`")
            }
            _ => format!(
                "the design that detects the most of {} wins (detected: McNemar's exact one-sided \
                 p that it fails more than `{}`, maps pooled, below {}), ties broken by the sum of \
                 their z",
                s.targets
                    .iter()
                    .map(|t| format!("`{}`", label_of(t)))
                    .collect::<Vec<_>>()
                    .join(", "),
                grid.reference,
                s.alpha.unwrap_or(DETECT_ALPHA),
            ),
        };
        md += &format!(
            "Selection rule (fixed in the grid file before any flight): a design is admissible when \
             `{}` succeeds on at least {} % of each map's flights and `{}` fails on at least {} % \
             of all flights; among admissible designs {wins}. With none admissible, the same among \
             designs where `{}` succeeds on at least {} % of each map's flights.\n\n",
            grid.reference,
            pct(s.min_success),
            s.floor,
            pct(s.min_floor_failure),
            grid.reference,
            pct(s.fallback_min_success),
        );
        match sel {
            None => md += "**Selection:** waits until every cell is finished.\n\n",
            Some(sel) => {
                let names = |v: &[usize]| {
                    v.iter()
                        .map(|&i| format!("`{}`", designs[i].design.label))
                        .collect::<Vec<_>>()
                        .join(", ")
                };
                md += &format!(
                    "**Admissible designs:** {}.\n\n",
                    if sel.admissible.is_empty() {
                        "none".into()
                    } else {
                        names(&sel.admissible)
                    }
                );
                md += &match (sel.chosen, sel.fallback) {
                    (Some(i), false) => {
                        format!("**Chosen:** `{}`.\n\n", designs[i].design.label)
                    }
                    (Some(i), true) => format!(
                        "**No design is admissible.** Chosen among those admissible at {} %: `{}`.\n\n",
                        pct(s.fallback_min_success),
                        designs[i].design.label
                    ),
                    (None, _) => "**No design is admissible, even at the fallback.**\n\n".into(),
                };
            }
        }
    }
    // The summary: one row per design, or, with a single design (no axes, no selection), one row
    // per method (a grid of many methods reads down, not across).
    let single = designs.len() == 1 && selection.is_none() && grid.reference_design.is_none();
    if single {
        md += &method_rows(grid, &designs[0]);
    } else {
        md += &design_rows(grid, &designs, &selection);
    }
    if let Some(l) = &grid.ladder {
        md += &ladder_section(grid, l, &designs, single);
    }
    if grid.ladder.is_some() || grid.acceptance.is_some() {
        md += &acceptance_section(grid, &designs);
    }
    if !grid.detection.is_empty() {
        md += &detection_section(grid, &designs);
    }
    if let Some(c) = &grid.closest {
        md += &closest_section(grid, c, &designs);
    }
    // The detail: one row per design and method.
    md += "\n## Every cell\n\nSuccess, collision and timeout, maps pooled, and success per map (in the suite's map order).\n\n";
    md += &format!(
        "| design | method | flights | success % | collision % | timeout % | success % per map | only ref. {verb} | only this {verb} | p (one-sided) |\n"
    );
    md += "|---|---|---|---|---|---|---|---|---|---|\n";
    let mut rows = vec![];
    for d in &designs {
        for (m, c) in grid.methods.iter().zip(&d.cells) {
            let Some(c) = c else {
                md += &format!(
                    "| {} | `{}` | not flown | | | | | | | |\n",
                    d.design.label,
                    label_of(m)
                );
                continue;
            };
            let p = &c.pooled;
            let one_sided = if grid.is_reference(&d.design, &c.label) {
                String::new()
            } else {
                format!(
                    "{:.2e}",
                    stats::mcnemar_exact_one_sided(c.only_ref, c.only_this)
                )
            };
            md += &format!(
                "| {} | `{}` | {} | {} | {} | {} | {} | {} | {} | {one_sided} |\n",
                d.design.label,
                c.label,
                p.flights,
                pct_ci(p.success_rate(), p.success_ci95()),
                pct_ci(p.collision_rate, p.collision_rate_ci95),
                pct_ci(p.timeout_rate(), p.timeout_ci95()),
                c.maps
                    .iter()
                    .map(|(_, s)| pct(s.success_rate()))
                    .collect::<Vec<_>>()
                    .join(" / "),
                c.only_ref,
                c.only_this
            );
            let ci = grid.outcome.ci95(p);
            rows.push(simrun_record::RateRow {
                map: d.design.label.clone(),
                method: label_of(m),
                rate: grid.outcome.rate(p),
                lo: ci[0],
                hi: ci[1],
            });
        }
    }
    if grid.per_map {
        md += &format!(
            "\n## Every cell on every map\n\nSuccess, collision and timeout in %, with 95 % Wilson \
             intervals; the flights only the reference ({}) and only this cell count as {noun}s on \
             the map, and the one-sided McNemar exact p that this cell {verb} more.\n\n",
            against_words(grid)
        );
        md += "| design | method | map | flights | success % | collision % | timeout % | only ref. / only this | p (one-sided) |\n";
        md += "|---|---|---|---|---|---|---|---|---|\n";
        for d in &designs {
            for c in d.cells.iter().flatten() {
                for ((map, s), (b, k)) in c.maps.iter().zip(&c.map_pairs) {
                    let test = if grid.is_reference(&d.design, &c.label) {
                        " | ".to_string()
                    } else {
                        format!("{b} / {k} | {:.2e}", stats::mcnemar_exact_one_sided(*b, *k))
                    };
                    md += &format!(
                        "| {} | `{}` | {} | {} | {} | {} | {} | {test} |\n",
                        d.design.label,
                        c.label,
                        map,
                        s.flights,
                        pct_ci(s.success_rate(), s.success_ci95()),
                        pct_ci(s.collision_rate, s.collision_rate_ci95),
                        pct_ci(s.timeout_rate(), s.timeout_ci95())
                    );
                }
            }
        }
    }
    md += &classes_section(&designs);
    if !rows.is_empty() {
        let stem = grid
            .report
            .file_stem()
            .map(|s| s.to_string_lossy().to_string())
            .unwrap_or_default();
        let title = match grid.outcome {
            Measure::Failure => "Failure rate",
            Measure::Collision => "Collision rate",
        };
        md += &format!("\n![{title} per design and method]({stem}.svg)\n");
    }
    Ok((md, rows))
}

/// What each finished cell's failures were, per map: the kinds of object collided with (as the
/// flights recorded them) and the timeouts; `-` where a map's flights all reached the goal.
fn classes_section(designs: &[DesignStats]) -> String {
    let Some(first) = designs.iter().flat_map(|d| d.cells.iter().flatten()).next() else {
        return String::new();
    };
    let maps: Vec<&str> = first.maps.iter().map(|(m, _)| m.as_str()).collect();
    let mut md = String::from(
        "\n## Failures by class\n\nEach finished cell's failures per map: collisions by the kind of \
         object hit, and timeouts.\n\n| design | method |",
    );
    for m in &maps {
        md += &format!(" {m} |");
    }
    md += "\n|---|---|";
    md += &"---|".repeat(maps.len());
    md += "\n";
    for d in designs {
        for c in d.cells.iter().flatten() {
            md += &format!("| {} | `{}` |", d.design.label, c.label);
            for (_, s) in &c.maps {
                let mut parts: Vec<String> = s
                    .collisions_by_kind
                    .iter()
                    .map(|(k, n)| format!("{k} {n}"))
                    .collect();
                let unnamed = s.collisions
                    - s.collisions_by_kind
                        .iter()
                        .map(|(_, n)| n)
                        .sum::<usize>()
                        .min(s.collisions);
                if unnamed > 0 {
                    parts.push(format!("other {unnamed}"));
                }
                if s.timeouts > 0 {
                    parts.push(format!("timeout {}", s.timeouts));
                }
                md += &format!(
                    " {} |",
                    if parts.is_empty() {
                        "-".into()
                    } else {
                        parts.join(", ")
                    }
                );
            }
            md += "\n";
        }
    }
    md
}

/// One scored configuration of a [`Closest`] rule.
struct Scored {
    label: String,
    distance: f64,
    /// Per row: the method and its rates per map (%).
    rows: Vec<(String, Vec<f64>)>,
    /// Every method but the first row's fails (collides) more than the reference on every map.
    worse_everywhere: bool,
    /// The first row's hardest and easiest map (`None`: a tie).
    hardest: Option<String>,
    easiest: Option<String>,
}

/// The calibration section: every configuration scored by its distance to the paper's rows, the
/// closest first.
fn closest_section(grid: &Grid, c: &Closest, designs: &[DesignStats]) -> String {
    let at = |name: &str| grid.methods.iter().position(|m| m == name);
    let (noun, verb) = (grid.outcome.noun(), grid.outcome.verb());
    let mut scored = vec![];
    let mut unscored = 0;
    for d in designs {
        // Every combination of one alternative per row, in row order (the last row fastest).
        let mut combos: Vec<Vec<usize>> = vec![vec![]];
        for r in &c.rows {
            combos = combos
                .into_iter()
                .flat_map(|v| {
                    (0..r.methods.len()).map(move |i| {
                        let mut w = v.clone();
                        w.push(i);
                        w
                    })
                })
                .collect();
        }
        for combo in combos {
            let cells: Option<Vec<&CellStats>> = c
                .rows
                .iter()
                .zip(&combo)
                .map(|(r, &i)| at(&r.methods[i]).and_then(|j| d.cells[j].as_ref()))
                .collect();
            let Some(cells) = cells else {
                unscored += 1;
                continue;
            };
            let mut label = d.design.label.clone();
            for (r, &i) in c.rows.iter().zip(&combo) {
                if r.methods.len() > 1 {
                    label += "_";
                    label += r.labels.get(i).unwrap_or(&r.methods[i]);
                }
            }
            let (mut sum, mut n) = (0.0, 0usize);
            let mut rows = vec![];
            for (r, cell) in c.rows.iter().zip(&cells) {
                let paper = paper_row(&r.paper).expect("checked at load");
                let mut rates = vec![];
                for (map, s) in &cell.maps {
                    let rate = 100.0 * grid.outcome.rate(s);
                    if let Some((_, p)) = paper.iter().find(|(m, _)| m == map) {
                        sum += (rate - p).abs();
                        n += 1;
                    }
                    rates.push(rate);
                }
                rows.push((cell.label.clone(), rates));
            }
            let worse_everywhere = cells.iter().skip(1).all(|cell| {
                cell.map_pairs
                    .iter()
                    .all(|(b, k)| stats::mcnemar_exact_one_sided(*b, *k) < DETECT_ALPHA)
            });
            let first = &cells[0].maps;
            let extreme = |pick: fn(f64, f64) -> bool| {
                let rate = |s: &Summary| grid.outcome.rate(s);
                let best = first
                    .iter()
                    .map(|(_, s)| rate(s))
                    .reduce(|a, b| if pick(b, a) { b } else { a })?;
                let at: Vec<&String> = first
                    .iter()
                    .filter(|(_, s)| rate(s) == best)
                    .map(|(m, _)| m)
                    .collect();
                (at.len() == 1).then(|| at[0].clone())
            };
            scored.push(Scored {
                label,
                distance: sum / n.max(1) as f64,
                rows,
                worse_everywhere,
                hardest: extreme(|a, b| a > b),
                easiest: extreme(|a, b| a < b),
            });
        }
    }
    // Stable: ties keep the grid's order.
    scored.sort_by(|a, b| a.distance.total_cmp(&b.distance));
    let mut md = format!(
        "\n## Closest to the paper\n\nThe calibration rule (fixed in the grid file before any flight): \
         every configuration (a design, with one method for each of the paper's rows) scored by its \
         **distance**, the mean absolute difference of the {noun} rate in percentage points over the \
         cells of the paper's Table 6 rows {}; the smallest wins, ties to the earlier configuration. \
         Rates per map in the suite's order, in %. Reported, not used: whether every row's method \
         but the first's {verb} more than `{}` on every map (one-sided McNemar exact p < {DETECT_ALPHA}), and \
         the first row's hardest and easiest map.\n\n{} of {} configurations scored.\n\n",
        c.rows
            .iter()
            .map(|r| format!("`{}` ({})", r.paper, r.methods.join(" or ")))
            .collect::<Vec<_>>()
            .join(", "),
        grid.reference,
        scored.len(),
        scored.len() + unscored,
    );
    if let Some(best) = scored.first() {
        md += &format!(
            "**Closest:** `{}` ({:.2} pp).\n\n",
            best.label, best.distance
        );
    }
    md += "| # | configuration | distance pp |";
    for r in &c.rows {
        md += &format!(" `{}` row |", r.paper);
    }
    md += &format!(" {verb} more on every map | hardest | easiest |\n|---|---|---|");
    md += &"---|".repeat(c.rows.len() + 3);
    md += "\n";
    let fmt = |v: &[f64]| {
        v.iter()
            .map(|x| format!("{x:.1}"))
            .collect::<Vec<_>>()
            .join("/")
    };
    for (i, s) in scored.iter().enumerate() {
        md += &format!("| {} | `{}` | {:.2} |", i + 1, s.label, s.distance);
        for (m, rates) in &s.rows {
            md += &format!(" {} ({m}) |", fmt(rates));
        }
        md += &format!(
            " {} | {} | {} |\n",
            if s.worse_everywhere { "yes" } else { "no" },
            s.hardest.as_deref().unwrap_or("tie"),
            s.easiest.as_deref().unwrap_or("tie")
        );
    }
    md += "| | *the paper (AirSim, 400 flights per map)* | |";
    for r in &c.rows {
        let paper: Vec<f64> = paper_row(&r.paper)
            .expect("checked at load")
            .into_iter()
            .map(|(_, p)| p)
            .collect();
        md += &format!(" *{}* |", fmt(&paper));
    }
    md += " | | |\n";
    md
}

/// What the cells are paired with, in words: "`m`", or "the same method in design `d`".
fn against_words(grid: &Grid) -> String {
    match &grid.reference_design {
        Some(d) => format!("the same method in design `{d}`"),
        None => format!("`{}`", grid.reference),
    }
}

/// The detection section: per error type of `[[detection]]` and design, the smallest magnitude
/// detected (a table of errors by designs), then every rung's rate and p.
fn detection_section(grid: &Grid, designs: &[DesignStats]) -> String {
    let (noun, verb) = (grid.outcome.noun(), grid.outcome.verb());
    fn cell_of<'a>(grid: &Grid, d: &'a DesignStats, m: &str) -> Option<&'a CellStats> {
        let i = grid.methods.iter().position(|x| x == m)?;
        d.cells[i].as_ref()
    }
    let cell = |d, m| cell_of(grid, d, m);
    let p = |c: &CellStats| stats::mcnemar_exact_one_sided(c.only_ref, c.only_this);
    let mut md = format!(
        "\n## Detection by error type\n\nThe smallest magnitude of each error type that {verb} more \
         than {} on the same flights, maps pooled (one-sided McNemar exact, p < {DETECT_ALPHA}); the \
         magnitudes are listed smallest first in the grid file, fixed before its flights. \
         \"larger not\" names a larger magnitude that is not detected.{}\n\n| error |",
        against_words(grid),
        if grid.detection.iter().any(|e| e.stop_at_first) {
            " Error types marked * fly no magnitude above the smallest detected (`stop_at_first`): \
             their larger magnitudes show as not flown."
        } else {
            ""
        }
    );
    for d in designs {
        md += &format!(" {} |", d.design.label);
    }
    md += "\n|---|";
    md += &"---|".repeat(designs.len());
    md += "\n";
    for e in &grid.detection {
        md += &format!("| {}{} |", e.error, if e.stop_at_first { " *" } else { "" });
        for d in designs {
            let cells: Vec<Option<&CellStats>> = e.methods.iter().map(|m| cell(d, m)).collect();
            let first = cells
                .iter()
                .position(|c| c.is_some_and(|c| p(c) < DETECT_ALPHA));
            let waiting = cells.iter().filter(|c| c.is_none()).count();
            md += &match first {
                // A smaller magnitude still to fly may yet be detected.
                Some(i) if cells[..i].iter().any(Option::is_none) => {
                    format!(" `{}` so far ({waiting} to fly) |", e.methods[i])
                }
                Some(i) => {
                    let larger: Vec<String> = cells[i + 1..]
                        .iter()
                        .zip(&e.methods[i + 1..])
                        .filter(|(c, _)| c.is_some_and(|c| p(c) >= DETECT_ALPHA))
                        .map(|(_, m)| format!("`{m}`"))
                        .collect();
                    let not = if larger.is_empty() {
                        String::new()
                    } else {
                        format!(" (larger not: {})", larger.join(", "))
                    };
                    format!(" **`{}`**{not} |", e.methods[i])
                }
                None if waiting == cells.len() => " waits |".into(),
                None if waiting > 0 => format!(" none so far ({waiting} to fly) |"),
                None => format!(" none of {} |", cells.len()),
            };
        }
        md += "\n";
    }
    md += &format!(
        "\nEvery rung: pooled {noun} % and its one-sided p against {}.\n\n| error | rung |",
        against_words(grid)
    );
    for d in designs {
        md += &format!(" {} |", d.design.label);
    }
    md += "\n|---|---|";
    md += &"---|".repeat(designs.len());
    md += "\n";
    for e in &grid.detection {
        for m in &e.methods {
            md += &format!("| {} | `{m}` |", e.error);
            for d in designs {
                md += &match cell(d, m) {
                    Some(c) => format!(
                        " {:.1} (p {:.2e}) |",
                        100.0 * grid.outcome.rate(&c.pooled),
                        p(c)
                    ),
                    None => " - |".into(),
                };
            }
            md += "\n";
        }
    }
    md
}

/// The acceptance section: per design, each claim of the grid's `[acceptance]` and its `[ladder]`,
/// and whether it holds.
fn acceptance_section(grid: &Grid, designs: &[DesignStats]) -> String {
    let (noun, verb) = (grid.outcome.noun(), grid.outcome.verb());
    let at = |name: &str| grid.methods.iter().position(|m| m == name);
    let verdict = |bad: Vec<String>, what: &str| {
        if bad.is_empty() {
            "**holds**.".to_string()
        } else {
            format!("**fails** {what} {}.", bad.join(", "))
        }
    };
    let mut md = format!(
        "\n## Acceptance\n\nClaims fixed in the grid file before its flights; tests one-sided \
         McNemar exact on {noun}s against {}, p < {DETECT_ALPHA}.\n",
        against_words(grid)
    );
    for d in designs {
        md += &format!("\n{}:\n\n", d.design.label);
        let cell = |m: &str| at(m).and_then(|i| d.cells[i].as_ref());
        let missing = |ms: &[&String]| ms.iter().any(|m| cell(m).is_none());
        if let Some(l) = &grid.ladder {
            let rungs: Vec<&String> = l.methods.iter().collect();
            if missing(&rungs) {
                md += "- The ladder's claims wait until every rung is flown.\n";
            } else {
                let c: Vec<&CellStats> = rungs.iter().map(|m| cell(m).expect("flown")).collect();
                let rate = |c: &CellStats| grid.outcome.rate(&c.pooled);
                let pairs = |f: &dyn Fn(&CellStats, &CellStats) -> bool| -> Vec<String> {
                    c.windows(2)
                        .filter(|w| !f(w[0], w[1]))
                        .map(|w| format!("`{}` -> `{}`", w[0].label, w[1].label))
                        .collect()
                };
                md += &format!(
                    "- The pooled {noun} rate never falls as sigma grows: {}\n",
                    verdict(pairs(&|a, b| rate(b) >= rate(a)), "at")
                );
                md += &format!(
                    "- Nor below the previous rung's lower 95 % bound: {}\n",
                    verdict(
                        pairs(&|a, b| rate(b) >= grid.outcome.ci95(&a.pooled)[0]),
                        "at"
                    )
                );
                let power = l.sigmas.iter().zip(&c).skip(1).find(|(_, c)| {
                    stats::mcnemar_exact_one_sided(c.only_ref, c.only_this) < DETECT_ALPHA
                });
                md += &format!(
                    "- Resolving power (the smallest sigma whose rung {verb} more, maps pooled): {}\n",
                    match power {
                        Some((s, c)) => format!(
                            "**sigma {s}** ({} / {}, p {:.2e}).",
                            c.only_ref,
                            c.only_this,
                            stats::mcnemar_exact_one_sided(c.only_ref, c.only_this)
                        ),
                        None => format!("**none**: no rung differs at p < {DETECT_ALPHA}."),
                    }
                );
            }
        }
        let Some(a) = &grid.acceptance else {
            continue;
        };
        for m in &a.worse_pooled {
            md += &match cell(m) {
                None => format!("- `{m}` {verb} more, maps pooled: waits for its cell.\n"),
                Some(c) => {
                    let p = stats::mcnemar_exact_one_sided(c.only_ref, c.only_this);
                    format!(
                        "- `{m}` {verb} more, maps pooled ({} / {}, p {p:.2e}): {}\n",
                        c.only_ref,
                        c.only_this,
                        if p < DETECT_ALPHA {
                            "**holds**."
                        } else {
                            "**fails**."
                        }
                    )
                }
            };
        }
        let reference = at(&grid.reference).and_then(|i| d.cells[i].as_ref());
        for m in &a.worse_on_every_map {
            let (Some(c), Some(r)) = (cell(m), reference) else {
                md += &format!("- `{m}` {verb} more on every map: waits for its cells.\n");
                continue;
            };
            let bad: Vec<String> = c
                .maps
                .iter()
                .zip(&c.map_pairs)
                .zip(&r.maps)
                .filter(|((_, (b, k)), (_, rs))| {
                    grid.outcome.rate(rs) < a.unless_reference_at_least
                        && stats::mcnemar_exact_one_sided(*b, *k) >= DETECT_ALPHA
                })
                .map(|(((map, _), _), _)| map.clone())
                .collect();
            let unless = if a.unless_reference_at_least < 1.0 {
                format!(
                    " where `{}`'s rate is under {} %",
                    grid.reference,
                    pct(a.unless_reference_at_least)
                )
            } else {
                String::new()
            };
            md += &format!(
                "- `{m}` {verb} more on every map{unless}: {}\n",
                verdict(bad, "on")
            );
        }
    }
    md
}

/// The summary of a grid of designs: one row per design, a column per method's rate and per
/// method's z against the reference; then one such table per `also_against` method.
fn design_rows(
    grid: &Grid,
    designs: &[DesignStats],
    selection: &Option<(&Select, Option<Selection>)>,
) -> String {
    let (noun, verb) = (grid.outcome.noun(), grid.outcome.verb());
    let mut md = String::new();
    let short = |m: &str| format!("`{}`", label_of(m));
    md += "| design | ";
    md += &grid
        .methods
        .iter()
        .map(|m| format!("{} {} % [CI]", short(m), grid.outcome.short()))
        .collect::<Vec<_>>()
        .join(" | ");
    md += &format!(" | `{}` success % per map (min) |", grid.reference);
    // Against a reference design every method has a z of its own; against a reference method, all
    // but that method.
    let paired_with_self = grid.reference_design.is_some();
    let others: Vec<&String> = grid
        .methods
        .iter()
        .filter(|m| paired_with_self || **m != grid.reference)
        .collect();
    for m in &others {
        md += &format!(" z {} |", short(m));
    }
    md += "\n|---|";
    md += &"---|".repeat(grid.methods.len() + 1 + others.len());
    md += "\n";
    let ri = grid
        .methods
        .iter()
        .position(|m| *m == grid.reference)
        .unwrap_or(0);
    for (i, d) in designs.iter().enumerate() {
        let mark = match &selection {
            Some((_, Some(sel))) if sel.chosen == Some(i) => " **(chosen)**",
            Some((_, Some(sel))) if sel.admissible.contains(&i) => " (admissible)",
            _ => "",
        };
        md += &format!("| {}{mark} |", d.design.label);
        for c in &d.cells {
            md += &match c {
                Some(c) => format!(
                    " {} |",
                    pct_ci(grid.outcome.rate(&c.pooled), grid.outcome.ci95(&c.pooled))
                ),
                None => " not flown |".into(),
            };
        }
        md += &match &d.cells[ri] {
            Some(c) => {
                let per: Vec<f64> = c.maps.iter().map(|(_, s)| s.success_rate()).collect();
                let min = per.iter().cloned().fold(1.0, f64::min);
                format!(
                    " {} ({}) |",
                    per.iter().map(|v| pct(*v)).collect::<Vec<_>>().join(" / "),
                    pct(min)
                )
            }
            None => " - |".into(),
        };
        for (j, c) in d.cells.iter().enumerate() {
            if j == ri && !paired_with_self {
                continue;
            }
            md += &match c {
                Some(c) => format!(" {:+.2} (p {:.2e}) |", c.z(), c.p()),
                None => " - |".into(),
            };
        }
        md += "\n";
    }
    // Pairs against the grid's other comparison methods.
    for (k, against) in grid.also_against.iter().enumerate() {
        md += &format!(
            "\nPaired with `{against}` (McNemar's exact test on {noun}s, maps pooled; z > 0: {verb} more than `{against}`):\n\n| design |"
        );
        let own = grid.method_index(against);
        let rest: Vec<(usize, &String)> = grid
            .methods
            .iter()
            .enumerate()
            .filter(|(i, _)| Some(*i) != own)
            .collect();
        for (_, m) in &rest {
            md += &format!(" {} |", short(m));
        }
        md += "\n|---|";
        md += &"---|".repeat(rest.len());
        md += "\n";
        for d in designs {
            md += &format!("| {} |", d.design.label);
            for (j, _) in &rest {
                md += &match d.cells[*j].as_ref().and_then(|c| c.also[k]) {
                    Some(pair) => format!(" {} |", paired(pair, "p ")),
                    None => " - |".into(),
                };
            }
            md += "\n";
        }
    }
    md
}

/// The summary of a single design: one row per method, its rate, its z against the reference and
/// against each `also_against` method; then the reference's success per map.
fn method_rows(grid: &Grid, d: &DesignStats) -> String {
    let out = grid.outcome.short();
    let mut md = format!(
        "| method | {out} % [CI] | z against `{}` (p) |",
        grid.reference
    );
    for against in &grid.also_against {
        md += &format!(
            " z against `{against}` (p; only it / only this {}s) |",
            grid.outcome.noun()
        );
    }
    md += "\n|---|---|---|";
    md += &"---|".repeat(grid.also_against.len());
    md += "\n";
    for (i, (m, c)) in grid.methods.iter().zip(&d.cells).enumerate() {
        md += &format!("| `{}` |", label_of(m));
        let Some(c) = c else {
            md += " not flown |";
            md += &" |".repeat(1 + grid.also_against.len());
            md += "\n";
            continue;
        };
        md += &format!(
            " {} |",
            pct_ci(grid.outcome.rate(&c.pooled), grid.outcome.ci95(&c.pooled))
        );
        md += &if *m == grid.reference {
            " (reference) |".into()
        } else {
            format!(" {:+.2} ({:.2e}) |", c.z(), c.p())
        };
        for (k, against) in grid.also_against.iter().enumerate() {
            md += &match c.also[k] {
                _ if grid.method_index(against) == Some(i) => " |".into(),
                Some(pair) => format!(" {} |", paired(pair, "")),
                None => " - |".into(),
            };
        }
        md += "\n";
    }
    if let Some(c) = grid
        .method_index(&grid.reference)
        .and_then(|i| d.cells[i].as_ref())
    {
        let per: Vec<f64> = c.maps.iter().map(|(_, s)| s.success_rate()).collect();
        md += &format!(
            "\n`{}` success % per map: {} (least {}). z > 0: {} more than the method it is paired with.\n",
            grid.reference,
            per.iter().map(|v| pct(*v)).collect::<Vec<_>>().join(" / "),
            pct(per.iter().cloned().fold(1.0, f64::min)),
            grid.outcome.verb(),
        );
    }
    md
}

/// The ladder's section of a report (one row per method when `single`): per design, the ladder's curve (pooled failure rate against
/// sigma) and each other method's noise-equivalent sigma with its interval.
fn ladder_section(grid: &Grid, l: &Ladder, designs: &[DesignStats], single: bool) -> String {
    let at = |name: &str| grid.method_index(name);
    let mut md = format!(
        "\n## Noise-equivalent sigma\n\nEach method's pooled {} rate read off the ladder's curve \
         ({}; the rung of sigma `s` multiplies each 16 x 16 block's depth by `exp(s z)`), linear in \
         sigma between the first two rungs that bracket it; in brackets the same for the ends of its \
         95 % interval. `<= s`: at or below the first rung's rate; `> s`: above every rung's.\n\n",
        grid.outcome.noun(),
        l.methods
            .iter()
            .zip(&l.sigmas)
            .map(|(m, s)| format!("`{m}` {s}"))
            .collect::<Vec<_>>()
            .join(", ")
    );
    let others: Vec<&String> = grid
        .methods
        .iter()
        .filter(|m| !l.methods.contains(m))
        .collect();
    if let ([d], true) = (designs, single) {
        return md + &ladder_method_rows(grid, l, d, &others);
    }
    md += &format!("| design | ladder {} % (by sigma) |", grid.outcome.short());
    for m in &others {
        md += &format!(" `{}` |", label_of(m));
    }
    md += "\n|---|---|";
    md += &"---|".repeat(others.len());
    md += "\n";
    for d in designs {
        let Some(curve) = ladder_curve(grid, l, d) else {
            md += &format!(
                "| {} | not flown |{}\n",
                d.design.label,
                " - |".repeat(others.len())
            );
            continue;
        };
        md += &format!(
            "| {} | {} |",
            d.design.label,
            curve
                .iter()
                .map(|(_, f)| pct(*f))
                .collect::<Vec<_>>()
                .join(" / ")
        );
        for m in &others {
            md += &format!(
                " {} |",
                equivalent(grid, &curve, at(m).and_then(|i| d.cells[i].as_ref()))
            );
        }
        md += "\n";
    }
    md
}

/// A pair's cell: z and McNemar's exact p of the discordant flights `(b, c)` (only the other
/// method fails, only this one), with the p labelled `p_label`, and the pair.
fn paired((b, c): (usize, usize), p_label: &str) -> String {
    format!(
        "{:+.2} ({p_label}{:.2e}; {b} / {c})",
        z_of(b, c),
        stats::mcnemar_exact(b, c)
    )
}

/// The ladder's curve in design `d`: (sigma, pooled rate) per rung; `None` until every rung is
/// flown.
pub(crate) fn ladder_curve(grid: &Grid, l: &Ladder, d: &DesignStats) -> Option<Vec<(f64, f64)>> {
    l.methods
        .iter()
        .zip(&l.sigmas)
        .map(|(m, s)| {
            grid.method_index(m)
                .and_then(|i| d.cells[i].as_ref())
                .map(|c| (*s, grid.outcome.rate(&c.pooled)))
        })
        .collect()
}

/// A cell's noise-equivalent sigma on `curve`, with its interval's; `-` when not flown.
pub(crate) fn equivalent(grid: &Grid, curve: &[(f64, f64)], c: Option<&CellStats>) -> String {
    match c {
        Some(c) => {
            let [lo, hi] = grid.outcome.ci95(&c.pooled);
            format!(
                "{} [{}, {}]",
                sigma_of(curve, grid.outcome.rate(&c.pooled)),
                sigma_of(curve, lo),
                sigma_of(curve, hi)
            )
        }
        None => "-".into(),
    }
}

/// The ladder's section for a single design: the curve on a line, then one row per method.
fn ladder_method_rows(grid: &Grid, l: &Ladder, d: &DesignStats, others: &[&String]) -> String {
    let Some(curve) = ladder_curve(grid, l, d) else {
        return "The ladder's curve waits until every rung is flown.\n".into();
    };
    let mut md = format!(
        "The ladder's pooled {} % by sigma: {}.\n\n| method | noise-equivalent sigma [CI] |\n|---|---|\n",
        grid.outcome.short(),
        curve
            .iter()
            .map(|(s, f)| format!("{} at {s}", pct(*f)))
            .collect::<Vec<_>>()
            .join(", ")
    );
    for m in others {
        let c = grid.method_index(m).and_then(|i| d.cells[i].as_ref());
        md += &format!("| `{}` | {} |\n", label_of(m), equivalent(grid, &curve, c));
    }
    md
}

/// Write the grid's report and its plot.
pub fn write_report(grid: &Grid, grid_path: &Path) -> Result<PathBuf> {
    let (md, rows) = report(grid, grid_path)?;
    if let Some(dir) = grid.report.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    }
    std::fs::write(&grid.report, md)
        .with_context(|| format!("cannot write {}", grid.report.display()))?;
    if !rows.is_empty() {
        simrun_record::rate_plot_with(
            &grid.report.with_extension("svg"),
            &grid.report.with_extension("png"),
            &rows,
            &match grid.outcome {
                Measure::Failure => simrun_record::PlotText {
                    title: "Failure rate (collision or timeout) per design and method, maps pooled (95 % interval)",
                    x: "design",
                    y: "failure rate (%)",
                },
                Measure::Collision => simrun_record::PlotText {
                    title: "Collision rate per design and method, maps pooled (95 % interval)",
                    x: "design",
                    y: "collision rate (%)",
                },
            },
        )?;
    }
    Ok(grid.report.clone())
}

#[cfg(test)]
mod tests {
    use super::*;
    use simrun_experiment::sweep::testing::*;

    #[test]
    fn acceptance_claims_are_checked_per_design() {
        let text = format!(
            "{GRID}\n[acceptance]\nworse_pooled = [\"depth255:noise=0.25\", \"constant\"]\nworse_on_every_map = [\"depth255:noise=0.25\"]\n[ladder]\nsigmas = [0.0, 0.25]\nmethods = [\"depth255\", \"depth255:noise=0.25\"]\n"
        );
        let g = grid(&text).unwrap();
        // The noise rung: 9 flights only it fails, all on map b (p = 2^-9); the floor: none.
        let designs = vec![design("a", [10, 9], (0, 9), 2)];
        let md = acceptance_section(&g, &designs);
        assert!(
            md.contains(
                "- `depth255:noise=0.25` fails more, maps pooled (0 / 9, p 1.95e-3): **holds**."
            ),
            "{md}"
        );
        assert!(
            md.contains("- `constant` fails more, maps pooled (0 / 0, p 1.00e0): **fails**."),
            "{md}"
        );
        assert!(
            md.contains("- `depth255:noise=0.25` fails more on every map: **fails** on a."),
            "{md}"
        );
        assert!(md.contains("never falls as sigma grows: **holds**"), "{md}");
        assert!(md.contains("**sigma 0.25** (0 / 9"), "{md}");
        // A missing rung: the ladder's claims wait.
        let mut partial = designs.clone();
        partial[0].cells[1] = None;
        let md = acceptance_section(&g, &partial);
        assert!(md.contains("wait until every rung is flown"), "{md}");
        assert!(md.contains("waits for its cell"), "{md}");
    }

    /// Each finished cell's failures by class per map: the kinds hit, collisions of no recorded
    /// kind as `other`, timeouts; `-` for a map without failures.
    #[test]
    fn failures_are_listed_by_class_per_map() {
        let mut designs = vec![design("a", [10, 9], (0, 9), 2)];
        let c = designs[0].cells[1].as_mut().unwrap();
        c.maps[1].1.collisions_by_kind = vec![("roof".into(), 1)];
        c.maps[0].1.timeouts = 2;
        c.maps[0].1.collisions = 0;
        designs[0].cells[2] = None;
        let md = classes_section(&designs);
        assert!(md.contains("| design | method | a | b |"), "{md}");
        assert!(md.contains("| a | `depth255` | - | other 1 |"), "{md}");
        assert!(
            md.contains("| a | `depth255:noise=0.25` | timeout 2 | roof 1 |"),
            "{md}"
        );
        assert!(
            !md.contains("`constant`"),
            "an unfinished cell has no row: {md}"
        );
    }

    /// A grid of one design reads down: a row per method (its rate, its z against the reference),
    /// the ladder's noise-equivalent sigmas likewise; a grid of designs keeps a row per design.
    #[test]
    fn a_single_design_gets_a_row_per_method() {
        let single = "name = \"t\"\nsuite = \"ci\"\nout = \"o\"\nreport = \"r.md\"\nmethods = [\"depth255\", \"depth255:noise=0.25\", \"constant\"]\nreference = \"depth255\"\n[ladder]\nsigmas = [0.0, 0.25]\nmethods = [\"depth255\", \"depth255:noise=0.25\"]\n";
        let g = grid(single).unwrap();
        let d = design("default", [10, 9], (0, 9), 2);
        let md = method_rows(&g, &d);
        let lines: Vec<&str> = md.lines().collect();
        assert_eq!(
            lines[0], "| method | fail % [CI] | z against `depth255` (p) |",
            "{md}"
        );
        assert_eq!(
            lines[2], "| `depth255` | 5.0 [0.9, 23.6] | (reference) |",
            "{md}"
        );
        assert!(
            lines[3].starts_with("| `depth255:noise=0.25` | ")
                && lines[3].ends_with(" | +3.00 (3.91e-3) |"),
            "{md}"
        );
        assert!(lines[4].starts_with("| `constant` | 90.0 "), "{md}");
        assert!(
            md.contains("`depth255` success % per map: 100.0 / 90.0 (least 90.0)."),
            "{md}"
        );
        let md = ladder_section(
            &g,
            g.ladder.as_ref().unwrap(),
            std::slice::from_ref(&d),
            true,
        );
        assert!(
            md.contains(
                "| method | noise-equivalent sigma [CI] |\n|---|---|\n| `constant` | > 0.25 "
            ),
            "{md}"
        );
        // Several designs: a row each, a column per method.
        let g = grid(GRID).unwrap();
        let designs = vec![d.clone(), design("b", [10, 9], (0, 0), 2)];
        let md = design_rows(&g, &designs, &None);
        assert!(
            md.starts_with("| design | `depth255` fail % [CI] | "),
            "{md}"
        );
        assert_eq!(
            md.lines().filter(|l| l.starts_with("| b |")).count(),
            1,
            "{md}"
        );
    }

    #[test]
    fn detection_names_the_smallest_magnitude_detected_per_design() {
        let text = format!(
            "{GRID}\n[[detection]]\nerror = \"noise\"\nmethods = [\"depth255:noise=0.25\", \"constant\"]\n"
        );
        let g = grid(&text).unwrap();
        // Design a: the noise rung fails 9 flights more (p 2^-9), `constant` none more: the smallest
        // detected is the noise rung, and the larger magnitude is not.
        let a = design("a", [10, 9], (0, 9), 2);
        let mut b = design("b", [10, 9], (0, 0), 2);
        if let Some(c) = b.cells[2].as_mut() {
            c.only_this = 9;
        }
        let mut waiting = design("w", [10, 9], (0, 0), 2);
        waiting.cells[1] = None;
        let md = detection_section(&g, &[a, b, waiting]);
        assert!(md.contains("| error | a | b | w |"), "{md}");
        assert!(
            md.contains(
                "| noise | **`depth255:noise=0.25`** (larger not: `constant`) | **`constant`** | none so far (1 to fly) |"
            ),
            "{md}"
        );
        assert!(md.contains("| noise | `depth255:noise=0.25` |"), "{md}");
        // A rung the grid does not fly is an error.
        let bad = format!("{GRID}\n[[detection]]\nerror = \"e\"\nmethods = [\"ours\"]\n");
        assert!(
            grid(&bad)
                .unwrap_err()
                .contains("[[detection]] `e` names `ours`")
        );
    }

    #[test]
    fn the_closest_configuration_has_the_least_distance_to_the_papers_rows() {
        let g = grid(
            r#"
name = "c"
suite = "ci"
out = "o"
report = "r.md"
outcome = "collision"
methods = ["depth255", "depth10", "depth10-clamp"]
reference = "depth255"
[[axis]]
name = "mode"
values = [{ label = "hold", altitude_mode = "hold" }, { label = "free", altitude_mode = "free" }]
[closest]
rows = [
  { paper = "depth255", methods = ["depth255"] },
  { paper = "depth10", methods = ["depth10", "depth10-clamp"], labels = ["zero", "clamp"] },
]
"#,
        )
        .unwrap();
        // Collision % per map (of 100 flights) for one design's three cameras.
        let cell = |m: &str, coll: [usize; 4], worse: bool| {
            let maps: Vec<(String, Summary)> = simrun_maps::MAPS
                .iter()
                .zip(coll)
                .map(|(n, c)| (n.to_string(), summary(100, 100 - c)))
                .collect();
            Some(CellStats {
                label: m.into(),
                pooled: summary(400, 400 - coll.iter().sum::<usize>()),
                maps,
                only_ref: 0,
                only_this: 0,
                map_pairs: vec![if worse { (0, 20) } else { (0, 0) }; 4],
                also: vec![],
            })
        };
        let design = |label: &str, cells| DesignStats {
            design: Design {
                label: label.into(),
                overrides: Overrides::default(),
            },
            cells,
        };
        let designs = vec![
            // The paper's depth255 row but Coastline's 0.25; depth10 3.25 to 4 points off:
            // distance (0.25 + 14.25) / 8 = 1.81.
            design(
                "hold",
                vec![
                    cell("depth255", [7, 26, 0, 7], false),
                    cell("depth10", [62, 77, 74, 86], true),
                    cell("depth10-clamp", [7, 26, 0, 7], false),
                ],
            ),
            // depth255 0.75 to 1 point off, depth10 0 to 0.5: distance (3.75 + 1.25) / 8 = 0.62.
            design(
                "free",
                vec![
                    cell("depth255", [8, 27, 1, 8], false),
                    cell("depth10", [59, 73, 70, 82], true),
                    None,
                ],
            ),
        ];
        let md = closest_section(&g, g.closest.as_ref().unwrap(), &designs);
        assert!(md.contains("3 of 4 configurations scored"), "{md}");
        assert!(md.contains("**Closest:** `free_zero` (0.62 pp)"), "{md}");
        let rows: Vec<&str> = md
            .lines()
            .filter(|l| l.starts_with("| 1 ") || l.starts_with("| 2 ") || l.starts_with("| 3 "))
            .collect();
        assert!(
            rows[0].contains("`free_zero` | 0.62 |") && rows[0].contains("| yes |"),
            "{md}"
        );
        assert!(rows[1].contains("`hold_zero` | 1.81 |"), "{md}");
        assert!(
            rows[2].contains("`hold_clamp`") && rows[2].contains("| no | city | coastline |"),
            "{md}"
        );
    }
}
