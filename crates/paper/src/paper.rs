//! # simrun-paper
//!
//! The numbers of Shimada et al., "Fast and High-Quality Monocular Depth Estimation with Optical
//! Flow for Autonomous Drones" (Drones 2023, 7, 134), as the paper prints them: its maps, Tables 1 to
//! 6. Every table simrun makes prints them beside its own from here, and `--latency-profile` flies
//! with Table 3's times; no other crate writes a number of the paper.
//!
//! Rows are keyed by simrun's names (a method's `--method` name, a network of the comparison's
//! `simrun bench-nets` name) or, for rows simrun has no name for, by the paper's label. This crate
//! knows nothing of simrun: it holds plain names and numbers, depends on nothing, and must not
//! compute anything.

/// The paper's maps (simrun's map names) and their titles, in the order of its tables: the order of
/// [`TABLE6`]'s rates.
pub const MAPS: [(&str, &str); 4] = [
    ("blocks", "Blocks"),
    ("city", "City"),
    ("coastline", "Coastline"),
    ("neighborhood", "Neighborhood"),
];

/// Open-loop depth metrics as the paper's Tables 1, 2 and 5 print them: RMSE (m), Rel, delta1-3.
pub type Metrics = [f64; 5];

/// Inference times (ms) on the paper's three devices: Jetson Nano, Jetson Xavier NX,
/// GeForce RTX 2070 SUPER.
pub type Times = [f64; 3];

/// Table 1 (the AirSim dataset), by method name.
pub const TABLE1: [(&str, Metrics); 4] = [
    ("pix2pix", [5.924, 0.133, 0.882, 0.956, 0.977]),
    ("pix2pix-flow", [5.917, 0.131, 0.886, 0.957, 0.982]),
    ("cyclegan", [5.961, 0.135, 0.891, 0.960, 0.984]),
    ("ours", [5.771, 0.131, 0.898, 0.970, 0.994]),
];

/// Table 2 (KITTI, Eigen split), by the paper's row label.
pub const TABLE2: [(&str, Metrics); 6] = [
    ("Eigen et al. [19]", [7.156, 1.515, 0.692, 0.899, 0.967]),
    ("Liu et al. [23]", [6.986, 0.217, 0.647, 0.882, 0.961]),
    (
        "Kuznietsov et al. [18]",
        [4.621, 0.113, 0.862, 0.960, 0.986],
    ),
    ("Shimada et al. [34]", [7.605, 0.154, 0.813, 0.958, 0.985]),
    ("Xin et al. [36]", [5.752, 0.125, 0.869, 0.956, 0.980]),
    ("Ours (the paper)", [4.712, 0.121, 0.870, 0.973, 0.992]),
];

/// Table 3 (inference time, AirSim, 256x256), by network name.
pub const TABLE3: [(&str, Times); 7] = [
    ("eigen", [8.8, 5.1, 1.4]),
    ("pix2pix", [18.4, 13.4, 2.9]),
    ("pix2pix-flow", [18.0, 12.5, 2.7]),
    ("cyclegan", [32.1, 23.1, 4.5]),
    ("xin", [33.4, 22.2, 4.8]),
    ("kuznietsov", [70.1, 39.1, 9.6]),
    ("ours", [23.8, 14.5, 3.6]),
];

/// Table 4 (inference time, KITTI, 256x1024), by network name.
pub const TABLE4: [(&str, Times); 7] = [
    ("eigen", [9.5, 7.0, 1.6]),
    ("pix2pix", [18.4, 12.9, 3.1]),
    ("pix2pix-flow", [17.7, 13.4, 3.0]),
    ("cyclegan", [34.5, 24.6, 5.7]),
    ("xin", [35.2, 24.8, 5.5]),
    ("kuznietsov", [76.3, 41.3, 12.0]),
    ("ours", [25.9, 16.4, 4.3]),
];

/// Table 5 (ablations of ours, AirSim dataset), keyed by (perceptual loss, attention, skip
/// connections).
pub const TABLE5: [((bool, bool, bool), Metrics); 8] = [
    ((false, false, false), [6.721, 0.244, 0.774, 0.887, 0.928]),
    ((true, false, false), [6.227, 0.237, 0.768, 0.883, 0.923]),
    ((false, true, false), [6.290, 0.226, 0.771, 0.888, 0.929]),
    ((false, false, true), [5.942, 0.134, 0.887, 0.956, 0.977]),
    ((true, true, false), [6.287, 0.236, 0.768, 0.887, 0.930]),
    ((true, false, true), [5.951, 0.206, 0.818, 0.915, 0.950]),
    ((false, true, true), [5.929, 0.131, 0.887, 0.960, 0.986]),
    ((true, true, true), [5.771, 0.131, 0.898, 0.970, 0.994]),
];

/// Table 6 (collision rate %, AirSim, 400 flights per map), by method name, its rates in [`MAPS`]
/// order. Its columns, in the paper's order.
pub const TABLE6: [(&str, [f64; 4]); 6] = [
    ("depth10", [58.75, 73.5, 70.5, 82.0]),
    ("depth255", [7.0, 26.0, 0.25, 7.0]),
    ("pix2pix", [17.5, 34.75, 1.5, 2.5]),
    ("pix2pix-flow", [14.5, 34.0, 1.25, 1.0]),
    ("cyclegan", [15.0, 36.5, 1.5, 5.5]),
    ("ours", [5.5, 26.5, 0.0, 0.25]),
];

fn row<V: Copy>(table: &[(&str, V)], key: &str) -> Option<V> {
    table.iter().find(|(k, _)| *k == key).map(|(_, v)| *v)
}

/// A method's row of Table 1.
pub fn table1(method: &str) -> Option<Metrics> {
    row(&TABLE1, method)
}

/// A network's row of Table 3.
pub fn table3(network: &str) -> Option<Times> {
    row(&TABLE3, network)
}

/// A network's row of Table 4.
pub fn table4(network: &str) -> Option<Times> {
    row(&TABLE4, network)
}

/// The row of Table 5 of an ablation (perceptual loss, attention, skip connections).
pub fn table5(ablation: (bool, bool, bool)) -> Option<Metrics> {
    TABLE5.iter().find(|(k, _)| *k == ablation).map(|(_, v)| *v)
}

/// A method's collision rates (%) in Table 6, in [`MAPS`] order.
pub fn table6(method: &str) -> Option<[f64; 4]> {
    row(&TABLE6, method)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Lookups find the printed rows and nothing else; the full method is Table 5's last row and
    /// Table 1's `ours`, as the paper prints them.
    #[test]
    fn rows_are_found_by_their_keys() {
        assert_eq!(table6("ours"), Some([5.5, 26.5, 0.0, 0.25]));
        assert_eq!(table6("depth255-rel"), None);
        assert_eq!(table3("kuznietsov"), Some([70.1, 39.1, 9.6]));
        assert_eq!(table4("no-such-network"), None);
        assert_eq!(table5((true, true, true)), table1("ours"));
        assert_eq!(table5((false, false, false)).unwrap()[0], 6.721);
        // Each key appears once.
        for keys in [
            TABLE1.map(|(k, _)| k).to_vec(),
            TABLE3.map(|(k, _)| k).to_vec(),
            TABLE6.map(|(k, _)| k).to_vec(),
        ] {
            let mut sorted = keys.clone();
            sorted.sort();
            sorted.dedup();
            assert_eq!(sorted.len(), keys.len());
        }
    }
}
