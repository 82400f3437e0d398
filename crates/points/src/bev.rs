//! The LiDAR height histogram on the bird's-eye-view grid
//! ([`fusenav_core::nav::BEV`]) that the TransFuser-style peer reads.

use crate::grid::Xyz;

pub use fusenav_core::nav::{BevGeometry, BEV};

/// Histogram channels: returns near the ground, and above it.
pub const BEV_HISTOGRAM_CHANNELS: usize = 2;
/// Height (Velodyne frame, metres) splitting the two channels: the sensor
/// sits 1.73 m above the road, so this is 0.5 m above it.
pub const GROUND_SPLIT_Z_M: f32 = -1.23;
/// Counts saturate here, as in TransFuser's LiDAR histogram.
const HISTOGRAM_SATURATION: f32 = 5.0;

/// `[BEV_HISTOGRAM_CHANNELS, cells, cells]` point counts on `grid`,
/// saturated and scaled to 0..1.
pub fn histogram(grid: &BevGeometry, points: impl IntoIterator<Item = Xyz>) -> Vec<f32> {
    let plane = grid.len();
    let mut counts = vec![0.0f32; BEV_HISTOGRAM_CHANNELS * plane];
    for [x, y, z] in points {
        if let Some((row, col)) = grid.cell_of(x, y) {
            let channel = usize::from(z >= GROUND_SPLIT_Z_M);
            counts[channel * plane + row * grid.cells + col] += 1.0;
        }
    }
    counts
        .iter_mut()
        .for_each(|c| *c = c.min(HISTOGRAM_SATURATION) / HISTOGRAM_SATURATION);
    counts
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn histogram_splits_ground_and_obstacles_and_saturates() {
        let mut points = vec![[1.0, 0.0, -1.7]; 7];
        points.push([1.0, 0.0, 0.0]);
        let h = histogram(&BEV, points);
        // x = 1 m is the second row from the bottom; y = 0 the first column left of the centre.
        let cell = 62 * 64 + 31;
        assert_eq!(h[cell], 1.0);
        assert!((h[64 * 64 + cell] - 0.2).abs() < 1e-6);
    }
}
