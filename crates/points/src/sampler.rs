//! The density/complexity-adaptive sampler: the cloud is cut into regions
//! (voxels of `region_m`), and each region's share of the point budget grows
//! with its point count (sub-linearly, so that sparse far regions keep some
//! points) and with its curvature (surface variation of its covariance), so
//! that edges, poles and objects keep more points than flat ground.

use crate::covariance::{symmetric_eigenvalues, Moments};
use crate::grid::{GridShape, Xyz};

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SamplingMode {
    /// Quota per region from density and curvature (the paper's dynamic sampling).
    Adaptive,
    /// Evenly spaced points in scan order (plain PointNet++'s fixed sampling).
    Uniform,
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SamplerConfig {
    pub mode: SamplingMode,
    /// Points kept in all.
    pub budget: usize,
    pub region_m: f32,
    /// Quota ~ count^density_exponent: 1 keeps the raw density, 0 makes
    /// every region equal.
    pub density_exponent: f32,
    /// Quota ~ 1 + curvature_gain * curvature / (1/3), curvature in [0, 1/3].
    pub curvature_gain: f32,
}

impl Default for SamplerConfig {
    fn default() -> Self {
        Self {
            mode: SamplingMode::Adaptive,
            budget: 4096,
            region_m: 2.0,
            density_exponent: 0.7,
            curvature_gain: 3.0,
        }
    }
}

/// Indices of at most `config.budget` points of `points`, ascending.
pub fn sample(points: &[Xyz], config: &SamplerConfig) -> Vec<u32> {
    if points.len() <= config.budget {
        return (0..points.len() as u32).collect();
    }
    match config.mode {
        SamplingMode::Uniform => evenly_spaced(points.len(), config.budget)
            .map(|i| i as u32)
            .collect(),
        SamplingMode::Adaptive => adaptive(points, config),
    }
}

/// Two passes over the points in scan order, no bucketing: the first sums
/// each region's moments, the second takes each region's evenly spaced
/// members as they come, so the indices come out ascending.
fn adaptive(points: &[Xyz], config: &SamplerConfig) -> Vec<u32> {
    let shape = GridShape::covering(points, config.region_m);
    // Regions numbered as first seen; `u32::MAX` marks an empty cell.
    let mut region_of_cell = vec![u32::MAX; shape.cell_count()];
    let mut cell_of_region = Vec::new();
    let mut moments: Vec<Moments> = Vec::new();
    let region_of_point: Vec<u32> = points
        .iter()
        .map(|p| {
            let cell = shape.cell_of(p);
            let mut region = region_of_cell[cell];
            if region == u32::MAX {
                region = moments.len() as u32;
                region_of_cell[cell] = region;
                cell_of_region.push(cell);
                moments.push(Moments::default());
            }
            moments[region as usize].add(p);
            region
        })
        .collect();
    // The quotas are split over the regions in cell order.
    let mut by_cell: Vec<u32> = (0..moments.len() as u32).collect();
    by_cell.sort_unstable_by_key(|&r| cell_of_region[r as usize]);
    let weights: Vec<f64> = by_cell
        .iter()
        .map(|&r| region_weight(&moments[r as usize], config))
        .collect();
    let counts: Vec<usize> = by_cell
        .iter()
        .map(|&r| moments[r as usize].count as usize)
        .collect();
    let mut quota_of_region = vec![0; moments.len()];
    for (&r, q) in by_cell
        .iter()
        .zip(allocate(&weights, &counts, config.budget))
    {
        quota_of_region[r as usize] = q;
    }
    let mut picks: Vec<EvenPicks> = moments
        .iter()
        .zip(quota_of_region)
        .map(|(m, quota)| EvenPicks::new(m.count as usize, quota))
        .collect();
    let mut chosen = Vec::with_capacity(config.budget);
    for (i, &r) in region_of_point.iter().enumerate() {
        if picks[r as usize].take_next() {
            chosen.push(i as u32);
        }
    }
    chosen
}

/// The picks of [`evenly_spaced`] made one member at a time, in order.
#[derive(Clone, Copy, Debug, Default)]
struct EvenPicks {
    step: f64,
    quota: u32,
    taken: u32,
    seen: u32,
    /// The member the next pick falls on (`u32::MAX` once all are taken).
    next: u32,
}

impl EvenPicks {
    fn new(len: usize, quota: usize) -> Self {
        let mut picks = Self {
            step: len as f64 / quota.max(1) as f64,
            quota: quota.min(len) as u32,
            ..Self::default()
        };
        picks.next = picks.position();
        picks
    }

    fn position(&self) -> u32 {
        if self.taken < self.quota {
            ((f64::from(self.taken) + 0.5) * self.step) as u32
        } else {
            u32::MAX
        }
    }

    /// Whether the region's next member is one of its picks.
    fn take_next(&mut self) -> bool {
        let take = self.seen == self.next;
        if take {
            self.taken += 1;
            self.next = self.position();
        }
        self.seen += 1;
        take
    }
}

/// Splits `budget` over regions in proportion to `weights`, no region given
/// more than its `counts`: the scale is found by bisection (water filling),
/// the remainder handed out by largest fractional part.
pub fn allocate(weights: &[f64], counts: &[usize], budget: usize) -> Vec<usize> {
    let total = |s: f64| -> f64 {
        weights
            .iter()
            .zip(counts)
            .map(|(w, &n)| (s * w).min(n as f64))
            .sum()
    };
    let (mut lo, mut hi) = (0.0, 1.0);
    while total(hi) < budget as f64 && hi < 1e12 {
        hi *= 2.0;
    }
    for _ in 0..60 {
        let mid = 0.5 * (lo + hi);
        if total(mid) < budget as f64 {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    let exact: Vec<f64> = weights
        .iter()
        .zip(counts)
        .map(|(w, &n)| (hi * w).min(n as f64))
        .collect();
    let mut quotas: Vec<usize> = exact.iter().map(|e| e.floor() as usize).collect();
    let given: usize = quotas.iter().sum();
    let mut by_fraction: Vec<usize> = (0..quotas.len())
        .filter(|&r| quotas[r] < counts[r])
        .collect();
    by_fraction
        .sort_by(|&a, &b| (exact[b] - exact[b].floor()).total_cmp(&(exact[a] - exact[a].floor())));
    for &r in by_fraction.iter().take(budget.saturating_sub(given)) {
        quotas[r] += 1;
    }
    quotas
}

/// `count` positions spread evenly over `0..len`.
fn evenly_spaced(len: usize, count: usize) -> impl Iterator<Item = usize> {
    let step = len as f64 / count.max(1) as f64;
    (0..count.min(len)).map(move |i| ((i as f64 + 0.5) * step) as usize)
}

/// A region's share of the budget before the water filling: its count to
/// the density exponent, raised with its curvature.
fn region_weight(moments: &Moments, config: &SamplerConfig) -> f64 {
    f64::from(moments.count).powf(f64::from(config.density_exponent))
        * (1.0 + f64::from(config.curvature_gain) * 3.0 * f64::from(surface_variation(moments)))
}

/// `l_min / (l0 + l1 + l2)` of a region's covariance; 0 for fewer than 3 points.
fn surface_variation(moments: &Moments) -> f32 {
    if moments.count < 3 {
        return 0.0;
    }
    let eigen = symmetric_eigenvalues(moments.covariance());
    let trace: f64 = eigen.iter().map(|l| l.max(0.0)).sum();
    if trace <= 1e-12 {
        0.0
    } else {
        (eigen[0].max(0.0) / trace) as f32
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The bucketed form of the adaptive rule: each region's members
    /// gathered in scan order, its quota taken evenly spaced among them.
    fn bucketed_reference(points: &[Xyz], config: &SamplerConfig) -> Vec<u32> {
        let grid = crate::grid::VoxelGrid::build(points, config.region_m);
        let regions: Vec<&[u32]> = grid.occupied_cells().map(|c| grid.points_in(c)).collect();
        let weights: Vec<f64> = regions
            .iter()
            .map(|members| {
                let mut m = Moments::default();
                members.iter().for_each(|&i| m.add(&points[i as usize]));
                region_weight(&m, config)
            })
            .collect();
        let counts: Vec<usize> = regions.iter().map(|m| m.len()).collect();
        let mut chosen: Vec<u32> = regions
            .iter()
            .zip(allocate(&weights, &counts, config.budget))
            .flat_map(|(members, q)| evenly_spaced(members.len(), q).map(|j| members[j]))
            .collect();
        chosen.sort_unstable();
        chosen
    }

    #[test]
    fn streaming_picks_are_those_of_the_bucketed_rule() {
        let mut seed = 7u32;
        let mut uniform = move || {
            seed = seed.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
            (seed >> 8) as f32 / (1 << 24) as f32
        };
        // A ring of ground and clustered objects, as a sweep sees them.
        let points: Vec<Xyz> = (0..20_000)
            .map(|i| {
                let angle = i as f32 * 0.013;
                let range = 3.0 + 40.0 * uniform() * uniform();
                let z = if i % 5 == 0 { 2.0 * uniform() } else { -1.7 };
                [range * angle.cos(), range * angle.sin(), z]
            })
            .collect();
        for budget in [500, 4096, 15_000] {
            let config = SamplerConfig {
                budget,
                ..SamplerConfig::default()
            };
            let chosen = sample(&points, &config);
            assert_eq!(chosen.len(), budget);
            assert_eq!(
                chosen,
                bucketed_reference(&points, &config),
                "budget {budget}"
            );
        }
    }

    #[test]
    fn allocation_fills_the_budget_without_exceeding_any_region() {
        let quotas = allocate(&[1.0, 2.0, 10.0], &[100, 100, 5], 60);
        assert_eq!(quotas.iter().sum::<usize>(), 60);
        assert_eq!(quotas[2], 5);
        assert!(quotas[1] > quotas[0]);
    }

    /// Three regions 10 m apart: a dense flat patch, a sparse flat patch and a
    /// sparse curved one (a pole: points scattered in a volume).
    #[test]
    fn dense_and_curved_regions_get_more_points() {
        let mut points = Vec::new();
        let patch = |x0: f32, n: usize, curved: bool, out: &mut Vec<Xyz>| {
            let side = (n as f32).sqrt().ceil() as usize;
            for i in 0..n {
                let (u, v) = (
                    (i % side) as f32 / side as f32,
                    (i / side) as f32 / side as f32,
                );
                let z = if curved {
                    ((i * 7919) % 97) as f32 / 97.0 * 1.5
                } else {
                    0.0
                };
                out.push([x0 + 1.5 * u, 1.5 * v, z]);
            }
        };
        patch(0.0, 2000, false, &mut points);
        patch(10.0, 200, false, &mut points);
        patch(20.0, 200, true, &mut points);
        let config = SamplerConfig {
            budget: 300,
            region_m: 2.0,
            ..SamplerConfig::default()
        };
        let chosen = sample(&points, &config);
        assert_eq!(chosen.len(), 300);
        let count_in = |x0: f32| {
            chosen
                .iter()
                .filter(|&&i| (points[i as usize][0] - x0).abs() < 2.0)
                .count()
        };
        let (dense, sparse_flat, sparse_curved) = (count_in(0.5), count_in(10.5), count_in(20.5));
        assert!(dense > sparse_flat, "{dense} vs {sparse_flat}");
        assert!(
            sparse_curved > sparse_flat,
            "{sparse_curved} vs {sparse_flat}"
        );
        // Sub-linear in density: the sparse flat patch keeps more than its raw share.
        assert!(sparse_flat as f32 / 300.0 > 200.0 / 2400.0);
    }
}
