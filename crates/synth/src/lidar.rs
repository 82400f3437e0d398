//! The Velodyne HDL-64E: beams in two blocks (+2..-8.33 and -8.83..-24.9
//! degrees), a full turn of azimuth steps, range noise, and an intensity from
//! reflectivity, incidence and range; weather attenuates, drops and adds
//! false near returns.

use fusenav_core::Pose;
use fusenav_kitti::{Scan, VeloPoint};
use rayon::prelude::*;

use crate::camera::world_from_ego;
use crate::config::LidarConfig;
use crate::geometry::{Ray, V3};
use crate::light::Environment;
use crate::noise::{gaussian, unit};
use crate::scene::{ConeBuffers, FrameScene, Hit};
use crate::weather::LidarWeather;

const TOP_DEG: f32 = 2.0;
const UPPER_BLOCK_BOTTOM_DEG: f32 = -8.33;
const LOWER_BLOCK_TOP_DEG: f32 = -8.83;
const BOTTOM_DEG: f32 = -24.9;
/// Echoes weaker than this are lost in the detector's noise.
const DETECTION_THRESHOLD: f32 = 0.006;
/// The range at which the inverse-square falloff halves an echo.
const FALLOFF_RANGE_M: f32 = 70.0;
const MIN_RANGE_M: f32 = 1.5;
/// Firings cast together: a chunk of a beam's turn.
const CHUNK: usize = 16;
/// Chunks spanning more azimuth than this are cast ray by ray.
const MAX_CHUNK_SPAN_RAD: f32 = 0.25;
/// Slack on a chunk's cone beyond its chords' sag, in metres at one metre:
/// far above the rounding of a firing's direction.
const CHUNK_SLACK: f32 = 1e-4;

/// Elevation (radians) of beam `i` of `beams`, top beam first.
pub fn beam_elevation(i: usize, beams: usize) -> f32 {
    let spread = |i: usize, n: usize, top: f32, bottom: f32| {
        if n <= 1 {
            top
        } else {
            top + (bottom - top) * i as f32 / (n - 1) as f32
        }
    };
    let degrees = if beams < 4 {
        spread(i, beams, TOP_DEG, BOTTOM_DEG)
    } else {
        let upper = beams / 2;
        if i < upper {
            spread(i, upper, TOP_DEG, UPPER_BLOCK_BOTTOM_DEG)
        } else {
            spread(i - upper, beams - upper, LOWER_BLOCK_TOP_DEG, BOTTOM_DEG)
        }
    };
    degrees.to_radians()
}

pub fn scan(
    config: &LidarConfig,
    scene: &FrameScene,
    env: &Environment,
    ego_pose: &Pose,
    seed: u64,
) -> Scan {
    let (rotation, translation) = world_from_ego(ego_pose);
    let weather = LidarWeather::new(env.weather, env.severity);
    let steps = config.azimuth_steps;
    let direction = |elevation: f32, step: usize| {
        let azimuth = std::f32::consts::PI - std::f32::consts::TAU * step as f32 / steps as f32;
        V3::new(
            elevation.cos() * azimuth.cos(),
            elevation.cos() * azimuth.sin(),
            elevation.sin(),
        )
    };
    // The firings of a beam are cast in chunks, each inside one cone: its
    // side planes are chords of the beam's circle, which sags between them
    // by less than a span squared over eight.
    let span = std::f32::consts::TAU * (CHUNK - 1) as f32 / steps as f32;
    let cones = span < MAX_CHUNK_SPAN_RAD;
    let pad = span * span / 8.0 + CHUNK_SLACK;
    let rings: Vec<Vec<VeloPoint>> = (0..config.beams)
        .into_par_iter()
        .map(|beam| {
            let elevation = beam_elevation(beam, config.beams);
            let mut ring = Vec::with_capacity(steps);
            let mut buffers = ConeBuffers::default();
            for first in (0..steps).step_by(CHUNK) {
                let chunk = first..steps.min(first + CHUNK);
                let dirs: Vec<V3> = chunk
                    .clone()
                    .map(|step| direction(elevation, step))
                    .collect();
                let rays: Vec<Ray> = dirs
                    .iter()
                    .map(|dir| Ray {
                        origin: translation,
                        dir: rotation * dir,
                    })
                    .collect();
                let last = chunk.end - 1;
                let corners = (cones && chunk.len() > 1).then(|| {
                    [
                        (elevation + pad, first),
                        (elevation + pad, last),
                        (elevation - pad, last),
                        (elevation - pad, first),
                    ]
                    .map(|(e, step)| rotation * direction(e, step))
                });
                let hits = scene.cast_cone(
                    &rays,
                    corners,
                    CHUNK_SLACK,
                    config.max_range_m,
                    &mut buffers,
                );
                for ((step, dir), (ray, hit)) in chunk.zip(&dirs).zip(rays.iter().zip(hits)) {
                    let id = (beam * steps + step) as u64;
                    if let Some((range, intensity)) =
                        echo(config, env, &weather, ray, hit, seed, id)
                    {
                        let p = dir * range;
                        ring.push(VeloPoint {
                            x: p.x,
                            y: p.y,
                            z: p.z,
                            reflectance: intensity,
                        });
                    }
                }
            }
            ring
        })
        .collect();
    Scan {
        points: rings.concat(),
        dropped_non_finite: 0,
    }
}

/// The range and intensity the sensor reports for one firing, if any.
fn echo(
    config: &LidarConfig,
    env: &Environment,
    weather: &LidarWeather,
    ray: &Ray,
    hit: Option<Hit>,
    seed: u64,
    id: u64,
) -> Option<(f32, f32)> {
    let true_echo = hit.and_then(|hit| {
        let surface = hit.surface(&env.conditions);
        let r = hit.t;
        let incidence = hit.normal.dot(&ray.dir).abs();
        let transmission = (-2.0 * weather.extinction_per_m * r).exp();
        let power = surface.reflectivity * incidence.sqrt() * transmission
            / (1.0 + (r / FALLOFF_RANGE_M).powi(2));
        let lost =
            power < DETECTION_THRESHOLD || unit(seed, id, 0) < weather.drop || r < MIN_RANGE_M;
        let intensity = surface.reflectivity * (0.5 + 0.5 * incidence) * transmission
            + 0.01 * gaussian(seed, id, 1);
        let noisy_r = r + config.range_noise_m * weather.noise_factor * gaussian(seed, id, 2);
        (!lost).then_some((noisy_r, intensity.clamp(0.0, 1.0)))
    });
    if unit(seed, id, 3) < weather.false_return {
        let r = MIN_RANGE_M + (weather.false_max_m - MIN_RANGE_M) * unit(seed, id, 4).powf(1.5);
        if true_echo.is_none_or(|(true_r, _)| r < true_r) {
            return Some((r, 0.02 + 0.08 * unit(seed, id, 5)));
        }
    }
    true_echo
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn beams_span_the_hdl64e_field_of_view() {
        let deg = |i| beam_elevation(i, 64).to_degrees();
        assert!((deg(0) - 2.0).abs() < 1e-4 && (deg(63) + 24.9).abs() < 1e-4);
        assert!((deg(31) + 8.33).abs() < 1e-4 && (deg(32) + 8.83).abs() < 1e-4);
        assert!((0..63).all(|i| deg(i) > deg(i + 1)));
    }
}
