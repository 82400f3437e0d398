//! Odometry metrics: the KITTI devkit's segment errors (t_rel, r_rel), ATE
//! after a rigid Umeyama alignment (as `evo_ape -a`), and the paper's
//! localization precision LP over windows of W frames.

use fusenav_core::Pose;
use nalgebra::{Matrix3, Matrix4, Vector3};
use serde::Serialize;

/// Segment lengths of the KITTI odometry benchmark, metres.
pub const SEGMENT_LENGTHS_M: [f64; 8] = [100.0, 200.0, 300.0, 400.0, 500.0, 600.0, 700.0, 800.0];
/// A new segment starts every this many frames (one second at 10 Hz).
pub const SEGMENT_STEP_FRAMES: usize = 10;

/// One segment's errors, per metre of its length, as the devkit keeps them.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SegmentError {
    pub first_frame: usize,
    pub length_m: f64,
    /// Translation error / length.
    pub t_err_per_m: f64,
    /// Rotation error (radians) / length.
    pub r_err_per_m: f64,
}

/// The devkit's cumulative distances. It accumulates in single precision,
/// which decides where long segments end; so does this.
fn devkit_distances(poses: &[Matrix4<f64>]) -> Vec<f32> {
    let mut dist = Vec::with_capacity(poses.len());
    dist.push(0.0f32);
    for w in poses.windows(2) {
        let d = w[0].fixed_view::<3, 1>(0, 3) - w[1].fixed_view::<3, 1>(0, 3);
        let (dx, dy, dz) = (d.x as f32, d.y as f32, d.z as f32);
        let last = *dist.last().unwrap_or(&0.0);
        dist.push(last + (dx * dx + dy * dy + dz * dz).sqrt());
    }
    dist
}

/// The devkit's rotation error, computed in single precision as it does
/// (this quantises errors below about 3e-4 rad to zero).
fn devkit_rotation_error(m: &Matrix4<f64>) -> f64 {
    let (a, b, c) = (m[(0, 0)] as f32, m[(1, 1)] as f32, m[(2, 2)] as f32);
    // `float d = 0.5*(a+b+c-1.0);`: the sum in float, the rest in double.
    let d = (0.5 * (f64::from(a + b + c) - 1.0)) as f32;
    f64::from(d.clamp(-1.0, 1.0).acos())
}

/// Errors of every segment of `estimate` against `ground_truth` (same length,
/// same frame convention), as `calcSequenceErrors` of the KITTI devkit. The
/// poses are homogeneous matrices as printed (see
/// `fusenav_kitti::poses::read_pose_matrices`): the devkit inverts them as
/// general matrices, and so does this, to reproduce its digits.
pub fn segment_errors(
    ground_truth: &[Matrix4<f64>],
    estimate: &[Matrix4<f64>],
) -> Vec<SegmentError> {
    assert_eq!(
        ground_truth.len(),
        estimate.len(),
        "one estimated pose a frame"
    );
    let dist = devkit_distances(ground_truth);
    let mut errors = Vec::new();
    for first in (0..ground_truth.len()).step_by(SEGMENT_STEP_FRAMES) {
        for &length in &SEGMENT_LENGTHS_M {
            let target = dist[first] + length as f32;
            let Some(last) = (first..dist.len()).find(|&i| dist[i] > target) else {
                continue;
            };
            let delta_gt = inverse(&ground_truth[first]) * ground_truth[last];
            let delta_est = inverse(&estimate[first]) * estimate[last];
            let error = inverse(&delta_est) * delta_gt;
            errors.push(SegmentError {
                first_frame: first,
                length_m: length,
                t_err_per_m: error.fixed_view::<3, 1>(0, 3).norm() / length,
                r_err_per_m: devkit_rotation_error(&error) / length,
            });
        }
    }
    errors
}

fn inverse(m: &Matrix4<f64>) -> Matrix4<f64> {
    // A singular pose matrix has no meaning; NaN makes its segments visible.
    m.try_inverse()
        .unwrap_or_else(|| Matrix4::from_element(f64::NAN))
}

/// Segment errors of rigid trajectories (e.g. a network's estimate against
/// ground truth read as rigid poses).
pub fn segment_errors_of_poses(ground_truth: &[Pose], estimate: &[Pose]) -> Vec<SegmentError> {
    let homogeneous = |poses: &[Pose]| poses.iter().map(Pose::to_homogeneous).collect::<Vec<_>>();
    segment_errors(&homogeneous(ground_truth), &homogeneous(estimate))
}

/// t_rel (%) and r_rel (deg / 100 m): the mean over all segments given.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct RelativeErrors {
    pub t_rel_percent: f64,
    pub r_rel_deg_per_100m: f64,
    pub segments: usize,
}

pub fn relative_errors(segments: &[SegmentError]) -> Option<RelativeErrors> {
    if segments.is_empty() {
        return None;
    }
    let n = segments.len() as f64;
    let t: f64 = segments.iter().map(|s| s.t_err_per_m).sum::<f64>() / n;
    let r: f64 = segments.iter().map(|s| s.r_err_per_m).sum::<f64>() / n;
    Some(RelativeErrors {
        t_rel_percent: 100.0 * t,
        r_rel_deg_per_100m: r.to_degrees() * 100.0,
        segments: segments.len(),
    })
}

/// The rigid motion (no scale) that best maps `from` onto `to` in the least
/// squares sense (Umeyama 1991).
pub fn umeyama_rigid(from: &[Vector3<f64>], to: &[Vector3<f64>]) -> Pose {
    assert_eq!(from.len(), to.len());
    let n = from.len().max(1) as f64;
    let mean_from = from.iter().sum::<Vector3<f64>>() / n;
    let mean_to = to.iter().sum::<Vector3<f64>>() / n;
    let mut covariance = Matrix3::zeros();
    for (x, y) in from.iter().zip(to) {
        covariance += (y - mean_to) * (x - mean_from).transpose();
    }
    covariance /= n;
    let svd = covariance.svd(true, true);
    let (u, v_t) = (
        svd.u.unwrap_or_else(Matrix3::identity),
        svd.v_t.unwrap_or_else(Matrix3::identity),
    );
    let mut s = Matrix3::identity();
    if (u.determinant() * v_t.determinant()) < 0.0 {
        s[(2, 2)] = -1.0;
    }
    let rotation = u * s * v_t;
    let translation = mean_to - rotation * mean_from;
    let mut m = nalgebra::Matrix4::identity();
    m.fixed_view_mut::<3, 3>(0, 0).copy_from(&rotation);
    m.fixed_view_mut::<3, 1>(0, 3).copy_from(&translation);
    fusenav_core::se3::pose_from_matrix(&m)
}

/// ATE: RMSE of the positions of `estimate`, rigidly aligned to `ground_truth`.
pub fn absolute_trajectory_error(ground_truth: &[Pose], estimate: &[Pose]) -> f64 {
    let gt: Vec<Vector3<f64>> = ground_truth.iter().map(|p| p.translation.vector).collect();
    let est: Vec<Vector3<f64>> = estimate.iter().map(|p| p.translation.vector).collect();
    let align = umeyama_rigid(&est, &gt);
    let sum: f64 = est
        .iter()
        .zip(&gt)
        .map(|(e, g)| {
            (align * nalgebra::Point3::from(*e) - nalgebra::Point3::from(*g)).norm_squared()
        })
        .sum();
    (sum / gt.len().max(1) as f64).sqrt()
}

/// LP over windows of `window` frames: for each t >= W, chain the relative
/// motions `relative[t-W+1..=t]` (`relative[k] = T_{k-1}^-1 T_k`, index 0
/// unused) onto the ground-truth pose of t-W, and average the distance of
/// the result to the ground-truth position of t. `None` if no frame qualifies.
pub fn localization_precision(
    ground_truth: &[Pose],
    relative: &[Pose],
    window: usize,
) -> Option<f64> {
    assert_eq!(ground_truth.len(), relative.len());
    let frames = window.max(1)..ground_truth.len();
    if frames.is_empty() {
        return None;
    }
    let count = frames.len();
    let total: f64 = frames
        .map(|t| {
            let chained = relative[t + 1 - window..=t]
                .iter()
                .fold(ground_truth[t - window], |pose, step| pose * step);
            (chained.translation.vector - ground_truth[t].translation.vector).norm()
        })
        .sum();
    Some(total / count as f64)
}

/// The relative motions `T_{k-1}^-1 T_k` of a trajectory (identity at 0).
pub fn relative_motions(poses: &[Pose]) -> Vec<Pose> {
    std::iter::once(Pose::identity())
        .chain(poses.windows(2).map(|w| w[0].inverse() * w[1]))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use fusenav_core::se3::exp;
    use nalgebra::Vector6;

    fn straight_line(frames: usize, step_m: f64) -> Vec<Pose> {
        (0..frames)
            .map(|i| Pose::translation(i as f64 * step_m, 0.0, 0.0))
            .collect()
    }

    #[test]
    fn one_percent_scale_error_on_a_straight_road_is_one_percent() {
        // 1 km at 0.1 m a frame. Segments end at the first frame beyond their
        // length (100.1 m for a nominal 100 m), as in the devkit.
        let gt = straight_line(10_000, 0.1);
        let est = straight_line(10_000, 0.101);
        let rel = relative_errors(&segment_errors_of_poses(&gt, &est)).unwrap();
        assert_eq!(format!("{:.2}", rel.t_rel_percent), "1.00", "{rel:?}");
        assert_eq!(rel.r_rel_deg_per_100m, 0.0);
    }

    #[test]
    fn a_rotated_copy_has_zero_ate() {
        let gt: Vec<Pose> = (0..200)
            .map(|i| {
                let t = i as f64 * 0.1;
                exp(&Vector6::new(
                    t * 5.0,
                    (t * 0.7).sin() * 3.0,
                    0.1 * t,
                    0.0,
                    0.0,
                    0.2 * t,
                ))
            })
            .collect();
        let offset = exp(&Vector6::new(40.0, -7.0, 2.0, 0.1, -0.2, 1.3));
        let est: Vec<Pose> = gt.iter().map(|p| offset * p).collect();
        assert!(absolute_trajectory_error(&gt, &est) < 1e-9);
        let shifted: Vec<Pose> = gt
            .iter()
            .map(|p| Pose::translation(0.0, 0.0, 0.5) * p)
            .collect();
        assert!(absolute_trajectory_error(&gt, &shifted) < 1e-9);
    }

    #[test]
    fn lp_of_exact_motion_is_zero_and_grows_with_window() {
        let gt = straight_line(50, 1.0);
        assert_eq!(
            localization_precision(&gt, &relative_motions(&gt), 10),
            Some(0.0)
        );
        let est = straight_line(50, 1.1);
        let rel = relative_motions(&est);
        let lp1 = localization_precision(&gt, &rel, 1).unwrap();
        let lp10 = localization_precision(&gt, &rel, 10).unwrap();
        assert!((lp1 - 0.1).abs() < 1e-12 && (lp10 - 1.0).abs() < 1e-12);
    }
}
