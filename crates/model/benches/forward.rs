//! Batch-1 forward of every variant at default sizes on a real KITTI frame:
//! the streaming step (one new frame, the runtime's path) and, for the full
//! model, the batched window of T = 4 frames; and the frame input itself
//! (resize, normalisation, image quality, point preprocessing). Also the
//! backend's matrix-multiply rate (criterion's elements/s are FLOP/s), the
//! peak the network's FLOP count per frame is judged against.

use burn::prelude::*;
use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use fusenav_core::Projection;
use fusenav_kitti::calib::read_raw_calib;
use fusenav_kitti::fixtures::kitti_fixtures;
use fusenav_kitti::image::read_image;
use fusenav_kitti::velodyne::read_scan;
use fusenav_kitti::Scan;
use fusenav_model::{
    FrameInput, FusionNetConfig, NavBatch, NavSample, StreamState, TransFuserConfig, Variant,
};

/// The allocator of the `fusenav` binary, so that the figures are its.
#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;

/// The first frame of the raw fixture drive: image, scan, and the projection
/// into the image.
fn kitti_sensors() -> Result<(image::RgbImage, Scan, Projection), String> {
    let root = kitti_fixtures()?.join("raw/2011_09_26");
    let drive = root.join("2011_09_26_drive_unknown_sync");
    let image =
        read_image(&drive.join("image_02/data/0000000000.png")).map_err(|e| e.to_string())?;
    let scan =
        read_scan(&drive.join("velodyne_points/data/0000000000.bin")).map_err(|e| e.to_string())?;
    let projection = read_raw_calib(&root)
        .map_err(|e| e.to_string())?
        .projection(
            fusenav_kitti::calib::LEFT_COLOUR_CAMERA,
            fusenav_core::ImageSize::new(image.width(), image.height()),
        );
    Ok((image, scan, projection))
}

fn frame_input(
    (image, scan, projection): &(image::RgbImage, Scan, Projection),
    config: &FusionNetConfig,
) -> Result<FrameInput, String> {
    FrameInput::from_sensors(
        Some(image),
        Some(scan),
        projection,
        &config.points.preprocess_config(),
    )
    .map_err(|e| e.to_string())
}

/// Square f32 matrix products on the flex backend: 2 n^3 FLOP each.
fn matmul_peak(c: &mut Criterion) {
    let device = Device::flex();
    let mut group = c.benchmark_group("matmul");
    for n in [256usize, 512, 1024] {
        let a = Tensor::<2>::random([n, n], burn::tensor::Distribution::Default, &device);
        let b = Tensor::<2>::random([n, n], burn::tensor::Distribution::Default, &device);
        group.throughput(Throughput::Elements(2 * (n as u64).pow(3)));
        group.bench_function(format!("{n}x{n}"), |bench| {
            bench.iter(|| a.clone().matmul(b.clone()).into_data())
        });
    }
    group.finish();
}

fn bench(c: &mut Criterion) {
    let device = Device::flex();
    let base = FusionNetConfig::new();
    let frame = match kitti_sensors().and_then(|sensors| {
        // The sensor thread's share of the runtime, without the reading and
        // the registration: resize, normalisation, image quality, points.
        c.bench_function("frame input from the sensors", |b| {
            b.iter(|| frame_input(&sensors, &base))
        });
        frame_input(&sensors, &base)
    }) {
        Ok(frame) => frame,
        Err(message) => {
            eprintln!("skipping: {message}");
            return;
        }
    };
    let sample = |steps: usize| NavSample {
        frames: vec![frame.clone(); steps],
        goal: [30.0, 0.0],
        motions: std::array::from_fn(|age| {
            Some([1.0 - 0.02 * age as f32, 0.0, 0.0, 0.0, 0.0, 0.0])
        }),
    };
    let (Ok(one), Ok(window)) = (
        NavBatch::from_samples(&[sample(1)], &device),
        NavBatch::from_samples(&[sample(4)], &device),
    ) else {
        return;
    };
    for variant in Variant::ALL {
        let Ok(model) = variant.apply(base.clone()).init(&device) else {
            continue;
        };
        c.bench_function(&format!("step {}", variant.name()), |b| {
            b.iter(|| {
                model.step(
                    &one.frames,
                    one.goal.clone(),
                    &one.prior,
                    StreamState::default(),
                )
            })
        });
        if variant == Variant::Full {
            c.bench_function("window T=4 full", |b| b.iter(|| model.forward(&window)));
        }
    }
    let transfuser = TransFuserConfig::new().init(&device);
    c.bench_function("transfuser", |b| b.iter(|| transfuser.forward(&one)));
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(20).measurement_time(std::time::Duration::from_secs(4));
    targets = bench, matmul_peak
}
criterion_main!(benches);
