//! The paper's Table 6 from result files: one run per (map, method) ([`Cells`]), the columns and the
//! paper's rates from the method registry, McNemar's exact test of `ours` against each other method,
//! the Markdown of `results/<runs>.md` and of the README's compact copy between its markers.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use simrun_harness::{MapRun, ResultFile, compare};

/// The paper's Table 6 columns: our method names and the paper's headers (from the method registry).
pub fn table6_columns() -> Vec<(&'static str, &'static str)> {
    simrun_methods::registry::table6_columns()
        .into_iter()
        .filter(|(_, t)| t.paper.is_some())
        .map(|(m, t)| (m, t.header))
        .collect()
}

/// Extra columns shown when their runs exist (registry methods with a column the paper lacks).
pub fn table6_extra() -> Vec<(&'static str, &'static str)> {
    simrun_methods::registry::table6_columns()
        .into_iter()
        .filter(|(_, t)| t.paper.is_none())
        .map(|(m, t)| (m, t.header))
        .collect()
}

/// The paper's Table 6 (AirSim, %): per map, its rates in the order of [`table6_columns`].
pub fn paper_table6() -> Vec<(&'static str, &'static str, Vec<f64>)> {
    let cols = simrun_methods::registry::table6_columns();
    simrun_paper::MAPS
        .iter()
        .enumerate()
        .map(|(k, (map, title))| {
            let rates = cols
                .iter()
                .filter_map(|(_, t)| t.paper.map(|r| r[k]))
                .collect();
            (*map, *title, rates)
        })
        .collect()
}

pub fn map_title(map: &str) -> String {
    paper_table6()
        .iter()
        .find(|(m, _, _)| *m == map)
        .map_or_else(|| map.to_string(), |(_, t, _)| t.to_string())
}

pub fn rate_cell(r: &MapRun) -> String {
    let s = &r.summary;
    format!(
        "{:.2} [{:.2}, {:.2}]",
        100.0 * s.collision_rate,
        100.0 * s.collision_rate_ci95[0],
        100.0 * s.collision_rate_ci95[1]
    )
}

/// A rate cell with the flight's timeouts beside it: a method that never arrives must not look safe.
pub fn rate_timeout_cell(r: &MapRun) -> String {
    format!("{} ({} t/o)", rate_cell(r), r.summary.timeouts)
}

/// Success % with its interval, then collision % and timeout %: `87.50 [80.1, 92.5] / 10.00 / 2.50`.
pub fn outcome_cell(r: &MapRun) -> String {
    let m = &r.summary;
    let [lo, hi] = m.success_ci95();
    format!(
        "{:.2} [{:.1}, {:.1}] / {:.2} / {:.2}",
        100.0 * m.success_rate(),
        100.0 * lo,
        100.0 * hi,
        100.0 * m.collision_rate,
        100.0 * m.timeout_rate()
    )
}

/// The rate plot's rows: one per run.
pub fn rate_rows<'a>(runs: impl Iterator<Item = &'a MapRun>) -> Vec<simrun_record::RateRow> {
    runs.map(|r| simrun_record::RateRow {
        map: r.map.clone(),
        method: r.method.clone(),
        rate: r.summary.collision_rate,
        lo: r.summary.collision_rate_ci95[0],
        hi: r.summary.collision_rate_ci95[1],
    })
    .collect()
}

/// One run per (map, method), with the file it came from.
pub struct Cells {
    pub runs: BTreeMap<(String, String), (MapRun, usize)>,
    pub files: Vec<(PathBuf, ResultFile)>,
}

/// Why the file at `p` holds no flights: a table cell of it would show a 0.00 % rate as if flown.
fn no_flights(p: &Path, f: &ResultFile) -> String {
    let why = match &f.shard {
        Some(s) if s.flights(f.suite.flights).is_empty() => format!(
            "it is shard {} of {} of a run of {} flights per map, and none of them falls to this shard; tabulate the merged run (simrun merge) instead",
            s.index, s.count, f.suite.flights
        ),
        Some(s) => format!(
            "it is shard {} of {}, interrupted before its first map was done; finish it with --resume",
            s.index, s.count
        ),
        None => "it is no finished run".into(),
    };
    format!(
        "{}: the file holds no flights, so there is nothing to tabulate: {why}",
        p.display()
    )
}

impl Cells {
    pub fn read(paths: &[PathBuf]) -> Result<Cells> {
        let mut cells = Cells {
            runs: BTreeMap::new(),
            files: vec![],
        };
        for p in paths {
            let file = simrun_experiment::results::read_results(p)?;
            if file.runs.iter().all(|r| r.flights.is_empty()) {
                bail!("{}", no_flights(p, &file));
            }
            for r in file.runs.clone() {
                let key = (r.map.clone(), r.method.clone());
                if let Some((_, other)) = cells.runs.get(&key) {
                    bail!(
                        "{} and {} both hold map {} with method {}",
                        cells.files[*other].0.display(),
                        p.display(),
                        key.0,
                        key.1
                    );
                }
                cells.runs.insert(key, (r, cells.files.len()));
            }
            cells.files.push((p.clone(), file));
        }
        // Cells are only comparable on the same flights.
        let mut suites = cells
            .files
            .iter()
            .map(|(p, f)| (p, (&f.suite.name, f.suite.seed, f.suite.flights)));
        if let Some((p0, s0)) = suites.next()
            && let Some((p, s)) = suites.find(|(_, s)| *s != s0)
        {
            bail!(
                "{} flies suite {} seed {} ({} flights per map) but {} flies suite {} seed {} ({}): not the same flights",
                p0.display(),
                s0.0,
                s0.1,
                s0.2,
                p.display(),
                s.0,
                s.1,
                s.2
            );
        }
        Ok(cells)
    }

    pub fn get(&self, map: &str, method: &str) -> Option<&MapRun> {
        self.runs
            .get(&(map.to_string(), method.to_string()))
            .map(|(r, _)| r)
    }

    pub fn file_of(&self, map: &str, method: &str) -> Option<&(PathBuf, ResultFile)> {
        self.runs
            .get(&(map.to_string(), method.to_string()))
            .map(|(_, i)| &self.files[*i])
    }

    /// Table 6's columns: the paper's six, then the extra ones that have runs.
    pub fn columns(&self) -> Vec<(&'static str, &'static str)> {
        table6_columns()
            .iter()
            .copied()
            .chain(
                table6_extra()
                    .iter()
                    .copied()
                    .filter(|(m, _)| self.runs.keys().any(|(_, rm)| rm == m)),
            )
            .collect()
    }

    /// Maps in the paper's order first, then any others.
    pub fn maps(&self) -> Vec<String> {
        let mut maps: Vec<String> = paper_table6()
            .iter()
            .map(|(m, _, _)| m.to_string())
            .filter(|m| self.runs.keys().any(|(rm, _)| rm == m))
            .collect();
        for (m, _) in self.runs.keys() {
            if !maps.contains(m) {
                maps.push(m.clone());
            }
        }
        maps
    }
}

/// The command that writes the README's Table 6 blocks.
pub const BY: &str = "simrun table --paper";

/// The compact Table 6 of the README: our rates per map and method, and one row of the paper's.
pub fn readme_table6(cells: &Cells) -> String {
    let columns = cells.columns();
    let mut md = String::from("| map |");
    for (m, _) in &columns {
        let extra = if table6_extra().iter().any(|(e, _)| e == m) {
            " (extra)"
        } else if *m == "depth10" {
            " (no return)"
        } else {
            ""
        };
        let _ = write!(md, " {m}{extra} |");
    }
    md.push_str("\n|---|");
    md.push_str(&"---|".repeat(columns.len()));
    md.push('\n');
    for (map, title, _) in &paper_table6() {
        let _ = write!(md, "| {title} |");
        for (m, _) in &columns {
            match cells.get(map, m) {
                Some(r) => {
                    let _ = write!(md, " {} |", rate_timeout_cell(r));
                }
                None => md.push_str(" not run |"),
            }
        }
        md.push('\n');
    }
    md.push_str("| *paper (AirSim)* |");
    for (m, _) in &columns {
        // The paper's rates are in `table6_columns()` order; extra columns have none.
        match table6_columns().iter().position(|(c, _)| c == m) {
            Some(i) => {
                let rates: Vec<String> = paper_table6()
                    .iter()
                    .map(|(_, _, r)| format!("{:.2}", r[i]))
                    .collect();
                let _ = write!(md, " *{}* |", rates.join(" / "));
            }
            None => md.push_str(" |"),
        }
    }
    md.push('\n');
    md
}

/// The eight ablation variants of Table 5, in the paper's row order.
pub fn ablation_files(models: &Path) -> Vec<PathBuf> {
    ["", "P", "A", "S", "PA", "PS", "AS", "PAS"]
        .iter()
        .map(|tag| {
            models.join("ablations").join(format!(
                "ours-{}.bin",
                if tag.is_empty() { "none" } else { tag }
            ))
        })
        .collect()
}

pub fn table6_markdown(cells: &Cells, results: &Path, name: &str) -> String {
    let mut md = String::from("# Table 6: collision rate in simrun's worlds\n\n");
    let first = cells.files.first().map(|(_, f)| f);
    match first {
        Some(f) => {
            let _ = writeln!(
                md,
                "Collision rate % [95 % Wilson interval] (flights that timed out: reached neither the goal \
                 nor an obstacle), {} flights per map (suite `{}`, seed {}, altitude mode `{}`, canopy {}, \
                 route altitude {}); every method flies the same flights. Written by \
                 `simrun table --paper --runs {name}` from `{}`.\n",
                f.suite.flights,
                f.suite.name,
                f.suite.seed,
                f.suite.altitude_mode.name(),
                if f.suite.canopy { "on" } else { "off" },
                f.suite
                    .altitude
                    .map_or("from each world file".to_string(), |[lo, hi]| format!(
                        "{lo}-{hi} m"
                    )),
                results.join(name).display()
            );
        }
        None => md.push_str("No runs yet.\n\n"),
    }
    let columns = cells.columns();
    let header = |md: &mut String, cols: &[(&str, &str)]| {
        md.push_str("| Map |");
        for (_, h) in cols {
            let _ = write!(md, " {h} |");
        }
        md.push_str("\n|---|");
        md.push_str(&"---|".repeat(cols.len()));
        md.push('\n');
    };
    header(&mut md, &columns);
    let maps: Vec<String> = paper_table6()
        .iter()
        .map(|(m, _, _)| m.to_string())
        .chain(
            cells
                .maps()
                .into_iter()
                .filter(|m| !paper_table6().iter().any(|(p, _, _)| p == m)),
        )
        .collect();
    let mut missing = vec![];
    for map in &maps {
        let _ = write!(md, "| {} |", map_title(map));
        for (m, _) in &columns {
            match cells.get(map, m) {
                Some(r) => {
                    let _ = write!(md, " {} |", rate_timeout_cell(r));
                }
                None => {
                    md.push_str(" not run |");
                    missing.push((map.clone(), m.to_string()));
                }
            }
        }
        md.push('\n');
    }
    md.push_str("\nThe paper's Table 6 (AirSim, %):\n\n");
    header(&mut md, &table6_columns());
    for (_, title, rates) in &paper_table6() {
        let _ = write!(md, "| {title} |");
        for r in rates {
            let _ = write!(md, " {r:.2} |");
        }
        md.push('\n');
    }
    md.push_str(
        "\nOurs against each method, per map, on the same flights: McNemar's exact two-sided p \
         (flights where only ours collided / only the other method collided):\n\n",
    );
    let others: Vec<(&str, &str)> = columns
        .iter()
        .copied()
        .filter(|(m, _)| *m != "ours")
        .collect();
    header(&mut md, &others);
    for map in &maps {
        let _ = write!(md, "| {} |", map_title(map));
        for (m, _) in &others {
            let cell = match (cells.get(map, "ours"), cells.get(map, m)) {
                (Some(o), Some(x)) => match compare(o, x) {
                    Ok(p) => format!("{:.2e} ({} / {})", p.p_two_sided, p.only_a, p.only_b),
                    Err(e) => format!("not paired: {e}"),
                },
                _ => "-".into(),
            };
            let _ = write!(md, " {cell} |");
        }
        md.push('\n');
    }
    if !cells.runs.is_empty() {
        let _ = writeln!(
            md,
            "\n![Collision rate per map and method, 95 % intervals]({name}.svg)"
        );
    }
    md.push_str("\nWhere each column comes from:\n\n");
    let fingerprint = first.map(|f| simrun_experiment::results::fingerprint_of(&f.suite));
    for (m, h) in &columns {
        let files: Vec<&(PathBuf, ResultFile)> = maps
            .iter()
            .filter_map(|map| cells.file_of(map, m))
            .fold(vec![], |mut v, f| {
                if !v.iter().any(|g: &&(PathBuf, ResultFile)| g.0 == f.0) {
                    v.push(f);
                }
                v
            });
        for (p, f) in files {
            let mut notes = vec![];
            if Some(&f.fingerprint) != fingerprint.as_ref() {
                notes.push("**stale: flown by a simulator with another fingerprint**".to_string());
            }
            if let Some(w) = &f.weights {
                let path = w.rsplit_once('#').map_or(w.as_str(), |(p, _)| p);
                let now = std::fs::read(path)
                    .ok()
                    .map(|b| format!("{:016x}", simrun_hash::fnv1a64(&b)));
                if now.as_deref() != simrun_experiment::results::digest_of(w) {
                    notes.push(format!("**stale: `{path}` now holds other weights**"));
                }
            }
            let maps_here: Vec<&str> = f.runs.iter().map(|r| r.map.as_str()).collect();
            let _ = writeln!(
                md,
                "- {h}: `{}` (maps {}; method `{}`{}, latency {} ms, git {}){}",
                p.display(),
                maps_here.join(", "),
                f.method,
                f.weights
                    .as_ref()
                    .map_or(String::new(), |w| format!(", weights `{w}`")),
                f.settings.latency * 1000.0,
                f.git_revision,
                if notes.is_empty() {
                    String::new()
                } else {
                    format!(" {}", notes.join("; "))
                }
            );
        }
    }
    if !missing.is_empty() {
        md.push_str("\nNot run yet (one command each, from the repository root):\n\n");
        for (map, m) in &missing {
            let _ = writeln!(
                md,
                "- `simrun --map {map} --method {m} --out {}`",
                results.join(name).join(format!("{m}_{map}.json")).display()
            );
        }
    }
    md
}

/// A table of maps (rows) by methods (columns), each cell `cell(run)` or `-`.
fn map_table(md: &mut String, cells: &Cells, methods: &[String], cell: fn(&MapRun) -> String) {
    md.push_str("| Map |");
    for m in methods {
        let _ = write!(md, " {m} |");
    }
    md.push_str("\n|---|");
    md.push_str(&"---|".repeat(methods.len()));
    md.push('\n');
    for map in cells.maps() {
        let _ = write!(md, "| {} |", map_title(&map));
        for m in methods {
            let c = cells.get(&map, m).map_or("-".into(), cell);
            let _ = write!(md, " {c} |");
        }
        md.push('\n');
    }
}

/// The Markdown table of result `files`: returned, or written to `out` with the rate plot beside it
/// (`out` with `.svg` and `.png`; none of the three may be one of the inputs).
pub fn write_results_table(files: &[PathBuf], out: Option<&Path>) -> Result<String> {
    if let Some(md) = out {
        // The plot goes beside it: `d/` would put `d.svg` outside the directory.
        simrun_experiment::results::check_not_directory(
            md,
            "--markdown",
            "the Markdown file's path",
            "table.md",
        )?;
        let inputs: Vec<&Path> = files.iter().map(|p| p.as_path()).collect();
        let outputs = [
            md.to_path_buf(),
            md.with_extension("svg"),
            md.with_extension("png"),
        ];
        simrun_experiment::results::check_outputs_distinct(&outputs, &inputs)?;
    }
    let md = results_markdown(&Cells::read(files)?, out)?;
    if let Some(path) = out {
        std::fs::write(path, &md).with_context(|| format!("cannot write {}", path.display()))?;
    }
    Ok(md)
}

/// A Markdown table of result files: collision rate per map (rows) and method (columns), with 95 %
/// intervals and timeouts, then success, collision and timeout rates. With `plot`, the rate plot is
/// drawn beside that Markdown file and embedded; without, the plots each run drew beside its result
/// file are embedded.
pub fn results_markdown(cells: &Cells, plot: Option<&Path>) -> Result<String> {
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
    md.push_str("\n\n");
    map_table(&mut md, cells, &methods, rate_timeout_cell);
    // Every flight counted once: success (reached the goal), collision, timeout.
    md.push_str("\nSuccess % [95 % Wilson interval] / collision % / timeout %\n\n");
    map_table(&mut md, cells, &methods, outcome_cell);
    match plot {
        Some(md_path) => {
            let svg = md_path.with_extension("svg");
            simrun_record::rate_plot(
                &svg,
                &md_path.with_extension("png"),
                &rate_rows(cells.runs.values().map(|(r, _)| r)),
            )?;
            let name = svg.file_name().map(|n| n.to_string_lossy().into_owned());
            let _ = write!(
                md,
                "\n![Collision rate per map and method]({})\n",
                name.unwrap_or_default()
            );
        }
        None => {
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
        }
    }
    Ok(md)
}

/// Write the paper's tables from what is under `results`: `<results>/<name>.md` (Table 6, with its
/// plot) from `<results>/<name>/*.json`, the README's copy of it between the `<name>` markers, and
/// with `data` (a dataset directory) Tables 1 and 5 from the weights in `<results>/models/` evaluated
/// on its test split. Returns one line per file written or left, for the caller to print.
pub fn write_paper(
    results: &Path,
    name: &str,
    data: Option<&Path>,
    progress: &dyn simrun_learning::learn::TrainProgress,
) -> Result<Vec<String>> {
    if name.is_empty() || name.contains(['/', '\\']) || name.starts_with('.') {
        bail!(
            "--runs `{name}`: give a directory name under {}",
            results.display()
        );
    }
    let dir = results.join(name);
    let mut paths: Vec<PathBuf> = match std::fs::read_dir(&dir) {
        Ok(rd) => rd
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.extension().is_some_and(|x| x == "json"))
            .collect(),
        Err(e) => bail!("cannot read {}: {e}", dir.display()),
    };
    paths.sort();
    let cells = Cells::read(&paths)?;
    let md = table6_markdown(&cells, results, name);
    let out = results.join(format!("{name}.md"));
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
    let mut report = vec![format!(
        "{} written: {} of {} cells ({} extra) from {} result files in {}",
        out.display(),
        count(&table6_columns()),
        paper_table6().len() * table6_columns().len(),
        count(&table6_extra()),
        cells.files.len(),
        dir.display()
    )];
    // The copies of Table 6 in the README and the guide, between their markers, so that they
    // cannot go stale.
    let root = results.parent().unwrap_or(Path::new(""));
    for doc in crate::readme::documents(root) {
        if crate::readme::update(&doc, name, BY, &readme_table6(&cells))? {
            report.push(format!("{}: `{name}` block updated", doc.display()));
        }
    }
    let Some(data) = data else {
        report.push("tables 1 and 5 not rewritten: they need the dataset (--data DIR)".into());
        return Ok(report);
    };
    let models = results.join("models");
    let paper_methods = ["pix2pix", "pix2pix-flow", "cyclegan", "ours"];
    for (kind, file, weights) in [
        (
            simrun_learning::learn::TableKind::Table1,
            "table1.md",
            table1_files(&models, &paper_methods),
        ),
        (
            simrun_learning::learn::TableKind::Table5,
            "table5.md",
            ablation_files(&models),
        ),
    ] {
        let out = results.join(file);
        report.push(simrun_learning::learn::write_table(
            kind, data, &weights, &out, progress,
        )?);
    }
    Ok(report)
}

/// Table 1's weights: each method's `<models>/<m>.bin`, after its earlier weights
/// `<models>/epoch2/<m>.bin` where those are kept (the 2-epoch row beside the longer-trained one)
/// and before its other widths `<models>/<m>-ngf<N>.bin` (CycleGAN retrained at ngf 16), in
/// order of N.
fn table1_files(models: &Path, methods: &[&str]) -> Vec<PathBuf> {
    let mut files = Vec::new();
    for m in methods {
        let earlier = models.join("epoch2").join(format!("{m}.bin"));
        if earlier.exists() {
            files.push(earlier);
        }
        files.push(models.join(format!("{m}.bin")));
        let prefix = format!("{m}-ngf");
        let mut widths: Vec<(usize, PathBuf)> = std::fs::read_dir(models)
            .into_iter()
            .flatten()
            .filter_map(|e| {
                let name = e.ok()?.file_name().into_string().ok()?;
                let n = name.strip_prefix(&prefix)?.strip_suffix(".bin")?;
                Some((n.parse().ok()?, models.join(&name)))
            })
            .collect();
        widths.sort();
        files.extend(widths.into_iter().map(|(_, p)| p));
    }
    files
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn table1_puts_kept_2_epoch_weights_before_the_current_ones() {
        let dir = std::env::temp_dir().join(format!("simrun-table1-{}", std::process::id()));
        std::fs::create_dir_all(dir.join("epoch2")).unwrap();
        std::fs::write(dir.join("epoch2").join("ours.bin"), b"x").unwrap();
        for f in [
            "cyclegan-ngf16.bin",
            "cyclegan-ngf4.bin",
            "cyclegan-ngfx.bin",
            "pix2pix-flow.bin",
        ] {
            std::fs::write(dir.join(f), b"x").unwrap();
        }
        let files = table1_files(&dir, &["pix2pix", "cyclegan", "ours"]);
        let _ = std::fs::remove_dir_all(&dir);
        assert_eq!(
            files,
            vec![
                dir.join("pix2pix.bin"),
                dir.join("cyclegan.bin"),
                dir.join("cyclegan-ngf4.bin"),
                dir.join("cyclegan-ngf16.bin"),
                dir.join("epoch2").join("ours.bin"),
                dir.join("ours.bin"),
            ]
        );
    }

    #[test]
    pub fn table6_reads_every_registered_column() {
        let registered: Vec<&str> = simrun_methods::registry::METHODS
            .iter()
            .filter(|m| m.table6.is_some())
            .map(|m| m.name)
            .collect();
        let shown: Vec<&str> = table6_columns()
            .iter()
            .chain(&table6_extra())
            .map(|(m, _)| *m)
            .collect();
        let mut a = registered.clone();
        let mut b = shown.clone();
        a.sort();
        b.sort();
        assert_eq!(a, b);
        for (_, _, rates) in paper_table6() {
            assert_eq!(rates.len(), table6_columns().len());
        }
        // The paper's City row, in column order (10 m, 255 m, pix2pix, pix2pix-flow, CycleGAN, ours).
        assert_eq!(paper_table6()[1].2, [73.5, 26.0, 34.75, 34.0, 36.5, 26.5]);
    }

    #[test]
    pub fn readme_table_lists_every_paper_cell_and_the_paper_row() {
        let cells = Cells {
            runs: BTreeMap::new(),
            files: vec![],
        };
        let md = readme_table6(&cells);
        assert!(
            md.starts_with("| map | depth10 (no return) | depth255 |"),
            "{md}"
        );
        assert_eq!(md.matches("not run").count(), 24, "{md}");
        assert!(
            md.contains("| *paper (AirSim)* | *58.75 / 73.50 / 70.50 / 82.00* |"),
            "{md}"
        );
        assert!(md.contains("*5.50 / 26.50 / 0.00 / 0.25* |\n"), "{md}");
    }
}
