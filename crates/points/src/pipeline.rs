//! One frame's point preprocessing, in the order the point branch consumes
//! it: crop, adaptive sampling, then per set-abstraction level farthest
//! point sampling of centres, ball query and neighbourhood geometry. Every
//! array has a fixed size with a validity mask; valid entries come first.

use fusenav_kitti::VeloPoint;

use crate::ball_query::{ball_query, Neighbourhoods};
use crate::bev::{histogram, BEV};
use crate::error::PointsError;
use crate::fps::farthest_point_sampling;
use crate::grid::Xyz;
use crate::local_frame::neighbourhood_geometry;
use crate::quality::LidarQuality;
use crate::registration::RegistrationConfig;
use crate::sampler::{sample, SamplerConfig};

/// Per point: x / 40, y / 40, z / 4 (metres), reflectance.
pub const POINT_FEATURES: usize = 4;

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LevelConfig {
    pub centres: usize,
    pub radius_m: f32,
    pub neighbours: usize,
}

#[derive(Clone, Debug, PartialEq)]
pub struct PreprocessConfig {
    pub min_range_m: f32,
    pub max_range_m: f32,
    pub sampler: SamplerConfig,
    pub levels: Vec<LevelConfig>,
    /// Of consecutive scans, for the motion prior.
    pub registration: RegistrationConfig,
}

impl Default for PreprocessConfig {
    fn default() -> Self {
        Self {
            min_range_m: 1.0,
            max_range_m: 80.0,
            sampler: SamplerConfig::default(),
            levels: vec![
                LevelConfig {
                    centres: 512,
                    radius_m: 2.0,
                    neighbours: 16,
                },
                LevelConfig {
                    centres: 128,
                    radius_m: 4.0,
                    neighbours: 16,
                },
            ],
            registration: RegistrationConfig::default(),
        }
    }
}

impl PreprocessConfig {
    pub fn validate(&self) -> Result<(), PointsError> {
        if !(self.min_range_m >= 0.0 && self.max_range_m > self.min_range_m) {
            return Err(PointsError::RangeCrop {
                min: self.min_range_m,
                max: self.max_range_m,
            });
        }
        if self.sampler.budget == 0 {
            return Err(PointsError::EmptyBudget);
        }
        let mut previous = self.sampler.budget;
        for (level, l) in self.levels.iter().enumerate() {
            if l.centres == 0
                || l.centres > previous
                || l.neighbours == 0
                || !l.radius_m.is_finite()
                || l.radius_m <= 0.0
            {
                return Err(PointsError::Level {
                    level,
                    centres: l.centres,
                    previous,
                    neighbours: l.neighbours,
                    radius_m: l.radius_m,
                });
            }
            previous = l.centres;
        }
        Ok(())
    }
}

/// One set-abstraction level: centres chosen from the previous set (the
/// sampled points for level 0) and their neighbourhoods in it.
#[derive(Clone, Debug, PartialEq)]
pub struct PreparedLevel {
    pub radius_m: f32,
    /// `[centres]` indices into the previous set.
    pub centre_index: Vec<u32>,
    pub centre_xyz: Vec<Xyz>,
    pub centre_valid: Vec<bool>,
    /// `[centres * k]` indices into the previous set.
    pub neighbours: Neighbourhoods,
    /// `[centres * k * GEOMETRY_FEATURES]`.
    pub geometry: Vec<f32>,
}

#[derive(Clone, Debug, PartialEq)]
pub struct PreparedPoints {
    /// `[budget]` sampled points (zeros past the valid ones).
    pub xyz: Vec<Xyz>,
    /// `[budget * POINT_FEATURES]`.
    pub features: Vec<f32>,
    pub valid: Vec<bool>,
    pub levels: Vec<PreparedLevel>,
    /// Statistics of the cropped scan.
    pub quality: LidarQuality,
    /// `[BEV_HISTOGRAM_CHANNELS, 64, 64]` of every cropped point.
    pub bev_histogram: Vec<f32>,
}

/// The points with a finite range in `[min_range_m, max_range_m]`.
pub fn crop(points: &[VeloPoint], min_range_m: f32, max_range_m: f32) -> Vec<VeloPoint> {
    let (lo2, hi2) = (min_range_m * min_range_m, max_range_m * max_range_m);
    // Reserved for the whole scan: most points stay, and a growing vector
    // would copy (and fault in) its megabytes again at every doubling.
    let mut kept = Vec::with_capacity(points.len());
    kept.extend(points.iter().filter(|p| {
        let r2 = p.x * p.x + p.y * p.y + p.z * p.z;
        p.is_finite() && r2 >= lo2 && r2 <= hi2
    }));
    kept
}

/// Everything the point branch gathers from, for one scan (possibly empty).
pub fn preprocess(
    scan: &[VeloPoint],
    config: &PreprocessConfig,
) -> Result<PreparedPoints, PointsError> {
    config.validate()?;
    let cropped = crop(scan, config.min_range_m, config.max_range_m);
    let quality = LidarQuality::measure(&cropped);
    let bev_histogram = histogram(&BEV, cropped.iter().map(VeloPoint::xyz));
    let all_xyz: Vec<Xyz> = cropped.iter().map(VeloPoint::xyz).collect();
    let kept = sample(&all_xyz, &config.sampler);
    let budget = config.sampler.budget;
    let mut xyz = vec![[0.0; 3]; budget];
    let mut features = vec![0.0; budget * crate::POINT_FEATURES];
    for (slot, &i) in kept.iter().enumerate() {
        let p = cropped[i as usize];
        xyz[slot] = p.xyz();
        features[slot * POINT_FEATURES..][..POINT_FEATURES].copy_from_slice(&[
            p.x / 40.0,
            p.y / 40.0,
            p.z / 4.0,
            p.reflectance,
        ]);
    }
    let mut valid = vec![false; budget];
    valid[..kept.len()].fill(true);

    let mut levels = Vec::with_capacity(config.levels.len());
    let mut previous: Vec<Xyz> = xyz[..kept.len()].to_vec();
    for level in &config.levels {
        let prepared = prepare_level(&previous, level);
        previous = prepared
            .centre_xyz
            .iter()
            .zip(&prepared.centre_valid)
            .filter(|(_, &v)| v)
            .map(|(p, _)| *p)
            .collect();
        levels.push(prepared);
    }
    Ok(PreparedPoints {
        xyz,
        features,
        valid,
        levels,
        quality,
        bev_histogram,
    })
}

fn prepare_level(points: &[Xyz], level: &LevelConfig) -> PreparedLevel {
    let chosen = farthest_point_sampling(points, level.centres);
    let mut centre_index = vec![0u32; level.centres];
    centre_index[..chosen.len()].copy_from_slice(&chosen);
    let mut centre_valid = vec![false; level.centres];
    centre_valid[..chosen.len()].fill(true);
    let found: Vec<Xyz> = chosen.iter().map(|&i| points[i as usize]).collect();
    let mut neighbours = ball_query(points, &found, level.radius_m, level.neighbours);
    let mut geometry = neighbourhood_geometry(points, &found, &neighbours, level.radius_m);
    let missing = level.centres - chosen.len();
    neighbours
        .index
        .extend(std::iter::repeat_n(0, missing * level.neighbours));
    neighbours
        .valid
        .extend(std::iter::repeat_n(false, missing * level.neighbours));
    geometry.resize(
        level.centres * level.neighbours * crate::GEOMETRY_FEATURES,
        0.0,
    );
    let mut centre_xyz = found;
    centre_xyz.resize(level.centres, [0.0; 3]);
    PreparedLevel {
        radius_m: level.radius_m,
        centre_index,
        centre_xyz,
        centre_valid,
        neighbours,
        geometry,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::GEOMETRY_FEATURES;

    fn ring_scan(n: usize) -> Vec<VeloPoint> {
        (0..n)
            .map(|i| {
                let a = i as f32 * 0.01;
                let r = 5.0 + (i % 50) as f32;
                VeloPoint {
                    x: r * a.cos(),
                    y: r * a.sin(),
                    z: -1.7 + (i % 7) as f32 * 0.1,
                    reflectance: 0.3,
                }
            })
            .collect()
    }

    #[test]
    fn arrays_have_fixed_sizes_and_valid_entries_first() {
        let config = PreprocessConfig::default();
        let prepared = preprocess(&ring_scan(20_000), &config).unwrap();
        assert_eq!(prepared.xyz.len(), 4096);
        assert!(prepared.valid.iter().all(|&v| v));
        for (l, level) in prepared.levels.iter().zip(&config.levels) {
            assert_eq!(l.centre_index.len(), level.centres);
            assert_eq!(l.neighbours.index.len(), level.centres * level.neighbours);
            assert_eq!(
                l.geometry.len(),
                level.centres * level.neighbours * GEOMETRY_FEATURES
            );
            // Nearest first: each centre is its own first neighbour.
            assert_eq!(l.neighbours.index[0], l.centre_index[0]);
        }
    }

    #[test]
    fn an_empty_or_small_scan_is_padded_and_masked() {
        let config = PreprocessConfig::default();
        let empty = preprocess(&[], &config).unwrap();
        assert!(empty.valid.iter().all(|&v| !v));
        assert!(empty
            .levels
            .iter()
            .all(|l| l.centre_valid.iter().all(|&v| !v)));
        assert_eq!(empty.quality.point_count, 0);
        let small = preprocess(&ring_scan(300), &config).unwrap();
        assert_eq!(small.valid.iter().filter(|&&v| v).count(), 300);
        assert_eq!(
            small.levels[0].centre_valid.iter().filter(|&&v| v).count(),
            300
        );
        assert_eq!(
            small.levels[1].centre_valid.iter().filter(|&&v| v).count(),
            128
        );
    }

    #[test]
    fn crop_keeps_1_to_80_metres() {
        let p = |x: f32| VeloPoint {
            x,
            y: 0.0,
            z: 0.0,
            reflectance: 0.0,
        };
        let kept = crop(&[p(0.5), p(1.5), p(79.0), p(81.0), p(f32::NAN)], 1.0, 80.0);
        assert_eq!(kept, vec![p(1.5), p(79.0)]);
    }

    #[test]
    fn bad_configs_are_errors() {
        let mut config = PreprocessConfig::default();
        config.levels[1].centres = 5000;
        assert!(matches!(
            preprocess(&[], &config),
            Err(PointsError::Level { level: 1, .. })
        ));
        config = PreprocessConfig::default();
        config.sampler.budget = 0;
        assert!(matches!(
            preprocess(&[], &config),
            Err(PointsError::EmptyBudget)
        ));
    }
}
