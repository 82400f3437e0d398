//! How far the ego's past motion alone carries: NA of the accelerated
//! extrapolation ([`accelerated_positions`]) over windows of 2 to
//! [`MOTIONS`] motions, from the LiDAR registration (what the network
//! reads) and from the true poses, on one part of the generated dataset.
//!
//! `cargo run --release --example motion_window -- [data/synth] [test|val|train]`

use std::collections::HashMap;
use std::path::PathBuf;

use fusenav_core::se3::relative_pose_vector;
use fusenav_data::targets::targets_at;
use fusenav_data::SampleSet;
use fusenav_kitti::dataset::{DatasetConfig, Part, Split};
use fusenav_metrics::navigation::{ade, NA_THRESHOLD_M};
use fusenav_model::prior::{accelerated_positions, motion_prior, Motions, MOTIONS};
use fusenav_points::RegistrationConfig;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let root = PathBuf::from(args.next().unwrap_or_else(|| "data/synth".into()));
    let part = match args.next().as_deref() {
        Some("val") => Part::Val,
        Some("train") => Part::Train,
        _ => Part::Test,
    };
    let config = DatasetConfig {
        root,
        split: Split::Gt,
        window: Default::default(),
    };
    let set = SampleSet::open(&config, part)?;
    let registration = RegistrationConfig::default();
    // Samples overlap: each frame's scan is registered once.
    let mut registered: HashMap<(usize, usize), Option<[f32; 6]>> = HashMap::new();
    let windows: Vec<usize> = (2..=MOTIONS).collect();
    let mut hits = vec![[0usize; 2]; windows.len()];
    let mut count = 0;
    for sample in set.samples() {
        let (sequence, poses, t) = (set.sequence(sample), set.ego_poses(sample), sample.frame);
        let Some(targets) = targets_at(poses, t) else {
            continue;
        };
        if t < MOTIONS {
            continue;
        }
        let truth: Motions = std::array::from_fn(|age| {
            let k = t - age;
            Some(relative_pose_vector(&(poses[k - 1].inverse() * poses[k])))
        });
        let mut lidar: Motions = [None; MOTIONS];
        for (age, motion) in lidar.iter_mut().enumerate() {
            let k = t - age;
            *motion = match registered.get(&(sample.sequence, k)) {
                Some(m) => *m,
                None => {
                    let (previous, current) = (sequence.read_scan(k - 1)?, sequence.read_scan(k)?);
                    let m = motion_prior(previous.present(), current.present(), &registration);
                    registered.insert((sample.sequence, k), m);
                    m
                }
            };
        }
        count += 1;
        for (w, hit) in windows.iter().zip(&mut hits) {
            for (motions, hit) in [lidar, truth].iter().zip(hit.iter_mut()) {
                let mut window = *motions;
                window[*w..].fill(None);
                if let Some(p) = accelerated_positions(&window) {
                    *hit += usize::from(ade(&p, &targets.waypoints) < NA_THRESHOLD_M);
                }
            }
        }
    }
    println!("{count} samples of {part} with {MOTIONS} frames before them");
    println!("| motions | NA, LiDAR registration (%) | NA, true poses (%) |\n|---|---|---|");
    for (w, [lidar, truth]) in windows.iter().zip(hits) {
        let pct = |h: usize| 100.0 * h as f64 / count.max(1) as f64;
        println!("| {w} | {:.1} | {:.1} |", pct(lidar), pct(truth));
    }
    Ok(())
}
