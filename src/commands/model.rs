//! `fusenav model summary`: parameters, batch-1 forward time and peak bytes
//! allocated per module, for every variant, on a real KITTI frame.

use anyhow::Context;
use burn::prelude::Device;
use fusenav_kitti::calib::{read_raw_calib, LEFT_COLOUR_CAMERA};
use fusenav_kitti::image::read_image;
use fusenav_kitti::velodyne::read_scan;
use fusenav_model::summary::summarize;
use fusenav_model::{FrameInput, FusionNetConfig, NavBatch, NavSample, Variant};

pub fn summary(variant: Option<String>, repeats: usize, device: &Device) -> anyhow::Result<()> {
    let root = fusenav_kitti::fixtures::kitti_fixtures()
        .map_err(anyhow::Error::msg)?
        .join("raw/2011_09_26");
    let drive = root.join("2011_09_26_drive_unknown_sync");
    let image = read_image(&drive.join("image_02/data/0000000000.png"))?;
    let scan = read_scan(&drive.join("velodyne_points/data/0000000000.bin"))?;
    let projection = read_raw_calib(&root)?.projection(
        LEFT_COLOUR_CAMERA,
        fusenav_core::ImageSize::new(image.width(), image.height()),
    );
    if let Some(name) = &variant {
        anyhow::ensure!(
            Variant::from_name(name).is_some(),
            "unknown variant `{name}`"
        );
    }
    for v in Variant::ALL
        .into_iter()
        .filter(|v| variant.as_deref().is_none_or(|n| n == v.name()))
    {
        let config = FusionNetConfig::variant(v);
        let started = std::time::Instant::now();
        let frame = FrameInput::from_sensors(
            Some(&image),
            Some(&scan),
            &projection,
            &config.points.preprocess_config(),
        )?;
        let prepare_ms = started.elapsed().as_secs_f64() * 1e3;
        let batch = NavBatch::from_samples(
            &[NavSample {
                frames: vec![frame],
                goal: [30.0, 0.0],
                // One scan, nothing to register: the head's cost is the same.
                motion_prior: None,
            }],
            device,
        )?;
        let model = config
            .init(device)
            .with_context(|| format!("building {}", v.name()))?;
        let table = summarize(&model, &batch, Some(&crate::ALLOCATOR), repeats);
        println!(
            "## {} (frame input {prepare_ms:.1} ms)\n\n{}",
            v.name(),
            table.to_markdown()
        );
    }
    Ok(())
}
