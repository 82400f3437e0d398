//! End-to-end checks of generated sequences: read back by fusenav-kitti,
//! poses equal to the source, determinism and resumption.

use std::ops::ControlFlow;
use std::path::{Path, PathBuf};

use fusenav_core::se3::velo_pose_from_cam0_pose;
use fusenav_kitti::inspect::inspect_sequence;
use fusenav_kitti::poses::read_poses;
use fusenav_kitti::sequence::open_odometry_sequence;
use fusenav_kitti::sidecar::{
    bev_path, frames_path, read_bev, read_frames, read_sequence_info, sequence_info_path, Light,
    Traffic, Weather,
};
use fusenav_synth::{
    generate, Driver, LidarConfig, ScenarioChange, SequenceConfig, SynthConfig, SynthError,
    TrajectorySource,
};

const START: usize = 3300;
const FRAMES: usize = 5;

fn odometry_fixtures() -> PathBuf {
    fusenav_kitti::fixtures::kitti_fixtures()
        .expect("KITTI fixtures")
        .join("odometry")
}

/// A small, fast config: two short sequences at a quarter of the resolution,
/// one on sequence 00's real trajectory with a scenario change, one procedural.
fn small_config(seed: u64) -> SynthConfig {
    let mut config = SynthConfig {
        seed,
        kitti_odometry: Some(odometry_fixtures()),
        ..SynthConfig::default()
    };
    config.camera.scale = 0.25;
    config.lidar = LidarConfig {
        beams: 32,
        azimuth_steps: 512,
        ..LidarConfig::default()
    };
    config.sequences = vec![
        SequenceConfig {
            id: "00".into(),
            start_frame: START,
            frames: FRAMES,
            scenarios: vec![
                ScenarioChange::default(),
                ScenarioChange {
                    from_frame: 3,
                    light: Light::Dusk,
                    weather: Weather::Rain,
                    severity: 2,
                    traffic: Traffic::Dense,
                },
            ],
            ..SequenceConfig::default()
        },
        SequenceConfig {
            id: "21".into(),
            source: TrajectorySource::Procedural,
            frames: 3,
            ..SequenceConfig::default()
        },
    ];
    config
}

fn run(config: &SynthConfig, out: &Path) -> Result<fusenav_synth::Summary, SynthError> {
    generate(config, out, &mut |_| ControlFlow::Continue(()))
}

/// Every file under `root`, relative, sorted, with its bytes.
fn tree(root: &Path) -> Vec<(PathBuf, Vec<u8>)> {
    fn walk(dir: &Path, root: &Path, out: &mut Vec<(PathBuf, Vec<u8>)>) {
        for entry in std::fs::read_dir(dir).unwrap() {
            let path = entry.unwrap().path();
            if path.is_dir() {
                walk(&path, root, out);
            } else {
                out.push((
                    path.strip_prefix(root).unwrap().to_path_buf(),
                    std::fs::read(&path).unwrap(),
                ));
            }
        }
    }
    let mut out = Vec::new();
    walk(root, root, &mut out);
    out.sort();
    out
}

#[test]
fn output_reads_back_as_kitti_with_the_source_poses() {
    let dir = tempfile::tempdir().unwrap();
    let config = SynthConfig {
        driver: Driver::Replay,
        ..small_config(1)
    };
    let summary = run(&config, dir.path()).unwrap();
    assert_eq!(summary.frames_written, FRAMES + 3);

    let sequence = open_odometry_sequence(&dir.path().join("sequences/00")).unwrap();
    assert_eq!(sequence.len(), FRAMES);
    assert_eq!(
        sequence.image_size.map(|s| (s.width, s.height)),
        Some((311, 94))
    );
    let report = inspect_sequence(&sequence, FRAMES).unwrap();
    assert_eq!(report.scans.scans_read, FRAMES);
    let share = report.scans.in_view_share().unwrap();
    assert!(share > 0.99, "in-view projection share {share}");
    assert!(
        report.scans.min_points > 5000,
        "{}",
        report.scans.min_points
    );

    // Poses: the real trajectory, re-based on the slice's first frame.
    let tr = sequence.calibration(0).unwrap().cam0_from_velo();
    let real = read_poses(&odometry_fixtures().join("poses/00.txt")).unwrap();
    let real_velo: Vec<_> = real[START..START + FRAMES]
        .iter()
        .map(|p| velo_pose_from_cam0_pose(p, &tr))
        .collect();
    for (i, written) in sequence.velo_poses().unwrap().iter().enumerate() {
        let expected = real_velo[0].inverse() * real_velo[i];
        let error = (written.inverse() * expected).translation.vector.norm();
        assert!(error < 1e-6, "frame {i}: {error} m from the source");
    }
    let real_times = fusenav_kitti::times::read_times(
        &odometry_fixtures().join("sequences/00/times.txt"),
        fusenav_kitti::times::TimeCheck::Strict,
    )
    .unwrap()
    .secs;
    assert!((sequence.times.secs[4] - (real_times[START + 4] - real_times[START])).abs() < 1e-5);

    // Sidecar: one record a frame with the scenario change, a BEV grid a frame.
    let seq_dir = dir.path().join("sequences/00");
    let records = read_frames(&frames_path(&seq_dir)).unwrap();
    assert_eq!(records.len(), FRAMES);
    assert_eq!(
        (records[2].weather, records[3].weather, records[3].light),
        (Weather::Clear, Weather::Rain, Light::Dusk)
    );
    for i in 0..FRAMES {
        read_bev(&bev_path(&seq_dir, i)).unwrap();
    }
    assert_eq!(
        read_sequence_info(&sequence_info_path(&seq_dir))
            .unwrap()
            .seed,
        1
    );

    let procedural = open_odometry_sequence(&dir.path().join("sequences/21")).unwrap();
    assert_eq!(procedural.velo_poses().unwrap().len(), 3);
}

#[test]
fn same_seed_gives_the_same_bytes_and_another_seed_does_not() {
    let (a, b, c) = (
        tempfile::tempdir().unwrap(),
        tempfile::tempdir().unwrap(),
        tempfile::tempdir().unwrap(),
    );
    run(&small_config(7), a.path()).unwrap();
    run(&small_config(7), b.path()).unwrap();
    run(&small_config(8), c.path()).unwrap();
    let (ta, tb, tc) = (tree(a.path()), tree(b.path()), tree(c.path()));
    assert!(ta.len() > 30);
    assert!(ta == tb, "same seed, different files");
    let image = Path::new("sequences/00/image_2/000002.png");
    let bytes =
        |t: &[(PathBuf, Vec<u8>)]| t.iter().find(|(p, _)| p == image).map(|(_, b)| b.clone());
    assert_ne!(bytes(&ta), bytes(&tc));
}

#[test]
fn an_interrupted_run_resumes_to_the_same_bytes() {
    let (whole, broken) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
    let config = small_config(3);
    run(&config, whole.path()).unwrap();

    let mut seen = 0;
    let stopped = generate(&config, broken.path(), &mut |_| {
        seen += 1;
        if seen == 4 {
            ControlFlow::Break(())
        } else {
            ControlFlow::Continue(())
        }
    });
    assert!(
        matches!(stopped, Err(SynthError::Interrupted { frames_done: 4 })),
        "{stopped:?}"
    );
    // A crash inside frame 3: its scan is gone. And a half-written image of
    // a frame not reached yet (the run stopped in sequence 00) lies about.
    let seq = broken.path().join("sequences/00");
    std::fs::remove_file(seq.join("velodyne/000003.bin")).unwrap();
    let partial = broken
        .path()
        .join("sequences/21/image_2/000000.png.partial");
    std::fs::create_dir_all(partial.parent().unwrap()).unwrap();
    std::fs::write(&partial, b"half").unwrap();

    let resumed = run(&config, broken.path()).unwrap();
    // Frames 0-2 were kept, and frame 4 too if it was in flight at the stop.
    assert!((3..=4).contains(&resumed.frames_resumed), "{resumed:?}");
    assert_eq!(resumed.frames_resumed + resumed.frames_written, FRAMES + 3);
    // The rewrite of that image went through the same temporary name.
    assert!(!partial.exists());
    assert!(
        tree(whole.path()) == tree(broken.path()),
        "resumed output differs"
    );

    // Other options in the same folder are refused, not mixed in.
    let mut other = config.clone();
    other.lidar.beams = 16;
    assert!(matches!(
        run(&other, broken.path()),
        Err(SynthError::OptionsChanged { .. })
    ));
}

/// The expert drives the real trajectory's route at a speed of its own:
/// every pose lies on the source's path, frames are 0.1 s apart, and each
/// frame says why the expert drove as it did.
#[test]
fn the_expert_drives_the_source_route_and_labels_every_frame() {
    let dir = tempfile::tempdir().unwrap();
    let mut config = small_config(4);
    config.sequences[0].frames = 40;
    config.sequences.truncate(1);
    run(&config, dir.path()).unwrap();
    let sequence = open_odometry_sequence(&dir.path().join("sequences/00")).unwrap();
    // In the world frame (the source's first Velodyne frame): the written
    // poses are re-based on the expert's first pose, whose heading is the
    // road's, not the human's.
    let renderer = fusenav_synth::SequenceRenderer::new(&config, &config.sequences[0]).unwrap();
    let tr = sequence.calibration(0).unwrap().cam0_from_velo();
    let real = read_poses(&odometry_fixtures().join("poses/00.txt")).unwrap();
    let path: Vec<_> = real[START..START + 600]
        .iter()
        .map(|p| velo_pose_from_cam0_pose(p, &tr).translation.vector)
        .collect();
    let poses = sequence.velo_poses().unwrap();
    assert_eq!(renderer.trajectory.velo_poses.len(), poses.len());
    for (i, (world, written)) in renderer
        .trajectory
        .velo_poses
        .iter()
        .zip(&poses)
        .enumerate()
    {
        let rebased = renderer.trajectory.velo_poses[0].inverse() * world;
        let error = (rebased.inverse() * written).translation.vector.norm();
        assert!(
            error < 1e-3,
            "frame {i}: the written pose is {error} m from the driven one"
        );
        let p = world.translation.vector;
        let off = path
            .windows(2)
            .map(|w| {
                let (a, ab) = (w[0].xy(), (w[1] - w[0]).xy());
                let f = ((p.xy() - a).dot(&ab) / ab.norm_squared().max(1e-9)).clamp(0.0, 1.0);
                (a + ab * f - p.xy()).norm()
            })
            .fold(f64::INFINITY, f64::min);
        assert!(off < 0.2, "frame {i}: {off} m off the source's path");
    }
    assert!(sequence
        .times
        .secs
        .windows(2)
        .all(|w| (w[1] - w[0] - 0.1).abs() < 1e-9));
    let records = read_frames(&frames_path(&dir.path().join("sequences/00"))).unwrap();
    assert_eq!(records.len(), 40);
    for (record, w) in records.iter().zip(poses.windows(2)) {
        let expert = record.expert.as_ref().expect("an expert label");
        let speed = (w[1].translation.vector - w[0].translation.vector).norm() / 0.1;
        assert!(
            (f64::from(expert.speed_mps) - speed).abs() < 0.5,
            "frame {}: labelled {} m/s, drove {speed}",
            record.index,
            expert.speed_mps
        );
    }
}

/// The green-to-amber changes of the labelled light ahead in `records`,
/// as the ego front's distance from the stop line when the light changed.
fn amber_onsets(records: &[fusenav_kitti::sidecar::ExpertRecord]) -> Vec<f32> {
    use fusenav_kitti::sidecar::LightState;
    records
        .windows(2)
        .filter_map(|w| match (w[0].light, w[1].light) {
            (Some((LightState::Green, before)), Some((LightState::Amber, d)))
                if d <= before + 0.5 =>
            {
                Some(d)
            }
            _ => None,
        })
        .collect()
}

/// With `lights.onset_share = 1` the lights the ego reaches turn amber in
/// front of it, within the drawn distances (give or take what the road
/// users delay it by); with the default random cycles such a change is
/// rarer (13 against 6 on these routes). Planned only: nothing is rendered.
#[test]
fn onset_lights_turn_amber_as_the_ego_approaches() {
    let mut config = SynthConfig {
        seed: 7,
        ..SynthConfig::default()
    };
    config.sequences = (0..12)
        .map(|k| SequenceConfig {
            id: format!("p{k}"),
            source: TrajectorySource::Procedural,
            frames: 300,
            ..SequenceConfig::default()
        })
        .collect();
    let onsets = |share: f64| {
        let mut config = config.clone();
        config.lights.onset_share = share;
        config
            .sequences
            .iter()
            .flat_map(|sequence| {
                let renderer = fusenav_synth::SequenceRenderer::new(&config, sequence).unwrap();
                amber_onsets(renderer.expert.as_ref().expect("the expert drives"))
            })
            .collect::<Vec<f32>>()
    };
    let (random, timed) = (onsets(0.0), onsets(1.0));
    let [near, far] = config.lights.onset_distance_m;
    let within = timed
        .iter()
        .filter(|&&d| (near - 2.0..far + 15.0).contains(&d))
        .count();
    assert!(
        timed.len() >= 6 && within * 5 >= timed.len() * 4,
        "onsets at {timed:?}"
    );
    assert!(
        2 * timed.len() >= 3 * random.len().max(1),
        "timed {timed:?}, random {random:?}"
    );
}
