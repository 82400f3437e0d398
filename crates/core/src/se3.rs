//! SE(3) rigid motions: compose and invert (nalgebra's `Isometry3`), the
//! exponential and logarithm maps, KITTI's 3x4 row-major pose text, and the
//! change of frame between KITTI's cam-0 poses and Velodyne (ego) poses.

use nalgebra::{
    Isometry3, Matrix3, Matrix4, Rotation3, Translation3, UnitQuaternion, Vector3, Vector6,
};

use crate::nav::RelativePose;

/// A rigid motion `a_from_b`, double precision.
pub type Pose = Isometry3<f64>;

/// Below this rotation angle (radians) the closed forms of exp/log switch to
/// their Taylor expansions, whose error is then far below f64 precision.
const SMALL_ANGLE: f64 = 1e-6;

/// The nearest rotation (in the Frobenius sense) to a 3x3 matrix that is
/// almost orthonormal, as KITTI's printed 7-digit rotations are.
pub fn nearest_rotation(m: &Matrix3<f64>) -> Rotation3<f64> {
    let svd = m.svd(true, true);
    let (u, v_t) = (svd.u.expect("computed"), svd.v_t.expect("computed"));
    let mut r = u * v_t;
    if r.determinant() < 0.0 {
        // A reflection: flip the axis of the smallest singular value.
        let mut u = u;
        u.column_mut(2).neg_mut();
        r = u * v_t;
    }
    Rotation3::from_matrix_unchecked(r)
}

/// A pose from the 12 numbers of a row-major 3x4 matrix `[R | t]`. The rotation
/// is projected onto SO(3), so later inversions are exact.
pub fn pose_from_rows(rows: &[f64; 12]) -> Pose {
    let m = Matrix3::new(
        rows[0], rows[1], rows[2], rows[4], rows[5], rows[6], rows[8], rows[9], rows[10],
    );
    let rotation = UnitQuaternion::from_rotation_matrix(&nearest_rotation(&m));
    Pose::from_parts(Translation3::new(rows[3], rows[7], rows[11]), rotation)
}

/// A pose from a homogeneous 4x4 matrix (its bottom row is ignored).
pub fn pose_from_matrix(m: &Matrix4<f64>) -> Pose {
    let mut rows = [0.0; 12];
    for r in 0..3 {
        for c in 0..4 {
            rows[r * 4 + c] = m[(r, c)];
        }
    }
    pose_from_rows(&rows)
}

/// The 12 numbers of the row-major 3x4 matrix `[R | t]` of a pose.
pub fn pose_to_rows(pose: &Pose) -> [f64; 12] {
    let m = pose.to_homogeneous();
    let mut rows = [0.0; 12];
    for r in 0..3 {
        for c in 0..4 {
            rows[r * 4 + c] = m[(r, c)];
        }
    }
    rows
}

fn skew(v: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -v.z, v.y, v.z, 0.0, -v.x, -v.y, v.x, 0.0)
}

/// The exponential map: a twist `[rho; phi]` (translation part first, then the
/// rotation vector in radians) to the rigid motion it generates.
pub fn exp(twist: &Vector6<f64>) -> Pose {
    let rho = twist.fixed_rows::<3>(0).into_owned();
    let phi = twist.fixed_rows::<3>(3).into_owned();
    let theta = phi.norm();
    let k = skew(&phi);
    let (a, b) = if theta < SMALL_ANGLE {
        (
            0.5 - theta * theta / 24.0,
            1.0 / 6.0 - theta * theta / 120.0,
        )
    } else {
        let t2 = theta * theta;
        (
            (1.0 - theta.cos()) / t2,
            (theta - theta.sin()) / (t2 * theta),
        )
    };
    let v = Matrix3::identity() + k * a + k * k * b;
    Pose::from_parts(
        Translation3::from(v * rho),
        UnitQuaternion::from_scaled_axis(phi),
    )
}

/// The logarithm map, inverse of [`exp`] for rotations below pi.
pub fn log(pose: &Pose) -> Vector6<f64> {
    let phi = pose.rotation.scaled_axis();
    let theta = phi.norm();
    let k = skew(&phi);
    let c = if theta < SMALL_ANGLE {
        1.0 / 12.0 + theta * theta / 720.0
    } else {
        (1.0 - theta * theta.sin() / (2.0 * (1.0 - theta.cos()))) / (theta * theta)
    };
    let v_inv = Matrix3::identity() - k * 0.5 + k * k * c;
    let rho = v_inv * pose.translation.vector;
    Vector6::new(rho.x, rho.y, rho.z, phi.x, phi.y, phi.z)
}

/// KITTI odometry ground truth gives `cam0_world_from_cam0_i`, the pose of the
/// rectified left camera. The ego frame is the Velodyne frame; with
/// `cam0_from_velo` (calib.txt's `Tr`) the ego pose is
/// `T_velo_i = Tr^-1 * P_i * Tr`, relative to the Velodyne frame of frame 0.
pub fn velo_pose_from_cam0_pose(cam0_pose: &Pose, cam0_from_velo: &Pose) -> Pose {
    cam0_from_velo.inverse() * cam0_pose * cam0_from_velo
}

/// Inverse of [`velo_pose_from_cam0_pose`]: `P_i = Tr * T_velo_i * Tr^-1`.
pub fn cam0_pose_from_velo_pose(velo_pose: &Pose, cam0_from_velo: &Pose) -> Pose {
    cam0_from_velo * velo_pose * cam0_from_velo.inverse()
}

/// Cam-0 poses as KITTI's `poses/NN.txt` has them, from a drive's Velodyne
/// poses: relative to the first frame, `P_i = Tr * (T_0^-1 T_i) * Tr^-1`.
pub fn cam0_poses_from_first(velo_poses: &[Pose], cam0_from_velo: &Pose) -> Vec<Pose> {
    let first_inv = velo_poses
        .first()
        .map_or_else(Pose::identity, Pose::inverse);
    velo_poses
        .iter()
        .map(|p| cam0_pose_from_velo_pose(&(first_inv * p), cam0_from_velo))
        .collect()
}

/// The relative motion `dT_t = T_{t-1}^-1 * T_t` between two poses of one
/// trajectory, expressed in the frame of `previous`.
pub fn relative(previous: &Pose, current: &Pose) -> Pose {
    previous.inverse() * current
}

/// Yaw (rotation about the frame's z axis, radians) of a pose whose z axis is up.
pub fn yaw(pose: &Pose) -> f64 {
    let x_axis = pose.rotation * Vector3::x();
    x_axis.y.atan2(x_axis.x)
}

/// A relative pose as (translation, rotation vector): the plain translation,
/// which is what LP chains and what a user reads, not the twist of `se3::log`.
pub fn relative_pose_vector(pose: &Pose) -> RelativePose {
    let t = pose.translation.vector;
    let r = pose.rotation.scaled_axis();
    [t.x, t.y, t.z, r.x, r.y, r.z].map(|v| v as f32)
}

/// Inverse of [`relative_pose_vector`].
pub fn pose_from_relative_vector(v: &RelativePose) -> Pose {
    let [tx, ty, tz, rx, ry, rz] = v.map(f64::from);
    Pose::from_parts(
        Translation3::new(tx, ty, tz),
        UnitQuaternion::from_scaled_axis(Vector3::new(rx, ry, rz)),
    )
}

/// The planar positions `(x, y)` reached by repeating `step` (constant
/// velocity), every `stride` steps, `count` of them: the waypoints of a
/// vehicle that keeps its last motion.
pub fn repeated_positions(step: &Pose, stride: usize, count: usize) -> Vec<[f32; 2]> {
    let mut pose = Pose::identity();
    let mut positions = Vec::with_capacity(count);
    for k in 1..=stride * count {
        pose *= step;
        if k % stride == 0 {
            let t = pose.translation.vector;
            positions.push([t.x as f32, t.y as f32]);
        }
    }
    positions
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn repeated_positions_of_a_straight_and_a_turning_step() {
        let straight = pose_from_relative_vector(&[1.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
        let positions = repeated_positions(&straight, 2, 3);
        assert_eq!(positions, vec![[2.0, 0.0], [4.0, 0.0], [6.0, 0.0]]);
        // A quarter turn over the 4 steps of the first position: it ends beside the start.
        let turning = exp(&Vector6::new(
            1.0,
            0.0,
            0.0,
            0.0,
            0.0,
            std::f64::consts::FRAC_PI_8,
        ));
        let [x, y] = repeated_positions(&turning, 4, 1)[0];
        assert!(x > 0.0 && y > 0.0 && (f64::from(x) - f64::from(y)).abs() < 1e-5);
    }

    fn assert_pose_near(a: &Pose, b: &Pose, tol: f64) {
        let d = log(&(a.inverse() * b));
        assert!(d.norm() < tol, "poses differ by twist {d:?}");
    }

    fn twist() -> impl Strategy<Value = Vector6<f64>> {
        (
            prop::array::uniform3(-50.0..50.0f64),
            prop::array::uniform3(-1.7..1.7f64),
        )
            .prop_map(|(t, r)| Vector6::new(t[0], t[1], t[2], r[0], r[1], r[2]))
    }

    proptest! {
        #[test]
        fn log_inverts_exp(v in twist()) {
            let back = log(&exp(&v));
            prop_assert!((back - v).norm() < 1e-9, "{v:?} -> {back:?}");
        }

        #[test]
        fn cam0_velo_conversion_round_trips(v in twist(), w in twist()) {
            let pose = exp(&v);
            let tr = exp(&w);
            let back = cam0_pose_from_velo_pose(&velo_pose_from_cam0_pose(&pose, &tr), &tr);
            assert_pose_near(&back, &pose, 1e-9);
        }
    }

    #[test]
    fn exp_of_small_twist_is_first_order() {
        let v = Vector6::new(1.0, 2.0, 3.0, 1e-9, -2e-9, 3e-9);
        let pose = exp(&v);
        assert!((pose.translation.vector - Vector3::new(1.0, 2.0, 3.0)).norm() < 1e-8);
        assert!((log(&pose) - v).norm() < 1e-15);
    }

    #[test]
    fn exp_of_quarter_turn_about_z() {
        // Moving 1 m along x while turning 90 degrees traces a quarter circle
        // of radius 2/pi: it ends at (2/pi, 2/pi).
        let v = Vector6::new(1.0, 0.0, 0.0, 0.0, 0.0, std::f64::consts::FRAC_PI_2);
        let pose = exp(&v);
        let r = 2.0 / std::f64::consts::PI;
        assert!((pose.translation.vector - Vector3::new(r, r, 0.0)).norm() < 1e-12);
        assert!((yaw(&pose) - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
    }

    #[test]
    fn rows_round_trip_and_relative_motion() {
        let a = exp(&Vector6::new(3.0, -1.0, 0.5, 0.1, 0.2, -0.3));
        let b = exp(&Vector6::new(-2.0, 4.0, 1.0, -0.2, 0.05, 0.7));
        assert_pose_near(&pose_from_rows(&pose_to_rows(&a)), &a, 1e-12);
        assert_pose_near(&(a * relative(&a, &b)), &b, 1e-12);
    }

    #[test]
    fn nearest_rotation_repairs_printed_rotations() {
        // KITTI's raw R_rect_00, printed with 7 digits: not exactly orthonormal.
        let m = Matrix3::new(
            9.999239e-01,
            9.837760e-03,
            -7.445048e-03,
            -9.869795e-03,
            9.999421e-01,
            -4.278459e-03,
            7.402527e-03,
            4.351614e-03,
            9.999631e-01,
        );
        let r = nearest_rotation(&m);
        let rt_r = r.matrix().transpose() * r.matrix();
        assert!((rt_r - Matrix3::identity()).norm() < 1e-12);
        assert!((r.matrix() - m).norm() < 1e-6);
    }
}
