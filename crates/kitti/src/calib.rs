//! The three KITTI calibration formats, read into one [`Calibration`]:
//! - odometry `calib.txt`: `P0..P3` and `Tr` (Velodyne -> rectified cam 0);
//! - object `calib/%06d.txt`: `P0..P3`, `R0_rect`, `Tr_velo_to_cam`;
//! - raw `calib_cam_to_cam.txt` (`P_rect_00..03`, `R_rect_00`) with
//!   `calib_velo_to_cam.txt` (`R`, `T`).
//!
//! Every format is `KEY: numbers` lines; other keys (`calib_time`, `K_00`,
//! ...) are allowed and ignored.

use std::collections::HashMap;
use std::fmt::Write as _;
use std::path::Path;

use fusenav_core::se3::{pose_from_matrix, Pose};
use fusenav_core::{ImageSize, Projection};
use nalgebra::{Matrix3, Matrix3x4, Matrix4};

use crate::error::{parse_number, read_text, KittiError, Result};

/// One frame's calibration, whatever format it came from.
#[derive(Clone, Debug, PartialEq)]
pub struct Calibration {
    /// `P0..P3`: pixels of rectified camera i from rectified cam-0 coordinates.
    pub pixel_from_rect: [Matrix3x4<f64>; 4],
    /// Rectified cam-0 coordinates from Velodyne coordinates (odometry `Tr`;
    /// `R_rect_00 * [R|T]` for raw data; `R0_rect * Tr_velo_to_cam` for objects).
    pub rect_from_velo: Matrix4<f64>,
}

/// The colour camera the network sees (`image_2`, raw `image_02`).
pub const LEFT_COLOUR_CAMERA: usize = 2;

impl Calibration {
    /// Projection of Velodyne points into camera `camera` (0..=3) whose
    /// images are `size` as stored on disk.
    pub fn projection(&self, camera: usize, size: ImageSize) -> Projection {
        let pixel_from_velo = self.pixel_from_rect[camera] * self.rect_from_velo;
        Projection::new(pixel_from_velo, size)
    }

    /// The rigid transform rectified cam 0 <- Velodyne (odometry's `Tr`), with
    /// its rotation projected onto SO(3).
    pub fn cam0_from_velo(&self) -> Pose {
        pose_from_matrix(&self.rect_from_velo)
    }

    /// The odometry layout's `calib.txt` text: `P0..P3` and `Tr`, 12 numbers each.
    pub fn to_odometry_text(&self) -> String {
        let mut text = String::new();
        for (i, p) in self.pixel_from_rect.iter().enumerate() {
            let _ = writeln!(text, "P{i}: {}", format_3x4(p));
        }
        let tr: Matrix3x4<f64> = self.rect_from_velo.fixed_view::<3, 4>(0, 0).into_owned();
        let _ = writeln!(text, "Tr: {}", format_3x4(&tr));
        text
    }
}

/// The 12 numbers of a 3x4 matrix, row-major, as KITTI prints them.
pub fn format_3x4(m: &Matrix3x4<f64>) -> String {
    (0..3)
        .flat_map(|r| (0..4).map(move |c| format_sci(m[(r, c)])))
        .collect::<Vec<_>>()
        .join(" ")
}

/// A number as C's `%.12e` prints it (`7.070493000000e+02`), as KITTI's
/// calibration and pose files have them.
pub fn format_sci(x: f64) -> String {
    format_sci_digits(x, 12)
}

/// A number as C's `%.{digits}e` prints it.
pub fn format_sci_digits(x: f64, digits: usize) -> String {
    let s = format!("{x:.digits$e}");
    match s.split_once('e') {
        Some((mantissa, exp)) => {
            let (sign, digits) = match exp.strip_prefix('-') {
                Some(d) => ('-', d),
                None => ('+', exp),
            };
            format!("{mantissa}e{sign}{digits:0>2}")
        }
        None => s,
    }
}

/// The `KEY: values` lines of a calibration file, numbers parsed on demand.
struct KeyValues<'a> {
    path: &'a Path,
    entries: HashMap<&'a str, (usize, &'a str)>,
}

impl<'a> KeyValues<'a> {
    fn parse(path: &'a Path, text: &'a str) -> Result<Self> {
        let mut entries = HashMap::new();
        for (i, line) in text.lines().enumerate() {
            if line.trim().is_empty() {
                continue;
            }
            let (key, values) = line
                .split_once(':')
                .ok_or_else(|| KittiError::syntax(path, i + 1, "expected `KEY: values`"))?;
            entries.insert(key.trim(), (i + 1, values));
        }
        Ok(Self { path, entries })
    }

    /// Fails listing every key of `keys` that is absent.
    fn require(&self, keys: &[&str]) -> Result<()> {
        let missing: Vec<String> = keys
            .iter()
            .filter(|k| !self.entries.contains_key(*k))
            .map(|k| k.to_string())
            .collect();
        if missing.is_empty() {
            Ok(())
        } else {
            Err(KittiError::CalibMissingKeys {
                path: self.path.to_path_buf(),
                keys: missing,
            })
        }
    }

    fn numbers<const N: usize>(&self, key: &str) -> Result<[f64; N]> {
        let (line, text) =
            self.entries
                .get(key)
                .copied()
                .ok_or_else(|| KittiError::CalibMissingKeys {
                    path: self.path.to_path_buf(),
                    keys: vec![key.to_string()],
                })?;
        let values = text
            .split_whitespace()
            .map(|t| parse_number(self.path, line, t))
            .collect::<Result<Vec<_>>>()?;
        values
            .try_into()
            .map_err(|v: Vec<f64>| KittiError::CalibCount {
                path: self.path.to_path_buf(),
                key: key.to_string(),
                expected: N,
                found: v.len(),
            })
    }

    fn matrix3x4(&self, key: &str) -> Result<Matrix3x4<f64>> {
        Ok(Matrix3x4::from_row_slice(&self.numbers::<12>(key)?))
    }

    fn matrix3(&self, key: &str) -> Result<Matrix3<f64>> {
        Ok(Matrix3::from_row_slice(&self.numbers::<9>(key)?))
    }
}

fn homogeneous(rotation: &Matrix3<f64>, translation: [f64; 3]) -> Matrix4<f64> {
    let mut m = Matrix4::identity();
    m.fixed_view_mut::<3, 3>(0, 0).copy_from(rotation);
    for (r, t) in translation.iter().enumerate() {
        m[(r, 3)] = *t;
    }
    m
}

fn homogeneous_3x4(m: &Matrix3x4<f64>) -> Matrix4<f64> {
    let mut h = Matrix4::identity();
    h.fixed_view_mut::<3, 4>(0, 0).copy_from(m);
    h
}

fn four_projections(kv: &KeyValues, keys: [&str; 4]) -> Result<[Matrix3x4<f64>; 4]> {
    Ok([
        kv.matrix3x4(keys[0])?,
        kv.matrix3x4(keys[1])?,
        kv.matrix3x4(keys[2])?,
        kv.matrix3x4(keys[3])?,
    ])
}

/// Parses odometry `calib.txt` text (`P0..P3`, `Tr`).
pub fn parse_odometry_calib(path: &Path, text: &str) -> Result<Calibration> {
    let kv = KeyValues::parse(path, text)?;
    kv.require(&["P0", "P1", "P2", "P3", "Tr"])?;
    Ok(Calibration {
        pixel_from_rect: four_projections(&kv, ["P0", "P1", "P2", "P3"])?,
        rect_from_velo: homogeneous_3x4(&kv.matrix3x4("Tr")?),
    })
}

/// Parses an object benchmark calibration (`P0..P3`, `R0_rect`, `Tr_velo_to_cam`).
pub fn parse_object_calib(path: &Path, text: &str) -> Result<Calibration> {
    let kv = KeyValues::parse(path, text)?;
    kv.require(&["P0", "P1", "P2", "P3", "R0_rect", "Tr_velo_to_cam"])?;
    let rect_from_cam0 = homogeneous(&kv.matrix3("R0_rect")?, [0.0; 3]);
    let cam0_from_velo = homogeneous_3x4(&kv.matrix3x4("Tr_velo_to_cam")?);
    Ok(Calibration {
        pixel_from_rect: four_projections(&kv, ["P0", "P1", "P2", "P3"])?,
        rect_from_velo: rect_from_cam0 * cam0_from_velo,
    })
}

/// Parses a raw drive's two calibration files.
pub fn parse_raw_calib(
    cam_to_cam_path: &Path,
    cam_to_cam: &str,
    velo_to_cam_path: &Path,
    velo_to_cam: &str,
) -> Result<Calibration> {
    let cams = KeyValues::parse(cam_to_cam_path, cam_to_cam)?;
    let projection_keys = ["P_rect_00", "P_rect_01", "P_rect_02", "P_rect_03"];
    let mut required = projection_keys.to_vec();
    required.push("R_rect_00");
    cams.require(&required)?;
    let velo = KeyValues::parse(velo_to_cam_path, velo_to_cam)?;
    velo.require(&["R", "T"])?;
    let rect_from_cam0 = homogeneous(&cams.matrix3("R_rect_00")?, [0.0; 3]);
    let cam0_from_velo = homogeneous(&velo.matrix3("R")?, velo.numbers::<3>("T")?);
    Ok(Calibration {
        pixel_from_rect: four_projections(&cams, projection_keys)?,
        rect_from_velo: rect_from_cam0 * cam0_from_velo,
    })
}

pub fn read_odometry_calib(path: &Path) -> Result<Calibration> {
    parse_odometry_calib(path, &read_text(path)?)
}

pub fn read_object_calib(path: &Path) -> Result<Calibration> {
    parse_object_calib(path, &read_text(path)?)
}

/// Reads `calib_cam_to_cam.txt` and `calib_velo_to_cam.txt` of a raw date folder.
pub fn read_raw_calib(date_dir: &Path) -> Result<Calibration> {
    let cam_path = date_dir.join("calib_cam_to_cam.txt");
    let velo_path = date_dir.join("calib_velo_to_cam.txt");
    parse_raw_calib(
        &cam_path,
        &read_text(&cam_path)?,
        &velo_path,
        &read_text(&velo_path)?,
    )
}

/// Reads `Tr_imu_to_velo` from a raw date folder's `calib_imu_to_velo.txt`
/// (`R`, `T`): Velodyne coordinates from IMU coordinates.
pub fn read_raw_velo_from_imu(date_dir: &Path) -> Result<Pose> {
    let path = date_dir.join("calib_imu_to_velo.txt");
    parse_raw_velo_from_imu(&path, &read_text(&path)?)
}

/// Parses `calib_imu_to_velo.txt` text (`R`, `T`); `path` names it in errors.
pub fn parse_raw_velo_from_imu(path: &Path, text: &str) -> Result<Pose> {
    let kv = KeyValues::parse(path, text)?;
    kv.require(&["R", "T"])?;
    Ok(pose_from_matrix(&homogeneous(
        &kv.matrix3("R")?,
        kv.numbers::<3>("T")?,
    )))
}

#[cfg(test)]
mod tests {
    use super::*;

    const ODOMETRY: &str = "P0: 7.18856e+02 0 6.071928e+02 0 0 7.18856e+02 1.852157e+02 0 0 0 1 0
P1: 7.18856e+02 0 6.071928e+02 -3.861448e+02 0 7.18856e+02 1.852157e+02 0 0 0 1 0
P2: 7.18856e+02 0 6.071928e+02 4.538225e+01 0 7.18856e+02 1.852157e+02 -1.130887e-01 0 0 1 3.779761e-03
P3: 7.18856e+02 0 6.071928e+02 -3.372877e+02 0 7.18856e+02 1.852157e+02 2.369057e+00 0 0 1 4.915215e-03
Tr: 4.276802e-04 -9.999672e-01 -8.084491e-03 -1.198459e-02 -7.210626e-03 8.081198e-03 -9.999413e-01 -5.403984e-02 9.999738e-01 4.859485e-04 -7.206933e-03 -2.921968e-01
";

    #[test]
    fn odometry_text_round_trips() {
        let path = Path::new("calib.txt");
        let calib = parse_odometry_calib(path, ODOMETRY).unwrap();
        let again = parse_odometry_calib(path, &calib.to_odometry_text()).unwrap();
        assert_eq!(calib, again);
        assert!(calib.to_odometry_text().contains("P0: 7.188560000000e+02 "));
    }

    #[test]
    fn lists_every_missing_key() {
        let text: String = ODOMETRY
            .lines()
            .filter(|l| !l.starts_with("P1") && !l.starts_with("Tr"))
            .map(|l| format!("{l}\n"))
            .collect();
        let err = parse_odometry_calib(Path::new("seq/calib.txt"), &text).unwrap_err();
        assert_eq!(
            err.to_string(),
            "seq/calib.txt: missing calibration keys: P1, Tr"
        );
    }

    #[test]
    fn names_a_key_with_the_wrong_count() {
        let text = ODOMETRY.replace("Tr: 4.276802e-04 ", "Tr: ");
        let err = parse_odometry_calib(Path::new("calib.txt"), &text).unwrap_err();
        assert_eq!(
            err.to_string(),
            "calib.txt: calibration key Tr has 11 numbers, expected 12"
        );
    }

    #[test]
    fn formats_numbers_as_c_does() {
        assert_eq!(format_sci(718.856), "7.188560000000e+02");
        assert_eq!(format_sci(-0.0011308), "-1.130800000000e-03");
        assert_eq!(format_sci(0.0), "0.000000000000e+00");
    }
}
