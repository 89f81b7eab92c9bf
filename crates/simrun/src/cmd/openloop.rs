//! `simrun openloop`: estimators' open-loop metrics on a dataset split (`simrun_learning::openloop`).

use simrun_learning::openloop::{self, Spec};

#[derive(clap::Args, Debug)]
pub struct OpenloopArgs {
    #[command(flatten)]
    spec: Spec,
    #[arg(long, short)]
    quiet: bool,
}

pub fn run(a: OpenloopArgs) -> anyhow::Result<()> {
    use simrun_experiment::results::check_not_directory;
    if let Some(out) = &a.spec.out {
        // Its journal is OUT.jsonl beside it.
        check_not_directory(out, "--out", "the JSON file's path", "openloop.json")?;
    }
    if let Some(md) = &a.spec.markdown {
        check_not_directory(md, "--markdown", "the Markdown file's path", "openloop.md")?;
    }
    print!(
        "{}",
        openloop::run(&a.spec, &simrun_progress::Bar::new(a.quiet))?
    );
    Ok(())
}
