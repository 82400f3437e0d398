//! Prints the model summary of every variant at default sizes, batch 1, on
//! a real KITTI frame: `cargo run --release --example summary`.

use burn::prelude::*;
use fusenav_kitti::calib::read_raw_calib;
use fusenav_kitti::fixtures::kitti_fixtures;
use fusenav_kitti::image::read_image;
use fusenav_kitti::velodyne::read_scan;
use fusenav_model::summary::{summarize, CountingAllocator};
use fusenav_model::{FrameInput, FusionNetConfig, NavBatch, NavSample, Variant};

#[global_allocator]
static ALLOC: CountingAllocator = CountingAllocator::new();

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let root = kitti_fixtures()?.join("raw/2011_09_26");
    let drive = root.join("2011_09_26_drive_unknown_sync");
    let image = read_image(&drive.join("image_02/data/0000000000.png"))?;
    let scan = read_scan(&drive.join("velodyne_points/data/0000000000.bin"))?;
    let calibration = read_raw_calib(&root)?;
    let device = Device::flex();
    let filter = std::env::args().nth(1);
    for variant in Variant::ALL {
        if filter.as_deref().is_some_and(|f| f != variant.name()) {
            continue;
        }
        let config = FusionNetConfig::variant(variant);
        let start = std::time::Instant::now();
        let frame = FrameInput::from_sensors(
            Some(&image),
            Some(&scan),
            &calibration.projection(
                fusenav_kitti::calib::LEFT_COLOUR_CAMERA,
                fusenav_core::ImageSize::new(image.width(), image.height()),
            ),
            &config.points.preprocess_config(),
        )?;
        let prep_ms = start.elapsed().as_secs_f64() * 1e3;
        let batch = NavBatch::from_samples(
            &[NavSample {
                frames: vec![frame],
                goal: [30.0, 0.0],
            }],
            &device,
        )?;
        let model = config.init(&device)?;
        let summary = summarize(&model, &batch, Some(&ALLOC), 15);
        println!(
            "## {} (frame input {prep_ms:.1} ms)\n\n{}",
            variant.name(),
            summary.to_markdown()
        );
    }
    Ok(())
}
