//! Samples from a KITTI-layout sequence built from the real fixtures: the raw
//! drive's scans and images (repeated to 30 frames) with the first 30 real
//! ground-truth poses of odometry sequence 00.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use fusenav_data::augment::{augment, AugmentConfig, Augmentation};
use fusenav_data::loader::Loader;
use fusenav_data::{SampleData, SampleSet};
use fusenav_kitti::dataset::{DatasetIndex, Part, WindowConfig};
use fusenav_kitti::sequence::open_odometry_sequence;
use fusenav_kitti::sidecar::BevClass;
use rand::SeedableRng;

const FRAMES: usize = 30;

fn build(dir: &Path) -> PathBuf {
    fusenav_kitti::fixtures::odometry_sequence_from_raw(&dir.join("odometry"), FRAMES)
        .unwrap_or_else(|m| panic!("{m}"))
}

fn open(seq: &Path) -> SampleSet {
    let window = WindowConfig::default();
    let index = DatasetIndex::from_sequences(
        Part::Train,
        vec![open_odometry_sequence(seq).unwrap()],
        &window,
    );
    SampleSet::from_index(index, window).unwrap()
}

#[test]
fn samples_have_history_targets_and_bev_from_scans() {
    let dir = tempfile::tempdir().unwrap();
    let set = open(&build(dir.path()));
    // Frames 3..=9 have 3 frames before them and 20 after.
    assert_eq!(set.len(), 7);
    let sample = set.load(0).unwrap();
    assert_eq!(sample.frame, 3);
    assert_eq!(
        sample.history.iter().map(|f| f.index).collect::<Vec<_>>(),
        [0, 1, 2, 3]
    );
    assert!(sample
        .history
        .iter()
        .all(|f| f.image.present().is_some() && f.projection.is_some()));
    // Frame 9: the motion history's scans reach back to frame 1; the
    // frames before the window carry their scan only.
    let late = set.load(6).unwrap();
    assert_eq!(late.frame, 9);
    let indices: Vec<_> = late.history.iter().map(|f| f.index).collect();
    assert_eq!(indices, (1..=9).collect::<Vec<_>>());
    for f in &late.history {
        let in_window = f.index >= 6;
        assert_eq!(f.image.present().is_some(), in_window, "frame {}", f.index);
        assert_eq!(f.projection.is_some(), in_window, "frame {}", f.index);
        assert!(f.scan.present().is_some(), "frame {}", f.index);
    }
    assert_eq!(late.past_motion.len(), late.history.len());
    // Sequence 00 starts by driving forward at about 5 m/s.
    let last = sample.targets.waypoints[9];
    assert!(last[0] > 5.0 && last[1].abs() < 1.0, "{last:?}");
    assert!(sample.targets.relative_pose[0] > 0.2);
    let occupied = sample.bev.count(BevClass::Static);
    assert!(occupied > 50, "{occupied} occupied cells");
    assert!(sample.tags.is_none());
}

#[test]
fn the_loader_gives_the_same_augmented_samples_whatever_the_threads() {
    let dir = tempfile::tempdir().unwrap();
    let set = Arc::new(open(&build(dir.path())));
    let run = |workers: usize| {
        let set = set.clone();
        let order = vec![4, 0, 6, 2, 5, 1, 3];
        let loader = Loader::spawn(order, workers, 3, move |position, index| {
            let mut s = set.load(index).unwrap();
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1000 + position as u64);
            augment(&mut s, &AugmentConfig::default(), &mut rng);
            (
                s.frame,
                s.targets.waypoints,
                s.current().scan.present().map(|s| s.points.len()),
            )
        });
        loader.collect::<Vec<_>>()
    };
    let one = run(1);
    assert_eq!(
        one.iter().map(|s| s.0).collect::<Vec<_>>(),
        [7, 3, 9, 5, 8, 4, 6]
    );
    assert_eq!(one, run(3));
}

/// A run of consecutive samples reads the frames of all their windows once,
/// and each sample keeps its own targets and BEV ground truth.
#[test]
fn a_run_reads_each_frame_once_and_keeps_each_samples_labels() {
    let dir = tempfile::tempdir().unwrap();
    let seq = build(dir.path());
    let set = open(&seq);
    // Samples 2..5 are frames 5, 6 and 7: their windows are frames 2..=7,
    // the first one's motion history reaches back to frame 0.
    let run = set.load_run(2..5).unwrap();
    let span = &run.span;
    assert_eq!(span.frame, 7);
    assert_eq!(
        span.history.iter().map(|f| f.index).collect::<Vec<_>>(),
        (0..=7).collect::<Vec<_>>()
    );
    assert_eq!(span.window_frames, 6);
    for (j, member) in run.members.iter().enumerate() {
        let alone = set.load(2 + j).unwrap();
        assert_eq!(member.frame, alone.frame);
        assert_eq!(member.targets, alone.targets, "targets of sample {}", 2 + j);
        assert_eq!(member.bev, alone.bev, "BEV of sample {}", 2 + j);
        assert_eq!(span.history[run.current_of(j)].index, alone.frame);
        // Every frame a sample reads is the span's, read alike.
        for frame in &alone.history {
            let same = &span.history[frame.index];
            assert_eq!(same.scan, frame.scan, "scan of frame {}", frame.index);
            if frame.image.present().is_some() {
                assert_eq!(same.image, frame.image, "image of frame {}", frame.index);
                assert_eq!(same.projection, frame.projection);
            }
        }
    }
    let last = set.load(4).unwrap();
    assert_eq!(span.targets, last.targets);
    // Each member cut out of the span is the sample as read alone, also
    // where its motion history starts after the span's (frame 9 of 6..=9).
    for indices in [2..5, 3..7] {
        let run = set.load_run(indices.clone()).unwrap();
        for j in 0..run.members.len() {
            let (member, alone) = (run.member(j), set.load(indices.start + j).unwrap());
            let frames = |s: &SampleData| s.history.iter().map(|f| f.index).collect::<Vec<_>>();
            assert_eq!(
                frames(&member),
                frames(&alone),
                "frames of frame {}",
                alone.frame
            );
            for (cut, read) in member.history.iter().zip(&alone.history) {
                assert_eq!(cut.image, read.image, "image of frame {}", read.index);
                assert_eq!(cut.projection, read.projection);
                assert_eq!(cut.scan, read.scan);
                assert_eq!(cut.stamp_secs, read.stamp_secs);
            }
            assert_eq!(
                (member.frame, member.window_frames),
                (alone.frame, alone.window_frames)
            );
            assert_eq!(member.past_motion, alone.past_motion);
            assert_eq!(member.targets, alone.targets);
            assert_eq!(member.bev, alone.bev);
            assert_eq!(member.tags, alone.tags);
            let labels = run.labels_of(j);
            assert_eq!(labels.past_motion, &alone.past_motion[..]);
            assert_eq!(labels.frame, alone.frame);
        }
    }

    // Samples two frames apart are no run: the error names the sequence.
    let window = WindowConfig {
        stride: 2,
        ..WindowConfig::default()
    };
    let index = DatasetIndex::from_sequences(
        Part::Train,
        vec![open_odometry_sequence(&seq).unwrap()],
        &window,
    );
    let strided = SampleSet::from_index(index, window).unwrap();
    let error = strided.load_run(0..2).unwrap_err().to_string();
    assert!(
        error.contains(&seq.display().to_string()) && error.contains("not consecutive"),
        "{error}"
    );
}

/// The augmentation drawn for a run moves each sample's targets as
/// augmenting that sample alone, from a generator in the same state, does.
#[test]
fn a_runs_augmentation_moves_each_samples_labels_as_its_own_would() {
    let dir = tempfile::tempdir().unwrap();
    let set = open(&build(dir.path()));
    let geometric = AugmentConfig {
        flip_prob: 1.0,
        rotate_prob: 1.0,
        scale_prob: 1.0,
        ..AugmentConfig::none()
    };
    let rng = || rand_chacha::ChaCha8Rng::seed_from_u64(17);
    let mut run = set.load_run(1..4).unwrap();
    let mut generator = rng();
    let augmentation = Augmentation::draw(&geometric, &mut generator);
    augmentation.apply_to_run(&mut run, &mut generator);
    for (j, member) in run.members.iter().enumerate() {
        let mut alone = set.load(1 + j).unwrap();
        let clean = alone.clone();
        augment(&mut alone, &geometric, &mut rng());
        assert_ne!(alone.targets, clean.targets);
        assert_eq!(member.targets, alone.targets, "sample {}", 1 + j);
        assert_eq!(member.bev, alone.bev, "sample {}", 1 + j);
    }
    assert_eq!(run.span.targets, run.members[2].targets);
}

/// The temporal-misalignment corruptions read late frames: with the camera
/// 3 frames late, frame k's image is frame k - 3's (frame 0's before the
/// stream starts) and its scan its own; the LiDAR late likewise.
#[test]
fn delayed_loads_read_the_late_stream_and_only_it() {
    let dir = tempfile::tempdir().unwrap();
    let seq = build(dir.path());
    let set = open(&seq);
    let sequence = open_odometry_sequence(&seq).unwrap();
    let image = |k: usize| sequence.read_image(k).unwrap();
    let scan = |k: usize| sequence.read_scan(k).unwrap();
    // The fixture's frames differ, so reading the wrong one would show.
    assert_ne!(image(5), image(2));
    assert_ne!(scan(5), scan(3));
    for (camera_delay, lidar_delay) in [(3, 0), (0, 2), (1, 4)] {
        // Sample 3 is frame 6, its window frames 3..=6, the motion
        // history's scans from frame 0.
        let sample = set.load_delayed(3, camera_delay, lidar_delay).unwrap();
        assert_eq!(sample.frame, 6);
        for frame in &sample.history {
            let k = frame.index;
            if k >= 3 {
                assert_eq!(
                    frame.image,
                    image(k.saturating_sub(camera_delay)),
                    "image of {k}"
                );
            }
            assert_eq!(
                frame.scan,
                scan(k.saturating_sub(lidar_delay)),
                "scan of {k}"
            );
        }
        assert_eq!(
            sample.targets,
            set.load(3).unwrap().targets,
            "targets stay on time"
        );
    }
}

#[test]
fn a_set_without_images_or_scans_loads_the_same_samples_with_that_sensor_missing() {
    let dir = tempfile::tempdir().unwrap();
    let seq = build(dir.path());
    let (with, without) = (open(&seq), open(&seq).reading(false, true));
    let (a, b) = (with.load(3).unwrap(), without.load(3).unwrap());
    assert!(a.history.iter().any(|f| f.image.present().is_some()));
    for (x, y) in a.history.iter().zip(&b.history) {
        assert!(y.image.present().is_none(), "frame {}", y.index);
        assert_eq!(x.scan, y.scan);
        assert_eq!(x.projection, y.projection);
    }
    assert_eq!(a.targets, b.targets);
    assert_eq!(a.bev, b.bev);

    let without = open(&seq).reading(true, false);
    let c = without.load(3).unwrap();
    for (x, z) in a.history.iter().zip(&c.history) {
        assert!(z.scan.present().is_none(), "frame {}", z.index);
        assert_eq!(x.image, z.image);
    }
    assert_eq!(a.targets, c.targets);
    assert_eq!(a.bev, c.bev, "the BEV still made from the scans");
}

#[test]
fn samples_whose_future_holds_a_swerve_onset_are_left_out() {
    use fusenav_kitti::sidecar::{frames_path, write_frames, FrameRecord, Light, Traffic, Weather};
    let dir = tempfile::tempdir().unwrap();
    let seq = build(dir.path());
    let records: Vec<FrameRecord> = (0..FRAMES)
        .map(|index| FrameRecord {
            index,
            light: Light::Day,
            weather: Weather::Clear,
            severity: 0,
            traffic: Traffic::Normal,
            dynamic_nearby: 0,
            objects: Vec::new(),
            expert: None,
            swerving: index == 27,
        })
        .collect();
    std::fs::create_dir_all(frames_path(&seq).parent().unwrap()).unwrap();
    write_frames(&frames_path(&seq), &records).unwrap();
    // Frames 3..=9 are samples; those whose 2 s (20 frames) reach frame 27 go.
    let frames: Vec<usize> = open(&seq).samples().iter().map(|s| s.frame).collect();
    assert_eq!(frames, vec![3, 4, 5, 6]);
}
