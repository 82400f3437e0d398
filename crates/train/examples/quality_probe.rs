//! The evidence the reliability scorer reads against the health it is
//! taught: for every `stride`-th validation sample of a training config and
//! each corruption of the suite that acts on frames (severities 1, 3, 5), a
//! tab-separated line of the measured (camera, LiDAR) health and the quality
//! features of the window's last image and scan (the image at the network's
//! input size, as the network measures it).
//!
//! `cargo run --release -p fusenav-train --example quality_probe -- CONFIG [STRIDE]`

use std::path::PathBuf;

use fusenav_data::corrupt::Corruption;
use fusenav_data::sample::open_from_config;
use fusenav_kitti::dataset::Part;
use fusenav_kitti::Observation;
use fusenav_model::input::resize_to_input;
use fusenav_points::pipeline::crop;
use fusenav_points::{ImageQuality, LidarQuality, PreprocessConfig};
use rand::SeedableRng;

fn joined(values: &[f32]) -> String {
    values
        .iter()
        .map(|v| format!("{v:.4}"))
        .collect::<Vec<_>>()
        .join("\t")
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let config = PathBuf::from(args.next().ok_or("usage: quality_probe CONFIG [STRIDE]")?);
    let stride: usize = args.next().map_or(Ok(24), |s| s.parse())?;
    let set = open_from_config(&config, None, Part::Val)?;
    let range = PreprocessConfig::default();
    let corruptions = std::iter::once(None).chain(
        Corruption::ALL
            .iter()
            .filter(|c| c.acts_on_frames())
            .map(|&c| Some(c)),
    );
    let corruptions: Vec<Option<Corruption>> = corruptions.collect();
    println!(
        "sample\tcorruption\tseverity\tcamera_health\tlidar_health\timage_features\tlidar_features"
    );
    for i in (0..set.len()).step_by(stride.max(1)) {
        for &corruption in &corruptions {
            let severities: &[u8] = if corruption.is_some() {
                &[1, 3, 5]
            } else {
                &[0]
            };
            for &severity in severities {
                let mut sample = set.load(i)?;
                let mut rng =
                    rand_chacha::ChaCha8Rng::seed_from_u64(i as u64 * 7 + u64::from(severity));
                let health = corruption.map_or([1.0, 1.0], |c| {
                    let health = c.apply_to_window(&mut sample.history, severity, &mut rng);
                    health.last().copied().unwrap_or([1.0, 1.0])
                });
                let last = sample.current();
                let image = match &last.image {
                    Observation::Present(image) => ImageQuality::measure(&resize_to_input(image)?)
                        .features()
                        .to_vec(),
                    _ => vec![],
                };
                let lidar = match &last.scan {
                    Observation::Present(scan) => {
                        let cropped = crop(&scan.points, range.min_range_m, range.max_range_m);
                        LidarQuality::measure(&cropped).features().to_vec()
                    }
                    _ => vec![],
                };
                println!(
                    "{i}\t{}\t{severity}\t{:.4}\t{:.4}\t{}\t{}",
                    corruption.map_or("clean", Corruption::name),
                    health[0],
                    health[1],
                    joined(&image),
                    joined(&lidar)
                );
            }
        }
    }
    Ok(())
}
