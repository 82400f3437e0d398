//! The synthetic car carries KITTI's own sensor rig: the official
//! 2011_09_26 calibration (KITTI raw, the left colour camera image_02 at
//! 1242x375 and the Velodyne HDL-64E), converted to odometry's P0..P3 and Tr.

use std::path::Path;

use fusenav_core::ImageSize;
use fusenav_kitti::calib::parse_raw_calib;
use fusenav_kitti::Calibration;

use crate::error::Result;

/// The rectified image size of that calibration (`S_rect_02`).
pub const KITTI_IMAGE_SIZE: ImageSize = ImageSize {
    width: 1242,
    height: 375,
};

/// `calib_cam_to_cam.txt` of 2011_09_26, the keys the conversion needs.
const CAM_TO_CAM: &str = "\
R_rect_00: 9.999239e-01 9.837760e-03 -7.445048e-03 -9.869795e-03 9.999421e-01 -4.278459e-03 7.402527e-03 4.351614e-03 9.999631e-01
P_rect_00: 7.215377e+02 0.000000e+00 6.095593e+02 0.000000e+00 0.000000e+00 7.215377e+02 1.728540e+02 0.000000e+00 0.000000e+00 0.000000e+00 1.000000e+00 0.000000e+00
P_rect_01: 7.215377e+02 0.000000e+00 6.095593e+02 -3.875744e+02 0.000000e+00 7.215377e+02 1.728540e+02 0.000000e+00 0.000000e+00 0.000000e+00 1.000000e+00 0.000000e+00
P_rect_02: 7.215377e+02 0.000000e+00 6.095593e+02 4.485728e+01 0.000000e+00 7.215377e+02 1.728540e+02 2.163791e-01 0.000000e+00 0.000000e+00 1.000000e+00 2.745884e-03
P_rect_03: 7.215377e+02 0.000000e+00 6.095593e+02 -3.395242e+02 0.000000e+00 7.215377e+02 1.728540e+02 2.199936e+00 0.000000e+00 0.000000e+00 1.000000e+00 2.729905e-03
";

/// `calib_velo_to_cam.txt` of 2011_09_26.
const VELO_TO_CAM: &str = "\
R: 7.533745e-03 -9.999714e-01 -6.166020e-04 1.480249e-02 7.280733e-04 -9.998902e-01 9.998621e-01 7.523790e-03 1.480755e-02
T: -4.069766e-03 -7.631618e-02 -2.717806e-01
";

/// KITTI's calibration for images of `size` (the projections scaled from
/// 1242x375 with the pixel-centre convention of `fusenav_core::projection`).
pub fn kitti_calibration(size: ImageSize) -> Result<Calibration> {
    let mut calib = parse_raw_calib(
        Path::new("2011_09_26/calib_cam_to_cam.txt"),
        CAM_TO_CAM,
        Path::new("2011_09_26/calib_velo_to_cam.txt"),
        VELO_TO_CAM,
    )?;
    let pixel_from_pixel = fusenav_core::projection::resize_pixels(KITTI_IMAGE_SIZE, size);
    for p in &mut calib.pixel_from_rect {
        *p = pixel_from_pixel * *p;
    }
    Ok(calib)
}

/// The image size for a scale factor of KITTI's (at least 16x8 pixels).
pub fn scaled_size(scale: f64) -> ImageSize {
    let side = |n: u32, min: u32| ((f64::from(n) * scale).round() as u32).max(min);
    ImageSize::new(
        side(KITTI_IMAGE_SIZE.width, 16),
        side(KITTI_IMAGE_SIZE.height, 8),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn matches_the_published_raw_calibration() {
        let root = fusenav_kitti::fixtures::kitti_fixtures().unwrap();
        let published = fusenav_kitti::calib::read_raw_calib(&root.join("raw/2011_09_26")).unwrap();
        assert_eq!(kitti_calibration(KITTI_IMAGE_SIZE).unwrap(), published);
    }

    #[test]
    fn scaling_matches_resizing_the_projection() {
        let full = kitti_calibration(KITTI_IMAGE_SIZE).unwrap();
        let size = scaled_size(0.5);
        let half = kitti_calibration(size).unwrap();
        let expected = full.projection(2, KITTI_IMAGE_SIZE).resized(size);
        let got = half.projection(2, size);
        assert!((expected.pixel_from_velo - got.pixel_from_velo).norm() < 1e-9);
    }
}
