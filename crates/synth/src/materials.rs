//! What surfaces look like to both sensors: colour and texture (linear RGB
//! albedo), light they emit at night, glossiness, and LiDAR reflectivity.

use fusenav_kitti::sidecar::LightState;

use crate::geometry::{Shape, ShapeHit, V3};
use crate::noise::{texture_2d, unit, value_2d};
use crate::road::{RoadSample, Zone, PROFILE};

/// Buildings reach this far below the ground, so that uneven ground never
/// shows a gap under them.
pub const BURIED_M: f32 = 1.0;
const FLOOR_M: f32 = 3.0;
const WINDOW_PITCH_M: f32 = 2.8;
const DASH_M: f32 = 3.0;
const DASH_GAP_M: f32 = 5.0;
const LINE_HALF_WIDTH_M: f32 = 0.07;

pub type Rgb = [f32; 3];

/// A lit signal lamp's radiance: bright enough to read in daylight.
const SIGNAL_GLOW: f32 = 3.0;

#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Material {
    Facade {
        colour: Rgb,
        seed: u32,
    },
    CarBody {
        colour: Rgb,
    },
    CarCabin {
        colour: Rgb,
    },
    Bark,
    Leaves {
        tint: f32,
    },
    Metal,
    LampHead,
    SignFace {
        colour: Rgb,
    },
    Curb,
    Cloth {
        colour: Rgb,
    },
    Skin,
    /// A traffic signal's head: dark, matt.
    SignalHousing,
    /// One lamp of a signal head; the lit one glows by day and night alike.
    SignalLamp {
        colour: LightState,
        lit: bool,
    },
}

/// A surface point as the sensors see it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Surface {
    pub albedo: Rgb,
    /// Radiance emitted (windows, lamps, car lights) when lights are on.
    pub emission: Rgb,
    /// Share of sky reflected like a mirror (glass, wet asphalt).
    pub gloss: f32,
    /// LiDAR reflectivity, 0..1.
    pub reflectivity: f32,
}

fn scale(c: Rgb, k: f32) -> Rgb {
    [c[0] * k, c[1] * k, c[2] * k]
}

fn mix(a: Rgb, b: Rgb, t: f32) -> Rgb {
    [
        a[0] + (b[0] - a[0]) * t,
        a[1] + (b[1] - a[1]) * t,
        a[2] + (b[2] - a[2]) * t,
    ]
}

fn plain(albedo: Rgb, reflectivity: f32) -> Surface {
    Surface {
        albedo,
        emission: [0.0; 3],
        gloss: 0.0,
        reflectivity,
    }
}

/// Which face of a box a local hit point lies on: (axis, sign).
fn box_face(local: &V3, half: &V3) -> (usize, f32) {
    let ratios = [
        local.x.abs() / half.x,
        local.y.abs() / half.y,
        local.z.abs() / half.z,
    ];
    let axis = if ratios[0] >= ratios[1] && ratios[0] >= ratios[2] {
        0
    } else if ratios[1] >= ratios[2] {
        1
    } else {
        2
    };
    (axis, local[axis].signum())
}

/// Environment conditions that change how surfaces look.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Conditions {
    pub lights_on: bool,
    /// 0 dry ..= 1 soaked.
    pub wet: f32,
    /// 0 none ..= 1 covered.
    pub snow: f32,
}

impl Material {
    pub fn surface(&self, shape: &Shape, hit: &ShapeHit, conditions: &Conditions) -> Surface {
        let half = match shape {
            Shape::Box { half, .. } => *half,
            _ => V3::repeat(1.0),
        };
        let l = hit.local;
        match *self {
            Material::Facade { colour, seed } => facade(colour, seed, &l, &half, conditions),
            Material::CarBody { colour } => {
                let (axis, sign) = box_face(&l, &half);
                let height = l.z + half.z;
                let lamp_row = axis == 0 && l.z > 0.0 && (0.45..0.8).contains(&l.y.abs());
                if height < 0.28 {
                    plain([0.015; 3], 0.1)
                } else if lamp_row && sign > 0.0 {
                    let on = if conditions.lights_on { 6.0 } else { 0.0 };
                    Surface {
                        albedo: [0.7; 3],
                        emission: [on, on * 0.95, on * 0.8],
                        gloss: 0.3,
                        reflectivity: 0.9,
                    }
                } else if lamp_row {
                    let on = if conditions.lights_on { 1.5 } else { 0.0 };
                    Surface {
                        albedo: [0.5, 0.02, 0.02],
                        emission: [on, on * 0.05, on * 0.02],
                        gloss: 0.3,
                        reflectivity: 0.9,
                    }
                } else {
                    Surface {
                        albedo: colour,
                        emission: [0.0; 3],
                        gloss: 0.12,
                        reflectivity: 0.45,
                    }
                }
            }
            Material::CarCabin { colour } => {
                let (axis, _) = box_face(&l, &half);
                let pillar = axis == 1 && l.x.abs() > half.x - 0.15;
                if axis == 2 || pillar {
                    Surface {
                        albedo: colour,
                        emission: [0.0; 3],
                        gloss: 0.12,
                        reflectivity: 0.45,
                    }
                } else {
                    Surface {
                        albedo: [0.02, 0.025, 0.03],
                        emission: [0.0; 3],
                        gloss: 0.45,
                        reflectivity: 0.08,
                    }
                }
            }
            Material::Bark => plain(
                scale(
                    [0.09, 0.06, 0.035],
                    0.7 + 0.6 * texture_2d(7, l.z * 3.0, l.x * 9.0, 1.0),
                ),
                0.35,
            ),
            Material::Leaves { tint } => {
                let n = texture_2d(11, l.x * 2.5 + l.z * 1.5, l.y * 2.5 - l.z, 1.0);
                let green = mix([0.035, 0.09, 0.02], [0.09, 0.12, 0.03], tint);
                let snowy = mix(
                    scale(green, 0.6 + 0.8 * n),
                    [0.6; 3],
                    conditions.snow * 0.5 * hit.normal.z.max(0.0),
                );
                plain(snowy, 0.5)
            }
            Material::Metal => Surface {
                albedo: [0.25, 0.26, 0.27],
                emission: [0.0; 3],
                gloss: 0.1,
                reflectivity: 0.5,
            },
            Material::LampHead => {
                let on = if conditions.lights_on { 12.0 } else { 0.0 };
                Surface {
                    albedo: [0.7; 3],
                    emission: [on, on * 0.8, on * 0.55],
                    gloss: 0.0,
                    reflectivity: 0.6,
                }
            }
            Material::SignFace { colour } => plain(colour, 0.95),
            Material::Curb => plain(mix([0.3, 0.3, 0.29], [0.7; 3], conditions.snow), 0.3),
            Material::Cloth { colour } => plain(colour, 0.3),
            Material::Skin => plain([0.45, 0.3, 0.22], 0.35),
            Material::SignalHousing => plain([0.03, 0.03, 0.035], 0.25),
            Material::SignalLamp { colour, lit } => {
                let tint = match colour {
                    LightState::Red => [1.0, 0.06, 0.03],
                    LightState::Amber => [1.0, 0.55, 0.05],
                    LightState::Green => [0.05, 1.0, 0.45],
                };
                let glow = if lit { SIGNAL_GLOW } else { 0.0 };
                Surface {
                    albedo: scale(tint, 0.08),
                    emission: scale(tint, glow),
                    gloss: 0.3,
                    reflectivity: 0.3,
                }
            }
        }
    }
}

fn facade(colour: Rgb, seed: u32, l: &V3, half: &V3, conditions: &Conditions) -> Surface {
    let (axis, _) = box_face(l, half);
    if axis == 2 {
        return plain(mix([0.07, 0.065, 0.06], [0.65; 3], conditions.snow), 0.2);
    }
    let along = if axis == 0 {
        l.y + half.y
    } else {
        l.x + half.x
    };
    let height = l.z + half.z - BURIED_M;
    let top = 2.0 * half.z - BURIED_M;
    let seed = u64::from(seed);
    let grain = 0.85 + 0.3 * texture_2d(seed, along * 1.5, height * 1.5, 1.0);
    let floor = crate::noise::floor(height / FLOOR_M);
    let column = crate::noise::floor(along / WINDOW_PITCH_M);
    let (fu, fv) = (along / WINDOW_PITCH_M - column, height / FLOOR_M - floor);
    let is_window = height > 1.0
        && height < top - 0.7
        && (0.22..0.78).contains(&fu)
        && (0.3..0.8).contains(&fv);
    if is_window {
        let lit =
            conditions.lights_on && unit(seed, floor as u64, column as u64 ^ axis as u64) < 0.3;
        let glow = if lit { 1.2 } else { 0.0 };
        return Surface {
            albedo: [0.025, 0.03, 0.04],
            emission: [glow, glow * 0.75, glow * 0.4],
            gloss: 0.35,
            reflectivity: 0.05,
        };
    }
    // A darker band at each floor slab and a plinth at street level.
    let band = if fv < 0.05 || height < 0.5 { 0.7 } else { 1.0 };
    plain(scale(colour, grain * band), 0.4)
}

/// The ground at a point: road, markings, curb, sidewalk or verge.
pub fn ground_surface(
    sample: Option<RoadSample>,
    x: f32,
    y: f32,
    conditions: &Conditions,
) -> Surface {
    let fine = value_2d(5, x * 9.0, y * 9.0);
    let base = match sample {
        Some(s) if s.zone == Zone::Asphalt => {
            let dash = (s.s / (DASH_M + DASH_GAP_M)).fract() < DASH_M / (DASH_M + DASH_GAP_M);
            let on_centre = (s.d - PROFILE.centre_line).abs() < LINE_HALF_WIDTH_M && dash;
            let on_edge = (s.d - PROFILE.parking_line).abs() < LINE_HALF_WIDTH_M
                || (s.d - (PROFILE.left_edge - 0.3)).abs() < LINE_HALF_WIDTH_M;
            if on_centre || on_edge || s.painted {
                plain([0.55, 0.55, 0.52], 0.75)
            } else {
                let grain = texture_2d(3, x * 2.0, y * 2.0, 1.0);
                let wear = 0.8 + 0.25 * grain + 0.15 * fine;
                Surface {
                    albedo: scale([0.085, 0.085, 0.09], wear),
                    emission: [0.0; 3],
                    gloss: 0.0,
                    reflectivity: 0.12 + 0.05 * fine,
                }
            }
        }
        Some(s) if s.zone == Zone::Curb => plain([0.3, 0.3, 0.29], 0.3),
        Some(s) => {
            let tile = ((s.s / 0.6).fract() < 0.06)
                || (((s.d - PROFILE.left_edge) / 0.6).fract().abs() < 0.06);
            let k = if tile { 0.75 } else { 0.9 + 0.2 * fine };
            plain(scale([0.24, 0.23, 0.21], k), 0.28)
        }
        None => {
            let patch = texture_2d(9, x * 0.15, y * 0.15, 1.0);
            let grass = mix(
                [0.04, 0.085, 0.02],
                [0.11, 0.09, 0.05],
                (patch - 0.35).clamp(0.0, 1.0) * 1.5,
            );
            plain(scale(grass, 0.7 + 0.5 * fine), 0.45)
        }
    };
    weathered(
        base,
        sample.is_some_and(|s| s.zone == Zone::Asphalt),
        fine,
        conditions,
    )
}

/// Wet ground darkens and mirrors the sky; snow whitens it (less on roads,
/// where traffic clears it).
fn weathered(mut s: Surface, is_road: bool, fine: f32, conditions: &Conditions) -> Surface {
    if conditions.wet > 0.0 {
        s.albedo = scale(s.albedo, 1.0 - 0.45 * conditions.wet);
        if is_road {
            s.gloss = 0.25 * conditions.wet;
            s.reflectivity *= 1.0 - 0.5 * conditions.wet;
        }
    }
    if conditions.snow > 0.0 {
        let cover = if is_road {
            conditions.snow * (0.25 + 0.3 * fine)
        } else {
            conditions.snow * (0.7 + 0.3 * fine)
        };
        s.albedo = mix(s.albedo, [0.75, 0.77, 0.8], cover.min(1.0));
        s.reflectivity = s.reflectivity + (0.6 - s.reflectivity) * cover.min(1.0);
    }
    s
}
