//! BEV ground truth from LiDAR when a sequence has no object labels: the
//! scans of frames t-5..t+5 moved into the ego frame of t, a cell occupied
//! when a return stands in it between 0.3 m and 2.0 m above the ground
//! (static and dynamic collapse to one "occupied" class, docs/targets.md).

use fusenav_core::nav::SENSOR_HEIGHT_M;
use fusenav_core::Pose;
use fusenav_kitti::sidecar::{BevClass, BevGrid};
use fusenav_kitti::Scan;
use nalgebra::Point3;

/// Frames on each side of t whose scans are accumulated.
pub const BEV_FRAMES_AROUND: usize = 5;
pub const OBSTACLE_MIN_HEIGHT_M: f32 = 0.3;
pub const OBSTACLE_MAX_HEIGHT_M: f32 = 2.0;
/// Returns a cell needs to count as occupied: single stray returns (rain,
/// dust) do not make an obstacle.
pub const MIN_RETURNS: u16 = 2;

/// Marks the cells of `grid` that the scans hit as obstacles. Each scan comes
/// with `ego_t_from_ego_k`, the pose of its frame in the frame of t.
pub fn occupancy_from_scans<'a>(scans: impl IntoIterator<Item = (Pose, &'a Scan)>) -> BevGrid {
    let mut hits = vec![0u16; fusenav_kitti::sidecar::BEV_ROWS * fusenav_kitti::sidecar::BEV_COLS];
    let (low, high) = (
        OBSTACLE_MIN_HEIGHT_M - SENSOR_HEIGHT_M,
        OBSTACLE_MAX_HEIGHT_M - SENSOR_HEIGHT_M,
    );
    for (ego_t_from_ego_k, scan) in scans {
        let m = ego_t_from_ego_k.cast::<f32>();
        for p in &scan.points {
            let q = m * Point3::new(p.x, p.y, p.z);
            if q.z < low || q.z > high {
                continue;
            }
            if let Some((row, col)) = BevGrid::cell_of(q.x, q.y) {
                let h = &mut hits[row * fusenav_kitti::sidecar::BEV_COLS + col];
                *h = h.saturating_add(1);
            }
        }
    }
    BevGrid {
        cells: hits
            .iter()
            .map(|&h| {
                if h >= MIN_RETURNS {
                    BevClass::Static
                } else {
                    BevClass::Free
                }
            })
            .collect(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use fusenav_kitti::VeloPoint;

    fn point(x: f32, y: f32, z: f32) -> VeloPoint {
        VeloPoint {
            x,
            y,
            z,
            reflectance: 0.5,
        }
    }

    #[test]
    fn walls_count_ground_and_overhangs_do_not() {
        let scan = Scan {
            points: vec![
                point(10.0, 0.2, -1.0),
                point(10.0, 0.3, -0.5),
                point(20.0, 5.0, -SENSOR_HEIGHT_M),
                point(20.0, 5.1, -SENSOR_HEIGHT_M + 0.05),
                point(30.0, -5.0, 1.5),
                point(30.0, -5.0, 1.6),
                point(40.0, 3.0, 0.0),
            ],
            dropped_non_finite: 0,
        };
        let grid = occupancy_from_scans([(Pose::identity(), &scan)]);
        assert_eq!(grid.count(BevClass::Static), 1, "only the wall at 10 m");
        let (r, c) = BevGrid::cell_of(10.0, 0.25).unwrap();
        assert_eq!(grid.get(r, c), BevClass::Static);
        // The same scan seen from a frame 4 m behind lands 4 m further ahead.
        let moved = occupancy_from_scans([(Pose::translation(4.0, 0.0, 0.0), &scan)]);
        let (r, c) = BevGrid::cell_of(14.0, 0.25).unwrap();
        assert_eq!(moved.get(r, c), BevClass::Static);
    }
}
