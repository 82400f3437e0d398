//! Weather as each sensor suffers it. The camera's haze is applied while
//! shading (light.rs); here are the rain streaks and snowflakes drawn over
//! the image, and the LiDAR's losses, false near returns and range noise.

use fusenav_kitti::sidecar::{Light, Weather};

use crate::light::{visibility_m, Environment};
use crate::materials::Rgb;
use crate::noise::unit;

/// How a LiDAR ray fares in the weather.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LidarWeather {
    /// Extinction of the beam (1/m); the echo travels twice.
    pub extinction_per_m: f32,
    /// Chance that a ray returns from a droplet or flake before any surface...
    pub false_return: f32,
    /// ...at a range up to this.
    pub false_max_m: f32,
    /// Chance that a true return is lost anyway.
    pub drop: f32,
    /// Factor on the range noise.
    pub noise_factor: f32,
}

impl LidarWeather {
    pub fn new(weather: Weather, severity: u8) -> Self {
        let s = f32::from(severity.clamp(1, 5));
        let extinction = 3.912 / visibility_m(weather, severity);
        match weather {
            Weather::Clear => Self {
                extinction_per_m: 0.0,
                false_return: 0.0,
                false_max_m: 0.0,
                drop: 0.0,
                noise_factor: 1.0,
            },
            Weather::Fog => Self {
                extinction_per_m: extinction,
                false_return: 0.012 * s,
                false_max_m: 12.0,
                drop: 0.0,
                noise_factor: 1.5,
            },
            Weather::Rain => Self {
                extinction_per_m: extinction,
                false_return: 0.004 * s,
                false_max_m: 8.0,
                drop: 0.03 * s,
                noise_factor: 1.0 + 0.5 * s,
            },
            Weather::Snow => Self {
                extinction_per_m: extinction,
                false_return: 0.012 * s,
                false_max_m: 15.0,
                drop: 0.02 * s,
                noise_factor: 1.0 + 0.3 * s,
            },
        }
    }
}

/// Draws rain streaks or snowflakes into a linear radiance buffer of
/// `width` x `height` pixels; `seed` makes them the frame's own.
pub fn precipitation(
    radiance: &mut [Rgb],
    width: usize,
    height: usize,
    env: &Environment,
    seed: u64,
) {
    let area = (width * height) as f32 / (1242.0 * 375.0);
    let px = (width as f32 / 1242.0).max(0.25);
    let s = f32::from(env.severity);
    // What lights the drops: the sky by day, the headlights by night.
    let lit = if env.light == Light::Night {
        0.06
    } else {
        env.sky_horizon[1] * 0.5
    };
    match env.weather {
        Weather::Rain => {
            let count = (120.0 * s * area) as u64;
            for k in 0..count {
                let x0 = unit(seed, k, 0) * width as f32;
                let y0 = unit(seed, k, 1) * height as f32;
                let length = (12.0 + 30.0 * unit(seed, k, 2)) * px;
                let alpha = 0.08 + 0.12 * unit(seed, k, 3);
                for step in 0..length as usize {
                    let (x, y) = (x0 + 0.15 * step as f32, y0 + step as f32);
                    blend(radiance, width, height, x, y, [lit * 1.6; 3], alpha);
                }
            }
        }
        Weather::Snow => {
            let count = (350.0 * s * area) as u64;
            for k in 0..count {
                let (cx, cy) = (
                    unit(seed, k, 0) * width as f32,
                    unit(seed, k, 1) * height as f32,
                );
                // Near flakes are big and few, far ones small.
                let r = (0.6 + 2.0 * unit(seed, k, 2).powi(3)) * px;
                let brightness = lit * (1.5 + unit(seed, k, 3));
                let reach = r.ceil() as i32;
                for dy in -reach..=reach {
                    for dx in -reach..=reach {
                        let d = ((dx * dx + dy * dy) as f32).sqrt();
                        if d <= r {
                            blend(
                                radiance,
                                width,
                                height,
                                cx + dx as f32,
                                cy + dy as f32,
                                [brightness; 3],
                                0.8 * (1.0 - d / (r + 1.0)),
                            );
                        }
                    }
                }
            }
        }
        Weather::Clear | Weather::Fog => {}
    }
}

fn blend(
    radiance: &mut [Rgb],
    width: usize,
    height: usize,
    x: f32,
    y: f32,
    colour: Rgb,
    alpha: f32,
) {
    if x < 0.0 || y < 0.0 || x >= width as f32 || y >= height as f32 {
        return;
    }
    let pixel = &mut radiance[y as usize * width + x as usize];
    for k in 0..3 {
        pixel[k] += (colour[k] - pixel[k]) * alpha;
    }
}
