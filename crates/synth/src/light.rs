//! Light: the sun and sky of day and dusk/dawn, the dark of night with
//! street lamps and headlights, the overcast of bad weather, and how a
//! surface point is lit by all of it.

use fusenav_kitti::sidecar::{Light, Weather};

use crate::config::Scenario;
use crate::geometry::V3;
use crate::materials::{Conditions, Rgb, Surface};

/// Street lamps farther than this from the ego are not lit (their light
/// would not reach what the sensors see).
const LAMP_REACH_M: f32 = 45.0;
const LAMP_POWER: f32 = 30.0;
const HEADLIGHT_POWER: f32 = 220.0;
/// Cosine of the headlight cone's half angle, and of its soft edge.
const HEADLIGHT_CONE_COS: f32 = 0.94;
const HEADLIGHT_EDGE_COS: f32 = 0.985;

/// Where the ego is and which way it faces, world frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EgoAxes {
    pub position: V3,
    pub forward: V3,
    pub left: V3,
}

#[derive(Clone, Debug)]
pub struct Environment {
    pub light: Light,
    pub weather: Weather,
    pub severity: u8,
    /// Unit vector towards the sun, world frame.
    pub sun_dir: V3,
    /// Direct sunlight (zero at night and under overcast).
    pub sun: Rgb,
    /// Skylight on a surface facing up.
    pub ambient: Rgb,
    pub sky_zenith: Rgb,
    pub sky_horizon: Rgb,
    pub conditions: Conditions,
    /// Camera extinction, 1/m, and the colour of the haze.
    pub haze_per_m: f32,
    pub haze: Rgb,
    pub exposure: f32,
    /// Sensor noise, standard deviation in 8-bit levels.
    pub noise_levels: f32,
    /// Veiling glare of a low sun.
    pub glare: f32,
    /// Lamp heads within reach of the ego, and its headlights (position, forward).
    pub lamps: Vec<V3>,
    pub headlights: Option<([V3; 2], V3)>,
}

/// Meteorological visibility (m) of fog or snow at a severity 1..=5.
pub fn visibility_m(weather: Weather, severity: u8) -> f32 {
    let s = f32::from(severity.clamp(1, 5));
    match weather {
        Weather::Clear => 20_000.0,
        Weather::Fog => 400.0 / s.powf(1.3),
        Weather::Rain => 3000.0 / s,
        Weather::Snow => 1200.0 / s.powf(1.2),
    }
}

fn scale(c: Rgb, k: f32) -> Rgb {
    [c[0] * k, c[1] * k, c[2] * k]
}

fn add(a: Rgb, b: Rgb) -> Rgb {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}

fn mul(a: Rgb, b: Rgb) -> Rgb {
    [a[0] * b[0], a[1] * b[1], a[2] * b[2]]
}

impl Environment {
    /// `sun_azimuth` is the sequence's (radians, world frame); lamps are all
    /// the world's, filtered to those near the ego.
    pub fn new(scenario: &Scenario, sun_azimuth: f32, ego: &EgoAxes, lamps: &[V3]) -> Self {
        let (light, weather, severity) = (scenario.light, scenario.weather, scenario.severity);
        let (ego_position, ego_forward, ego_left) = (ego.position, ego.forward, ego.left);
        let elevation: f32 = match light {
            Light::Day => 0.75,
            Light::Dusk => 0.07,
            Light::Night => -0.4,
        };
        let sun_dir = V3::new(
            elevation.cos() * sun_azimuth.cos(),
            elevation.cos() * sun_azimuth.sin(),
            elevation.sin(),
        );
        let overcast = matches!(weather, Weather::Rain | Weather::Snow | Weather::Fog);
        let (mut sun, mut ambient, mut zenith, mut horizon, exposure, noise): (
            Rgb,
            Rgb,
            Rgb,
            Rgb,
            f32,
            f32,
        ) = match light {
            Light::Day => (
                [2.6, 2.45, 2.2],
                [0.55, 0.62, 0.75],
                [0.18, 0.35, 0.75],
                [0.65, 0.75, 0.9],
                1.0,
                1.2,
            ),
            Light::Dusk => (
                [2.2, 1.1, 0.45],
                [0.22, 0.2, 0.27],
                [0.12, 0.14, 0.35],
                [0.95, 0.5, 0.25],
                1.6,
                2.0,
            ),
            Light::Night => (
                [0.0; 3],
                [0.012, 0.014, 0.02],
                [0.003, 0.004, 0.01],
                [0.02, 0.018, 0.02],
                2.5,
                5.0,
            ),
        };
        if overcast {
            let grey = match light {
                Light::Day => 0.55,
                Light::Dusk => 0.25,
                Light::Night => 0.02,
            };
            sun = scale(sun, if weather == Weather::Fog { 0.15 } else { 0.05 });
            ambient = [grey * 1.1; 3];
            zenith = [grey * 0.9; 3];
            horizon = [grey * 1.15; 3];
        }
        let severity = if weather == Weather::Clear {
            0
        } else {
            severity.clamp(1, 5)
        };
        let lights_on = light != Light::Day || (weather == Weather::Fog && severity >= 3);
        let conditions = Conditions {
            lights_on,
            wet: if weather == Weather::Rain {
                (0.4 + 0.15 * f32::from(severity)).min(1.0)
            } else {
                0.0
            },
            snow: if weather == Weather::Snow {
                (0.35 + 0.13 * f32::from(severity)).min(1.0)
            } else {
                0.0
            },
        };
        let haze = if overcast {
            horizon
        } else {
            scale(horizon, 0.9)
        };
        let lamps = if lights_on {
            lamps
                .iter()
                .copied()
                .filter(|l| (l - ego_position).norm() < LAMP_REACH_M + 60.0)
                .collect()
        } else {
            Vec::new()
        };
        let headlights = lights_on.then(|| {
            let front = ego_position + ego_forward * 2.2 - V3::new(0.0, 0.0, 1.0);
            (
                [front + ego_left * 0.7, front - ego_left * 0.7],
                (ego_forward - V3::new(0.0, 0.0, 0.04)).normalize(),
            )
        });
        Self {
            light,
            weather,
            severity,
            sun_dir,
            sun,
            ambient,
            sky_zenith: zenith,
            sky_horizon: horizon,
            conditions,
            haze_per_m: 3.912 / visibility_m(weather, severity),
            haze,
            exposure,
            noise_levels: noise,
            glare: if light == Light::Dusk && !overcast {
                1.0
            } else {
                0.0
            },
            lamps,
            headlights,
        }
    }

    /// Radiance of the sky seen along `dir`.
    pub fn sky(&self, dir: &V3) -> Rgb {
        let up = dir.z.max(0.0);
        let t = up.powf(0.45);
        let mut c =
            [0, 1, 2].map(|k| self.sky_horizon[k] + (self.sky_zenith[k] - self.sky_horizon[k]) * t);
        if self.sun[0] > 0.5 {
            let cos = dir.dot(&self.sun_dir);
            let disc = if cos > 0.9997 { 40.0 } else { 0.0 };
            let glow = 0.5 * (-(1.0 - cos) * 60.0).exp();
            c = add(c, scale(self.sun, disc + glow));
        }
        c
    }

    /// Light leaving a surface point towards the viewer: `sunlit` tells
    /// whether the sun reaches it (shadows are the caller's business).
    pub fn shade(
        &self,
        surface: &Surface,
        point: &V3,
        normal: &V3,
        view_dir: &V3,
        sunlit: bool,
    ) -> Rgb {
        let sky_share = 0.6 + 0.4 * normal.z;
        let mut light = scale(self.ambient, sky_share);
        let cos_sun = normal.dot(&self.sun_dir);
        if sunlit && cos_sun > 0.0 {
            light = add(light, scale(self.sun, cos_sun));
        }
        light = add(light, self.artificial(point, normal));
        let mut out = add(mul(surface.albedo, light), surface.emission);
        if surface.gloss > 0.0 {
            let reflected = view_dir - normal * (2.0 * view_dir.dot(normal));
            let fresnel = 0.3 + 0.7 * (1.0 + view_dir.dot(normal)).clamp(0.0, 1.0).powi(5);
            out = add(out, scale(self.sky(&reflected), surface.gloss * fresnel));
        }
        out
    }

    /// Street lamps and the ego's headlights (no shadows: they are near).
    fn artificial(&self, point: &V3, normal: &V3) -> Rgb {
        let mut total = 0.0;
        for lamp in &self.lamps {
            let to = lamp - point;
            let d2 = to.norm_squared();
            if d2 < LAMP_REACH_M * LAMP_REACH_M {
                total += LAMP_POWER * (normal.dot(&to) / d2.sqrt()).max(0.0) / (d2 + 4.0);
            }
        }
        let mut c = [total, total * 0.8, total * 0.55];
        if let Some((lights, forward)) = &self.headlights {
            for light in lights {
                let to = point - light;
                let d2 = to.norm_squared().max(0.25);
                let dir = to / d2.sqrt();
                let cone = ((dir.dot(forward) - HEADLIGHT_CONE_COS)
                    / (HEADLIGHT_EDGE_COS - HEADLIGHT_CONE_COS))
                    .clamp(0.0, 1.0);
                let k = HEADLIGHT_POWER * cone * (-normal.dot(&dir)).max(0.0) / d2;
                c = add(c, [k, k * 0.97, k * 0.9]);
            }
        }
        c
    }

    /// Mixes haze over light that travelled `distance_m`.
    pub fn through_haze(&self, colour: Rgb, distance_m: f32) -> Rgb {
        let keep = (-self.haze_per_m * distance_m).exp();
        let haze = self.haze_radiance();
        [0, 1, 2].map(|k| colour[k] * keep + haze[k] * (1.0 - keep))
    }

    /// Fog at night glows with the headlights rather than staying black.
    fn haze_radiance(&self) -> Rgb {
        if self.light == Light::Night && self.weather != Weather::Clear {
            [0.05, 0.05, 0.055]
        } else {
            self.haze
        }
    }
}
