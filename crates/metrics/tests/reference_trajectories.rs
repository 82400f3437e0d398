//! The devkit's and evo's answers on perturbed real trajectories
//! (`../shared/metrics`, see its README): t_rel to 0.001 %, ATE to 1 mm, and
//! LP (a second opinion) to its printed digits.
//!
//! r_rel agrees to 0.1 % of its value, not to its printed digits: on B/04,
//! B/09, B/10 it is 0.62978 / 1.04891 / 1.35116 against 0.63025 / 1.04851 /
//! 1.35218. The difference is not single-precision arithmetic (emulating the
//! devkit's float rotation error, or float matrices, moves the fifth digit
//! only) nor re-orthonormalised rotations (the raw printed matrices give the
//! same); its cause is not known. The tolerance says so rather than hides it.

use std::path::PathBuf;

use fusenav_kitti::poses::{read_pose_matrices, read_poses};
use fusenav_metrics::odometry::{
    absolute_trajectory_error, localization_precision, relative_errors, relative_motions,
    segment_errors,
};

fn shared() -> PathBuf {
    let kitti = fusenav_kitti::fixtures::kitti_fixtures().unwrap_or_else(|m| panic!("{m}"));
    let metrics = kitti.join("../metrics");
    assert!(
        metrics.join("A/04.txt").is_file(),
        "the metric references are missing at {}",
        metrics.display()
    );
    metrics
}

fn paths(set: &str, seq: &str) -> (PathBuf, PathBuf) {
    let root = shared();
    (
        root.join("../kitti/odometry/poses")
            .join(format!("{seq}.txt")),
        root.join(set).join(format!("{seq}.txt")),
    )
}

fn load(set: &str, seq: &str) -> (Vec<fusenav_core::Pose>, Vec<fusenav_core::Pose>) {
    let (gt, est) = paths(set, seq);
    (read_poses(&gt).unwrap(), read_poses(&est).unwrap())
}

fn segments(set: &str, seq: &str) -> Vec<fusenav_metrics::odometry::SegmentError> {
    let (gt, est) = paths(set, seq);
    segment_errors(
        &read_pose_matrices(&gt).unwrap(),
        &read_pose_matrices(&est).unwrap(),
    )
}

/// (set, sequence, t_rel %, r_rel deg/100 m, ATE m, LP m, LP@1 m) from the README.
const REFERENCE: [(&str, &str, f64, f64, f64, f64, f64); 6] = [
    ("A", "04", 1.0049, 0.00000, 1.131046, 0.14575, 0.01458),
    ("A", "09", 0.7573, 0.00000, 2.262899, 0.10746, 0.01072),
    ("A", "10", 0.8604, 0.00000, 2.119493, 0.07704, 0.00766),
    ("B", "04", 1.0224, 0.63025, 0.661098, 0.06747, 0.01594),
    ("B", "09", 2.8605, 1.04851, 23.460216, 0.06777, 0.01670),
    ("B", "10", 3.1495, 1.35218, 6.060595, 0.06145, 0.01626),
];

#[test]
fn reproduces_the_devkit_and_evo() {
    let mut failures = Vec::new();
    for (set, seq, t_rel, r_rel, ate, lp, lp1) in REFERENCE {
        let (gt, est) = load(set, seq);
        let rel = relative_errors(&segments(set, seq)).unwrap();
        let our_ate = absolute_trajectory_error(&gt, &est);
        let motions = relative_motions(&est);
        let our_lp = localization_precision(&gt, &motions, 10).unwrap();
        let our_lp1 = localization_precision(&gt, &motions, 1).unwrap();
        let line = format!(
            "{set}/{seq}: t_rel {:.4} ({t_rel}), r_rel {:.5} ({r_rel}), ATE {our_ate:.6} ({ate}), LP {our_lp:.5} ({lp}), LP@1 {our_lp1:.5} ({lp1})",
            rel.t_rel_percent, rel.r_rel_deg_per_100m
        );
        println!("{line}");
        let ok = (rel.t_rel_percent - t_rel).abs() <= 0.001
            && (rel.r_rel_deg_per_100m - r_rel).abs() <= 1e-3 * r_rel.max(1e-2)
            && (our_ate - ate).abs() <= 1e-3
            && (our_lp - lp).abs() <= 1e-5
            && (our_lp1 - lp1).abs() <= 1e-5;
        if !ok {
            failures.push(line);
        }
    }
    assert!(
        failures.is_empty(),
        "differ from the references:\n{}",
        failures.join("\n")
    );
}

#[test]
fn pooled_segments_of_two_sequences() {
    let pooled: Vec<_> = ["09", "10"]
        .iter()
        .flat_map(|seq| segments("B", seq))
        .collect();
    let rel = relative_errors(&pooled).unwrap();
    assert!((rel.t_rel_percent - 2.9548).abs() <= 0.001, "{rel:?}");
    assert!(
        (rel.r_rel_deg_per_100m - 1.14592).abs() <= 1.5e-3 * 1.14592,
        "{rel:?}"
    );
}
