//! The regression gate (`simrun gate`). Reruns a suite for each gated method and compares every flight
//! with the committed baseline (`results/baseline/<suite>_<method>.json`).
//!
//! It fails (exit 1, with a report) when
//! - a method collides more than its baseline: paired one-sided McNemar exact test over all the suite's
//!   flights (maps pooled), p < 0.05; or
//! - a method fails more than its baseline (does not reach the goal: collisions and timeouts), by the
//!   same test; or
//! - any flight's outcome changed although the world, scenario and physics code and the settings are the
//!   same as the baseline's (equal fingerprints), unless `--accept-changes` says the change is wanted.
//!
//! `--update` rewrites the baselines on purpose.

use crate::results::{read_results, write_result};
use crate::run::Progress;
use anyhow::{Context, Result, bail};
use simrun_harness::{ResultFile, compare, stats};
use std::path::PathBuf;

/// The suite of the measuring protocol's gate (`scenarios/primitives-gate.toml`: the protocol at
/// speed, the primitives rule at 5 m/s, on City's and Neighborhood's first 100 `ci` routes, sized
/// by `simrun power`), flown with the ideal camera.
pub const PROTOCOL_SUITE: &str = "primitives-gate";
/// The same protocol's gate of the paper's network with its committed weights
/// (`scenarios/primitives-gate-ours.toml`: Neighborhood's first 25 routes, sized by CI's time).
pub const NET_SUITE: &str = "primitives-gate-ours";
/// The gate of the 3 m/s clearance protocol the measuring protocol was before
/// (`scenarios/measuring-gate.toml`, `depth255` and `ours`). Still flown by default: under the
/// protocol at speed `ours` times out on every flight of [`NET_SUITE`], so only a flight that
/// newly reaches its goal or collides would show there, while here it collides on most flights and
/// any change of its flying shows.
pub const SLOW_PROTOCOL_SUITE: &str = "measuring-gate";

/// The methods gated on `suite` unless told otherwise: `depth255` on [`PROTOCOL_SUITE`], `ours`
/// on [`NET_SUITE`], both on [`SLOW_PROTOCOL_SUITE`], and on any other suite the registry's gated
/// cameras.
pub fn default_methods(suite: &str) -> Vec<String> {
    let names = match suite {
        PROTOCOL_SUITE => vec!["depth255"],
        NET_SUITE => vec!["ours"],
        SLOW_PROTOCOL_SUITE => vec!["depth255", "ours"],
        _ => simrun_methods::registry::gated(),
    };
    names.into_iter().map(String::from).collect()
}

/// The suites `simrun gate` flies unless told otherwise: the paper's protocol on `ci`, the
/// measuring protocol on [`PROTOCOL_SUITE`] and [`NET_SUITE`], and the 3 m/s clearance protocol on
/// [`SLOW_PROTOCOL_SUITE`].
pub fn default_suites() -> Vec<&'static str> {
    vec!["ci", PROTOCOL_SUITE, NET_SUITE, SLOW_PROTOCOL_SUITE]
}

/// The gates `simrun gate` flies: `suite` alone when given, else `ci` alone when `methods` are
/// given, else the [`default_suites`]; each with `methods`, or its [`default_methods`] when none
/// are given. `template` gives the rest (baselines, update, threads, worlds).
pub fn gates(suite: Option<&str>, methods: &[String], template: &Gate) -> Vec<Gate> {
    let suites: Vec<String> = match suite {
        Some(s) => vec![s.to_string()],
        None if !methods.is_empty() => vec!["ci".to_string()],
        None => default_suites().into_iter().map(String::from).collect(),
    };
    suites
        .into_iter()
        .map(|suite| Gate {
            methods: if methods.is_empty() {
                default_methods(&suite)
            } else {
                methods.to_vec()
            },
            suite,
            ..template.clone()
        })
        .collect()
}

/// Run several gates and join their verdicts: each suite's report under its name, and each failure
/// prefixed with its suite.
pub fn run_all(gates: &[Gate], progress: &dyn Progress) -> Result<Verdict> {
    let mut all = Verdict::default();
    for gate in gates {
        let v = run(gate, progress)?;
        all.report += &format!("suite {}:\n{}", gate.suite, v.report);
        all.failures.extend(
            v.failures
                .into_iter()
                .map(|f| format!("{} {f}", gate.suite)),
        );
    }
    Ok(all)
}

/// What to gate.
#[derive(Clone, Debug, Default)]
pub struct Gate {
    /// Suite name or file ([`crate::spec::load_suite`]).
    pub suite: String,
    pub methods: Vec<String>,
    /// Directory of the committed baselines (`<suite>_<method>.json`).
    pub baseline: PathBuf,
    /// Rewrite the baselines with this run's outcomes.
    pub update: bool,
    /// Outcome changes are intended: gate on McNemar only.
    pub accept_changes: bool,
    pub threads: Option<usize>,
    pub worlds: Option<PathBuf>,
}

/// What the gate found: a table of every method and map, and the reasons it fails (none: it passes).
#[derive(Clone, Debug, Default)]
pub struct Verdict {
    pub report: String,
    pub failures: Vec<String>,
}

impl Verdict {
    /// The gate's last words: that it passed, or a `FAIL` line per failure.
    pub fn conclusion(&self) -> String {
        if self.failures.is_empty() {
            return "gate passed: no method collides or fails more than its baseline".into();
        }
        let lines: Vec<String> = self.failures.iter().map(|f| format!("FAIL {f}")).collect();
        lines.join("\n")
    }
}

/// Rerun the suite for every gated method and judge it against its baseline (or, with `update`,
/// write the baselines).
pub fn run(a: &Gate, progress: &dyn Progress) -> Result<Verdict> {
    let suite = crate::spec::load_suite(&a.suite)?;
    let mut failures = Vec::new();
    let mut report = String::new();
    report.push_str(&header());
    for method in &a.methods {
        // The suite's protocol (planner rule, depth units) and the method's modelled latency.
        let spec = crate::spec::RunSpec {
            map: "all".into(),
            method: method.clone(),
            suite: a.suite.clone(),
            threads: a.threads,
            worlds: a.worlds.clone(),
            ..Default::default()
        };
        let plan = spec.plan()?;
        let new = plan.execute(None, false, &crate::record::RecordOpts::default(), progress)?;
        let path = a.baseline.join(format!("{}_{method}.json", suite.name));
        if a.update {
            write_result(&path, &new)?;
            report.push_str(&format!(
                "{method:<15} baseline written to {}\n",
                path.display()
            ));
            continue;
        }
        if !path.exists() {
            bail!(
                "no baseline {} for method {method}: run `simrun gate --suite {} --update` and commit it",
                path.display(),
                a.suite
            );
        }
        let base = read_results(&path)?;
        let verdict = judge(&base, &new, a.accept_changes, &mut report)?;
        if let Some(why) = verdict {
            failures.push(format!("{method}: {why}"));
        }
    }
    Ok(Verdict { report, failures })
}

/// The report's header line.
fn header() -> String {
    format!(
        "{:<15} {:<13} {:>7} {:>10} {:>10} {:>6} {:>6} {:>10} {:>10} {:>10} {:>6} {:>6} {:>10} {:>9}\n",
        "method",
        "map",
        "flights",
        "base coll%",
        "new coll%",
        "fixed",
        "broke",
        "p(worse)",
        "base fail%",
        "new fail%",
        "fixed",
        "broke",
        "p(worse)",
        "changed"
    )
}

/// A model gated against a result file (`simrun gate --method M --against FILE`): `method` flies the
/// file's suite, maps and protocol (its planner rule and depth units; the latency is the method's
/// own, as a run of it would have), and fails when it collides or fails more than the file's
/// method on the same flights (paired one-sided McNemar exact test, maps pooled, p < 0.05).
pub fn against(
    method: &str,
    weights: Option<&std::path::Path>,
    file: &std::path::Path,
    threads: Option<usize>,
    progress: &dyn Progress,
) -> Result<Verdict> {
    let base = read_results(file)?;
    if base.shard.is_some() {
        bail!(
            "{}: a shard's file; gate against the merged run (`simrun merge`)",
            file.display()
        );
    }
    let maps: Vec<String> = base.runs.iter().map(|r| r.map.clone()).collect();
    if maps.is_empty() {
        bail!("{}: the result file has no runs", file.display());
    }
    let mut settings = base.settings.clone();
    settings.latency = simrun_methods::modelled_latency_ms(method) / 1000.0;
    settings.latency_profile = None;
    let mut plan = crate::run::Plan::new(
        base.suite.clone(),
        settings,
        (method, weights),
        &maps,
        None,
        threads,
    )
    .with_context(|| format!("gating `{method}` against {}", file.display()))?;
    if let Some(ms) = plan.measured_latency_ms {
        plan.settings.latency = ms / 1000.0;
    }
    // The clearance rule's reaction time includes the method's latency.
    // (Refreshing keeps the file's threat distance: the one given here is not used.)
    plan.settings.planner.rule = plan
        .settings
        .planner
        .rule
        .refreshed(&crate::spec::rule_inputs(
            crate::spec::DEFAULT_THREAT_DISTANCE,
            &plan.settings,
        ));
    if plan.fingerprint() != base.fingerprint {
        progress.note(&format!(
            "{} was flown by a simulator with another fingerprint ({}; this one {}): its flights may differ from these",
            file.display(),
            base.fingerprint,
            plan.fingerprint()
        ));
    }
    let new = plan.execute(None, false, &crate::record::RecordOpts::default(), progress)?;
    let mut report = header();
    let mut failures = vec![];
    if let Some(why) = judge(&base, &new, true, &mut report)? {
        failures.push(format!(
            "{} against {} ({}): {why}",
            new.method,
            base.method,
            file.display()
        ));
    }
    Ok(Verdict { report, failures })
}

/// Compare a run with its baseline; `Some(reason)` when the gate must fail.
fn judge(
    base: &ResultFile,
    new: &ResultFile,
    accept_changes: bool,
    report: &mut String,
) -> Result<Option<String>> {
    let same_definition = base.fingerprint == new.fingerprint && base.settings == new.settings;
    let (mut b, mut c, mut fb, mut fc, mut changed, mut n) = (0, 0, 0, 0, 0, 0);
    let row = |method: &str,
               map: &str,
               n: usize,
               rates: [String; 4],
               p: &simrun_harness::Paired,
               ch: usize| {
        format!(
            "{:<15} {:<13} {:>7} {:>10} {:>10} {:>6} {:>6} {:>10.3e} {:>10} {:>10} {:>6} {:>6} {:>10.3e} {:>9}\n",
            method,
            map,
            n,
            rates[0],
            rates[1],
            p.only_a,
            p.only_b,
            p.p_b_worse,
            rates[2],
            rates[3],
            p.fail_only_a,
            p.fail_only_b,
            p.p_fail_b_worse,
            ch
        )
    };
    for r in &new.runs {
        let Some(br) = base.runs.iter().find(|x| x.map == r.map) else {
            bail!("baseline has no run for map {}; update the baseline", r.map);
        };
        let p = compare(br, r).map_err(anyhow::Error::msg)?;
        let ch = br
            .flights
            .iter()
            .zip(&r.flights)
            .filter(|(x, y)| x.outcome != y.outcome)
            .count();
        let pct = |v: f64| format!("{:.2}", 100.0 * v);
        report.push_str(&row(
            &new.method,
            &r.map,
            p.flights,
            [
                pct(br.summary.collision_rate),
                pct(r.summary.collision_rate),
                pct(br.summary.failure_rate()),
                pct(r.summary.failure_rate()),
            ],
            &p,
            ch,
        ));
        b += p.only_a;
        c += p.only_b;
        fb += p.fail_only_a;
        fc += p.fail_only_b;
        changed += ch;
        n += p.flights;
    }
    let p = stats::mcnemar_exact_one_sided(b, c);
    let pf = stats::mcnemar_exact_one_sided(fb, fc);
    let pooled = simrun_harness::Paired {
        map: "(all maps)".into(),
        a: base.method.clone(),
        b: new.method.clone(),
        flights: n,
        both_collided: 0,
        only_a: b,
        only_b: c,
        neither: 0,
        p_two_sided: stats::mcnemar_exact(b, c),
        p_b_worse: p,
        fail_only_a: fb,
        fail_only_b: fc,
        p_fail_two_sided: stats::mcnemar_exact(fb, fc),
        p_fail_b_worse: pf,
    };
    let blank = || String::new();
    report.push_str(&row(
        &new.method,
        "(all maps)",
        n,
        [blank(), blank(), blank(), blank()],
        &pooled,
        changed,
    ));
    if p < 0.05 {
        return Ok(Some(format!(
            "collides more than its baseline: {c} flights newly collide, {b} no longer do, one-sided McNemar exact p = {p:.3e} < 0.05"
        )));
    }
    if pf < 0.05 {
        return Ok(Some(format!(
            "fails more than its baseline (collisions and timeouts): {fc} flights newly fail, {fb} no longer do, one-sided McNemar exact p = {pf:.3e} < 0.05"
        )));
    }
    if changed > 0 && same_definition && !accept_changes {
        return Ok(Some(format!(
            "{changed} flight outcomes changed although the world, scenario and physics code and the settings are the baseline's (fingerprint {}); if the change is intended pass --accept-changes or --update",
            new.fingerprint
        )));
    }
    Ok(None)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn names(g: &[Gate]) -> Vec<(String, Vec<String>)> {
        g.iter()
            .map(|g| (g.suite.clone(), g.methods.clone()))
            .collect()
    }

    #[test]
    fn the_default_gates_are_both_protocols_and_named_methods_gate_ci_alone() {
        let t = Gate {
            baseline: "b".into(),
            threads: Some(3),
            ..Default::default()
        };
        let cameras: Vec<String> = simrun_methods::registry::gated()
            .into_iter()
            .map(String::from)
            .collect();
        let g = gates(None, &[], &t);
        assert_eq!(
            names(&g),
            vec![
                ("ci".to_string(), cameras.clone()),
                (PROTOCOL_SUITE.to_string(), vec!["depth255".into()]),
                (NET_SUITE.to_string(), vec!["ours".into()]),
                (
                    SLOW_PROTOCOL_SUITE.to_string(),
                    vec!["depth255".into(), "ours".into()]
                ),
            ]
        );
        assert!(
            g.iter()
                .all(|g| g.baseline == std::path::Path::new("b") && g.threads == Some(3))
        );
        let m = vec!["straight".to_string()];
        assert_eq!(names(&gates(None, &m, &t)), vec![("ci".into(), m.clone())]);
        assert_eq!(
            names(&gates(Some("mine.toml"), &[], &t)),
            vec![("mine.toml".into(), cameras)]
        );
        // Each protocol suite, named alone, flies its own methods.
        assert_eq!(
            names(&gates(Some(NET_SUITE), &[], &t)),
            vec![(NET_SUITE.to_string(), vec!["ours".into()])]
        );
    }
}
