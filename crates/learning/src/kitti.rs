//! The paper's Table 2 for users who have KITTI: weights files evaluated on a list of KITTI raw
//! frames (the Eigen test split by default) with the Eigen/Garg protocol of `simrun_kitti::eval`.
//!
//! Each frame goes through the network as a camera frame would in flight ([`Estimator`]: resized to
//! the network's square input, optical flow from the drive's previous frame for the flow methods),
//! the `size x size` estimate is resized back to the image (bilinear) and scored against the
//! ground truth.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use simrun_kitti::eval::{Metrics, Protocol, Summary, evaluate, resize_bilinear, summarize};
use simrun_kitti::split::Entry;
use simrun_kitti::{DepthMap, GroundTruth, load_sample};
use simrun_nets::{Estimator, NetConfig};

use crate::learn::TrainProgress;

/// What to evaluate.
#[derive(Clone, Debug)]
pub struct KittiSpec {
    /// The raw data's root (the folder holding the date folders).
    pub root: PathBuf,
    pub entries: Vec<Entry>,
    /// `eigen (697 frames)` or the list file, for the table.
    pub list_name: String,
    pub truth: GroundTruth,
    pub protocol: Protocol,
    pub weights: Vec<PathBuf>,
}

/// One weights file's result.
#[derive(Clone, Debug)]
pub struct KittiRow {
    pub cfg: NetConfig,
    pub path: PathBuf,
    /// FNV-1a of the weights file.
    pub digest: u64,
    pub summary: Summary,
}

/// The evaluation: its settings and a row per weights file.
#[derive(Clone, Debug)]
pub struct KittiEval {
    pub spec: KittiSpec,
    pub rows: Vec<KittiRow>,
    /// Frames whose previous frame is not on disk (flow methods then see no motion).
    pub without_previous: usize,
}

/// Evaluate every weights file on every frame.
pub fn evaluate_kitti(spec: &KittiSpec, progress: &dyn TrainProgress) -> Result<KittiEval> {
    if spec.weights.is_empty() {
        bail!("no weights file to evaluate (--weights W.bin)");
    }
    if !spec.root.is_dir() {
        bail!(
            "{}: not a folder (the KITTI raw data's root, holding 2011_09_26/ and the other dates)",
            spec.root.display()
        );
    }
    let device = simrun_nets::cpu();
    let mut nets = Vec::new();
    for path in &spec.weights {
        // Read once: the digest and the network come from the same bytes.
        let bytes =
            std::fs::read(path).with_context(|| format!("cannot read {}", path.display()))?;
        let file = simrun_nets::io::Container::from_bytes(&bytes, path)?;
        let (cfg, net, _) = simrun_nets::model::generator_from_file(file, path, &device)?;
        let est = Estimator::new(cfg, net, device.clone());
        nets.push((est, simrun_hash::fnv1a64(&bytes), Vec::new()));
    }
    let mut without_previous = 0;
    progress.phase("KITTI frames", spec.entries.len(), "frames");
    for entry in &spec.entries {
        let sample = load_sample(&spec.root, entry, spec.truth)?;
        without_previous += usize::from(sample.previous.is_none());
        let (w, h) = (sample.image.width, sample.image.height);
        for (est, _, results) in &mut nets {
            est.reset();
            if let Some(prev) = &sample.previous {
                est.set_previous(&prev.data, w, h);
            }
            let s = est.config().size;
            let depth = est.estimate(&sample.image.data, w, h)?;
            let prediction = DepthMap {
                width: w,
                height: h,
                data: resize_bilinear(&depth, s, s, w, h),
            };
            let r = evaluate(&prediction, &sample.truth, &spec.protocol)
                .map_err(|e| anyhow::anyhow!("{}: {e}", entry.label()))?;
            results.push(r);
        }
        progress.advance(None);
    }
    progress.end_phase();
    let rows = nets
        .into_iter()
        .zip(&spec.weights)
        .map(|((est, digest, results), path)| KittiRow {
            cfg: est.config().clone(),
            path: path.clone(),
            digest,
            summary: summarize(&results),
        })
        .collect();
    Ok(KittiEval {
        spec: spec.clone(),
        rows,
        without_previous,
    })
}

fn cells(m: &Metrics) -> String {
    format!(
        "{:.3} | {:.3} | {:.3} | {:.3} | {:.3} | {:.3} | {:.3}",
        m.rmse, m.abs_rel, m.delta1, m.delta2, m.delta3, m.sq_rel, m.rmse_log
    )
}

impl KittiEval {
    /// One line per weights file, for the terminal.
    pub fn report(&self) -> String {
        let mut s = String::new();
        for r in &self.rows {
            let m = &r.summary.mean;
            let _ = writeln!(
                s,
                "{:<14} RMSE {:.3}  Rel {:.3}  d1 {:.3}  d2 {:.3}  d3 {:.3}  SqRel {:.3}  RMSElog {:.3}  {}",
                r.cfg.kind.name(),
                m.rmse,
                m.abs_rel,
                m.delta1,
                m.delta2,
                m.delta3,
                m.sq_rel,
                m.rmse_log,
                r.path.display()
            );
            if let Some((med, std)) = r.summary.ratio {
                let _ = writeln!(
                    s,
                    "{:<14} median scaling: ratio median {med:.3}, std {std:.3}",
                    ""
                );
            }
        }
        let _ = writeln!(s, "{}", self.settings());
        s
    }

    fn settings(&self) -> String {
        let p = &self.spec.protocol;
        format!(
            "{} frames of {} from {}; ground truth: {}; {}cap {} m; {}; metrics per image, mean over images{}",
            self.rows.first().map_or(0, |r| r.summary.images),
            self.spec.list_name,
            self.spec.root.display(),
            match self.spec.truth {
                GroundTruth::Velodyne => "velodyne points projected with the calibration",
                GroundTruth::Annotated => "annotated depth maps (proj_depth/groundtruth)",
            },
            if p.garg_crop {
                "Garg's crop, "
            } else {
                "no crop, "
            },
            p.cap,
            if p.median_scaling {
                "median scaling per image"
            } else {
                "no median scaling (metric depth as predicted)"
            },
            if self.without_previous > 0 {
                format!(
                    "; {} frame(s) had no previous frame on disk, so the flow methods saw none there",
                    self.without_previous
                )
            } else {
                String::new()
            }
        )
    }

    /// Write [`KittiEval::markdown`] to `path` (its folder made if missing).
    pub fn write_markdown(&self, path: &Path, command: &str) -> Result<()> {
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).with_context(|| format!("{}", dir.display()))?;
        }
        std::fs::write(path, self.markdown(command))
            .with_context(|| format!("cannot write {}", path.display()))
    }

    /// `results/table2.md`: the paper's rows, then ours.
    pub fn markdown(&self, command: &str) -> String {
        let mut s = String::from("# Table 2: KITTI, Eigen split\n\n");
        let _ = writeln!(
            s,
            "Made by `{command}`: {}. The paper's rows are its Table 2 as printed; its Rel of 1.515 for \
             Eigen et al. matches the Sq Rel Eigen et al. report beside this RMSE and these deltas \
             (their Rel is about 0.19). simrun's committed networks are trained in simrun's worlds, not \
             on KITTI.\n",
            self.settings()
        );
        s.push_str("| Method | RMSE (m) | Rel | δ1 | δ2 | δ3 | Sq Rel | RMSE log |\n");
        s.push_str("|---|---:|---:|---:|---:|---:|---:|---:|\n");
        for (name, v) in simrun_paper::TABLE2 {
            let _ = writeln!(
                s,
                "| {name} | {:.3} | {:.3} | {:.3} | {:.3} | {:.3} | - | - |",
                v[0], v[1], v[2], v[3], v[4]
            );
        }
        for r in &self.rows {
            let _ = writeln!(
                s,
                "| simrun `{}` (`{}#{:016x}`) | {} |",
                r.cfg.kind.name(),
                r.path.display(),
                r.digest,
                cells(&r.summary.mean)
            );
        }
        s
    }
}
