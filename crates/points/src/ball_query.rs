//! Ball query on a voxel grid: for each centre, its `k` nearest points within
//! a radius, nearest first, padded to `k` with a validity mask.

use crate::grid::{distance2, VoxelGrid, Xyz};

/// Fixed-size neighbourhoods: row `i` is `index[i * k..(i + 1) * k]`.
#[derive(Clone, Debug, PartialEq)]
pub struct Neighbourhoods {
    pub k: usize,
    /// Indices into the queried points; padding repeats the nearest one (or 0
    /// when a centre has no neighbour), so every index can be gathered.
    pub index: Vec<u32>,
    pub valid: Vec<bool>,
}

impl Neighbourhoods {
    pub fn len(&self) -> usize {
        self.index.len() / self.k.max(1)
    }

    pub fn is_empty(&self) -> bool {
        self.index.is_empty()
    }
}

/// The `k` nearest of `points` within `radius_m` of each centre. Unlike the
/// first-found rule of the original PointNet++, nearest-first keeps the
/// neighbourhood centred when a ball holds more than `k` points.
pub fn ball_query(points: &[Xyz], centres: &[Xyz], radius_m: f32, k: usize) -> Neighbourhoods {
    let grid = VoxelGrid::build(points, radius_m);
    let r2 = radius_m * radius_m;
    let mut index = Vec::with_capacity(centres.len() * k);
    let mut valid = Vec::with_capacity(centres.len() * k);
    let mut found: Vec<(f32, u32)> = Vec::new();
    for c in centres {
        found.clear();
        for cell in grid.cells_near(c, radius_m) {
            for &i in grid.points_in(cell) {
                let d2 = distance2(&points[i as usize], c);
                if d2 <= r2 {
                    found.push((d2, i));
                }
            }
        }
        let by_distance = |a: &(f32, u32), b: &(f32, u32)| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1));
        if found.len() > k {
            found.select_nth_unstable_by(k - 1, by_distance);
            found.truncate(k);
        }
        found.sort_unstable_by(by_distance);
        let pad = found.first().map_or(0, |f| f.1);
        for j in 0..k {
            index.push(found.get(j).map_or(pad, |f| f.1));
            valid.push(j < found.len());
        }
    }
    Neighbourhoods { k, index, valid }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn brute_force(points: &[Xyz], c: &Xyz, radius: f32, k: usize) -> Vec<u32> {
        let mut all: Vec<(f32, u32)> = points
            .iter()
            .enumerate()
            .map(|(i, p)| (distance2(p, c), i as u32))
            .filter(|(d2, _)| *d2 <= radius * radius)
            .collect();
        all.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        all.into_iter().take(k).map(|(_, i)| i).collect()
    }

    #[test]
    fn agrees_with_brute_force() {
        let points: Vec<Xyz> = (0..800)
            .map(|i| {
                let t = i as f32;
                [
                    (t * 1.37).sin() * 10.0,
                    (t * 0.71).cos() * 8.0,
                    (t * 0.29).sin(),
                ]
            })
            .collect();
        let centres: Vec<Xyz> = points
            .iter()
            .step_by(37)
            .copied()
            .chain([[50.0, 0.0, 0.0]])
            .collect();
        for (radius, k) in [(1.0, 8), (2.5, 16), (0.3, 4)] {
            let n = ball_query(&points, &centres, radius, k);
            assert_eq!(n.len(), centres.len());
            for (row, c) in centres.iter().enumerate() {
                let expected = brute_force(&points, c, radius, k);
                let got = &n.index[row * k..row * k + expected.len()];
                assert_eq!(got, &expected[..], "radius {radius} row {row}");
                let mask = &n.valid[row * k..(row + 1) * k];
                assert_eq!(mask.iter().filter(|&&v| v).count(), expected.len());
            }
        }
    }
}
