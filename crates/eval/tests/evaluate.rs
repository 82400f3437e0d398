//! The evaluation loop on samples built from the real fixtures: an oracle
//! scores perfectly, an offset predictor fails NA, the constant-velocity
//! baseline lands in between, corruptions reach the predictor.

use std::path::Path;
use std::sync::Arc;

use fusenav_data::corrupt::Corruption;
use fusenav_data::{SampleData, SampleSet};
use fusenav_eval::baseline::Baseline;
use fusenav_eval::{evaluate, Decision, EvalOptions, Predictor};
use fusenav_kitti::dataset::{DatasetIndex, Part, WindowConfig};
use fusenav_kitti::sequence::open_odometry_sequence;

const FRAMES: usize = 60;

/// The raw fixture's 20 scans and images repeated to 60 frames, with the
/// first 60 real poses of odometry sequence 00.
fn sample_set(dir: &Path) -> Arc<SampleSet> {
    let seq = fusenav_kitti::fixtures::odometry_sequence_from_raw(&dir.join("odometry"), FRAMES)
        .unwrap_or_else(|m| panic!("{m}"));
    let window = WindowConfig::default();
    let index = DatasetIndex::from_sequences(
        Part::Test,
        vec![open_odometry_sequence(&seq).unwrap()],
        &window,
    );
    Arc::new(SampleSet::from_index(index, window).unwrap())
}

/// Predicts the ground truth, shifted sideways by `offset_m`.
struct Oracle {
    offset_m: f32,
    seen_points: Vec<usize>,
}

impl Predictor for Oracle {
    fn name(&self) -> String {
        format!("oracle + {} m", self.offset_m)
    }

    fn predict(&mut self, samples: &[SampleData]) -> Result<Vec<Decision>, String> {
        Ok(samples
            .iter()
            .map(|s| {
                self.seen_points.push(
                    s.current()
                        .scan
                        .present()
                        .map_or(0, |scan| scan.points.len()),
                );
                Decision {
                    waypoints: s.targets.waypoints.map(|w| [w[0], w[1] + self.offset_m]),
                    command: s.targets.command.index(),
                    relative_pose: s.targets.relative_pose,
                    bev: Some(s.bev.cells.iter().map(|&c| c as u8).collect()),
                    reliability: None,
                    fusion_weights: Some([0.5, 0.5]),
                }
            })
            .collect())
    }
}

#[test]
fn oracle_offset_and_baseline() {
    let dir = tempfile::tempdir().unwrap();
    let set = sample_set(dir.path());
    assert_eq!(set.len(), FRAMES - 3 - 20);
    let options = EvalOptions::default();

    let mut oracle = Oracle {
        offset_m: 0.0,
        seen_points: Vec::new(),
    };
    let result = evaluate(set.clone(), &mut oracle, &options, &mut |_, _| {}).unwrap();
    let s = result.overall().unwrap();
    assert_eq!(s.navigation.frames, set.len());
    assert_eq!(s.navigation.na, 1.0);
    assert!(s.navigation.ade_m < 1e-6 && s.navigation.command_accuracy == 1.0);
    assert!(s.lp_m.unwrap() < 1e-4 && s.lp1_m.unwrap() < 1e-5, "{s:?}");
    assert_eq!(s.bev.as_ref().unwrap().occupied_iou, Some(1.0));
    assert_eq!(result.odometry.len(), 1);
    assert!(result.odometry[0].ate_m < 1e-4);
    assert_eq!(s.fusion_weights, Some([0.5, 0.5]));

    let mut off = Oracle {
        offset_m: 0.6,
        seen_points: Vec::new(),
    };
    let off = evaluate(set.clone(), &mut off, &options, &mut |_, _| {})
        .unwrap()
        .overall()
        .unwrap();
    assert_eq!(off.navigation.na, 0.0);
    assert!((off.navigation.ade_m - 0.6).abs() < 1e-5);

    let cv = evaluate(
        set.clone(),
        &mut Baseline::ConstantVelocity,
        &options,
        &mut |_, _| {},
    )
    .unwrap();
    let cv_summary = cv.overall().unwrap();
    assert!(
        cv_summary.navigation.ade_m > 0.0 && cv_summary.navigation.ade_m < 5.0,
        "{cv_summary:?}"
    );
    assert!(cv_summary.lp1_m.unwrap() > 0.0);
}

#[test]
fn corruptions_reach_the_predictor_and_are_recorded() {
    let dir = tempfile::tempdir().unwrap();
    let set = sample_set(dir.path());
    let run = |corruption| {
        let mut oracle = Oracle {
            offset_m: 0.0,
            seen_points: Vec::new(),
        };
        let options = EvalOptions {
            corruption,
            max_samples: Some(6),
            ..EvalOptions::default()
        };
        let result = evaluate(set.clone(), &mut oracle, &options, &mut |_, _| {}).unwrap();
        (result, oracle.seen_points)
    };
    let (clean, clean_points) = run(None);
    let (reduced, reduced_points) = run(Some((Corruption::PointReduction, 5)));
    let (missing, missing_points) = run(Some((Corruption::LidarMissing, 1)));
    assert_eq!(clean.frames.len(), 6);
    assert!(clean.corruption.is_none());
    assert_eq!(reduced.corruption, Some(("point_reduction".to_string(), 5)));
    for i in 0..6 {
        assert!(
            reduced_points[i] < clean_points[i] / 5,
            "{} vs {}",
            reduced_points[i],
            clean_points[i]
        );
    }
    assert!(missing_points.iter().all(|&n| n == 0));
    assert_eq!(missing.frames.len(), 6);
    // Each frame carries its sensors' health: a tenth of the points kept is
    // a LiDAR at a tenth of its health, a missing one at 0.
    let health = |r: &fusenav_eval::evaluate::EvalResult| r.overall().unwrap().health;
    assert_eq!(health(&clean), [1.0, 1.0]);
    let [camera, lidar] = health(&reduced);
    assert!(camera == 1.0 && (lidar - 0.1).abs() < 0.03, "{lidar}");
    assert_eq!(health(&missing), [1.0, 0.0]);
}
