//! Per-frame point preprocessing on a real KITTI scan (about 120k points):
//! the whole pipeline, its parts, and the scan-to-scan registration.

use criterion::{criterion_group, criterion_main, Criterion};
use fusenav_core::Pose;
use fusenav_kitti::fixtures::kitti_fixtures;
use fusenav_kitti::velodyne::read_scan;
use fusenav_points::quality::ring_roughness;
use fusenav_points::{
    crop, farthest_point_sampling, preprocess, register, sampler, DownsampledScan, ImageQuality,
    LidarQuality, PreprocessConfig, RegistrationConfig, SamplingMode, ScanOdometry,
};

fn bench(c: &mut Criterion) {
    let root = match kitti_fixtures() {
        Ok(root) => root,
        Err(message) => {
            eprintln!("skipping: {message}");
            return;
        }
    };
    let path = root
        .join("raw/2011_09_26/2011_09_26_drive_unknown_sync/velodyne_points/data/0000000000.bin");
    let scan = match read_scan(&path) {
        Ok(scan) => scan,
        Err(e) => {
            eprintln!("skipping: {e}");
            return;
        }
    };
    for budget in [4096, 8192, 16384] {
        let mut config = PreprocessConfig::default();
        config.sampler.budget = budget;
        c.bench_function(
            &format!("preprocess {} points, budget {budget}", scan.points.len()),
            |b| b.iter(|| preprocess(&scan.points, &config)),
        );
    }
    let config = PreprocessConfig::default();
    let xyz: Vec<[f32; 3]> = crop(&scan.points, 1.0, 80.0)
        .iter()
        .map(|p| p.xyz())
        .collect();
    let cropped = crop(&scan.points, 1.0, 80.0);
    c.bench_function("LiDAR quality (ring roughness included)", |b| {
        b.iter(|| LidarQuality::measure(&cropped))
    });
    c.bench_function("ring roughness", |b| b.iter(|| ring_roughness(&cropped)));
    c.bench_function("adaptive sampler to 4096", |b| {
        b.iter(|| sampler::sample(&xyz, &config.sampler))
    });
    let uniform = sampler::SamplerConfig {
        mode: SamplingMode::Uniform,
        ..config.sampler
    };
    let kept: Vec<[f32; 3]> = sampler::sample(&xyz, &uniform)
        .iter()
        .map(|&i| xyz[i as usize])
        .collect();
    c.bench_function("grid FPS 4096 -> 1024", |b| {
        b.iter(|| farthest_point_sampling(&kept, 1024))
    });
    c.bench_function("grid FPS whole scan -> 1024", |b| {
        b.iter(|| farthest_point_sampling(&xyz, 1024))
    });
    let next = root
        .join("raw/2011_09_26/2011_09_26_drive_unknown_sync/velodyne_points/data/0000000001.bin");
    if let Ok(next) = read_scan(&next) {
        let registration = RegistrationConfig::default();
        // As the runtime does it: each scan is downsampled once, as the
        // source now and the target next frame.
        c.bench_function(
            "downsample a scan for registration (both voxel sizes)",
            |b| b.iter(|| DownsampledScan::new(&next.points, &registration)),
        );
        let source = DownsampledScan::new(&next.points, &registration).source;
        c.bench_function(
            "register consecutive scans (downsampling, normals, ICP)",
            |b| {
                b.iter(|| {
                    let mut target = DownsampledScan::new(&scan.points, &registration).target;
                    register(
                        &mut target,
                        &source,
                        Pose::identity(),
                        registration.max_correspondence_m,
                        &registration,
                    )
                })
            },
        );
    }
    // The runtime's path: every scan of the drive streamed through the
    // odometry (each scan downsampled once, registered from no motion).
    let drive = root.join("raw/2011_09_26/2011_09_26_drive_unknown_sync/velodyne_points/data");
    let scans: Vec<_> = (0..20)
        .filter_map(|k| read_scan(&drive.join(format!("{k:010}.bin"))).ok())
        .collect();
    c.bench_function(
        &format!("stream the odometry over {} fixture scans", scans.len()),
        |b| {
            b.iter(|| {
                let mut odometry = ScanOdometry::new(RegistrationConfig::default());
                scans
                    .iter()
                    .enumerate()
                    .filter_map(|(k, scan)| odometry.next(k, &scan.points))
                    .count()
            })
        },
    );
    let image = fusenav_kitti::image::read_image(
        &root.join("raw/2011_09_26/2011_09_26_drive_unknown_sync/image_02/data/0000000000.png"),
    );
    if let Ok(image) = image {
        let small =
            image::imageops::resize(&image, 416, 128, image::imageops::FilterType::Triangle);
        c.bench_function("image quality 416x128", |b| {
            b.iter(|| ImageQuality::measure(&small))
        });
    }
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(20).measurement_time(std::time::Duration::from_secs(3));
    targets = bench
}
criterion_main!(benches);
