//! The safe-speed envelope's report (`simrun envelope`, [`simrun_experiment::envelope`]): per
//! method and speed the rates with their intervals and the paired test against the ideal camera,
//! each method's safe speed and 10 % speed, and the figure of failure rate against speed (the
//! reference's curve black and dashed, [`simrun_record::line_plot_with_reference`]).

use anyhow::{Context, Result};
use simrun_experiment::envelope::{
    ALPHA, Envelope, FAILURE_LEVEL, REFERENCE, Stats, one_sided_p, passes, speed_words,
};
use simrun_experiment::sweep::CellStats;
use simrun_record::{LineChart, Series};
use std::path::PathBuf;

fn pct(x: f64) -> String {
    format!("{:.1}", 100.0 * x)
}

fn pct_ci(k: f64, ci: [f64; 2]) -> String {
    format!("{} [{}, {}]", pct(k), pct(ci[0]), pct(ci[1]))
}

/// The command that flies the envelope and writes this report (and, with `--report-only`,
/// writes it again from the cells): the same words whatever threads or progress it ran with.
pub fn command(e: &Envelope) -> String {
    let mut c = String::from("simrun envelope");
    for m in &e.methods {
        c += &format!(" --method {m}");
    }
    c += &format!(
        " --speeds {}",
        e.speeds
            .iter()
            .map(|s| s.to_string())
            .collect::<Vec<_>>()
            .join(",")
    );
    c += &format!(" --suite {}", e.suite);
    if let Some(n) = e.flights {
        c += &format!(" --flights {n}");
    }
    if let Some(p) = e.planner {
        c += &format!(" --planner {}", p.name());
    }
    if let Some(l) = e.latency_ms {
        c += &format!(" --latency-ms {l}");
    }
    c += &format!(" --out {}", e.out.display());
    if e.report != e.out.join("envelope.md") {
        c += &format!(" --report {}", e.report.display());
    }
    c
}

/// The report (Markdown) of an envelope's cells.
pub fn markdown(e: &Envelope, stats: &Stats) -> Result<String> {
    let grid = e.grid();
    let designs = grid.designs();
    let (suite, protocol) = grid.spec(&designs[0], REFERENCE, None).suite_protocol()?;
    let total = stats.curves.len() * e.speeds.len();
    let done: usize = stats
        .curves
        .iter()
        .map(|c| c.points.iter().filter(|(_, p)| p.is_some()).count())
        .sum();
    let speeds = e
        .speeds
        .iter()
        .map(|s| s.to_string())
        .collect::<Vec<_>>()
        .join(", ");
    let level = format!("{}", (100.0 * FAILURE_LEVEL).round());
    let mut md = String::from("# Safe-speed envelope\n\n");
    md += &format!(
        "Written by `{}` from the result files under `{}/` ({done} of {total} cells finished): \
         suite `{}` ({} flights per map on {}), planner `{}`, depth units `{}`, flown at {speeds} m/s. \
         At every speed the ideal camera `{REFERENCE}` (the reference) and each method fly the same \
         flights. Success: reached the goal; failure: a collision or a timeout. Rates in %, maps \
         pooled, with 95 % Wilson intervals. Paired at each speed: the flights only the reference \
         fails and only the method fails, and McNemar's exact one-sided p that the method fails \
         more; a speed **passes** when p >= {ALPHA}.\n\n",
        command(e),
        e.out.display(),
        suite.name,
        suite.flights,
        suite.maps.join(", "),
        protocol.planner.name(),
        protocol.depth_units.name(),
    );
    md += &format!(
        "**Safe speed**: the largest flown speed s such that the method passes at every flown speed \
         <= s; where a slower speed fails and a faster one passes, the envelope ends below the \
         slower (the per-speed verdicts show every speed). With {} flights per speed the test \
         detects only a clear excess of failures: passing says the method is not shown to fail \
         more, not that it fails as little. **{level} % speed**: the speed at which the failure \
         rate first reaches {level} %, linear between the flown speeds around the crossing \
         (`<= min`: reached at the slowest speed already; `> max`: at no flown speed).\n\n",
        suite.flights * suite.maps.len()
    );
    md += &format!(
        "| method | safe speed | verdict per speed (m/s) | {level} % speed |\n|---|---|---|---|\n"
    );
    for c in &stats.curves {
        let level_speed = c
            .level_speed()
            .map_or("waits for its cells".into(), speed_words);
        if c.reference {
            md += &format!("| `{}` (reference) | - | - | {level_speed} |\n", c.label);
            continue;
        }
        let verdicts = c
            .verdicts()
            .iter()
            .map(|(s, v)| {
                format!(
                    "{s}: {}",
                    match v {
                        Some(true) => "passes",
                        Some(false) => "**fails more**",
                        None => "not flown",
                    }
                )
            })
            .collect::<Vec<_>>()
            .join(", ");
        md += &format!(
            "| `{}` | {} | {verdicts} | {level_speed} |\n",
            c.label,
            c.safe_speed().expect("a method's curve")
        );
    }
    md += "\n## Every speed\n\n";
    md += "| method | speed m/s | flights | success % | collision % | timeout % | failure % | only ref. fails | only method fails | p (one-sided) | verdict |\n";
    md += "|---|---|---|---|---|---|---|---|---|---|---|\n";
    for c in &stats.curves {
        for (s, cell) in &c.points {
            let Some(cell) = cell else {
                md += &format!("| `{}` | {s} | not flown | | | | | | | | |\n", c.label);
                continue;
            };
            md += &row(&c.label, *s, cell, c.reference);
        }
    }
    if done > 0 {
        md += "\n![Failure rate against cruise speed](envelope.svg)\n";
    }
    Ok(md)
}

fn row(label: &str, speed: f32, c: &CellStats, reference: bool) -> String {
    let p = &c.pooled;
    let paired = if reference {
        "| | | reference".to_string()
    } else {
        format!(
            "{} | {} | {:.2e} | {}",
            c.only_ref,
            c.only_this,
            one_sided_p(c),
            if passes(c) {
                "passes"
            } else {
                "**fails more**"
            }
        )
    };
    format!(
        "| `{label}` | {speed} | {} | {} | {} | {} | {} | {paired} |\n",
        p.flights,
        pct_ci(p.success_rate(), p.success_ci95()),
        pct_ci(p.collision_rate, p.collision_rate_ci95),
        pct_ci(p.timeout_rate(), p.timeout_ci95()),
        pct_ci(p.failure_rate(), p.failure_ci95()),
    )
}

/// Write the report and its figure (`.svg`, `.png` beside it; the figure's name in the
/// Markdown is `envelope.svg`, so the report is `envelope.md` or the figure follows its stem).
pub fn write(e: &Envelope) -> Result<PathBuf> {
    let stats = e.read()?;
    let mut md = markdown(e, &stats)?;
    let stem = e
        .report
        .file_stem()
        .map(|s| s.to_string_lossy().to_string())
        .unwrap_or_else(|| "envelope".into());
    md = md.replace("(envelope.svg)", &format!("({stem}.svg)"));
    if let Some(dir) = e.report.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    }
    std::fs::write(&e.report, md)
        .with_context(|| format!("cannot write {}", e.report.display()))?;
    let series = |c: &simrun_experiment::envelope::Curve| Series {
        label: if c.reference {
            format!("{} (reference)", c.label)
        } else {
            c.label.clone()
        },
        points: c
            .points
            .iter()
            .filter_map(|(s, p)| {
                p.as_ref()
                    .map(|p| (*s as f64, 100.0 * p.pooled.failure_rate()))
            })
            .collect(),
    };
    let reference = series(&stats.curves[0]);
    let chart = LineChart {
        title: "Failure rate (collision or timeout) against cruise speed, maps pooled".into(),
        x: "cruise speed (m/s)".into(),
        y: "failure rate (%)".into(),
        min_extent: (
            1.05 * e.speeds.last().copied().unwrap_or(1.0) as f64,
            100.0 * FAILURE_LEVEL,
        ),
        series: stats.curves[1..].iter().map(series).collect(),
    };
    let has_points =
        reference.points.len() + chart.series.iter().map(|s| s.points.len()).sum::<usize>();
    if has_points > 0 {
        simrun_record::line_plot_with_reference(
            &e.report.with_extension("svg"),
            &e.report.with_extension("png"),
            &chart,
            &reference,
        )?;
    }
    Ok(e.report.clone())
}
