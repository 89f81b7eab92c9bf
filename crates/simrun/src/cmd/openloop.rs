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
    print!(
        "{}",
        openloop::run(&a.spec, &simrun_progress::Bar::new(a.quiet))?
    );
    Ok(())
}
