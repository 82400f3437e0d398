//! Reading the real fixtures: Velodyne scans (one read + a checked cast) and
//! PNG images, with throughput in bytes/s; projection of a scan into image_2.
//! `cargo bench -p fusenav-kitti --bench readers`

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use fusenav_core::ImageSize;
use fusenav_kitti::calib::{read_raw_calib, LEFT_COLOUR_CAMERA};
use fusenav_kitti::image::read_image;
use fusenav_kitti::velodyne::read_scan;

fn readers(c: &mut Criterion) {
    let root = fusenav_kitti::fixtures::kitti_fixtures().unwrap_or_else(|m| panic!("{m}"));
    let drive = root.join("raw/2011_09_26/2011_09_26_drive_unknown_sync");
    let scans: Vec<_> = (0..20)
        .map(|i| drive.join(format!("velodyne_points/data/{i:010}.bin")))
        .collect();
    let images: Vec<_> = (0..20)
        .map(|i| drive.join(format!("image_02/data/{i:010}.png")))
        .collect();
    let bytes = |paths: &[std::path::PathBuf]| -> u64 {
        paths
            .iter()
            .map(|p| std::fs::metadata(p).unwrap().len())
            .sum()
    };

    let mut group = c.benchmark_group("read");
    group.throughput(Throughput::Bytes(bytes(&scans)));
    group.bench_function("velodyne_20_scans", |b| {
        b.iter(|| {
            scans
                .iter()
                .map(|p| read_scan(p).unwrap().points.len())
                .sum::<usize>()
        })
    });
    group.sample_size(10);
    group.throughput(Throughput::Bytes(bytes(&images)));
    group.bench_function("png_20_images", |b| {
        b.iter(|| {
            images
                .iter()
                .map(|p| read_image(p).unwrap().len())
                .sum::<usize>()
        })
    });
    group.finish();

    let calib = read_raw_calib(&root.join("raw/2011_09_26")).unwrap();
    let projection = calib.projection(LEFT_COLOUR_CAMERA, ImageSize::new(1242, 375));
    let scan = read_scan(&scans[0]).unwrap();
    let mut group = c.benchmark_group("project");
    group.throughput(Throughput::Elements(scan.points.len() as u64));
    group.bench_function("scan_into_image_2", |b| {
        b.iter(|| {
            scan.points
                .iter()
                .filter(|p| projection.project(p.xyz()).inside)
                .count()
        })
    });
    group.finish();
}

criterion_group!(benches, readers);
criterion_main!(benches);
