//! Ground-truth poses, `poses/NN.txt`: one line a frame, the 12 numbers of a
//! row-major 3x4 matrix taking points of that frame's rectified cam 0 into
//! frame 0's (`cam0_0_from_cam0_i`).

use std::io::Write;
use std::path::Path;

use fusenav_core::se3::{pose_from_rows, pose_to_rows, Pose};
use nalgebra::Matrix4;

use crate::calib::format_sci;
use crate::error::{parse_number, read_text, KittiError, Result};

/// Parses a poses file into rigid poses (rotations projected onto SO(3)).
pub fn parse_poses(path: &Path, text: &str) -> Result<Vec<Pose>> {
    Ok(parse_pose_rows(path, text)?
        .iter()
        .map(pose_from_rows)
        .collect())
}

/// Parses a poses file into the 4x4 matrices exactly as printed, without
/// re-orthonormalising: the KITTI devkit evaluates these, and its rotation
/// errors depend on the printed digits.
pub fn parse_pose_matrices(path: &Path, text: &str) -> Result<Vec<Matrix4<f64>>> {
    Ok(parse_pose_rows(path, text)?
        .iter()
        .map(|rows| {
            let mut m = Matrix4::identity();
            for r in 0..3 {
                for c in 0..4 {
                    m[(r, c)] = rows[r * 4 + c];
                }
            }
            m
        })
        .collect())
}

fn parse_pose_rows(path: &Path, text: &str) -> Result<Vec<[f64; 12]>> {
    let mut poses = Vec::new();
    for (i, line) in text.lines().enumerate() {
        if line.trim().is_empty() {
            continue;
        }
        let numbers = line
            .split_whitespace()
            .map(|t| parse_number(path, i + 1, t))
            .collect::<Result<Vec<_>>>()?;
        let rows: [f64; 12] =
            numbers
                .try_into()
                .map_err(|v: Vec<f64>| KittiError::PoseColumns {
                    path: path.to_path_buf(),
                    line: i + 1,
                    found: v.len(),
                })?;
        poses.push(rows);
    }
    Ok(poses)
}

pub fn read_poses(path: &Path) -> Result<Vec<Pose>> {
    parse_poses(path, &read_text(path)?)
}

pub fn read_pose_matrices(path: &Path) -> Result<Vec<Matrix4<f64>>> {
    parse_pose_matrices(path, &read_text(path)?)
}

/// The text of a poses file, numbers as KITTI prints them.
pub fn poses_to_text(poses: &[Pose]) -> String {
    let mut text = String::with_capacity(poses.len() * 12 * 20);
    for pose in poses {
        let line: Vec<String> = pose_to_rows(pose).iter().map(|&x| format_sci(x)).collect();
        text.push_str(&line.join(" "));
        text.push('\n');
    }
    text
}

/// Writes poses in KITTI format, atomically.
pub fn write_poses(path: &Path, poses: &[Pose]) -> Result<()> {
    fusenav_core::atomic::write_with(path, |out| out.write_all(poses_to_text(poses).as_bytes()))
        .map_err(|e| KittiError::io(path, e))
}

/// Distance travelled along a trajectory, metres.
pub fn path_length(poses: &[Pose]) -> f64 {
    poses
        .windows(2)
        .map(|w| (w[1].translation.vector - w[0].translation.vector).norm())
        .sum()
}

/// Cumulative distance travelled at each frame (0 at the first).
pub fn travelled_distances(poses: &[Pose]) -> Vec<f64> {
    let mut total = 0.0;
    let mut out = Vec::with_capacity(poses.len());
    for (i, pose) in poses.iter().enumerate() {
        if i > 0 {
            total += (pose.translation.vector - poses[i - 1].translation.vector).norm();
        }
        out.push(total);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn text_round_trips_to_printed_precision() {
        let text = "1 0 0 0.5 0 1 0 -0.25 0 0 1 2\n9.999978e-01 5.272628e-04 -2.066935e-03 -4.690294e-02 -5.296506e-04 9.999992e-01 -1.154865e-03 -2.839928e-02 2.066324e-03 1.155958e-03 9.999971e-01 8.586941e-01\n";
        let poses = parse_poses(Path::new("p.txt"), text).unwrap();
        let again = parse_poses(Path::new("p.txt"), &poses_to_text(&poses)).unwrap();
        for (a, b) in poses.iter().zip(&again) {
            assert!((a.to_homogeneous() - b.to_homogeneous()).norm() < 1e-11);
        }
        let expected = (0.5f64 + 0.04690294)
            .hypot(-0.25 + 0.02839928)
            .hypot(2.0 - 0.8586941);
        assert!((path_length(&poses) - expected).abs() < 1e-9);
    }

    #[test]
    fn names_the_line_with_the_wrong_column_count() {
        let err = parse_poses(
            Path::new("00.txt"),
            "1 0 0 0 0 1 0 0 0 0 1 0\n1 0 0 0 0 1 0 0 0 0 1\n",
        )
        .unwrap_err();
        assert_eq!(
            err.to_string(),
            "00.txt:2: pose has 11 numbers, expected 12 (a row-major 3x4 matrix)"
        );
    }
}
