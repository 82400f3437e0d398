//! A dense voxel grid over a cloud's bounding box, built by counting sort:
//! the points of each cell are contiguous, so neighbourhood scans read memory
//! in order. The shared acceleration of the sampler, FPS and ball query.

/// Cells beyond this make clearing and scanning the grid cost more than it
/// saves; the cell size grows until the grid fits.
const MAX_CELLS: usize = 1 << 18;

pub type Xyz = [f32; 3];

/// The cubic cells of a grid over a cloud's bounding box, without its points.
#[derive(Clone, Copy, Debug)]
pub struct GridShape {
    origin: Xyz,
    cell_m: f32,
    inverse_cell_m: f32,
    dims: [usize; 3],
}

impl GridShape {
    /// Cells of at least `cell_m` over the bounds of `points` (grown when
    /// the box would need more than `MAX_CELLS` cells).
    pub fn covering(points: &[Xyz], cell_m: f32) -> Self {
        let (lo, hi) = bounds(points);
        let extent = [hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]];
        let mut cell_m = cell_m.max(1e-3);
        let dims = loop {
            let dims = extent.map(|e| (e / cell_m).floor() as usize + 1);
            if dims.iter().product::<usize>() <= MAX_CELLS {
                break dims;
            }
            cell_m *= 1.25;
        };
        Self {
            origin: lo,
            cell_m,
            inverse_cell_m: 1.0 / cell_m,
            dims,
        }
    }

    pub fn cell_m(&self) -> f32 {
        self.cell_m
    }

    pub fn cell_count(&self) -> usize {
        self.dims.iter().product()
    }

    fn coords(&self, p: &Xyz) -> [usize; 3] {
        // `as` truncates (and saturates below the origin at 0): the same as
        // floor here, without a libm call per coordinate.
        std::array::from_fn(|a| {
            (((p[a] - self.origin[a]) * self.inverse_cell_m) as usize).min(self.dims[a] - 1)
        })
    }

    pub fn cell_of(&self, p: &Xyz) -> usize {
        let [x, y, z] = self.coords(p);
        (x * self.dims[1] + y) * self.dims[2] + z
    }
}

/// A [`GridShape`] with the points bucketed into its cells.
#[derive(Clone, Debug)]
pub struct VoxelGrid {
    shape: GridShape,
    /// `cell_start[c]..cell_start[c + 1]` indexes `order` for cell `c`.
    cell_start: Vec<u32>,
    /// Point indices sorted by cell.
    order: Vec<u32>,
}

impl VoxelGrid {
    /// Buckets `points` into the cells of [`GridShape::covering`].
    pub fn build(points: &[Xyz], cell_m: f32) -> Self {
        let shape = GridShape::covering(points, cell_m);
        let mut cell_start = vec![0u32; shape.cell_count() + 1];
        let cells: Vec<u32> = points.iter().map(|p| shape.cell_of(p) as u32).collect();
        for &c in &cells {
            cell_start[c as usize + 1] += 1;
        }
        for c in 1..cell_start.len() {
            cell_start[c] += cell_start[c - 1];
        }
        let mut cursor = cell_start.clone();
        let mut order = vec![0; points.len()];
        for (i, &c) in cells.iter().enumerate() {
            order[cursor[c as usize] as usize] = i as u32;
            cursor[c as usize] += 1;
        }
        Self {
            shape,
            cell_start,
            order,
        }
    }

    pub fn cell_m(&self) -> f32 {
        self.shape.cell_m()
    }

    pub fn cell_count(&self) -> usize {
        self.cell_start.len() - 1
    }

    pub fn cell_of(&self, p: &Xyz) -> usize {
        self.shape.cell_of(p)
    }

    /// Indices of the points in cell `cell`.
    pub fn points_in(&self, cell: usize) -> &[u32] {
        &self.order[self.cell_start[cell] as usize..self.cell_start[cell + 1] as usize]
    }

    /// The cells holding at least one point.
    pub fn occupied_cells(&self) -> impl Iterator<Item = usize> + '_ {
        (0..self.cell_count()).filter(|&c| self.cell_start[c] != self.cell_start[c + 1])
    }

    /// Every cell that may hold a point within `radius` of `p`.
    pub fn cells_near(&self, p: &Xyz, radius: f32) -> impl Iterator<Item = usize> + '_ {
        let GridShape { cell_m, dims, .. } = self.shape;
        let reach = (radius / cell_m).ceil() as usize;
        let centre = self.shape.coords(p);
        let range =
            move |a: usize| centre[a].saturating_sub(reach)..=(centre[a] + reach).min(dims[a] - 1);
        let (ry, rz) = (range(1), range(2));
        range(0).flat_map(move |x| {
            let rz = rz.clone();
            ry.clone()
                .flat_map(move |y| rz.clone().map(move |z| (x * dims[1] + y) * dims[2] + z))
        })
    }
}

/// Axis-aligned bounds; a zero box at the origin for an empty cloud.
pub fn bounds(points: &[Xyz]) -> (Xyz, Xyz) {
    if points.is_empty() {
        return ([0.0; 3], [0.0; 3]);
    }
    points.iter().fold(
        ([f32::INFINITY; 3], [f32::NEG_INFINITY; 3]),
        |(lo, hi), p| {
            (
                std::array::from_fn(|a| lo[a].min(p[a])),
                std::array::from_fn(|a| hi[a].max(p[a])),
            )
        },
    )
}

pub fn distance2(a: &Xyz, b: &Xyz) -> f32 {
    let d = [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
    d[0] * d[0] + d[1] * d[1] + d[2] * d[2]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_point_is_in_exactly_its_cell() {
        let points: Vec<Xyz> = (0..500)
            .map(|i| {
                let t = i as f32;
                [
                    (t * 0.37).sin() * 20.0,
                    (t * 0.11).cos() * 15.0,
                    (t * 0.05).sin(),
                ]
            })
            .collect();
        let grid = VoxelGrid::build(&points, 1.5);
        let mut seen = vec![false; points.len()];
        for cell in grid.occupied_cells() {
            for &i in grid.points_in(cell) {
                assert_eq!(grid.cell_of(&points[i as usize]), cell);
                seen[i as usize] = true;
            }
        }
        assert!(seen.iter().all(|&s| s));
    }

    #[test]
    fn a_huge_box_grows_the_cells() {
        let points = [[0.0, 0.0, 0.0], [1000.0, 1000.0, 1000.0]];
        let grid = VoxelGrid::build(&points, 0.1);
        assert!(grid.cell_count() <= MAX_CELLS);
        assert!(grid.cell_m() > 0.1);
    }
}
