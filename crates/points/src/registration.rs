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
use nalgebra::{Matrix6, Vector3, Vector6};
use rustc_hash::FxHashSet;

use crate::covariance::{eigenvector, symmetric_eigenvalues, Moments};
use crate::grid::Xyz;

#[derive(Clone, Debug, PartialEq)]
pub struct RegistrationConfig {
    /// Nearer returns are the ego vehicle's own body.
    pub min_range_m: f32,
    /// The crop of a sparse scan (fewer than `dense_scan_points`): far
    /// returns lie metres apart there and match poorly.
    pub max_range_m: f32,
    /// The crop of a dense scan, whose far returns hold the heading better.
    pub dense_max_range_m: f32,
    pub dense_scan_points: usize,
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

impl RegistrationConfig {
    /// The crop of a scan of `points` points.
    pub fn range_for(&self, points: usize) -> f32 {
        if points >= self.dense_scan_points {
            self.dense_max_range_m
        } else {
            self.max_range_m
        }
    }
}

impl Default for RegistrationConfig {
    fn default() -> Self {
        Self {
            min_range_m: 2.5,
            // 80 m holds the heading better on 64-beam scans but worse on
            // sparse ones (bench/README.md, Design measurements): a 64-beam
            // scan holds about 120,000 points, a 16-beam one 28,000, the
            // tests' sparse 16 x 256 one 4,096.
            max_range_m: 40.0,
            dense_max_range_m: 80.0,
            dense_scan_points: 16_384,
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
    /// the previous one, as the relative pose target of docs/targets.md.
    pub motion: Pose,
    pub inliers: usize,
    /// Of the inliers at the final threshold.
    pub rmse_m: f32,
}

/// Neighbours that fit the local plane of a target point.
const NORMAL_NEIGHBOURS: NonZeroUsize = NonZeroUsize::new(8).expect("non-zero");

/// The previous scan, downsampled and indexed for nearest-neighbour queries
/// (built by [`DownsampledScan::new`]);
/// the normal of a point is fitted when a correspondence first needs it.
pub struct RegistrationTarget {
    points: Vec<Xyz>,
    tree: ImmutableKdTree<f32, 3>,
    normals: Vec<Option<Option<Vector3<f64>>>>,
}

impl RegistrationTarget {
    fn from_points(points: Vec<Xyz>) -> Self {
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
        let mut moments = Moments::default();
        for n in &neighbours {
            moments.add(&self.points[n.item as usize]);
        }
        let covariance = moments.covariance();
        let values = symmetric_eigenvalues(covariance);
        let normal = (neighbours.len() >= 3 && values[2] > 1e-9)
            .then(|| eigenvector(covariance, values[0]))
            .flatten()
            .map(Vector3::from);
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

/// The voxels seen so far: a bit each of the cube the range crop leaves
/// (the default 40 m at 1 m: 2^19 bits, 64 KB) or, for a cube of more than
/// 2^24 voxels, a hash set. The bits cost a third of the hash set's time.
enum VoxelSet {
    Dense {
        bits: Vec<u64>,
        side: usize,
        /// Voxels from the cube's corner to the origin.
        offset: f32,
        inverse: f32,
    },
    Sparse {
        seen: FxHashSet<[i32; 3]>,
        inverse: f32,
    },
}

impl VoxelSet {
    const MAX_DENSE_VOXELS: f32 = (1u32 << 24) as f32;

    fn new(voxel_m: f32, max_range_m: f32, capacity: usize) -> Self {
        let inverse = 1.0 / voxel_m;
        let offset = (max_range_m * inverse).ceil() + 1.0;
        let side = 2 * offset as usize + 1;
        if (side as f32).powi(3) <= Self::MAX_DENSE_VOXELS {
            Self::Dense {
                bits: vec![0; (side * side * side).div_ceil(64)],
                side,
                offset,
                inverse,
            }
        } else {
            Self::Sparse {
                seen: FxHashSet::with_capacity_and_hasher(capacity, Default::default()),
                inverse,
            }
        }
    }

    /// True when the voxel of `p` (a point within the range crop) is new.
    #[inline]
    fn insert(&mut self, p: &Xyz) -> bool {
        match self {
            Self::Dense {
                bits,
                side,
                offset,
                inverse,
            } => {
                // Shifted to positive, truncation is the floor of the hash
                // key below: both sets keep the same voxels. 32-bit integer
                // arithmetic: the side is below 2^8 (2^24 voxels).
                let last = *side as u32 - 1;
                let [x, y, z] = p.map(|c| ((c * *inverse + *offset) as u32).min(last));
                let side = *side as u32;
                let index = ((x * side + y) * side + z) as usize;
                let (word, bit) = (index / 64, 1u64 << (index % 64));
                let new = bits[word] & bit == 0;
                bits[word] |= bit;
                new
            }
            Self::Sparse { seen, inverse } => seen.insert(p.map(|c| (c * *inverse).floor() as i32)),
        }
    }
}

/// One scan downsampled, in one pass, for both of its roles in scan-to-scan
/// registration: the source of its own (coarser, as in KISS-ICP) and the
/// target of the next.
pub struct DownsampledScan {
    pub target: RegistrationTarget,
    pub source: Vec<Xyz>,
}

impl DownsampledScan {
    /// The first point of each occupied voxel, within the configured ranges.
    pub fn new(scan: &[VeloPoint], config: &RegistrationConfig) -> Self {
        let max_range_m = config.range_for(scan.len());
        let (near2, far2) = (config.min_range_m.powi(2), max_range_m.powi(2));
        let capacity = scan.len() / 8;
        let mut target_voxels = VoxelSet::new(config.target_voxel_m, max_range_m, capacity);
        let mut source_voxels = VoxelSet::new(config.source_voxel_m, max_range_m, capacity);
        let (mut target, mut source) = (Vec::new(), Vec::new());
        for p in scan {
            let p = p.xyz();
            // NaN fails the comparison: non-finite points are dropped here.
            if !(near2..=far2).contains(&(p[0] * p[0] + p[1] * p[1] + p[2] * p[2])) {
                continue;
            }
            if target_voxels.insert(&p) {
                target.push(p);
            }
            if source_voxels.insert(&p) {
                source.push(p);
            }
        }
        Self {
            target: RegistrationTarget::from_points(target),
            source,
        }
    }
}

/// Registers `current` onto `previous` from no motion.
pub fn register_scans(
    previous: &[VeloPoint],
    current: &[VeloPoint],
    config: &RegistrationConfig,
) -> Option<Registration> {
    let source = DownsampledScan::new(current, config).source;
    let mut target = DownsampledScan::new(previous, config).target;
    register(
        &mut target,
        &source,
        Pose::identity(),
        config.max_correspondence_m,
        config,
    )
}

/// Registers the `source` points ([`DownsampledScan::source`]) onto
/// `target` from the `initial` guess of the motion, with correspondences
/// first within `first_threshold_m` (halved down to the configured minimum
/// as the estimate converges). None when either cloud is too sparse or too
/// few points match at the end (a missing, blinded or unrelated scan).
pub fn register(
    target: &mut RegistrationTarget,
    source: &[Xyz],
    initial: Pose,
    first_threshold_m: f32,
    config: &RegistrationConfig,
) -> Option<Registration> {
    if source.len() < config.min_inliers || target.len() < config.min_inliers {
        return None;
    }
    let mut motion = initial;
    let mut threshold = first_threshold_m.max(config.min_correspondence_m);
    let mut last = (0, f32::INFINITY);
    for _ in 0..config.max_iterations {
        let step = gauss_newton_step(target, source, &motion, threshold);
        last = (step.inliers, step.rmse_m);
        if step.inliers < 6 {
            return None;
        }
        motion = se3::exp(&step.update) * motion;
        // The wider thresholds only bring the estimate into the final one's
        // reach: a centimetre is close enough there.
        let last_threshold = threshold <= config.min_correspondence_m;
        let tolerance = if last_threshold { 1.0 } else { 10.0 };
        let converged = step.update.fixed_rows::<3>(0).norm() < 1e-3 * tolerance
            && step.update.fixed_rows::<3>(3).norm() < 1e-4 * tolerance;
        if converged {
            if last_threshold {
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

/// Scan-to-scan odometry over a stream: each scan registered onto the last
/// one seen from no motion, as [`register_scans`] registers a pair, so that a
/// streamed frame gets the motion prior that training and evaluation compute
/// for it. The stream only saves downsampling the previous scan again.
pub struct ScanOdometry {
    config: RegistrationConfig,
    /// The last scan seen, downsampled as the next target, and its frame.
    previous: Option<(usize, RegistrationTarget)>,
}

impl ScanOdometry {
    pub fn new(config: RegistrationConfig) -> Self {
        Self {
            config,
            previous: None,
        }
    }

    /// The mean motion of one frame (`dT` of docs/targets.md) from the last
    /// scan seen to this one, frame `index`; None for the first scan, a scan
    /// that does not register, or an index not after the last one.
    pub fn next(&mut self, index: usize, scan: &[VeloPoint]) -> Option<Pose> {
        let DownsampledScan {
            target: current,
            source,
        } = DownsampledScan::new(scan, &self.config);
        let (previous_index, mut target) = self.previous.replace((index, current))?;
        let gap = index.checked_sub(previous_index).filter(|&g| g > 0)?;
        let found = register(
            &mut target,
            &source,
            Pose::identity(),
            self.config.max_correspondence_m,
            &self.config,
        )?
        .motion;
        Some(if gap == 1 {
            found
        } else {
            se3::exp(&(se3::log(&found) / gap as f64))
        })
    }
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
    fn a_dense_scan_keeps_its_far_returns_and_a_sparse_one_drops_them() {
        let config = RegistrationConfig::default();
        let scan = |points: usize| -> Vec<VeloPoint> {
            (0..points)
                .map(|i| VeloPoint {
                    // Every return 60-64 m out, on a wall ahead.
                    x: 60.0,
                    y: (i % 16) as f32 * 2.0 - 16.0,
                    z: (i / 16 % 16) as f32 * 0.5,
                    reflectance: 0.5,
                })
                .collect()
        };
        let far = |points: usize| {
            let downsampled = DownsampledScan::new(&scan(points), &config);
            downsampled.source.len()
        };
        assert_eq!(
            far(config.dense_scan_points - 1),
            0,
            "sparse: cropped at 40 m"
        );
        assert!(far(config.dense_scan_points) > 16, "dense: kept to 80 m");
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
        let found = register_scans(&previous, &current, &config).expect("registers");
        let error = found.motion.inverse() * motion;
        assert!(error.translation.vector.norm() < 0.02, "{error:?}");
        assert!(error.rotation.angle() < 1e-3, "{error:?}");
        assert!(found.rmse_m < 0.1);
    }

    #[test]
    fn the_dense_and_the_hashed_voxel_sets_keep_the_same_voxels() {
        let mut dense = VoxelSet::new(1.0, 40.0, 0);
        assert!(matches!(dense, VoxelSet::Dense { .. }));
        let mut sparse = VoxelSet::Sparse {
            seen: FxHashSet::default(),
            inverse: 1.0,
        };
        let points: Vec<Xyz> = scene()
            .iter()
            .map(VeloPoint::xyz)
            .chain([
                [-0.5, 0.0, 0.0],
                [-0.4, 0.2, 0.9],
                [0.0, 0.0, 0.0],
                [39.9, -39.9, 0.0],
            ])
            .collect();
        let kept = |set: &mut VoxelSet| points.iter().map(|p| set.insert(p)).collect::<Vec<_>>();
        let (a, b) = (kept(&mut dense), kept(&mut sparse));
        assert_eq!(a, b);
        assert!(a.iter().filter(|&&new| new).count() > 100);
        // The huge cube of a long range at a fine voxel goes to the hash set.
        assert!(matches!(
            VoxelSet::new(0.1, 120.0, 0),
            VoxelSet::Sparse { .. }
        ));
    }

    #[test]
    fn an_empty_or_tiny_scan_gives_none() {
        let config = RegistrationConfig::default();
        assert!(register_scans(&scene(), &[], &config).is_none());
        assert!(register_scans(&[], &scene(), &config).is_none());
    }
}
