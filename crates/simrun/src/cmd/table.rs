//! `simrun table`: Markdown tables of results, with the collision-rate plot embedded.
//!
//! - `simrun table A.json B.json ... [--markdown F]`: collision rate per map (rows) and method (columns)
//!   with 95 % intervals; with `--markdown`, the plot is drawn beside `F` and embedded.
//! - `simrun table --paper [--data DIR]`: the paper's tables from what is committed under `results/`:
//!   Table 6 from the result files in `results/table6/` (every map and method found there, paired with
//!   McNemar's exact test of `ours` against each other method), and with `--data` Tables 1 and 5 from the
//!   weights in `results/models/` evaluated on the dataset's test split. A `README.md` beside the
//!   results directory gets its compact copy of Table 6 rewritten between the `table6` markers.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use clap::Args;
use simrun_dataset::Split;

use simrun_experiment::learn::{self, TableKind};
use simrun_experiment::tables::*;

#[derive(Args, Debug)]
pub struct TableArgs {
    /// Result files (JSON) to tabulate.
    files: Vec<PathBuf>,
    /// Write the paper's tables: `<results>/table6.md` from `<results>/table6/*.json`, and with --data
    /// also `table1.md` and `table5.md` from the weights in `<results>/models/`.
    #[arg(long)]
    paper: bool,
    /// The results directory (with --paper).
    #[arg(long, default_value = "results")]
    results: PathBuf,
    /// Which Table 6 (with --paper): `table6` (the paper suite as it is now) or another directory of
    /// runs under the results directory, e.g. `table6-ceiling` (the runs before issue 14's settings).
    /// Reads `<results>/<NAME>/*.json`, writes `<results>/<NAME>.md` and the README block `<NAME>`.
    #[arg(long, default_value = "table6", value_name = "NAME")]
    runs: String,
    /// Dataset directory for Tables 1 and 5 (its test split); without it they are left as they are.
    #[arg(long)]
    data: Option<PathBuf>,
    /// Write the Markdown here (and the plot beside it) instead of printing it.
    #[arg(long)]
    markdown: Option<PathBuf>,
    #[arg(long, short)]
    quiet: bool,
}

pub fn run(a: TableArgs) -> Result<()> {
    if a.paper {
        if !a.files.is_empty() {
            bail!(
                "--paper reads results/table6/*.json itself: give either --paper or result files"
            );
        }
        return paper(&a);
    }
    if a.files.is_empty() {
        bail!("give result files to tabulate (simrun table A.json B.json ...), or --paper");
    }
    let cells = Cells::read(&a.files)?;
    let mut methods: Vec<String> = vec![];
    for (_, f) in &cells.files {
        if !methods.contains(&f.method) {
            methods.push(f.method.clone());
        }
    }
    let mut md = String::from("Collision rate % [95 % Wilson interval]");
    if let Some((_, f)) = cells.files.first() {
        let _ = write!(
            md,
            ", suite `{}` seed {}, {} flights per map; every method flies the same flights.",
            f.suite.name, f.suite.seed, f.suite.flights
        );
    }
    md.push_str("\n\n| Map |");
    for m in &methods {
        let _ = write!(md, " {m} |");
    }
    md.push_str("\n|---|");
    md.push_str(&"---|".repeat(methods.len()));
    md.push('\n');
    for map in cells.maps() {
        let _ = write!(md, "| {} |", map_title(&map));
        for m in &methods {
            let cell = cells.get(&map, m).map_or("-".into(), rate_timeout_cell);
            let _ = write!(md, " {cell} |");
        }
        md.push('\n');
    }
    let plot = |md_path: &Path| -> Result<String> {
        let svg = md_path.with_extension("svg");
        simrun_record::rate_plot(
            &svg,
            &md_path.with_extension("png"),
            &rate_rows(cells.runs.values().map(|(r, _)| r)),
        )?;
        Ok(svg
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default())
    };
    match &a.markdown {
        Some(path) => {
            let svg = plot(path)?;
            let _ = write!(md, "\n![Collision rate per map and method]({svg})\n");
            std::fs::write(path, &md)
                .with_context(|| format!("cannot write {}", path.display()))?;
            if !a.quiet {
                eprintln!(
                    "table written to {} (plot {})",
                    path.display(),
                    path.with_extension("svg").display()
                );
            }
        }
        None => {
            // Each run already drew its plot beside its result file.
            for (p, _) in &cells.files {
                let svg = p.with_extension("svg");
                if svg.exists() {
                    let _ = write!(
                        md,
                        "\n![Collision rate, {}]({})\n",
                        p.display(),
                        svg.display()
                    );
                }
            }
            print!("{md}");
        }
    }
    Ok(())
}

fn paper(a: &TableArgs) -> Result<()> {
    let name = a.runs.as_str();
    if name.is_empty() || name.contains(['/', '\\']) || name.starts_with('.') {
        bail!(
            "--runs `{name}`: give a directory name under {}",
            a.results.display()
        );
    }
    let dir = a.results.join(name);
    let mut paths: Vec<PathBuf> = match std::fs::read_dir(&dir) {
        Ok(rd) => rd
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.extension().is_some_and(|x| x == "json"))
            .collect(),
        Err(e) => bail!("cannot read {}: {e}", dir.display()),
    };
    paths.sort();
    let cells = Cells::read(&paths)?;
    let md = table6_markdown(&cells, &a.results, name);
    let out = a.results.join(format!("{name}.md"));
    let rows = rate_rows(
        cells
            .maps()
            .iter()
            .flat_map(|map| {
                table6_columns()
                    .iter()
                    .chain(&table6_extra())
                    .filter_map(|(m, _)| cells.get(map, m))
                    .collect::<Vec<_>>()
            })
            .collect::<Vec<_>>()
            .into_iter(),
    );
    if !rows.is_empty() {
        simrun_record::rate_plot(
            &out.with_extension("svg"),
            &out.with_extension("png"),
            &rows,
        )?;
    }
    std::fs::write(&out, md).with_context(|| format!("cannot write {}", out.display()))?;
    // The paper's 24 cells; extra columns (depth10-clamp) are counted apart.
    let count = |cols: &[(&str, &str)]| {
        paper_table6()
            .iter()
            .flat_map(|(map, _, _)| cols.iter().map(move |(m, _)| (*map, *m)))
            .filter(|(map, m)| cells.get(map, m).is_some())
            .count()
    };
    println!(
        "{} written: {} of {} cells ({} extra) from {} result files in {}",
        out.display(),
        count(&table6_columns()),
        paper_table6().len() * table6_columns().len(),
        count(&table6_extra()),
        cells.files.len(),
        dir.display()
    );
    // The README's copy of Table 6, between its markers, so that it cannot go stale.
    let readme = a
        .results
        .parent()
        .map_or_else(|| PathBuf::from("README.md"), |p| p.join("README.md"));
    if let Ok(text) = std::fs::read_to_string(&readme) {
        let block = readme_table6(&cells);
        match replace_block(&text, name, &block) {
            Ok(Some(new)) if new != text => {
                std::fs::write(&readme, new)
                    .with_context(|| format!("cannot write {}", readme.display()))?;
                println!("{}: `{name}` block updated", readme.display());
            }
            Ok(_) => {}
            Err(e) => bail!("{}: {e}", readme.display()),
        }
    }
    let Some(data) = &a.data else {
        println!("tables 1 and 5 not rewritten: they need the dataset (--data DIR)");
        return Ok(());
    };
    let models = a.results.join("models");
    for (kind, name, weights) in [
        (
            TableKind::Table1,
            "table1.md",
            ["pix2pix", "pix2pix-flow", "cyclegan", "ours"]
                .iter()
                .map(|m| models.join(format!("{m}.bin")))
                .collect::<Vec<_>>(),
        ),
        (TableKind::Table5, "table5.md", ablation_files(&models)),
    ] {
        let (have, missing): (Vec<PathBuf>, Vec<PathBuf>) =
            weights.into_iter().partition(|p| p.exists());
        let out = a.results.join(name);
        if have.is_empty() {
            println!("{} not written: no weights found", out.display());
            continue;
        }
        let ev = learn::evaluate_files(
            data,
            Split::Test,
            None,
            &have,
            &crate::cmd::learn::Bars::new(a.quiet),
        )?;
        let mut md = format!(
            "{}\n\nOur {} split: {} samples of `{}` (dataset seed {}), valid pixels: finite ground truth in [{}, {}) m, \
             metrics at the camera's full 256x256 resolution. Paper columns: its AirSim dataset.\n\n",
            if kind == TableKind::Table1 {
                "# Table 1: depth estimation on the test split"
            } else {
                "# Table 5: ablations of ours (equal short schedule, see results/models/README.md)"
            },
            ev.split,
            ev.samples,
            data.display(),
            simrun_dataset::Dataset::open(data)?.manifest.seed,
            simrun_nets::metrics::EVAL_MIN_M,
            simrun_nets::metrics::EVAL_MAX_M
        );
        md.push_str(&learn::table_markdown(Some(kind), &ev));
        md.push_str("\nWeights:\n\n");
        for (cfg, p, digest, meta, m) in &ev.rows {
            let sched = &meta["schedule"];
            let _ = writeln!(
                md,
                "- `{}` ({}, {}, {}x{}, ngf {}; {} epochs, {} steps of batch {} on {} training samples, {:.0} min of training; git {}): digest {digest:016x}; {}",
                p.display(),
                cfg.kind.name(),
                cfg.ablation_label(),
                cfg.size,
                cfg.size,
                cfg.ngf,
                meta["epochs_done"],
                meta["steps"],
                sched["batch"],
                meta["dataset"]["train_samples_used"],
                meta["wall_s"].as_f64().unwrap_or(f64::NAN) / 60.0,
                meta["git_revision"].as_str().unwrap_or("?"),
                learn::metrics_line(m)
            );
        }
        for p in &missing {
            let _ = writeln!(md, "- `{}`: not trained yet", p.display());
        }
        std::fs::write(&out, md).with_context(|| format!("cannot write {}", out.display()))?;
        println!(
            "{} written: {} rows{}",
            out.display(),
            ev.rows.len(),
            if missing.is_empty() {
                String::new()
            } else {
                format!(", {} weights files missing", missing.len())
            }
        );
    }
    Ok(())
}
