//! The scan odometry over a drive under a few registration settings: path,
//! heading and time a scan, and where the drive has ground truth (a generated
//! sequence) the mean error of a frame's motion. For a raw KITTI drive,
//! `bench/kiss_icp_compare.py` gives KISS-ICP's figures beside these.
//!
//! `cargo run --release -p fusenav-points --example register_drive -- DRIVE [FRAMES]`
//! (DRIVE: a raw `*_sync` folder or an odometry sequence folder)

use std::path::Path;
use std::time::Instant;

use fusenav_core::se3::{relative, yaw, Pose};
use fusenav_kitti::Observation;
use fusenav_points::{RegistrationConfig, ScanOdometry};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let drive = args
        .next()
        .ok_or("usage: register_drive DRIVE_DIR [FRAMES]")?;
    let sequence = fusenav_kitti::discover(Path::new(&drive))?
        .into_iter()
        .next()
        .ok_or_else(|| format!("{drive}: no sequence"))?;
    let frames = match args.next() {
        Some(n) => n.parse::<usize>()?.min(sequence.len()),
        None => sequence.len(),
    };
    let scans = (0..frames)
        .map(|i| sequence.read_scan(i))
        .collect::<Result<Vec<_>, _>>()?;
    let truth = sequence.velo_poses();
    let default = RegistrationConfig::default();
    let setting = |range: f32, target: f32, source: f32| RegistrationConfig {
        max_range_m: range,
        dense_max_range_m: range,
        target_voxel_m: target,
        source_voxel_m: source,
        ..default.clone()
    };
    let settings = [
        ("default", default.clone()),
        ("range 40 m", setting(40.0, 1.0, 1.5)),
        ("range 80 m", setting(80.0, 1.0, 1.5)),
        ("voxels 0.5 / 1.0 m", setting(40.0, 0.5, 1.0)),
        ("range 80 m, voxels 0.5 / 1.0 m", setting(80.0, 0.5, 1.0)),
        ("range 80 m, voxels 0.25 / 1.5 m", setting(80.0, 0.25, 1.5)),
        ("range 80 m, voxels 0.25 / 1.0 m", setting(80.0, 0.25, 1.0)),
        ("range 80 m, voxels 0.1 / 1.0 m", setting(80.0, 0.1, 1.0)),
    ];
    println!("{drive}, {frames} frames");
    for (name, config) in settings {
        let mut odometry = ScanOdometry::new(config);
        let (mut pose, mut path, mut error_m, mut registered) = (Pose::identity(), 0.0, 0.0, 0);
        // KISS-ICP's first registration starts from no motion and falls
        // short: bench/kiss_icp_compare.py compares from frame 1 as well.
        let mut path_from_1 = 0.0;
        let start = Instant::now();
        for (i, scan) in scans.iter().enumerate() {
            let Observation::Present(scan) = scan else {
                continue;
            };
            let Some(motion) = odometry.next(i, &scan.points) else {
                continue;
            };
            path += motion.translation.vector.norm();
            if i >= 2 {
                path_from_1 += motion.translation.vector.norm();
            }
            pose *= motion;
            if let Some(truth) = &truth {
                let true_motion = relative(&truth[i - 1], &truth[i]);
                error_m += (motion.translation.vector - true_motion.translation.vector).norm();
                registered += 1;
            }
        }
        let per_scan_ms = start.elapsed().as_secs_f64() * 1e3 / frames as f64;
        let heading = yaw(&pose).to_degrees();
        print!(
            "{name:32} path {path:.3} m ({path_from_1:.3} from frame 1), heading {heading:+.3} deg, \
             {per_scan_ms:.1} ms a scan"
        );
        if let Some(truth) = &truth {
            let true_heading = yaw(&relative(&truth[0], &truth[frames - 1])).to_degrees();
            let mean_mm = 1e3 * error_m / registered.max(1) as f64;
            print!(
                ", heading error {:+.3} deg, {mean_mm:.1} mm a frame",
                heading - true_heading
            );
        }
        println!();
    }
    Ok(())
}
