//! Property tests over every parser: arbitrary text or bytes give a value or
//! an error, never a panic; valid input round-trips.

use std::path::Path;

use fusenav_kitti::calib::{parse_object_calib, parse_odometry_calib, parse_raw_calib};
use fusenav_kitti::image::decode_png;
use fusenav_kitti::oxts::parse_oxts;
use fusenav_kitti::poses::{parse_poses, poses_to_text};
use fusenav_kitti::times::{parse_raw_timestamps, parse_times};
use fusenav_kitti::velodyne::{Scan, VeloPoint};
use proptest::prelude::*;

/// Text made of the pieces KITTI files are made of, so that the parsers get
/// past their first check often.
fn kitti_like_text() -> impl Strategy<Value = String> {
    let token = prop_oneof![
        Just("P0:".to_string()),
        Just("P1:".to_string()),
        Just("P2:".to_string()),
        Just("P3:".to_string()),
        Just("Tr:".to_string()),
        Just("R0_rect:".to_string()),
        Just("Tr_velo_to_cam:".to_string()),
        Just("nan".to_string()),
        Just("inf".to_string()),
        Just("\n".to_string()),
        Just(":".to_string()),
        Just("2011-09-26 13:02:25.964389445".to_string()),
        any::<f64>().prop_map(|x| x.to_string()),
        (-1000.0..1000.0f64).prop_map(|x| format!("{x:e}")),
        "[ -~]{0,8}",
    ];
    prop::collection::vec(token, 0..80).prop_map(|t| t.join(" "))
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(400))]

    #[test]
    fn text_parsers_never_panic(text in kitti_like_text()) {
        let p = Path::new("fuzz.txt");
        let _ = parse_odometry_calib(p, &text);
        let _ = parse_object_calib(p, &text);
        let _ = parse_raw_calib(p, &text, p, &text);
        let _ = parse_poses(p, &text);
        let _ = parse_times(p, &text);
        let _ = parse_raw_timestamps(p, &text);
        let _ = parse_oxts(p, &text);
    }

    #[test]
    fn scans_of_any_bytes(bytes in prop::collection::vec(any::<u8>(), 0..400)) {
        match Scan::from_bytes(Path::new("f.bin"), &bytes) {
            Ok(scan) => {
                prop_assert_eq!(bytes.len() % 16, 0);
                prop_assert_eq!(scan.points.len() + scan.dropped_non_finite, bytes.len() / 16);
                prop_assert!(scan.points.iter().all(VeloPoint::is_finite));
            }
            Err(_) => prop_assert_ne!(bytes.len() % 16, 0),
        }
    }

    #[test]
    fn mutated_pngs_never_panic(edits in prop::collection::vec((any::<prop::sample::Index>(), any::<u8>()), 1..8), cut in any::<prop::sample::Index>()) {
        let mut bytes = Vec::new();
        image::RgbImage::from_fn(23, 11, |x, y| image::Rgb([x as u8 * 9, y as u8 * 20, 3]))
            .write_to(&mut std::io::Cursor::new(&mut bytes), image::ImageFormat::Png)
            .unwrap();
        for (at, value) in edits {
            let i = at.index(bytes.len());
            bytes[i] = value;
        }
        bytes.truncate(cut.index(bytes.len() + 1));
        let _ = decode_png(Path::new("f.png"), &bytes);
    }

    #[test]
    fn poses_round_trip(values in prop::collection::vec(prop::array::uniform6(-3.0..3.0f64), 1..20)) {
        use nalgebra::Vector6;
        let poses: Vec<_> = values
            .iter()
            .map(|v| fusenav_core::se3::exp(&Vector6::new(v[0] * 100.0, v[1] * 100.0, v[2], v[3] / 3.0, v[4] / 3.0, v[5])))
            .collect();
        let back = parse_poses(Path::new("p.txt"), &poses_to_text(&poses)).unwrap();
        for (a, b) in poses.iter().zip(&back) {
            prop_assert!((a.to_homogeneous() - b.to_homogeneous()).norm() < 1e-9);
        }
    }
}
