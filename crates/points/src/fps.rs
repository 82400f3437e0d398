//! Farthest point sampling, accelerated with a voxel grid.
//!
//! Vanilla FPS updates every point's distance to the chosen set at every
//! step. Here each cell keeps a box around its points and the largest of
//! their distances; a new centre can only shrink a point's distance if it is
//! nearer than that, so whole cells are skipped once the set covers them.
//! The result is the same sequence as vanilla FPS started at point 0.

use crate::grid::{distance2, VoxelGrid, Xyz};

/// Points per cell the grid aims at: few enough that updating a touched cell
/// is cheap, enough that the scan over cells stays short.
const POINTS_PER_CELL: f32 = 12.0;

struct Cell {
    start: usize,
    end: usize,
    lo: Xyz,
    hi: Xyz,
    /// Largest squared distance to the chosen set among the cell's points, and where.
    best_d2: f32,
    best: usize,
}

impl Cell {
    fn box_distance2(&self, p: &Xyz) -> f32 {
        (0..3)
            .map(|a| {
                let d = (self.lo[a] - p[a]).max(p[a] - self.hi[a]).max(0.0);
                d * d
            })
            .sum()
    }
}

/// Indices of `count` points of `points` chosen by FPS from point 0 (all of
/// them, in order, when there are no more than `count`).
pub fn farthest_point_sampling(points: &[Xyz], count: usize) -> Vec<u32> {
    if points.len() <= count {
        return (0..points.len() as u32).collect();
    }
    let grid = VoxelGrid::build(points, cell_size(points));
    // Points copied in cell order so that a cell's update reads memory in order.
    let mut sorted: Vec<Xyz> = Vec::with_capacity(points.len());
    let mut original: Vec<u32> = Vec::with_capacity(points.len());
    let mut cells = Vec::new();
    for c in grid.occupied_cells() {
        let start = sorted.len();
        for &i in grid.points_in(c) {
            sorted.push(points[i as usize]);
            original.push(i);
        }
        let (lo, hi) = crate::grid::bounds(&sorted[start..]);
        cells.push(Cell {
            start,
            end: sorted.len(),
            lo,
            hi,
            best_d2: f32::INFINITY,
            best: start,
        });
    }
    let mut min_d2 = vec![f32::INFINITY; sorted.len()];
    let mut chosen = Vec::with_capacity(count);
    let mut next = points[0];
    chosen.push(0u32);
    while chosen.len() < count {
        for cell in cells.iter_mut() {
            if cell.box_distance2(&next) >= cell.best_d2 {
                continue;
            }
            let (mut best_d2, mut best) = (f32::NEG_INFINITY, cell.start);
            for i in cell.start..cell.end {
                let d2 = min_d2[i].min(distance2(&sorted[i], &next));
                min_d2[i] = d2;
                if d2 > best_d2 {
                    (best_d2, best) = (d2, i);
                }
            }
            (cell.best_d2, cell.best) = (best_d2, best);
        }
        let Some(far) = cells
            .iter()
            .max_by(|a, b| a.best_d2.total_cmp(&b.best_d2))
            .map(|c| c.best)
        else {
            break;
        };
        next = sorted[far];
        chosen.push(original[far]);
    }
    chosen
}

/// Cell size giving about `POINTS_PER_CELL` points a cell on a LiDAR scan,
/// whose points lie on surfaces: the footprint area counts, not the volume.
fn cell_size(points: &[Xyz]) -> f32 {
    let (lo, hi) = crate::grid::bounds(points);
    let area = ((hi[0] - lo[0]) * (hi[1] - lo[1])).max(1e-6);
    (area * POINTS_PER_CELL / points.len() as f32).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn vanilla_fps(points: &[Xyz], count: usize) -> Vec<u32> {
        let mut min_d2 = vec![f32::INFINITY; points.len()];
        let mut chosen = vec![0u32];
        while chosen.len() < count {
            let last = points[*chosen.last().unwrap() as usize];
            for (d, p) in min_d2.iter_mut().zip(points) {
                *d = d.min(distance2(p, &last));
            }
            let far = (0..points.len())
                .max_by(|&a, &b| min_d2[a].total_cmp(&min_d2[b]))
                .unwrap();
            chosen.push(far as u32);
        }
        chosen
    }

    fn cloud(n: usize, seed: u32) -> Vec<Xyz> {
        let mut state = seed;
        let mut next = move || {
            state ^= state << 13;
            state ^= state >> 17;
            state ^= state << 5;
            state as f32 / u32::MAX as f32
        };
        (0..n)
            .map(|_| [next() * 40.0 - 20.0, next() * 30.0 - 15.0, next() * 3.0])
            .collect()
    }

    #[test]
    fn agrees_with_vanilla_fps() {
        for (n, m, seed) in [(300, 40, 7), (1000, 250, 11), (64, 63, 3)] {
            let points = cloud(n, seed);
            let fast = farthest_point_sampling(&points, m);
            assert_eq!(fast, vanilla_fps(&points, m.min(n)), "n={n} m={m}");
        }
    }

    #[test]
    fn takes_everything_from_a_small_cloud() {
        let points = cloud(10, 5);
        assert_eq!(
            farthest_point_sampling(&points, 20),
            (0..10).collect::<Vec<_>>()
        );
        assert!(farthest_point_sampling(&[], 5).is_empty());
    }
}
