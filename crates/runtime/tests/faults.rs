//! A sequence with deleted, truncated and zeroed files streams to the end:
//! every frame has an output line, faults name their files, a frame without
//! any sensor is skipped while the state holds.

use std::fs;
use std::path::Path;

use fusenav_data::FrameData;
use fusenav_kitti::sequence::open_odometry_sequence_with;
use fusenav_kitti::times::TimeCheck;
use fusenav_runtime::{run, Decision, FrameStatus, Policy, Preprocess, RunOptions};

struct CountPoints;

impl Preprocess for CountPoints {
    type Input = (bool, usize);

    fn prepare(&mut self, frame: &FrameData) -> Result<(bool, usize), String> {
        Ok((
            frame.image.present().is_some(),
            frame.scan.present().map_or(0, |s| s.points.len()),
        ))
    }
}

/// Drives 1 m forward a frame; its "fusion weights" say which sensor it had.
struct Forward {
    steps: usize,
}

impl Policy for Forward {
    type Input = (bool, usize);

    fn step(&mut self, (image, points): (bool, usize)) -> Result<Decision, String> {
        self.steps += 1;
        let weights = match (image, points > 0) {
            (true, true) => [0.5, 0.5],
            (true, false) => [1.0, 0.0],
            _ => [0.0, 1.0],
        };
        Ok(Decision {
            waypoints: std::array::from_fn(|k| [2.0 * (k + 1) as f32, 0.0]),
            command: 0,
            relative_pose: [1.0, 0.0, 0.0, 0.0, 0.0, 0.0],
            reliability: Some(weights),
            fusion_weights: Some(weights),
            bev: None,
        })
    }
}

fn broken_sequence(dir: &Path) -> std::path::PathBuf {
    let kitti = fusenav_kitti::fixtures::kitti_fixtures().unwrap_or_else(|m| panic!("{m}"));
    let raw = kitti.join("raw/2011_09_26/2011_09_26_drive_unknown_sync");
    fusenav_kitti::convert::convert_raw_drive(&raw, dir, "00", false, &mut |_, _| {}).unwrap();
    let seq = dir.join("sequences/00");
    fs::remove_file(seq.join("image_2/000003.png")).unwrap();
    let scan = seq.join("velodyne/000005.bin");
    let bytes = fs::read(&scan).unwrap();
    fs::write(&scan, &bytes[..bytes.len() / 2 + 5]).unwrap();
    fs::write(seq.join("velodyne/000007.bin"), b"").unwrap();
    let image = seq.join("image_2/000009.png");
    let len = fs::metadata(&image).unwrap().len() as usize;
    fs::write(&image, vec![0u8; len]).unwrap();
    fs::remove_file(seq.join("image_2/000011.png")).unwrap();
    fs::remove_file(seq.join("velodyne/000011.bin")).unwrap();
    // Frame 14 repeats frame 13's timestamp.
    let times: Vec<String> = (0..20)
        .map(|i| format!("{:.6e}", if i == 14 { 1.3 } else { i as f64 * 0.1 }))
        .collect();
    fs::write(seq.join("times.txt"), times.join("\n")).unwrap();
    seq
}

#[test]
fn every_frame_gets_a_line_and_faults_are_named() {
    let dir = tempfile::tempdir().unwrap();
    let seq_dir = broken_sequence(dir.path());
    assert!(
        fusenav_kitti::sequence::open_odometry_sequence(&seq_dir).is_err(),
        "strict reading refuses the repeated stamp"
    );
    let sequence = open_odometry_sequence_with(&seq_dir, TimeCheck::Lenient).unwrap();
    let mut lines = Vec::new();
    let mut policy = Forward { steps: 0 };
    let options = RunOptions {
        warmup_frames: 2,
        ..RunOptions::default()
    };
    let summary = run(
        &sequence,
        &mut CountPoints,
        &mut policy,
        &options,
        &mut |out| {
            lines.push(serde_json::to_string(out).unwrap());
            Ok(())
        },
    )
    .unwrap();

    assert_eq!(lines.len(), 20);
    assert_eq!(summary.frames, 20);
    let status = |i: usize| -> String {
        let v: serde_json::Value = serde_json::from_str(&lines[i]).unwrap();
        assert_eq!(v["index"], i);
        v["status"].as_str().unwrap().to_string()
    };
    for i in [3, 5, 7, 9] {
        assert_eq!(status(i), "degraded", "frame {i}: {}", lines[i]);
    }
    assert_eq!(status(11), "skipped");
    assert_eq!(status(0), "ok");
    assert_eq!((summary.ok, summary.degraded, summary.skipped), (15, 4, 1));
    assert_eq!(
        policy.steps, 19,
        "the skipped frame never reaches the policy"
    );
    assert!(
        lines[3].contains("000003.png: missing image"),
        "{}",
        lines[3]
    );
    assert!(lines[5].contains("000005.bin: scan of"), "{}", lines[5]);
    assert!(lines[7].contains("000007.bin: empty scan"), "{}", lines[7]);
    assert!(
        lines[9].contains("000009.png: not a readable PNG image"),
        "{}",
        lines[9]
    );
    assert!(
        lines[14].contains("timestamp is not after"),
        "{}",
        lines[14]
    );
    assert_eq!(summary.time_faults, 1);
    assert_eq!(summary.faults, 7);
    // 1 m a frame, the skipped frame extrapolated: frame 19 is 19 m ahead.
    let last = summary.trajectory.last().unwrap();
    assert!(
        (last.translation.x - 19.0).abs() < 1e-9,
        "{:?}",
        last.translation
    );
    assert_eq!(summary.trajectory.len(), 20);
    assert!(summary.fps.is_some_and(|f| f > 0.0) && summary.model.samples > 0);
}

#[test]
fn a_sequence_shorter_than_the_history_is_reported() {
    let dir = tempfile::tempdir().unwrap();
    let kitti = fusenav_kitti::fixtures::kitti_fixtures().unwrap_or_else(|m| panic!("{m}"));
    let raw = kitti.join("raw/2011_09_26/2011_09_26_drive_unknown_sync");
    fusenav_kitti::convert::convert_raw_drive(&raw, dir.path(), "00", false, &mut |_, _| {})
        .unwrap();
    let seq = dir.path().join("sequences/00");
    for i in 2..20 {
        fs::remove_file(seq.join(format!("image_2/{i:06}.png"))).unwrap();
        fs::remove_file(seq.join(format!("velodyne/{i:06}.bin"))).unwrap();
    }
    fs::write(seq.join("times.txt"), "0.0\n0.1\n").unwrap();
    let sequence = open_odometry_sequence_with(&seq, TimeCheck::Lenient).unwrap();
    let summary = run(
        &sequence,
        &mut CountPoints,
        &mut Forward { steps: 0 },
        &RunOptions::default(),
        &mut |_| Ok(()),
    )
    .unwrap();
    assert_eq!(summary.frames, 2);
    assert_eq!(summary.partial_history_frames, 2);
    assert!(summary.ok == 2 && summary.skipped == 0);
}

/// Takes 250 ms a frame: too slow for 10 Hz.
struct Slow(Forward);

impl Policy for Slow {
    type Input = (bool, usize);

    fn step(&mut self, input: (bool, usize)) -> Result<Decision, String> {
        std::thread::sleep(std::time::Duration::from_millis(250));
        self.0.step(input)
    }
}

#[test]
fn realtime_pacing_drops_frames_it_cannot_keep_up_with() {
    let dir = tempfile::tempdir().unwrap();
    let kitti = fusenav_kitti::fixtures::kitti_fixtures().unwrap_or_else(|m| panic!("{m}"));
    let raw = kitti.join("raw/2011_09_26/2011_09_26_drive_unknown_sync");
    fusenav_kitti::convert::convert_raw_drive(&raw, dir.path(), "00", false, &mut |_, _| {})
        .unwrap();
    let sequence =
        open_odometry_sequence_with(&dir.path().join("sequences/00"), TimeCheck::Lenient).unwrap();
    let options = RunOptions {
        realtime: true,
        queue_depth: 1,
        ..RunOptions::default()
    };
    let mut indices = Vec::new();
    let summary = run(
        &sequence,
        &mut CountPoints,
        &mut Slow(Forward { steps: 0 }),
        &options,
        &mut |out| {
            indices.push((out.index, out.status));
            Ok(())
        },
    )
    .unwrap();
    assert_eq!(
        indices.len(),
        20,
        "every frame has a line, dropped ones too"
    );
    let mut sorted = indices.iter().map(|(i, _)| *i).collect::<Vec<_>>();
    sorted.sort();
    assert_eq!(sorted, (0..20).collect::<Vec<_>>());
    assert!(summary.dropped > 0, "{summary:?}");
    assert_eq!(
        indices
            .iter()
            .filter(|(_, s)| *s == FrameStatus::Dropped)
            .count(),
        summary.dropped
    );
    assert!(
        summary.wall_secs >= 1.9,
        "paced at the timestamps: {} s",
        summary.wall_secs
    );
}

/// Issue 17: `times.txt` with a finite but huge stamp (1e19 s) made
/// `run --realtime` panic ("a scoped thread panicked"): the sensor thread's
/// `start + Duration::from_secs_f64(due)` overflowed the clock (and at
/// 1e300 s `from_secs_f64` itself panics). A due time the clock cannot
/// reach, or more than `MAX_PACED_STEP_SECS` past the previous frame's, is
/// a fault of that frame, which is read at once; pacing goes on.
#[test]
fn realtime_pacing_reports_timestamps_it_cannot_wait_for() {
    let dir = tempfile::tempdir().unwrap();
    let kitti = fusenav_kitti::fixtures::kitti_fixtures().unwrap_or_else(|m| panic!("{m}"));
    let raw = kitti.join("raw/2011_09_26/2011_09_26_drive_unknown_sync");
    fusenav_kitti::convert::convert_raw_drive(&raw, dir.path(), "00", false, &mut |_, _| {})
        .unwrap();
    let seq = dir.path().join("sequences/00");
    let stamp = |i: usize| match i {
        5 => "1e19".to_string(),
        10 => "1e300".to_string(),
        15 => "1e6".to_string(),
        i => format!("{:.6e}", i as f64 * 0.1),
    };
    let times: Vec<String> = (0..20).map(stamp).collect();
    fs::write(seq.join("times.txt"), times.join("\n")).unwrap();
    let sequence = open_odometry_sequence_with(&seq, TimeCheck::Lenient).unwrap();
    let options = RunOptions {
        realtime: true,
        ..RunOptions::default()
    };
    let mut lines = Vec::new();
    let summary = run(
        &sequence,
        &mut CountPoints,
        &mut Forward { steps: 0 },
        &options,
        &mut |out| {
            lines.push((out.index, out.faults.join("; ")));
            Ok(())
        },
    )
    .unwrap();
    assert_eq!(summary.frames, 20);
    for (index, text) in [(5, "1e19"), (10, "1e300"), (15, "1e6")] {
        let (_, faults) = lines.iter().find(|(i, _)| *i == index).unwrap();
        assert!(
            faults.contains(&format!("frame {index}: timestamp {text} s is "))
                && faults.contains("real-time pacing cannot wait for it"),
            "frame {index}: {faults}"
        );
    }
    // Frames 6, 11 and 16 come "before" the huge stamps: out of order.
    assert_eq!(summary.time_faults, 6, "{summary:?}");
    assert!(
        (1.8..10.0).contains(&summary.wall_secs),
        "the other frames are paced at 10 Hz: {} s",
        summary.wall_secs
    );
}
