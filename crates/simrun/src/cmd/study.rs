//! `simrun study`: the depth-vs-crashes analysis (`simrun_report::depth_vs_crashes`) of a grid's
//! finished cells against an open-loop file.

use std::path::{Path, PathBuf};

const DEFAULT_OUT: &str = "results/depth-vs-crashes.md";

#[derive(clap::Args, Debug)]
pub struct StudyArgs {
    /// The study's grid (its finished cells are the flights).
    #[arg(default_value = "scenarios/depth-vs-crashes-grid.toml")]
    grid: PathBuf,
    /// The open-loop file (`simrun openloop --out`) of the same estimators.
    #[arg(long, default_value = "results/depth-vs-crashes/openloop.json")]
    openloop: PathBuf,
    /// The report (Markdown); its plots are written beside it.
    #[arg(long, default_value = DEFAULT_OUT)]
    out: PathBuf,
    /// The document whose `depth-vs-crashes` block (between its markers) gets the study's findings
    /// and plot; default: the README and the guide's chapters (docs/src/*.md) holding the block
    /// when --out is the default report, none otherwise.
    #[arg(long)]
    readme: Option<PathBuf>,
    /// Compare test splits instead (issue 50's diagnosis): NAME=FILE open-loop files of the same
    /// estimators on different splits, the first the baseline; the report (--out, required, not
    /// the study's) gives each metric's rho per split and each split's difference from the first.
    #[arg(long, num_args = 2.., value_name = "NAME=FILE", conflicts_with_all = ["openloop", "readme"])]
    compare: Vec<String>,
    #[arg(long, short)]
    quiet: bool,
}

pub fn run(a: StudyArgs) -> anyhow::Result<()> {
    // Its plots go beside it (`<stem>-<protocol>.svg`).
    simrun_experiment::results::check_not_directory(
        &a.out,
        "--out",
        "the report's path",
        "study.md",
    )?;
    if !a.compare.is_empty() {
        if a.out == Path::new(DEFAULT_OUT) {
            anyhow::bail!(
                "--compare writes its own report: give --out (not the study's {DEFAULT_OUT})"
            );
        }
        let splits = a
            .compare
            .iter()
            .map(|s| match s.split_once('=') {
                Some((n, f)) if !n.is_empty() && !f.is_empty() => {
                    Ok((n.to_string(), PathBuf::from(f)))
                }
                _ => anyhow::bail!("--compare {s}: expected NAME=FILE (an open-loop file)"),
            })
            .collect::<anyhow::Result<Vec<_>>>()?;
        let md = simrun_report::splits::write(&a.grid, &splits, &a.out)?;
        if !a.quiet {
            print!("{md}");
            eprintln!("simrun: wrote {}", a.out.display());
        }
        return Ok(());
    }
    let docs: Vec<PathBuf> = match a.readme {
        Some(r) => vec![r],
        None if a.out == Path::new(DEFAULT_OUT) => simrun_report::readme::documents(Path::new("")),
        None => vec![],
    };
    let md = simrun_report::depth_vs_crashes::write(&a.grid, &a.openloop, &a.out, &docs)?;
    if !a.quiet {
        print!("{md}");
        eprintln!("simrun: wrote {}", a.out.display());
    }
    Ok(())
}
