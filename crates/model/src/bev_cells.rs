//! The coarse BEV cells the fusion aggregates into: the road point under
//! each cell (where the image is sampled) and the mean of the LiDAR point
//! features falling in each cell (a scatter-add in tensor ops).

use burn::prelude::*;
use burn::tensor::IndexingUpdateOp;
use fusenav_core::nav::{BEV, SENSOR_HEIGHT_M};

/// Cells a side of the fused BEV map (3 m cells over the 48 m grid); the
/// head upsamples it to the 64 x 64 output.
pub const BEV_FEATURE_CELLS: usize = 16;
/// The road under the Velodyne, where the image is sampled for each BEV cell.
const GROUND_Z_M: f32 = -SENSOR_HEIGHT_M;

/// `[F, 256, 3]` points on the road at the centre of each BEV feature cell.
pub(crate) fn ground_cells(frames: usize, device: &Device) -> Tensor<3> {
    let grid = BEV.with_cells(BEV_FEATURE_CELLS);
    let cells = BEV_FEATURE_CELLS * BEV_FEATURE_CELLS;
    let xyz: Vec<f32> = (0..cells)
        .flat_map(|c| {
            let (x, y) = grid.cell_centre(c / BEV_FEATURE_CELLS, c % BEV_FEATURE_CELLS);
            [x, y, GROUND_Z_M]
        })
        .collect();
    Tensor::<2>::from_data(TensorData::new(xyz, [cells, 3]), device)
        .unsqueeze_dim::<3>(0)
        .repeat_dim(0, frames)
}

/// Mean of point features per BEV feature cell, and which cells have any.
///
/// # Shapes
/// `features [F, M, C]`, `xyz [F, M, 3]`, `mask [F, M]` -> `[F, 256, C]`, `[F, 256]`
pub(crate) fn scatter_to_cells(
    features: Tensor<3>,
    xyz: Tensor<3>,
    mask: Tensor<2>,
) -> (Tensor<3>, Tensor<2>) {
    let [f, m, c] = features.dims();
    let device = features.device();
    let grid = BEV.with_cells(BEV_FEATURE_CELLS);
    let cells = BEV_FEATURE_CELLS * BEV_FEATURE_CELLS;
    // One spare slot per frame collects the points outside the grid.
    let slots = cells + 1;
    let x = xyz.clone().slice([0..f, 0..m, 0..1]).reshape([f, m]);
    let y = xyz.slice([0..f, 0..m, 1..2]).reshape([f, m]);
    let from_near = ((x.clone() - grid.x_min_m as f64) / grid.cell_m as f64).floor();
    let from_right = ((y.clone() - grid.y_min_m as f64) / grid.cell_m as f64).floor();
    let n = BEV_FEATURE_CELLS as f64;
    let inside = mask
        .greater_elem(0.5)
        .bool_and(from_near.clone().greater_equal_elem(0.0))
        .bool_and(from_near.clone().lower_elem(n))
        .bool_and(from_right.clone().greater_equal_elem(0.0))
        .bool_and(from_right.clone().lower_elem(n));
    // Row 0 is the farthest, column 0 the leftmost (see `fusenav_points::bev`).
    let cell = ((from_near.neg() + (n - 1.0)) * n + (from_right.neg() + (n - 1.0))).mask_where(
        inside.clone().bool_not(),
        Tensor::full([f, m], cells as f32, &device),
    );
    let offsets = Tensor::<1, Int>::arange(0..f as i64, &device).reshape([f, 1]) * (slots as i64);
    let index = (cell.int() + offsets).reshape([f * m]);
    let sums = Tensor::zeros([f * slots, c], &device).select_assign(
        0,
        index.clone(),
        features.reshape([f * m, c]),
        IndexingUpdateOp::Add,
    );
    let counts = Tensor::zeros([f * slots, 1], &device).select_assign(
        0,
        index,
        inside.float().reshape([f * m, 1]),
        IndexingUpdateOp::Add,
    );
    let sums = sums.reshape([f, slots, c]).slice([0..f, 0..cells, 0..c]);
    let counts = counts.reshape([f, slots, 1]).slice([0..f, 0..cells, 0..1]);
    let occupied = counts.clone().greater_elem(0.5).float().reshape([f, cells]);
    (sums / counts.clamp_min(1.0), occupied)
}
