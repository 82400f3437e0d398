//! Raw drives' GPS/IMU records, `oxts/data/%010d.txt`: 30 numbers a file
//! (lat, lon, alt, roll, pitch, yaw, velocities, accelerations, rates,
//! accuracies and status), and the devkit's conversion to metric poses.

use std::path::Path;

use fusenav_core::Pose;
use nalgebra::{Rotation3, Translation3, UnitQuaternion, Vector3};

use crate::error::{parse_number, read_text, KittiError, Result};

const EARTH_RADIUS_M: f64 = 6_378_137.0;
const OXTS_FIELDS: usize = 30;

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OxtsRecord {
    pub lat_deg: f64,
    pub lon_deg: f64,
    pub alt_m: f64,
    pub roll: f64,
    pub pitch: f64,
    pub yaw: f64,
    /// Forward and leftward velocity, m/s.
    pub vf_mps: f64,
    pub vl_mps: f64,
}

pub fn parse_oxts(path: &Path, text: &str) -> Result<OxtsRecord> {
    let line = text
        .lines()
        .position(|l| !l.trim().is_empty())
        .ok_or_else(|| KittiError::syntax(path, 1, "empty oxts record"))?;
    let values = text
        .lines()
        .nth(line)
        .unwrap_or_default()
        .split_whitespace()
        .map(|t| parse_number(path, line + 1, t))
        .collect::<Result<Vec<_>>>()?;
    if values.len() != OXTS_FIELDS {
        return Err(KittiError::OxtsColumns {
            path: path.to_path_buf(),
            line: line + 1,
            found: values.len(),
        });
    }
    Ok(OxtsRecord {
        lat_deg: values[0],
        lon_deg: values[1],
        alt_m: values[2],
        roll: values[3],
        pitch: values[4],
        yaw: values[5],
        vf_mps: values[8],
        vl_mps: values[9],
    })
}

pub fn read_oxts(path: &Path) -> Result<OxtsRecord> {
    parse_oxts(path, &read_text(path)?)
}

/// IMU poses relative to the first record, as the KITTI raw devkit computes
/// them (`convertOxtsToPose`): a Mercator projection scaled at the first
/// latitude, and `R = Rz(yaw) Ry(pitch) Rx(roll)`.
pub fn imu_poses(records: &[OxtsRecord]) -> Vec<Pose> {
    let Some(first) = records.first() else {
        return Vec::new();
    };
    let scale = first.lat_deg.to_radians().cos();
    let world_from_imu = |r: &OxtsRecord| {
        let mx = scale * r.lon_deg.to_radians() * EARTH_RADIUS_M;
        let my = scale * EARTH_RADIUS_M * ((90.0 + r.lat_deg).to_radians() / 2.0).tan().ln();
        let rotation = Rotation3::from_axis_angle(&Vector3::z_axis(), r.yaw)
            * Rotation3::from_axis_angle(&Vector3::y_axis(), r.pitch)
            * Rotation3::from_axis_angle(&Vector3::x_axis(), r.roll);
        Pose::from_parts(
            Translation3::new(mx, my, r.alt_m),
            UnitQuaternion::from_rotation_matrix(&rotation),
        )
    };
    let origin_inv = world_from_imu(first).inverse();
    records
        .iter()
        .map(|r| origin_inv * world_from_imu(r))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn record(lat: f64, lon: f64, yaw: f64) -> String {
        let mut v = vec![0.0; OXTS_FIELDS];
        v[0] = lat;
        v[1] = lon;
        v[2] = 100.0;
        v[5] = yaw;
        v.iter()
            .map(|x| x.to_string())
            .collect::<Vec<_>>()
            .join(" ")
    }

    #[test]
    fn driving_east_moves_along_x() {
        // Heading east (yaw 0) at 49 degrees north: 1e-4 degrees of longitude.
        let a = parse_oxts(Path::new("a.txt"), &record(49.0, 8.4, 0.0)).unwrap();
        let b = parse_oxts(Path::new("b.txt"), &record(49.0, 8.4001, 0.0)).unwrap();
        let poses = imu_poses(&[a, b]);
        let expected = 49f64.to_radians().cos() * 1e-4f64.to_radians() * EARTH_RADIUS_M;
        let t = poses[1].translation.vector;
        assert!((t.x - expected).abs() < 1e-6 && t.y.abs() < 1e-6, "{t:?}");
    }

    #[test]
    fn names_a_short_record() {
        let err = parse_oxts(Path::new("0000000003.txt"), "49.0 8.4 100").unwrap_err();
        assert_eq!(
            err.to_string(),
            "0000000003.txt:1: oxts record has 3 numbers, expected 30"
        );
    }
}
