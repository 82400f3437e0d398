//! Small synthetic frames for the model tests: a textured image, a scan of
//! a street (road, two walls, a pole), and a KITTI-like calibration.

use burn::prelude::*;
use fusenav_kitti::{Calibration, Scan, VeloPoint};
use fusenav_model::{FrameInput, FusionNetConfig, NavBatch, NavSample};
use image::RgbImage;
use nalgebra::{Matrix3x4, Matrix4};

/// Sizes small enough for quick tests.
pub fn small_config() -> FusionNetConfig {
    let mut config =
        FusionNetConfig::new().with_motion_history(Some(fusenav_model::prior::MOTIONS));
    config.points.budget = 512;
    config.points.centres = vec![128, 32];
    config.points.neighbours = 8;
    config
}

pub fn calibration() -> Calibration {
    let p2 = Matrix3x4::new(
        721.5, 0.0, 609.6, 44.9, 0.0, 721.5, 172.9, 0.2, 0.0, 0.0, 1.0, 0.003,
    );
    let rect_from_velo = Matrix4::new(
        0.0, -1.0, 0.0, 0.0, //
        0.0, 0.0, -1.0, -0.08, //
        1.0, 0.0, 0.0, -0.27, //
        0.0, 0.0, 0.0, 1.0,
    );
    Calibration {
        pixel_from_rect: [p2; 4],
        rect_from_velo,
    }
}

pub fn image(seed: u32) -> RgbImage {
    RgbImage::from_fn(1242, 375, |x, y| {
        let v = ((x / 7 + y / 5 + seed) % 9) as u8 * 25;
        image::Rgb([v, v / 2 + (y % 50) as u8, 255 - v])
    })
}

/// A street seen by the LiDAR; `shift_m` moves the world backwards (the car drives forward).
pub fn scan(shift_m: f32) -> Scan {
    let mut points = Vec::new();
    for i in 0..6000 {
        let t = i as f32;
        let x = (t * 0.37) % 60.0 - 10.0 - shift_m;
        let y = (t * 0.61) % 14.0 - 7.0;
        points.push(VeloPoint {
            x,
            y,
            z: -1.73,
            reflectance: 0.2,
        });
        let side = if i % 2 == 0 { 7.0 } else { -7.0 };
        points.push(VeloPoint {
            x,
            y: side,
            z: (t * 0.13) % 3.0 - 1.7,
            reflectance: 0.5,
        });
        if i % 10 == 0 {
            points.push(VeloPoint {
                x: 15.0 - shift_m + (t * 0.01) % 0.2,
                y: 2.0,
                z: (t * 0.07) % 4.0 - 1.7,
                reflectance: 0.9,
            });
        }
    }
    Scan {
        points,
        dropped_non_finite: 0,
    }
}

pub fn frame(
    config: &FusionNetConfig,
    step: usize,
    image_present: bool,
    lidar_present: bool,
) -> FrameInput {
    let img = image(step as u32);
    let scan = if lidar_present {
        scan(step as f32 * 1.5)
    } else {
        Scan::default()
    };
    let size = fusenav_core::ImageSize::new(img.width(), img.height());
    FrameInput::from_sensors(
        image_present.then_some(&img),
        Some(&scan),
        &calibration().projection(fusenav_kitti::calib::LEFT_COLOUR_CAMERA, size),
        &config.points.preprocess_config(),
    )
    .unwrap()
}

pub fn sample(config: &FusionNetConfig, steps: usize) -> NavSample {
    NavSample {
        frames: (0..steps).map(|t| frame(config, t, true, true)).collect(),
        goal: [30.0, 2.0],
        motions: std::array::from_fn(|age| {
            let age = age as f32;
            Some([1.0 - 0.015 * age, 0.05, 0.0, 0.0, 0.0, 0.01 - 0.0005 * age])
        }),
    }
}

pub fn batch(config: &FusionNetConfig, samples: usize, steps: usize, device: &Device) -> NavBatch {
    let samples: Vec<NavSample> = (0..samples).map(|_| sample(config, steps)).collect();
    NavBatch::from_samples(&samples, device).unwrap()
}

pub fn values<const D: usize>(t: Tensor<D>) -> Vec<f32> {
    t.into_data().try_to_vec::<f32>().unwrap()
}

/// The largest difference of two tensors of the same shape; NaN if either
/// holds a NaN, so that `diff < tolerance` fails on it.
pub fn max_abs_diff<const D: usize>(a: Tensor<D>, b: Tensor<D>) -> f32 {
    assert_eq!(a.dims(), b.dims());
    values(a)
        .iter()
        .zip(values(b))
        .map(|(x, y)| (x - y).abs())
        .fold(
            0.0,
            |worst, d| if d.is_nan() || d > worst { d } else { worst },
        )
}
