//! `results/table3.md` and `results/table4.md`: our times of the seven networks beside the paper's
//! three devices.

use std::fmt::Write;

use super::Network;
use super::bench::{Protocol, Timing};
use super::cost::Cost;

/// One network's row: its cost and one timing per thread count.
#[derive(Clone, Debug)]
pub struct Row {
    pub net: Network,
    pub cost: Cost,
    pub timings: Vec<(usize, Timing)>,
}

/// What the table was made with.
#[derive(Clone, Debug)]
pub struct Meta {
    /// 3 (AirSim, 256x256) or 4 (KITTI, 256x1024).
    pub table: u8,
    pub h: usize,
    pub w: usize,
    pub ngf: usize,
    /// The CPU, cores, as words.
    pub machine: String,
    /// The command line that made it.
    pub command: String,
    pub protocol: Protocol,
}

impl Meta {
    fn paper(&self, net: Network) -> [f64; 3] {
        if self.table == 3 {
            net.paper_table3()
        } else {
            net.paper_table4()
        }
    }
}

/// Names in order of increasing time, by `key`.
fn ranking(rows: &[Row], key: impl Fn(&Row) -> f64) -> Vec<Network> {
    let mut v: Vec<&Row> = rows.iter().collect();
    v.sort_by(|a, b| key(a).total_cmp(&key(b)));
    v.iter().map(|r| r.net).collect()
}

fn names(order: &[Network]) -> String {
    order
        .iter()
        .map(|n| format!("`{}`", n.name()))
        .collect::<Vec<_>>()
        .join(" < ")
}

/// Where a ranking (fastest first) puts the paper's claim of section 4.1, "Eigen et al. achieves
/// the shortest inference time ..., and the proposed method has the second shortest".
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Claim {
    /// Eigen et al.'s place, 1 = fastest.
    pub eigen: usize,
    /// Ours' place among all seven.
    pub ours: usize,
    /// Ours' place among the other groups' networks and ours (without the authors' own earlier
    /// Pix2Pix networks [33] and [34], which the paper's own tables put ahead of ours).
    pub ours_among_others: usize,
}

impl Claim {
    pub fn of(order: &[Network]) -> Claim {
        let place = |net: Network, among: &[Network]| {
            among.iter().position(|&n| n == net).map_or(0, |p| p + 1)
        };
        let others: Vec<Network> = order
            .iter()
            .copied()
            .filter(|n| !matches!(n, Network::Pix2pix | Network::Pix2pixFlow))
            .collect();
        Claim {
            eigen: place(Network::Eigen, order),
            ours: place(Network::Ours, order),
            ours_among_others: place(Network::Ours, &others),
        }
    }

    /// The claim as written: Eigen first and ours second of all seven.
    pub fn holds(&self) -> bool {
        self.eigen == 1 && self.ours == 2
    }

    fn words(&self) -> String {
        format!(
            "Eigen et al. {}, ours {} of 7 ({} among the other groups' networks and ours)",
            ordinal(self.eigen),
            ordinal(self.ours),
            ordinal(self.ours_among_others)
        )
    }
}

fn ordinal(n: usize) -> String {
    let suffix = match (n % 10, n % 100) {
        (1, x) if x != 11 => "st",
        (2, x) if x != 12 => "nd",
        (3, x) if x != 13 => "rd",
        _ => "th",
    };
    format!("{n}{suffix}")
}

/// The table as Markdown.
pub fn markdown(meta: &Meta, rows: &[Row]) -> String {
    let mut s = String::new();
    let what = if meta.table == 3 {
        "AirSim-sized input"
    } else {
        "KITTI-sized input"
    };
    let _ = writeln!(
        s,
        "# Table {}: inference time, {}x{}x3 ({what})\n",
        meta.table, meta.h, meta.w
    );
    let p = &meta.protocol;
    let budget = match p.budget {
        Some(b) => format!(
            ", or fewer where a cell's timed runs reached {:.0} s (at least {}; the runs column says how many)",
            b.as_secs_f64(),
            p.min_runs
        ),
        None => String::new(),
    };
    let _ = writeln!(
        s,
        "Made by `{}` on {}. Batch 1, {} untimed warm-up runs, then {} consecutive timed runs{budget}; \
         all seven networks in burn 0.22 (Flex CPU backend), freshly initialised weights (timing does \
         not depend on them; subnormal floats flushed to zero, as a trained network rarely makes them). \
         The flown methods at the published width ngf {} (simrun flies them at 16 and 128x128). \
         Parameters and multiply-accumulates (convolutions and fully connected layers) are counted \
         layer by layer (`simrun_nets::zoo::cost`). The paper's times are on its three devices \
         (GPU inference); \"x ours\" is a row's time over `ours`' in the same column.\n",
        meta.command, meta.machine, p.warmup, p.runs, meta.ngf
    );
    let threads: Vec<usize> = rows
        .first()
        .map(|r| r.timings.iter().map(|t| t.0).collect())
        .unwrap_or_default();
    let ours = rows.iter().find(|r| r.net == Network::Ours);
    let mut head = "| Method | params (M) | GMACs |".to_string();
    let mut rule = "|---|---:|---:|".to_string();
    for t in &threads {
        let _ = write!(
            head,
            " {t} thread{}: mean / median ms | runs | x ours |",
            if *t == 1 { "" } else { "s" }
        );
        rule.push_str("---:|---:|---:|");
    }
    head.push_str(" paper Nano | paper Xavier NX | paper RTX 2070 SUPER | paper x ours (Nano) |");
    rule.push_str("---:|---:|---:|---:|");
    let _ = writeln!(s, "{head}\n{rule}");
    for r in rows {
        let _ = write!(
            s,
            "| {} | {:.2} | {:.2} |",
            r.net.paper_label(),
            r.cost.mparams(),
            r.cost.gmacs()
        );
        for (k, (_, t)) in r.timings.iter().enumerate() {
            let rel = ours
                .and_then(|o| o.timings.get(k))
                .map(|(_, o)| format!("{:.2}", t.mean_ms / o.mean_ms))
                .unwrap_or_else(|| "-".into());
            let _ = write!(
                s,
                " {:.1} / {:.1} | {} | {rel} |",
                t.mean_ms, t.median_ms, t.runs
            );
        }
        let pp = meta.paper(r.net);
        let po = meta.paper(Network::Ours)[0];
        let _ = writeln!(
            s,
            " {:.1} | {:.1} | {:.1} | {:.2} |",
            pp[0],
            pp[1],
            pp[2],
            pp[0] / po
        );
    }
    s.push('\n');
    let paper_order = ranking(rows, |r| meta.paper(r.net)[0]);
    let _ = writeln!(
        s,
        "Ranking in the paper (Jetson Nano): {}.",
        names(&paper_order)
    );
    for (k, t) in threads.iter().enumerate() {
        let order = ranking(rows, |r| r.timings[k].1.mean_ms);
        let _ = writeln!(
            s,
            "Ranking here, {t} thread{} (mean): {}.",
            if *t == 1 { "" } else { "s" },
            names(&order)
        );
    }
    let macs_order = ranking(rows, |r| r.cost.macs as f64);
    let _ = writeln!(s, "Ranking by MACs: {}.\n", names(&macs_order));
    let paper = Claim::of(&paper_order);
    let _ = writeln!(
        s,
        "The paper's claim (section 4.1): Eigen et al. fastest, ours second. In the paper's own table: {}{}.",
        paper.words(),
        if paper.holds() {
            ""
        } else {
            ", so the claim holds only without its authors' earlier Pix2Pix networks"
        }
    );
    for (k, t) in threads.iter().enumerate() {
        let here = Claim::of(&ranking(rows, |r| r.timings[k].1.mean_ms));
        let _ = writeln!(
            s,
            "Here, {t} thread{}: {}; the claim as written {}.",
            if *t == 1 { "" } else { "s" },
            here.words(),
            if here.holds() {
                "holds"
            } else {
                "does not hold"
            }
        );
    }
    s
}
