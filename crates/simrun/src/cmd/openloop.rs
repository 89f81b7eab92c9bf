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
    let bar = std::sync::Arc::new(simrun_progress::Bar::new(a.quiet));
    // Estimators are what a journal (--out) keeps: without one, the same command again starts over.
    let journal = a.spec.out.as_deref().map(openloop::journal_path);
    let (go_on, finishing) = match journal {
        Some(_) => (
            crate::interrupt::GoOn::Resume,
            "the estimator being evaluated finishes and is journalled",
        ),
        None => (
            crate::interrupt::GoOn::Again,
            "nothing is journalled without --out: the evaluation ends at the next sample",
        ),
    };
    let stop = crate::interrupt::install(
        go_on,
        finishing,
        bar.clone(),
        crate::interrupt::estimators_kept(journal, a.spec.estimators.len()),
    );
    print!("{}", openloop::run(&a.spec, &*bar, &stop)?);
    Ok(())
}
