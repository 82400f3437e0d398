//! The density/complexity-adaptive sampler: the cloud is cut into regions
//! (voxels of `region_m`), and each region's share of the point budget grows
//! with its point count (sub-linearly, so that sparse far regions keep some
//! points) and with its curvature (surface variation of its covariance), so
//! that edges, poles and objects keep more points than flat ground.

use crate::grid::{VoxelGrid, Xyz};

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
    let mut chosen = match config.mode {
        SamplingMode::Uniform => evenly_spaced(points.len(), config.budget)
            .map(|i| i as u32)
            .collect(),
        SamplingMode::Adaptive => adaptive(points, config),
    };
    chosen.sort_unstable();
    chosen
}

fn adaptive(points: &[Xyz], config: &SamplerConfig) -> Vec<u32> {
    let grid = VoxelGrid::build(points, config.region_m);
    let regions: Vec<&[u32]> = grid.occupied_cells().map(|c| grid.points_in(c)).collect();
    let weights: Vec<f64> = regions
        .iter()
        .map(|members| {
            let curvature = surface_variation(points, members);
            (members.len() as f64).powf(f64::from(config.density_exponent))
                * (1.0 + f64::from(config.curvature_gain) * 3.0 * f64::from(curvature))
        })
        .collect();
    let counts: Vec<usize> = regions.iter().map(|m| m.len()).collect();
    let quotas = allocate(&weights, &counts, config.budget);
    regions
        .iter()
        .zip(quotas)
        .flat_map(|(members, q)| evenly_spaced(members.len(), q).map(|j| members[j]))
        .collect()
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

/// `l_min / (l0 + l1 + l2)` of the members' covariance; 0 for fewer than 3 points.
fn surface_variation(points: &[Xyz], members: &[u32]) -> f32 {
    if members.len() < 3 {
        return 0.0;
    }
    let n = members.len() as f64;
    let mut sum = [0.0f64; 3];
    let mut outer = [0.0f64; 6];
    for &i in members {
        let p = points[i as usize].map(f64::from);
        for a in 0..3 {
            sum[a] += p[a];
        }
        outer[0] += p[0] * p[0];
        outer[1] += p[1] * p[1];
        outer[2] += p[2] * p[2];
        outer[3] += p[0] * p[1];
        outer[4] += p[0] * p[2];
        outer[5] += p[1] * p[2];
    }
    let m = sum.map(|s| s / n);
    let cov = [
        outer[0] / n - m[0] * m[0],
        outer[1] / n - m[1] * m[1],
        outer[2] / n - m[2] * m[2],
        outer[3] / n - m[0] * m[1],
        outer[4] / n - m[0] * m[2],
        outer[5] / n - m[1] * m[2],
    ];
    let eigen = symmetric_eigenvalues(cov);
    let trace: f64 = eigen.iter().map(|l| l.max(0.0)).sum();
    if trace <= 1e-12 {
        0.0
    } else {
        (eigen[0].max(0.0) / trace) as f32
    }
}

/// Ascending eigenvalues of the symmetric matrix `[xx, yy, zz, xy, xz, yz]`
/// in closed form (the trigonometric solution of the characteristic cubic).
pub fn symmetric_eigenvalues([xx, yy, zz, xy, xz, yz]: [f64; 6]) -> [f64; 3] {
    let off = xy * xy + xz * xz + yz * yz;
    if off <= 1e-18 {
        let mut d = [xx, yy, zz];
        d.sort_by(f64::total_cmp);
        return d;
    }
    let q = (xx + yy + zz) / 3.0;
    let p = (((xx - q).powi(2) + (yy - q).powi(2) + (zz - q).powi(2) + 2.0 * off) / 6.0).sqrt();
    let b = [
        (xx - q) / p,
        (yy - q) / p,
        (zz - q) / p,
        xy / p,
        xz / p,
        yz / p,
    ];
    let det_b = b[0] * (b[1] * b[2] - b[5] * b[5]) - b[3] * (b[3] * b[2] - b[5] * b[4])
        + b[4] * (b[3] * b[5] - b[1] * b[4]);
    let phi = (det_b / 2.0).clamp(-1.0, 1.0).acos() / 3.0;
    let largest = q + 2.0 * p * phi.cos();
    let smallest = q + 2.0 * p * (phi + 2.0 * std::f64::consts::FRAC_PI_3).cos();
    [smallest, 3.0 * q - largest - smallest, largest]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn closed_form_eigenvalues_match_nalgebra() {
        let m = nalgebra::Matrix3::new(4.0, 1.0, 0.5, 1.0, 3.0, 0.2, 0.5, 0.2, 1.0);
        let mut expected: Vec<f64> = m.symmetric_eigenvalues().iter().copied().collect();
        expected.sort_by(f64::total_cmp);
        let got = symmetric_eigenvalues([4.0, 3.0, 1.0, 1.0, 0.5, 0.2]);
        for (g, e) in got.iter().zip(&expected) {
            assert!((g - e).abs() < 1e-9, "{got:?} vs {expected:?}");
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
