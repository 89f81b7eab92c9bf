//! Reports: tables made from what the experiment wrote, never from flying.
//!
//! Modules:
//! - [`table6`]: the paper's Table 6 from result files (one run per map and method, McNemar's test of
//!   `ours` against each other method), `results/<runs>.md` and the README's compact copy, and the
//!   report of Tables 1 and 5 from weights files.
//! - [`depth_vs_crashes`]: issue 34's analysis, Spearman's rho of each open-loop metric against the
//!   failure rate per protocol with paired bootstrap intervals, the population's tables and the
//!   scatter plots, `results/depth-vs-crashes.md` and `-<protocol>.svg`/`.png` beside it.
//! - [`sweep`]: a grid's report (`simrun sweep`): rates and paired tests per design and method, the
//!   selection, calibration, acceptance, ladder and detection sections, and the plot.
//! - [`splits`]: issue 50's diagnosis, the same rho computed from several test splits' open-loop
//!   files, each split's difference from a baseline split with its paired bootstrap interval.
//! - [`readme`]: the README's blocks that reports write between marker lines.
//! - [`curves`]: the learned methods' learning curves from their training logs,
//!   `results/models/curves.md` and its plots.
//! - [`envelope`]: the safe-speed envelope's report from its cells (`simrun envelope`): rates and
//!   paired tests per method and speed, each method's safe speed and 10 % speed, and the figure of
//!   failure rate against speed.
//!
//! - [`flying_nets`]: issue 50's training experiment, `results/flying-nets.md`: its stages' rates and
//!   paired tests, hypotheses, checkpoints and best arm, error by distance, learning curves, the
//!   final weights' verdict and the figure of failure by round.
//!
//! It reads result files through `simrun_experiment::results` and evaluates weights through
//! `simrun_learning`, and reads training logs as `simrun train` wrote them; it must not fly, train
//! or know command lines.

pub mod curves;
pub mod depth_vs_crashes;
pub mod envelope;
pub mod flying_nets;
pub mod readme;
pub mod splits;
pub mod sweep;
pub mod table6;

#[cfg(test)]
mod tests {
    #[test]
    fn every_map_of_the_papers_tables_is_a_simrun_map() {
        for (map, _) in simrun_paper::MAPS {
            assert!(simrun_maps::MAPS.contains(&map), "{map}");
        }
    }
}
