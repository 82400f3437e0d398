//! LiDAR odometry by scan-to-scan registration: point-to-plane ICP with a
//! Geman-McClure kernel and a shrinking correspondence threshold, after
//! KISS-ICP. Point-to-plane rather than KISS-ICP's point-to-point because it
//! starts from no motion guess: ground and wall points then only resist
//! motion along their normals, so a metre of travel converges in a few
//! steps instead of hundreds. It gives the network a metric motion prior that it refines: a
//! global feature vector cannot measure a 1 m displacement to centimetres,
//! two overlapping scans can.

use std::num::NonZeroUsize;

use fusenav_core::se3::{self, Pose};
use fusenav_kitti::VeloPoint;
use kiddo::{ImmutableKdTree, SquaredEuclidean};
use nalgebra::{Matrix3, Matrix6, Vector3, Vector6};
use rustc_hash::FxHashSet;

use crate::grid::Xyz;

#[derive(Clone, Debug, PartialEq)]
pub struct RegistrationConfig {
    /// Nearer returns are the ego vehicle's own body.
    pub min_range_m: f32,
    pub max_range_m: f32,
    /// One point per voxel of the previous scan (the map).
    pub target_voxel_m: f32,
    /// One point per voxel of the current scan; coarser, as in KISS-ICP.
    pub source_voxel_m: f32,
    /// The first correspondence threshold: above the motion of one frame.
    pub max_correspondence_m: f32,
    /// The threshold halves down to this as the estimate converges.
    pub min_correspondence_m: f32,
    pub max_iterations: usize,
    /// Fewer inliers than this at the end and the estimate is not trusted.
    pub min_inliers: usize,
}

impl Default for RegistrationConfig {
    fn default() -> Self {
        Self {
            min_range_m: 2.5,
            // Measured on generated drives (2026-12-13): with 40 m, 1.0 m and
            // 1.5 m voxels and a 0.5 m final threshold a registration takes
            // 8.5 ms for a 7 mm mean error; 60 m, 0.5 m and 1.0 m voxels,
            // 0.25 m threshold: 20 ms for 3 mm.
            max_range_m: 40.0,
            target_voxel_m: 1.0,
            source_voxel_m: 1.5,
            max_correspondence_m: 2.0,
            min_correspondence_m: 0.5,
            max_iterations: 40,
            min_inliers: 100,
        }
    }
}

/// A registration of the current scan onto the previous one.
#[derive(Clone, Copy, Debug)]
pub struct Registration {
    /// `dT = T_prev^-1 * T_curr`: takes points of the current ego frame into
    /// the previous one, as the relative pose target of SPEC 3.
    pub motion: Pose,
    pub inliers: usize,
    /// Of the inliers at the final threshold.
    pub rmse_m: f32,
}

/// Neighbours that fit the local plane of a target point.
const NORMAL_NEIGHBOURS: NonZeroUsize = NonZeroUsize::new(8).expect("non-zero");

/// The previous scan, downsampled and indexed for nearest-neighbour queries;
/// the normal of a point is fitted when a correspondence first needs it.
pub struct RegistrationTarget {
    points: Vec<Xyz>,
    tree: ImmutableKdTree<f32, 3>,
    normals: Vec<Option<Option<Vector3<f64>>>>,
}

impl RegistrationTarget {
    pub fn new(scan: &[VeloPoint], config: &RegistrationConfig) -> Self {
        let points = voxel_downsample(scan, config, config.target_voxel_m);
        let tree = ImmutableKdTree::new_from_slice(&points);
        let normals = vec![None; points.len()];
        Self {
            points,
            tree,
            normals,
        }
    }

    /// The unit normal of the plane through point `i` and its neighbours;
    /// None when they do not span a plane.
    fn normal(&mut self, i: usize) -> Option<Vector3<f64>> {
        if let Some(normal) = self.normals[i] {
            return normal;
        }
        let neighbours = self
            .tree
            .nearest_n::<SquaredEuclidean>(&self.points[i], NORMAL_NEIGHBOURS);
        let at = |j: u64| {
            let p = self.points[j as usize];
            Vector3::new(f64::from(p[0]), f64::from(p[1]), f64::from(p[2]))
        };
        let mean = neighbours.iter().map(|n| at(n.item)).sum::<Vector3<f64>>()
            / neighbours.len().max(1) as f64;
        let covariance = neighbours
            .iter()
            .map(|n| {
                let d = at(n.item) - mean;
                d * d.transpose()
            })
            .sum::<Matrix3<f64>>();
        let eigen = covariance.symmetric_eigen();
        let (smallest, _) = eigen
            .eigenvalues
            .iter()
            .enumerate()
            .min_by(|a, b| a.1.total_cmp(b.1))
            .expect("three eigenvalues");
        let normal = (neighbours.len() >= 3 && eigen.eigenvalues.iter().any(|&v| v > 1e-9))
            .then(|| eigen.eigenvectors.column(smallest).normalize());
        self.normals[i] = Some(normal);
        normal
    }

    pub fn len(&self) -> usize {
        self.points.len()
    }

    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }
}

/// The first point of each occupied voxel, within the configured ranges.
fn voxel_downsample(scan: &[VeloPoint], config: &RegistrationConfig, voxel_m: f32) -> Vec<Xyz> {
    let inverse = 1.0 / voxel_m;
    let mut seen = FxHashSet::default();
    scan.iter()
        .filter(|p| {
            p.is_finite() && (config.min_range_m..=config.max_range_m).contains(&p.range_m())
        })
        .map(VeloPoint::xyz)
        .filter(|p| seen.insert(p.map(|c| (c * inverse).floor() as i32)))
        .collect()
}

/// Registers `scan` onto `target` from the `initial` guess of the motion.
/// None when either cloud is too sparse or too few points match at the end
/// (a missing, blinded or unrelated scan).
pub fn register(
    target: &mut RegistrationTarget,
    scan: &[VeloPoint],
    initial: Pose,
    config: &RegistrationConfig,
) -> Option<Registration> {
    let source = voxel_downsample(scan, config, config.source_voxel_m);
    if source.len() < config.min_inliers || target.len() < config.min_inliers {
        return None;
    }
    let mut motion = initial;
    let mut threshold = config.max_correspondence_m;
    let mut last = (0, f32::INFINITY);
    for _ in 0..config.max_iterations {
        let step = gauss_newton_step(target, &source, &motion, threshold);
        last = (step.inliers, step.rmse_m);
        if step.inliers < 6 {
            return None;
        }
        motion = se3::exp(&step.update) * motion;
        let converged = step.update.fixed_rows::<3>(0).norm() < 1e-3
            && step.update.fixed_rows::<3>(3).norm() < 1e-4;
        if converged {
            if threshold <= config.min_correspondence_m {
                break;
            }
            threshold = (threshold * 0.5).max(config.min_correspondence_m);
        }
    }
    let (inliers, rmse_m) = last;
    (inliers >= config.min_inliers).then_some(Registration {
        motion,
        inliers,
        rmse_m,
    })
}

struct Step {
    update: Vector6<f64>,
    inliers: usize,
    rmse_m: f32,
}

/// One robust Gauss-Newton step of `exp(update) * motion` on the
/// point-to-plane distances of the pairs nearer than `threshold`.
fn gauss_newton_step(
    target: &mut RegistrationTarget,
    source: &[Xyz],
    motion: &Pose,
    threshold: f32,
) -> Step {
    // Geman-McClure with its scale a third of the threshold, as in KISS-ICP.
    let scale2 = f64::from(threshold / 3.0).powi(2);
    let limit2 = threshold * threshold;
    let mut jtj = Matrix6::<f64>::zeros();
    let mut jtr = Vector6::<f64>::zeros();
    let (mut inliers, mut squared) = (0usize, 0.0f64);
    for p in source {
        let moved =
            motion * nalgebra::Point3::new(f64::from(p[0]), f64::from(p[1]), f64::from(p[2]));
        let query = [moved.x as f32, moved.y as f32, moved.z as f32];
        let nearest = target.tree.nearest_one::<SquaredEuclidean>(&query);
        if nearest.distance > limit2 {
            continue;
        }
        let Some(normal) = target.normal(nearest.item as usize) else {
            continue;
        };
        let q = target.points[nearest.item as usize];
        let offset = Vector3::new(
            moved.x - f64::from(q[0]),
            moved.y - f64::from(q[1]),
            moved.z - f64::from(q[2]),
        );
        let residual = normal.dot(&offset);
        let r2 = residual * residual;
        let weight = scale2 * scale2 / (scale2 + r2).powi(2);
        // d(residual) / d(update) = n^T [I | -[moved]x] = [n | moved x n].
        let rotation_part = moved.coords.cross(&normal);
        let jacobian = Vector6::new(
            normal.x,
            normal.y,
            normal.z,
            rotation_part.x,
            rotation_part.y,
            rotation_part.z,
        );
        jtj += jacobian * jacobian.transpose() * weight;
        jtr += jacobian * residual * weight;
        inliers += 1;
        squared += r2;
    }
    let update = jtj
        .cholesky()
        .map(|c| -c.solve(&jtr))
        .unwrap_or_else(Vector6::zeros);
    Step {
        update,
        inliers,
        rmse_m: (squared / inliers.max(1) as f64).sqrt() as f32,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Translation3, UnitQuaternion};

    /// Walls, posts and a ground plane, sampled at random: structure in
    /// every direction and no lattice to alias with the motion.
    fn scene() -> Vec<VeloPoint> {
        let mut seed = 12345u32;
        let mut uniform = move |lo: f32, hi: f32| {
            seed = seed.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
            lo + (hi - lo) * ((seed >> 8) as f32 / (1 << 24) as f32)
        };
        let mut points = Vec::new();
        let mut push = |x: f32, y: f32, z: f32| {
            points.push(VeloPoint {
                x,
                y,
                z,
                reflectance: 0.5,
            })
        };
        for _ in 0..8000 {
            let (s, z) = (uniform(-40.0, 40.0), uniform(-1.7, 1.5));
            push(s, 8.0 + 0.02 * s, z);
            push(s, -10.0, z);
            push(35.0, uniform(-9.0, 7.0), z);
        }
        for post in 0..12 {
            let (x, y) = (
                post as f32 * 5.0 - 27.0,
                if post % 2 == 0 { 4.0 } else { -6.0 },
            );
            for _ in 0..200 {
                let angle = uniform(0.0, std::f32::consts::TAU);
                push(
                    x + 0.3 * angle.cos(),
                    y + 0.3 * angle.sin(),
                    uniform(-1.7, 1.3),
                );
            }
        }
        for _ in 0..20_000 {
            push(uniform(-30.0, 30.0), uniform(-9.0, 8.0), -1.73);
        }
        points
    }

    fn moved(points: &[VeloPoint], pose: &Pose) -> Vec<VeloPoint> {
        points
            .iter()
            .map(|p| {
                let q =
                    pose * nalgebra::Point3::new(f64::from(p.x), f64::from(p.y), f64::from(p.z));
                VeloPoint {
                    x: q.x as f32,
                    y: q.y as f32,
                    z: q.z as f32,
                    ..*p
                }
            })
            .collect()
    }

    #[test]
    fn recovers_a_known_motion_from_identity() {
        let config = RegistrationConfig::default();
        let previous = scene();
        let motion = Pose::from_parts(
            Translation3::new(1.2, 0.1, 0.02),
            UnitQuaternion::from_euler_angles(0.0, 0.0, 0.03),
        );
        // The current scan sees the same world from `motion`: p_curr = dT^-1 p_prev.
        let current = moved(&previous, &motion.inverse());
        let mut target = RegistrationTarget::new(&previous, &config);
        let found = register(&mut target, &current, Pose::identity(), &config).expect("registers");
        let error = found.motion.inverse() * motion;
        assert!(error.translation.vector.norm() < 0.02, "{error:?}");
        assert!(error.rotation.angle() < 1e-3, "{error:?}");
        assert!(found.rmse_m < 0.1);
    }

    #[test]
    fn an_empty_or_tiny_scan_gives_none() {
        let config = RegistrationConfig::default();
        let mut target = RegistrationTarget::new(&scene(), &config);
        assert!(register(&mut target, &[], Pose::identity(), &config).is_none());
        let mut empty = RegistrationTarget::new(&[], &config);
        assert!(register(&mut empty, &scene(), Pose::identity(), &config).is_none());
    }
}
