//! Every corruption of the suite at every severity, on a real KITTI frame:
//! deterministic by seed, changing what it claims to change, more at
//! higher severity.

use fusenav_data::corrupt::{Corruption, Target, SEVERITIES};
use fusenav_data::FrameData;
use fusenav_kitti::sequence::{colour_projection, open_raw_drive};
use fusenav_kitti::Observation;
use rand::SeedableRng;

fn real_frame() -> FrameData {
    let kitti = fusenav_kitti::fixtures::kitti_fixtures().unwrap_or_else(|m| panic!("{m}"));
    let drive =
        open_raw_drive(&kitti.join("raw/2011_09_26/2011_09_26_drive_unknown_sync")).unwrap();
    FrameData {
        index: 5,
        stamp_secs: 0.5,
        image: drive.read_image(5).unwrap(),
        scan: drive.read_scan(5).unwrap(),
        projection: colour_projection(&drive, 5).unwrap(),
    }
}

fn corrupted(base: &FrameData, c: Corruption, severity: u8, seed: u64) -> FrameData {
    let mut frame = base.clone();
    c.apply(
        &mut frame,
        severity,
        &mut rand_chacha::ChaCha8Rng::seed_from_u64(seed),
    );
    frame
}

fn points(f: &FrameData) -> usize {
    f.scan.present().map_or(0, |s| s.points.len())
}

fn mean_brightness(f: &FrameData) -> f64 {
    let img = f.image.present().unwrap();
    img.as_raw().iter().map(|&v| f64::from(v)).sum::<f64>() / img.as_raw().len() as f64
}

fn in_view(f: &FrameData) -> usize {
    let p = f.projection.unwrap();
    f.scan
        .present()
        .unwrap()
        .points
        .iter()
        .filter(|q| q.x > 5.0 && p.project(q.xyz()).inside)
        .count()
}

#[test]
fn each_corruption_changes_its_sensor_deterministically() {
    let base = real_frame();
    for &c in Corruption::ALL {
        for severity in SEVERITIES {
            let a = corrupted(&base, c, severity, 11);
            let b = corrupted(&base, c, severity, 11);
            assert_eq!(a.image, b.image, "{c} {severity} not deterministic");
            assert_eq!(a.scan, b.scan, "{c} {severity} not deterministic");
            assert_eq!(
                a.projection, b.projection,
                "{c} {severity} not deterministic"
            );
            let image_changed = a.image != base.image;
            let scan_changed = a.scan != base.scan;
            let projection_changed = a.projection != base.projection;
            match c.target() {
                Target::Camera => assert!(image_changed && !scan_changed, "{c} {severity}"),
                Target::Lidar => assert!(scan_changed && !image_changed, "{c} {severity}"),
                // The temporal corruptions act when frames are read, and
                // change nothing here; spatial misalignment moves the
                // calibration only, differently for another seed.
                Target::Both if c.delays(severity) != (0, 0) => assert!(
                    !image_changed && !scan_changed && !projection_changed,
                    "{c} {severity}"
                ),
                Target::Both => {
                    let other = corrupted(&base, c, severity, 12);
                    assert!(
                        projection_changed
                            && other.projection != a.projection
                            && !image_changed
                            && !scan_changed,
                        "{c} {severity}"
                    );
                }
            }
        }
    }
}

#[test]
fn severity_orders_the_damage() {
    let base = real_frame();
    let n = points(&base);
    for c in [
        Corruption::LidarFog,
        Corruption::PointReduction,
        Corruption::BeamReduction,
        Corruption::FovLoss,
        Corruption::Cutout,
    ] {
        let counts: Vec<usize> = SEVERITIES
            .map(|s| points(&corrupted(&base, c, s, 3)))
            .collect();
        assert!(
            counts[0] < n && counts.windows(2).all(|w| w[1] <= w[0]),
            "{c}: {counts:?} of {n}"
        );
    }
    let dark: Vec<f64> = SEVERITIES
        .map(|s| mean_brightness(&corrupted(&base, Corruption::Darkness, s, 3)))
        .collect();
    assert!(
        dark[0] < mean_brightness(&base) && dark.windows(2).all(|w| w[1] < w[0]),
        "{dark:?}"
    );
    // Calibration noise moves points off the pixels they belong to; measured
    // here as fewer points ahead landing in the image at the widest error.
    let aligned = in_view(&base);
    let misaligned = in_view(&corrupted(&base, Corruption::SpatialMisalignment, 5, 3));
    assert_ne!(aligned, misaligned);
    assert_eq!(
        corrupted(&base, Corruption::CameraMissing, 1, 0).image,
        Observation::Missing
    );
    assert_eq!(
        corrupted(&base, Corruption::LidarMissing, 1, 0).scan,
        Observation::Missing
    );
    assert_eq!(Corruption::TemporalCamera.delays(3), (3, 0));
}

#[test]
fn the_lidar_health_is_what_the_corruption_left_of_the_scan() {
    let base = real_frame();
    let health = |c: Corruption, s: u8| {
        let mut frame = base.clone();
        c.apply(
            &mut frame,
            s,
            &mut rand_chacha::ChaCha8Rng::seed_from_u64(3),
        )
    };
    for c in [
        Corruption::LidarFog,
        Corruption::LidarRain,
        Corruption::LidarSnow,
        Corruption::PointReduction,
        Corruption::BeamReduction,
        Corruption::GaussianJitter,
    ] {
        let lidar: Vec<f32> = SEVERITIES.map(|s| health(c, s)[1]).collect();
        assert!(
            lidar[0] < 1.0 && lidar[4] > 0.0 && lidar.windows(2).all(|w| w[1] < w[0]),
            "{c}: {lidar:?}"
        );
        assert_eq!(health(c, 3)[0], 1.0, "{c} leaves the camera alone");
    }
    // Dropping half the points at random leaves half the scan, all true.
    let halved = health(Corruption::PointReduction, 3)[1];
    assert!((halved - 0.5).abs() < 0.01, "{halved}");
    // The severities of two corruptions do not match: snow at its worst
    // leaves more of a scan than fog at 3.
    assert!(health(Corruption::LidarSnow, 5)[1] > health(Corruption::LidarFog, 3)[1]);
    assert_eq!(health(Corruption::LidarMissing, 1), [1.0, 0.0]);
    assert_eq!(health(Corruption::CameraMissing, 1), [0.0, 1.0]);
    let dark: Vec<f32> = SEVERITIES
        .map(|s| health(Corruption::Darkness, s)[0])
        .collect();
    assert!((dark[2] - 0.46).abs() < 1e-6, "{dark:?}");
    assert_eq!(health(Corruption::SpatialMisalignment, 5), [1.0, 1.0]);
}
