//! The learned methods' learning curves: validation RMSE and delta1 by epoch of the long training
//! runs, from each run's `log.jsonl` (written by `simrun train`, one line per epoch; a warm start's
//! first line holds its starting weights' metrics), as `curves.md` and `curves-rmse` /
//! `curves-delta1` SVG and PNG. The output depends on the logs alone.

use anyhow::{Context, Result, bail};
use simrun_record::{LineChart, Series, line_plot};
use std::path::Path;

/// The runs drawn, in this order, whichever of them have a `<network>/log.jsonl`.
pub const NETWORKS: [&str; 4] = ["ours", "pix2pix", "pix2pix-flow", "cyclegan-ngf16"];

/// One validated epoch of a run.
#[derive(Clone, Debug, PartialEq)]
pub struct Epoch {
    pub epoch: usize,
    pub rmse: f64,
    pub delta1: f64,
    /// The run's starting weights (a warm start's first line), not an epoch it trained.
    pub init: bool,
    /// Seconds this epoch took (0 for the starting weights).
    pub seconds: f64,
}

/// A training run's validated epochs, in the log's order.
#[derive(Clone, Debug)]
pub struct Run {
    pub network: String,
    pub epochs: Vec<Epoch>,
}

/// The validated epochs of a `log.jsonl` (lines without validation are skipped; a line that is
/// not JSON, or a validation without its epoch, RMSE or delta1, is an error naming the line).
pub fn read_log(path: &Path) -> Result<Vec<Epoch>> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
    let mut out = Vec::new();
    for (i, line) in text.lines().enumerate() {
        if line.trim().is_empty() {
            continue;
        }
        let v: serde_json::Value = serde_json::from_str(line)
            .with_context(|| format!("{} line {}: not JSON", path.display(), i + 1))?;
        let val = &v["val"];
        if val.is_null() {
            continue;
        }
        let (Some(epoch), Some(rmse), Some(delta1)) = (
            v["epoch"].as_u64(),
            val["rmse"].as_f64(),
            val["delta1"].as_f64(),
        ) else {
            bail!(
                "{} line {}: a validation without epoch, val.rmse or val.delta1",
                path.display(),
                i + 1
            );
        };
        out.push(Epoch {
            epoch: epoch as usize,
            rmse,
            delta1,
            init: v.get("init").is_some(),
            seconds: v["epoch_s"].as_f64().unwrap_or(0.0),
        });
    }
    Ok(out)
}

/// The runs of [`NETWORKS`] under `runs` (`<runs>/<network>/log.jsonl`) that exist, with at least
/// one validated epoch; none is an error.
pub fn read_runs(runs: &Path) -> Result<Vec<Run>> {
    let mut out = Vec::new();
    for n in NETWORKS {
        let log = runs.join(n).join("log.jsonl");
        if log.exists() {
            let epochs = read_log(&log)?;
            if !epochs.is_empty() {
                out.push(Run {
                    network: n.into(),
                    epochs,
                });
            }
        }
    }
    if out.is_empty() {
        bail!(
            "no <network>/log.jsonl with a validated epoch under {} (networks: {})",
            runs.display(),
            NETWORKS.join(", ")
        );
    }
    Ok(out)
}

/// `curves.md`: where each run stands, and every validated epoch.
pub fn markdown(runs: &[Run]) -> String {
    let mut md = String::from(
        "# Learning curves\n\n\
         Made by `simrun curves` from `runs/<network>/log.jsonl`. Validation: the samples each run\n\
         evaluates after every epoch (`simrun train --val-limit`; all 1000 of the validation split for\n\
         the committed runs). The first point of a warm-started run is its starting weights (`init`).\n\
         Plots: `curves-rmse.svg`, `curves-delta1.svg` (and `.png`).\n\n\
         ![validation RMSE against epoch](curves-rmse.svg)\n\
         ![validation delta1 against epoch](curves-delta1.svg)\n\n\
         | network | epochs | best RMSE (epoch) | last RMSE | last delta1 | hours trained in this run |\n\
         |---|---:|---:|---:|---:|---:|\n",
    );
    for r in runs {
        let last = r.epochs.last().expect("a run has a validated epoch");
        let best = r
            .epochs
            .iter()
            .fold(&r.epochs[0], |b, e| if e.rmse < b.rmse { e } else { b });
        let hours: f64 = r.epochs.iter().map(|e| e.seconds).sum::<f64>() / 3600.0;
        md += &format!(
            "| {} | {} | {:.3} ({}) | {:.3} | {:.3} | {:.2} |\n",
            r.network, last.epoch, best.rmse, best.epoch, last.rmse, last.delta1, hours
        );
    }
    md += "\n| epoch | ";
    md += &runs
        .iter()
        .map(|r| format!("{} RMSE / delta1", r.network))
        .collect::<Vec<_>>()
        .join(" | ");
    md += " |\n|---:|";
    md += &"---:|".repeat(runs.len());
    md += "\n";
    let last = runs
        .iter()
        .flat_map(|r| r.epochs.iter().map(|e| e.epoch))
        .max()
        .unwrap_or(0);
    for e in 0..=last {
        let cells: Vec<String> = runs
            .iter()
            .map(|r| match r.epochs.iter().find(|x| x.epoch == e) {
                Some(x) => format!(
                    "{:.3} / {:.3}{}",
                    x.rmse,
                    x.delta1,
                    if x.init { " (init)" } else { "" }
                ),
                None => String::new(),
            })
            .collect();
        if cells.iter().any(|c| !c.is_empty()) {
            md += &format!("| {e} | {} |\n", cells.join(" | "));
        }
    }
    md
}

/// Read the runs under `runs` and write `curves.md`, `curves-rmse.{svg,png}` and
/// `curves-delta1.{svg,png}` to `out`; returns the Markdown.
pub fn write(runs: &Path, out: &Path) -> Result<String> {
    let runs = read_runs(runs)?;
    std::fs::create_dir_all(out).with_context(|| format!("cannot create {}", out.display()))?;
    let last = runs
        .iter()
        .flat_map(|r| r.epochs.iter().map(|e| e.epoch))
        .max()
        .unwrap_or(0) as f64;
    for (name, title, y, scale, least, pick) in [
        (
            "curves-rmse",
            "Validation RMSE by epoch",
            "validation RMSE (m)",
            1.0,
            16.0,
            (|e: &Epoch| e.rmse) as fn(&Epoch) -> f64,
        ),
        (
            "curves-delta1",
            "Validation delta1 by epoch",
            "validation delta1 x 100",
            100.0,
            100.0,
            |e: &Epoch| e.delta1,
        ),
    ] {
        let chart = LineChart {
            title: title.into(),
            x: "epoch".into(),
            y: y.into(),
            min_extent: (last.max(24.0), least),
            series: runs
                .iter()
                .map(|r| Series {
                    label: r.network.clone(),
                    points: r
                        .epochs
                        .iter()
                        .map(|e| (e.epoch as f64, scale * pick(e)))
                        .collect(),
                })
                .collect(),
        };
        line_plot(
            &out.join(format!("{name}.svg")),
            &out.join(format!("{name}.png")),
            &chart,
        )?;
    }
    let md = markdown(&runs);
    let path = out.join("curves.md");
    std::fs::write(&path, &md).with_context(|| format!("cannot write {}", path.display()))?;
    Ok(md)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn dir(name: &str) -> std::path::PathBuf {
        let d = std::env::temp_dir().join(format!("simrun-curves-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    /// A warm start's first line is its starting weights; lines without validation are skipped;
    /// the table gives the best and last epochs and the hours the run trained; the plots are written.
    #[test]
    fn a_log_makes_its_table_and_plots() {
        let d = dir("ok");
        std::fs::create_dir_all(d.join("ours")).unwrap();
        std::fs::write(
            d.join("ours/log.jsonl"),
            concat!(
                "{\"epoch\":2,\"init\":{\"path\":\"x\"},\"val\":{\"rmse\":13.0,\"delta1\":0.6}}\n",
                "{\"epoch\":3,\"epoch_s\":3600,\"val\":{\"rmse\":12.0,\"delta1\":0.7}}\n",
                "{\"epoch\":4,\"epoch_s\":1800,\"val\":null}\n",
                "\n",
                "{\"epoch\":5,\"epoch_s\":1800,\"val\":{\"rmse\":12.5,\"delta1\":0.75}}\n",
            ),
        )
        .unwrap();
        let md = write(&d, &d).unwrap();
        assert!(
            md.contains("| ours | 5 | 12.000 (3) | 12.500 | 0.750 | 1.50 |"),
            "{md}"
        );
        assert!(md.contains("| 2 | 13.000 / 0.600 (init) |"), "{md}");
        assert!(!md.contains("| 4 |"), "{md}");
        for f in [
            "curves.md",
            "curves-rmse.svg",
            "curves-rmse.png",
            "curves-delta1.png",
        ] {
            assert!(d.join(f).exists(), "{f}");
        }
        std::fs::remove_dir_all(&d).unwrap();
    }

    /// A torn line is an error naming the file and the line; no runs at all is an error naming
    /// the folder.
    #[test]
    fn a_torn_log_or_no_log_is_an_error_naming_it() {
        let d = dir("bad");
        let e = read_runs(&d).unwrap_err().to_string();
        assert!(e.contains(&d.display().to_string()), "{e}");
        std::fs::create_dir_all(d.join("pix2pix")).unwrap();
        std::fs::write(
            d.join("pix2pix/log.jsonl"),
            "{\"epoch\":1,\"val\":{\"rmse\":1.0,\"delta1\":0.5}}\n{\"epoch\":2,\"va",
        )
        .unwrap();
        let e = format!("{:#}", read_runs(&d).unwrap_err());
        assert!(e.contains("pix2pix/log.jsonl line 2: not JSON"), "{e}");
        std::fs::remove_dir_all(&d).unwrap();
    }
}
