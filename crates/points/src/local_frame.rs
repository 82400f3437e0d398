//! Local coordinate frames of neighbourhoods and the geometric features the
//! point branch encodes: each neighbour's offset in the ego frame and in the
//! neighbourhood's own frame, its distance, and the neighbourhood's normal
//! and curvature from the covariance of its points.

use nalgebra::{Matrix3, Vector3};

use crate::ball_query::Neighbourhoods;
use crate::grid::Xyz;

/// Per neighbour: ego offset (3), local-frame offset (3), distance (1),
/// normal (3), curvature (1). The first `EGO_OFFSET_FEATURES` are what plain
/// PointNet++ sees.
pub const GEOMETRY_FEATURES: usize = 11;
pub const EGO_OFFSET_FEATURES: usize = 3;

/// Orthonormal frame of a neighbourhood: rows are the major axis, the
/// in-plane minor axis and the normal.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LocalFrame {
    pub axes: Matrix3<f32>,
    /// Surface variation `l0 / (l0 + l1 + l2)`, 0 for a plane, 1/3 for isotropic scatter.
    pub curvature: f32,
}

impl LocalFrame {
    const IDENTITY: Self = Self {
        axes: Matrix3::new(1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0),
        curvature: 0.0,
    };

    /// The frame of `offsets` (neighbour minus centre): principal axes of
    /// their covariance, signs fixed so the frame does not flip between
    /// frames: the normal faces the sensor, the major axis points where the
    /// offsets are skewed, the minor axis completes a right-handed frame.
    pub fn from_offsets(centre: &Xyz, offsets: &[Vector3<f32>]) -> Self {
        if offsets.len() < 3 {
            return Self::IDENTITY;
        }
        let n = offsets.len() as f32;
        let mean = offsets.iter().sum::<Vector3<f32>>() / n;
        let cov = offsets
            .iter()
            .map(|o| (o - mean) * (o - mean).transpose())
            .sum::<Matrix3<f32>>()
            / n;
        let eigen = cov.symmetric_eigen();
        let mut order = [0usize, 1, 2];
        order.sort_by(|&a, &b| eigen.eigenvalues[a].total_cmp(&eigen.eigenvalues[b]));
        let trace: f32 = eigen.eigenvalues.iter().map(|l| l.max(0.0)).sum();
        if trace <= f32::EPSILON {
            return Self::IDENTITY;
        }
        let mut normal: Vector3<f32> = eigen.eigenvectors.column(order[0]).into();
        let mut major: Vector3<f32> = eigen.eigenvectors.column(order[2]).into();
        if normal.dot(&-Vector3::from(*centre)) < 0.0 {
            normal = -normal;
        }
        if offsets.iter().map(|o| o.dot(&major).powi(3)).sum::<f32>() < 0.0 {
            major = -major;
        }
        let minor = normal.cross(&major);
        Self {
            axes: Matrix3::from_rows(&[major.transpose(), minor.transpose(), normal.transpose()]),
            curvature: eigen.eigenvalues[order[0]].max(0.0) / trace,
        }
    }

    pub fn normal(&self) -> Vector3<f32> {
        self.axes.row(2).transpose()
    }
}

/// Geometric features `[centres * k * GEOMETRY_FEATURES]` of every
/// neighbourhood, offsets divided by `radius_m`; padded neighbours are zero.
pub fn neighbourhood_geometry(
    points: &[Xyz],
    centres: &[Xyz],
    neighbours: &Neighbourhoods,
    radius_m: f32,
) -> Vec<f32> {
    let k = neighbours.k;
    let mut features = vec![0.0; centres.len() * k * GEOMETRY_FEATURES];
    let mut offsets = Vec::with_capacity(k);
    for (row, centre) in centres.iter().enumerate() {
        let slots = row * k..(row + 1) * k;
        offsets.clear();
        offsets.extend(
            neighbours.index[slots.clone()]
                .iter()
                .zip(&neighbours.valid[slots.clone()])
                .filter(|(_, &v)| v)
                .map(|(&i, _)| Vector3::from(points[i as usize]) - Vector3::from(*centre)),
        );
        let frame = LocalFrame::from_offsets(centre, &offsets);
        let normal = frame.normal();
        for (j, offset) in offsets.iter().enumerate() {
            let local = frame.axes * offset;
            let out = &mut features[(row * k + j) * GEOMETRY_FEATURES..][..GEOMETRY_FEATURES];
            out[..3].copy_from_slice((offset / radius_m).as_slice());
            out[3..6].copy_from_slice((local / radius_m).as_slice());
            out[6] = offset.norm() / radius_m;
            out[7..10].copy_from_slice(normal.as_slice());
            out[10] = frame.curvature;
        }
    }
    features
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_ground_patch_has_an_upward_normal_and_no_curvature() {
        let centre = [10.0, 0.0, -1.7];
        let offsets: Vec<Vector3<f32>> = (0..25)
            .map(|i| Vector3::new((i % 5) as f32 * 0.2 - 0.4, (i / 5) as f32 * 0.1 - 0.2, 0.0))
            .collect();
        let frame = LocalFrame::from_offsets(&centre, &offsets);
        assert!((frame.normal() - Vector3::new(0.0, 0.0, 1.0)).norm() < 1e-4);
        assert!(frame.curvature < 1e-5);
        // The major axis is the long side of the patch (x), the frame right-handed.
        assert!(frame.axes.row(0)[0].abs() > 0.999);
        assert!((frame.axes.determinant() - 1.0).abs() < 1e-4);
    }

    #[test]
    fn a_corner_is_curved() {
        let mut offsets = Vec::new();
        for i in 0..10 {
            let t = i as f32 * 0.1;
            offsets.push(Vector3::new(t, 0.0, 0.0));
            offsets.push(Vector3::new(0.0, t, 0.0));
            offsets.push(Vector3::new(0.0, 0.0, t));
        }
        let frame = LocalFrame::from_offsets(&[5.0, 5.0, 0.0], &offsets);
        assert!(frame.curvature > 0.1, "{}", frame.curvature);
    }
}
