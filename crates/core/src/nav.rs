//! The navigation contract: what a navigation model decides for a frame, in
//! the ego frame of that frame, and the sizes every stage agrees on. The
//! data's targets, the network's head, evaluation and the runtime all read
//! these (docs/targets.md).

use serde::Serialize;

/// Waypoints at frames t + 2k, k = 1..=10: about 2 s ahead at 10 Hz.
pub const WAYPOINTS: usize = 10;
/// Frames between waypoints.
pub const WAYPOINT_STRIDE: usize = 2;
/// Frames after t that the waypoints reach.
pub const HORIZON: usize = WAYPOINTS * WAYPOINT_STRIDE;
/// The high-level commands, in the order of their index.
pub const COMMAND_NAMES: [&str; 4] = ["straight", "left", "right", "stop"];
pub const COMMANDS: usize = COMMAND_NAMES.len();
/// A relative pose: translation (m), rotation vector (rad).
pub const POSE_DOF: usize = 6;
/// The LiDAR motions (each scan registered onto the one before) a sample
/// carries into its last frame: eight, because the change of speed from
/// registrations a centimetre apart needs a window to average over
/// (docs/network.md, "The motion history").
pub const MOTIONS: usize = 8;
/// BEV cell classes: free, static obstacle, dynamic obstacle.
pub const BEV_CLASSES: usize = 3;
/// The goal point, as a global planner gives it, lies this far ahead along
/// the route. An arc through a point `d` ahead cuts a curve of radius `R` by
/// about `d^2 / 2R`: with 30 m, the goal-arc baseline cut a gentle curve by
/// 1.6 m in closed loop, into parked cars (docs/driving.md).
pub const GOAL_DISTANCE_M: f32 = 20.0;
/// Height of the KITTI Velodyne above the road, metres.
pub const SENSOR_HEIGHT_M: f32 = 1.73;

/// Ego `(x, y)` metres of the frames t + 2k, k = 1..=10.
pub type Waypoints = [[f32; 2]; WAYPOINTS];
/// `dT_t = T_{t-1}^-1 T_t`: translation (m), rotation vector (rad).
pub type RelativePose = [f32; POSE_DOF];

/// A square bird's-eye-view grid in the ego frame that reads as a map with
/// the driving direction up: row 0 is the farthest ahead, column 0 the
/// leftmost; cell `(row, col)` covers `x` in
/// `x_min_m + [n - 1 - row, n - row) * cell_m` and `y` in
/// `y_min_m + [n - 1 - col, n - col) * cell_m`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BevGeometry {
    pub x_min_m: f32,
    pub y_min_m: f32,
    pub cell_m: f32,
    pub cells: usize,
}

/// The grid of the BEV ground truth and of the network's BEV output: 0..48 m
/// ahead, -24..24 m sideways, 0.75 m cells.
pub const BEV: BevGeometry = BevGeometry {
    x_min_m: 0.0,
    y_min_m: -24.0,
    cell_m: 0.75,
    cells: 64,
};

impl BevGeometry {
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

    /// The far edge ahead, metres.
    pub fn x_max_m(&self) -> f32 {
        self.x_min_m + self.cells as f32 * self.cell_m
    }

    /// The left edge, metres.
    pub fn y_max_m(&self) -> f32 {
        self.y_min_m + self.cells as f32 * self.cell_m
    }

    /// Cells of the whole grid.
    pub fn len(&self) -> usize {
        self.cells * self.cells
    }

    pub fn is_empty(&self) -> bool {
        self.cells == 0
    }
}

/// What a navigation model decides for one frame.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Decision {
    pub waypoints: Waypoints,
    /// Index into [`COMMAND_NAMES`].
    pub command: usize,
    pub relative_pose: RelativePose,
    /// (camera, LiDAR) reliability scores, for models that fuse by reliability.
    pub reliability: Option<[f32; 2]>,
    /// (camera, LiDAR) fusion weights, for models that fuse by reliability.
    pub fusion_weights: Option<[f32; 2]>,
    /// Classes of the [`BEV`] grid, row-major, if predicted; scored per
    /// frame and drawn, too bulky for JSON lines.
    #[serde(skip)]
    pub bev: Option<Vec<u8>>,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cells_follow_the_documented_convention() {
        assert_eq!(BEV.cell_of(0.1, -23.9), Some((63, 63)));
        assert_eq!(BEV.cell_of(47.9, 23.9), Some((0, 0)));
        assert_eq!(BEV.cell_of(-0.1, 0.0), None);
        assert_eq!(BEV.cell_of(10.0, 24.0), None);
        let (x, y) = BEV.cell_centre(2, 32);
        assert_eq!(BEV.cell_of(x, y), Some((2, 32)));
        assert_eq!(BEV.with_cells(16).cell_of(47.0, 0.0), Some((0, 7)));
    }
}
