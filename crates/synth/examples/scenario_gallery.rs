//! Renders one frame of a KITTI trajectory under each scenario (day, dusk,
//! night, fog, rain, snow) and saves, per scenario, the camera image (at half
//! width) and a bird's-eye view of the LiDAR scan, for people to look at.
//!
//! `cargo run --release --example scenario_gallery -- OUT_DIR [KITTI_SEQ] [FRAME]`

use std::path::PathBuf;

use fusenav_kitti::sidecar::{Light, Traffic, Weather};
use fusenav_kitti::Scan;
use fusenav_synth::{ScenarioChange, SequenceConfig, SequenceRenderer, SynthConfig};
use image::{imageops, Rgb, RgbImage};

const BEV_PX: u32 = 320;
const BEV_RANGE_M: f32 = 40.0;

/// Points seen from above, ego at the bottom centre looking up, coloured
/// by height; the frame's object boxes outlined.
fn lidar_bev(scan: &Scan) -> RgbImage {
    let mut img = RgbImage::from_pixel(BEV_PX, BEV_PX, Rgb([10, 10, 14]));
    let scale = BEV_PX as f32 / (2.0 * BEV_RANGE_M);
    for p in &scan.points {
        let (col, row) = (
            (BEV_RANGE_M - p.y) * scale,
            (1.5 * BEV_RANGE_M - p.x) * scale,
        );
        if col < 0.0 || row < 0.0 || col >= BEV_PX as f32 || row >= BEV_PX as f32 {
            continue;
        }
        let h = ((p.z + 1.8) / 4.0).clamp(0.0, 1.0);
        let colour = Rgb([
            (60.0 + 195.0 * h) as u8,
            (200.0 - 120.0 * h) as u8,
            (255.0 * (1.0 - h)) as u8,
        ]);
        img.put_pixel(col as u32, row as u32, colour);
    }
    img
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let out = PathBuf::from(
        args.get(1)
            .ok_or("usage: scenario_gallery OUT_DIR [KITTI_SEQ] [FRAME]")?,
    );
    let kitti_sequence = args.get(2).cloned().unwrap_or_else(|| "00".into());
    let start: usize = args.get(3).map_or(Ok(3300), |s| s.parse())?;
    let root = fusenav_kitti::fixtures::kitti_fixtures()?;
    std::fs::create_dir_all(&out)?;
    let scenarios = [
        ("day", Light::Day, Weather::Clear, 0),
        ("dusk", Light::Dusk, Weather::Clear, 0),
        ("night", Light::Night, Weather::Clear, 0),
        ("fog", Light::Day, Weather::Fog, 3),
        ("rain", Light::Day, Weather::Rain, 3),
        ("snow", Light::Day, Weather::Snow, 3),
    ];
    for (name, light, weather, severity) in scenarios {
        let sequence = SequenceConfig {
            id: kitti_sequence.clone(),
            start_frame: start,
            frames: 30,
            scenarios: vec![ScenarioChange {
                from_frame: 0,
                light,
                weather,
                severity,
                traffic: Traffic::Dense,
            }],
            ..SequenceConfig::default()
        };
        let config = SynthConfig {
            kitti_odometry: Some(root.join("odometry")),
            sequences: vec![sequence.clone()],
            ..SynthConfig::default()
        };
        let renderer = SequenceRenderer::new(&config, &config.sequences[0])?;
        let frame = renderer.frame(20);
        let image = &frame.render.image;
        let small = imageops::resize(
            image,
            image.width() / 2,
            image.height() / 2,
            imageops::FilterType::Triangle,
        );
        small.save(out.join(format!("{name}_camera.png")))?;
        lidar_bev(&frame.scan).save(out.join(format!("{name}_lidar_bev.png")))?;
        println!(
            "{name}: {} points, {} objects, {} moving nearby",
            frame.scan.points.len(),
            frame.record.objects.len(),
            frame.record.dynamic_nearby
        );
    }
    Ok(())
}
