//! The bird's-eye-view grid of SPEC section 3 (0..48 m ahead, -24..24 m
//! sideways, 0.75 m cells: 64 x 64), and the LiDAR height histogram the
//! TransFuser-style peer reads.
//!
//! Cells follow the BEV ground truth (`fusenav_kitti::sidecar`): the grid
//! reads as a map with the driving direction up. Row 0 is the farthest
//! ahead, column 0 the leftmost; cell `(row, col)` covers `x` in
//! `x_min_m + [n - 1 - row, n - row) * cell_m` and `y` in
//! `y_min_m + [n - 1 - col, n - col) * cell_m`.

use crate::grid::Xyz;

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BevGrid {
    pub x_min_m: f32,
    pub y_min_m: f32,
    pub cell_m: f32,
    pub cells: usize,
}

/// The grid of the environment output.
pub const BEV_GRID: BevGrid = BevGrid {
    x_min_m: 0.0,
    y_min_m: -24.0,
    cell_m: 0.75,
    cells: 64,
};

/// Histogram channels: returns near the ground, and above it.
pub const BEV_HISTOGRAM_CHANNELS: usize = 2;
/// Height (Velodyne frame, metres) splitting the two channels: the sensor
/// sits 1.73 m above the road, so this is 0.5 m above it.
pub const GROUND_SPLIT_Z_M: f32 = -1.23;
/// Counts saturate here, as in TransFuser's LiDAR histogram.
const HISTOGRAM_SATURATION: f32 = 5.0;

impl BevGrid {
    /// The same area in `cells` x `cells` cells.
    pub fn with_cells(&self, cells: usize) -> Self {
        let extent = self.cell_m * self.cells as f32;
        Self {
            cell_m: extent / cells.max(1) as f32,
            cells,
            ..*self
        }
    }

    /// `(row, col)` of the cell holding ego `(x, y)`, if inside the grid.
    pub fn cell_of(&self, x: f32, y: f32) -> Option<(usize, usize)> {
        let from_near = (x - self.x_min_m) / self.cell_m;
        let from_right = (y - self.y_min_m) / self.cell_m;
        let n = self.cells as f32;
        // Truncation equals floor on the non-negative side checked first.
        let inside = from_near >= 0.0 && from_near < n && from_right >= 0.0 && from_right < n;
        inside.then(|| {
            (
                self.cells - 1 - from_near as usize,
                self.cells - 1 - from_right as usize,
            )
        })
    }

    /// Ego `(x, y)` of the centre of cell `(row, col)`.
    pub fn cell_centre(&self, row: usize, col: usize) -> (f32, f32) {
        (
            self.x_min_m + ((self.cells - 1 - row) as f32 + 0.5) * self.cell_m,
            self.y_min_m + ((self.cells - 1 - col) as f32 + 0.5) * self.cell_m,
        )
    }

    /// `[BEV_HISTOGRAM_CHANNELS, cells, cells]` point counts, saturated and
    /// scaled to 0..1.
    pub fn histogram(&self, points: impl IntoIterator<Item = Xyz>) -> Vec<f32> {
        let plane = self.cells * self.cells;
        let mut counts = vec![0.0f32; BEV_HISTOGRAM_CHANNELS * plane];
        for [x, y, z] in points {
            if let Some((row, col)) = self.cell_of(x, y) {
                let channel = usize::from(z >= GROUND_SPLIT_Z_M);
                counts[channel * plane + row * self.cells + col] += 1.0;
            }
        }
        counts
            .iter_mut()
            .for_each(|c| *c = c.min(HISTOGRAM_SATURATION) / HISTOGRAM_SATURATION);
        counts
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cells_follow_the_documented_convention() {
        assert_eq!(BEV_GRID.cell_of(0.1, -23.9), Some((63, 63)));
        assert_eq!(BEV_GRID.cell_of(47.9, 23.9), Some((0, 0)));
        assert_eq!(BEV_GRID.cell_of(-0.1, 0.0), None);
        assert_eq!(BEV_GRID.cell_of(10.0, 24.0), None);
        let (x, y) = BEV_GRID.cell_centre(2, 32);
        assert_eq!(BEV_GRID.cell_of(x, y), Some((2, 32)));
        assert_eq!(BEV_GRID.with_cells(16).cell_of(47.0, 0.0), Some((0, 7)));
    }

    #[test]
    fn cells_are_those_of_the_ground_truth() {
        use fusenav_kitti::sidecar;
        assert_eq!(
            (BEV_GRID.cells, BEV_GRID.cells),
            (sidecar::BEV_ROWS, sidecar::BEV_COLS)
        );
        for row in 0..BEV_GRID.cells {
            for col in (0..BEV_GRID.cells).step_by(7) {
                let (x, y) = BEV_GRID.cell_centre(row, col);
                assert_eq!(sidecar::BevGrid::cell_center_m(row, col), (x, y));
                assert_eq!(sidecar::BevGrid::cell_of(x, y), Some((row, col)));
            }
        }
    }

    #[test]
    fn histogram_splits_ground_and_obstacles_and_saturates() {
        let mut points = vec![[1.0, 0.0, -1.7]; 7];
        points.push([1.0, 0.0, 0.0]);
        let h = BEV_GRID.histogram(points);
        // x = 1 m is the second row from the bottom; y = 0 the first column left of the centre.
        let cell = 62 * 64 + 31;
        assert_eq!(h[cell], 1.0);
        assert!((h[64 * 64 + cell] - 0.2).abs() < 1e-6);
    }
}
