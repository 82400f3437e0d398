//! The corruption suite of docs/corruptions.md, after the public robustness
//! benchmarks (ImageNet-C style camera corruptions; the LiDAR and
//! multi-sensor corruptions of the 3D-detection robustness benchmarks):
//! every corruption at severities 1..=5, deterministic by seed, applied on
//! the fly to any frame of any dataset.

use fusenav_core::Projection;
use fusenav_kitti::{Observation, Scan, VeloPoint};
use image::RgbImage;
use nalgebra::{Matrix4, Rotation3, Vector3};
use rand::Rng;
use serde::{Deserialize, Deserializer, Serialize};

use crate::sample::FrameData;

/// Which sensor a corruption hits.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Target {
    Camera,
    Lidar,
    Both,
}

macro_rules! corruptions {
    ($($variant:ident = $name:literal, $target:ident;)*) => {
        #[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize)]
        pub enum Corruption { $(#[serde(rename = $name)] $variant),* }

        impl Corruption {
            pub const ALL: &'static [Corruption] = &[$(Corruption::$variant),*];

            pub fn name(self) -> &'static str {
                match self { $(Corruption::$variant => $name),* }
            }

            pub fn target(self) -> Target {
                match self { $(Corruption::$variant => Target::$target),* }
            }
        }
    };
}

corruptions! {
    Brightness = "brightness", Camera;
    Darkness = "darkness", Camera;
    CameraFog = "camera_fog", Camera;
    CameraRain = "camera_rain", Camera;
    CameraSnow = "camera_snow", Camera;
    MotionBlur = "motion_blur", Camera;
    GaussianNoise = "gaussian_noise", Camera;
    CameraMissing = "camera_missing", Camera;
    LidarFog = "lidar_fog", Lidar;
    LidarRain = "lidar_rain", Lidar;
    LidarSnow = "lidar_snow", Lidar;
    BeamReduction = "beam_reduction", Lidar;
    PointReduction = "point_reduction", Lidar;
    Crosstalk = "crosstalk", Lidar;
    Cutout = "cutout", Lidar;
    FovLoss = "fov_loss", Lidar;
    GaussianJitter = "gaussian_jitter", Lidar;
    LidarMissing = "lidar_missing", Lidar;
    SpatialMisalignment = "spatial_misalignment", Both;
    TemporalCamera = "temporal_camera", Both;
    TemporalLidar = "temporal_lidar", Both;
}

pub const SEVERITIES: std::ops::RangeInclusive<u8> = 1..=5;

impl std::fmt::Display for Corruption {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for Corruption {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, String> {
        Corruption::ALL
            .iter()
            .copied()
            .find(|c| c.name() == s)
            .ok_or_else(|| {
                let names: Vec<&str> = Corruption::ALL.iter().map(|c| c.name()).collect();
                format!("unknown corruption `{s}`; known: {}", names.join(", "))
            })
    }
}

/// Read by name, as configs write it (`"lidar_fog"`).
impl<'de> Deserialize<'de> for Corruption {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        String::deserialize(deserializer)?
            .parse()
            .map_err(serde::de::Error::custom)
    }
}

/// The value of a severity table at `severity` (1..=5, clamped).
fn at(table: [f32; 5], severity: u8) -> f32 {
    table[usize::from(severity.clamp(1, 5)) - 1]
}

impl Corruption {
    /// Frames by which one stream is late, for the temporal corruptions:
    /// (camera delay, LiDAR delay).
    pub fn delays(self, severity: u8) -> (usize, usize) {
        let s = usize::from(severity.clamp(1, 5));
        match self {
            Corruption::TemporalCamera => (s, 0),
            Corruption::TemporalLidar => (0, s),
            _ => (0, 0),
        }
    }

    /// Whether the corruption acts on single frames: the temporal ones
    /// replace a stream by earlier frames, read from the dataset.
    pub fn acts_on_frames(self) -> bool {
        self.delays(5) == (0, 0)
    }

    /// Corrupts every frame of a window alike (a weather lasts) and returns
    /// the health of each frame's sensors ([`Self::apply`]).
    pub fn apply_to_window(
        self,
        frames: &mut [FrameData],
        severity: u8,
        rng: &mut impl Rng,
    ) -> Vec<[f32; 2]> {
        frames
            .iter_mut()
            .map(|frame| self.apply(frame, severity, rng))
            .collect()
    }

    /// The health of a camera under this corruption at `severity`: 1
    /// untouched, falling with the severity to 0.1 at 5, 0 when missing.
    fn camera_health(self, severity: u8) -> f32 {
        match self {
            Corruption::CameraMissing => 0.0,
            _ => 1.0 - 0.18 * f32::from(severity.clamp(1, 5)),
        }
    }

    /// Corrupts one frame in place and returns the health of its (camera,
    /// LiDAR), the reliability scores' target: 1 for an untouched sensor, 0
    /// for a missing one. The camera's follows the severity; the LiDAR's is
    /// measured on the scan ([`scan_health`]), because the severities of
    /// different LiDAR corruptions do not match (rain at 5 keeps more of a
    /// scan than fog at 1). A misaligned calibration leaves both sensors'
    /// own data intact. The temporal corruptions act when frames are read
    /// (see [`Corruption::delays`]) and do nothing here.
    pub fn apply(self, frame: &mut FrameData, severity: u8, rng: &mut impl Rng) -> [f32; 2] {
        use Corruption::*;
        match self {
            CameraMissing => {
                frame.image = Observation::Missing;
                [0.0, 1.0]
            }
            LidarMissing => {
                frame.scan = Observation::Missing;
                [1.0, 0.0]
            }
            SpatialMisalignment => {
                if let Some(p) = &mut frame.projection {
                    misalign(p, severity, rng);
                }
                [1.0, 1.0]
            }
            TemporalCamera | TemporalLidar => [1.0, 1.0],
            Brightness | Darkness | CameraFog | CameraRain | CameraSnow | MotionBlur
            | GaussianNoise => {
                if let Observation::Present(image) = &mut frame.image {
                    self.apply_to_image(image, severity, rng);
                }
                [self.camera_health(severity), 1.0]
            }
            _ => match &mut frame.scan {
                Observation::Present(scan) => {
                    let clean = scan.points.len();
                    let false_returns = self.apply_to_scan(scan, severity, rng);
                    let health = scan_health(clean, scan.points.len(), false_returns);
                    if scan.is_empty() {
                        frame.scan = Observation::Empty;
                    }
                    [1.0, health]
                }
                _ => [1.0, 1.0],
            },
        }
    }

    fn apply_to_image(self, image: &mut RgbImage, severity: u8, rng: &mut impl Rng) {
        use Corruption::*;
        match self {
            Brightness => map_pixels(image, |v| {
                v + 255.0 * at([0.1, 0.2, 0.3, 0.4, 0.5], severity)
            }),
            Darkness => {
                // Low light: less signal, relatively more sensor noise.
                let gain = at([0.6, 0.45, 0.3, 0.2, 0.1], severity);
                let sigma = 255.0 * at([0.01, 0.015, 0.02, 0.025, 0.03], severity);
                map_pixels(image, |v| v * gain + sigma * gaussian(rng));
            }
            CameraFog => fog(image, at([0.25, 0.4, 0.55, 0.7, 0.85], severity)),
            CameraRain => rain_streaks(image, severity, rng),
            CameraSnow => snow_flakes(image, severity, rng),
            MotionBlur => horizontal_blur(
                image,
                [3, 5, 9, 13, 17][usize::from(severity.clamp(1, 5)) - 1],
            ),
            GaussianNoise => {
                let sigma = 255.0 * at([0.04, 0.06, 0.08, 0.09, 0.10], severity);
                map_pixels(image, |v| v + sigma * gaussian(rng));
            }
            _ => {}
        }
    }

    /// Corrupts the scan; returns how many of its returns are now false:
    /// added (back-scatter, crosstalk) or moved off their surface.
    fn apply_to_scan(self, scan: &mut Scan, severity: u8, rng: &mut impl Rng) -> usize {
        use Corruption::*;
        match self {
            LidarFog => {
                // Extinction beta per metre: returns are lost with the two-way
                // attenuation, and back-scatter gives false returns near the car.
                let beta = at([0.005, 0.01, 0.02, 0.03, 0.05], severity);
                drop_with(scan, rng, |p| 1.0 - (-2.0 * beta * p.range_m()).exp());
                let back_scatter = add_near_returns(
                    scan,
                    rng,
                    at([0.005, 0.01, 0.02, 0.03, 0.04], severity),
                    2.0..10.0,
                );
                scale_intensity(scan, 1.0 - 0.1 * f32::from(severity));
                back_scatter
            }
            LidarRain => {
                let rate = at([0.002, 0.004, 0.006, 0.008, 0.01], severity);
                drop_with(scan, rng, |p| (rate * p.range_m()).min(0.9));
                jitter(scan, rng, 0.01 * f32::from(severity))
                    + add_near_returns(
                        scan,
                        rng,
                        at([0.001, 0.002, 0.004, 0.006, 0.008], severity),
                        1.0..6.0,
                    )
            }
            LidarSnow => {
                let rate = at([0.003, 0.006, 0.009, 0.012, 0.015], severity);
                drop_with(scan, rng, |p| (rate * p.range_m()).min(0.9));
                add_near_returns(
                    scan,
                    rng,
                    at([0.01, 0.02, 0.03, 0.045, 0.06], severity),
                    1.0..15.0,
                )
            }
            BeamReduction => {
                let keep_every = [2, 3, 4, 8, 16][usize::from(severity.clamp(1, 5)) - 1];
                scan.points.retain(|p| beam_of(p) % keep_every == 0);
                0
            }
            PointReduction => {
                let keep = f64::from(at([0.9, 0.7, 0.5, 0.3, 0.1], severity));
                scan.points.retain(|_| rng.random_bool(keep));
                0
            }
            Crosstalk => {
                let share = at([0.006, 0.012, 0.018, 0.024, 0.03], severity);
                add_near_returns(scan, rng, share, 30.0..80.0)
            }
            Cutout => {
                let holes = [2, 3, 5, 7, 10][usize::from(severity.clamp(1, 5)) - 1];
                for _ in 0..holes {
                    if scan.points.is_empty() {
                        break;
                    }
                    let centre = scan.points[rng.random_range(0..scan.points.len())];
                    scan.points
                        .retain(|p| (p.x - centre.x).hypot(p.y - centre.y) > 2.0);
                }
                0
            }
            FovLoss => {
                let half_deg = at([60.0, 50.0, 40.0, 30.0, 20.0], severity);
                scan.points
                    .retain(|p| p.y.atan2(p.x).to_degrees().abs() <= half_deg);
                0
            }
            GaussianJitter => jitter(scan, rng, at([0.02, 0.04, 0.06, 0.08, 0.10], severity)),
            _ => 0,
        }
    }
}

/// A point moved further than this from its surface counts as a false
/// return: about the size of the point branch's finest neighbourhoods.
const SURFACE_TOLERANCE_M: f32 = 0.1;

/// The LiDAR's health after a corruption: the share of the clean scan's
/// returns still true, times the share of the corrupted scan's returns that
/// are true (a recall times a precision). 1 for an untouched scan.
fn scan_health(clean: usize, corrupted: usize, false_returns: usize) -> f32 {
    let true_returns = corrupted.saturating_sub(false_returns) as f32;
    if clean == 0 {
        return 1.0;
    }
    if corrupted == 0 {
        return 0.0;
    }
    (true_returns / clean as f32) * (true_returns / corrupted as f32)
}

fn map_pixels(image: &mut RgbImage, mut f: impl FnMut(f32) -> f32) {
    for v in image.iter_mut() {
        *v = f(f32::from(*v)).round().clamp(0.0, 255.0) as u8;
    }
}

/// A standard normal sample, by the ziggurat: a point jitter draws three
/// for each of a window's half a million returns, where Box-Muller's log
/// and cosine were a twentieth of a LiDAR-only training's time.
pub(crate) fn gaussian(rng: &mut impl Rng) -> f32 {
    rng.sample(rand_distr::StandardNormal)
}

/// Fog without depth: the airlight blends in most near the horizon (the
/// upper-middle rows of a forward camera, where the scene is farthest).
fn fog(image: &mut RgbImage, density: f32) {
    let airlight = 200.0;
    let height = image.height().max(1) as f32;
    for (_, y, px) in image.enumerate_pixels_mut() {
        let from_horizon = ((y as f32 / height) - 0.45).abs() / 0.55;
        let t = 1.0 - density * (1.0 - 0.6 * from_horizon).clamp(0.0, 1.0);
        for c in px.0.iter_mut() {
            *c = (f32::from(*c) * t + airlight * (1.0 - t))
                .round()
                .clamp(0.0, 255.0) as u8;
        }
    }
}

fn rain_streaks(image: &mut RgbImage, severity: u8, rng: &mut impl Rng) {
    map_pixels(image, |v| v * (1.0 - 0.05 * f32::from(severity)));
    let (w, h) = (image.width() as i64, image.height() as i64);
    let streaks = (w * h) as f32 * at([0.001, 0.002, 0.003, 0.004, 0.005], severity);
    let length = 4 + 2 * i64::from(severity);
    for _ in 0..streaks as usize {
        let (x0, y0) = (rng.random_range(0..w), rng.random_range(0..h));
        for k in 0..length {
            let (x, y) = (x0 + k / 3, y0 + k);
            if x < w && y < h {
                let px = image.get_pixel_mut(x as u32, y as u32);
                for c in px.0.iter_mut() {
                    *c = ((u16::from(*c) + 200) / 2) as u8;
                }
            }
        }
    }
}

fn snow_flakes(image: &mut RgbImage, severity: u8, rng: &mut impl Rng) {
    map_pixels(image, |v| v * 0.85 + 255.0 * 0.03 * f32::from(severity));
    let (w, h) = (image.width() as i64, image.height() as i64);
    let flakes = (w * h) as f32 * at([0.002, 0.004, 0.006, 0.008, 0.01], severity);
    for _ in 0..flakes as usize {
        let (cx, cy) = (rng.random_range(0..w), rng.random_range(0..h));
        let r: i64 = rng.random_range(1..=2);
        for y in (cy - r).max(0)..(cy + r + 1).min(h) {
            for x in (cx - r).max(0)..(cx + r + 1).min(w) {
                if (x - cx).pow(2) + (y - cy).pow(2) <= r * r {
                    image.put_pixel(x as u32, y as u32, image::Rgb([245, 245, 250]));
                }
            }
        }
    }
}

fn horizontal_blur(image: &mut RgbImage, kernel: u32) {
    let source = image.clone();
    let (w, half) = (image.width() as i64, i64::from(kernel / 2));
    for (x, y, px) in image.enumerate_pixels_mut() {
        let mut sum = [0u32; 3];
        let mut n = 0;
        for dx in -half..=half {
            let sx = (i64::from(x) + dx).clamp(0, w - 1) as u32;
            let s = source.get_pixel(sx, y).0;
            for c in 0..3 {
                sum[c] += u32::from(s[c]);
            }
            n += 1;
        }
        px.0 = sum.map(|s| (s / n) as u8);
    }
}

fn drop_with(scan: &mut Scan, rng: &mut impl Rng, probability: impl Fn(&VeloPoint) -> f32) {
    scan.points
        .retain(|p| !rng.random_bool(f64::from(probability(p).clamp(0.0, 1.0))));
}

/// Moves every point by a normal error of `sigma` per axis; returns how
/// many moved further than [`SURFACE_TOLERANCE_M`].
fn jitter(scan: &mut Scan, rng: &mut impl Rng, sigma: f32) -> usize {
    let mut moved_off = 0;
    for p in &mut scan.points {
        let d = [0; 3].map(|_| sigma * gaussian(rng));
        p.x += d[0];
        p.y += d[1];
        p.z += d[2];
        let off = d[0] * d[0] + d[1] * d[1] + d[2] * d[2] > SURFACE_TOLERANCE_M.powi(2);
        moved_off += usize::from(off);
    }
    moved_off
}

fn scale_intensity(scan: &mut Scan, factor: f32) {
    for p in &mut scan.points {
        p.reflectance *= factor.max(0.0);
    }
}

/// A point in a random direction of the HDL-64E's field of view.
fn random_point(rng: &mut impl Rng, range_m: std::ops::Range<f32>) -> VeloPoint {
    let azimuth = rng.random_range(-std::f32::consts::PI..std::f32::consts::PI);
    let elevation = rng.random_range(-24.9f32..2.0).to_radians();
    let r = rng.random_range(range_m);
    VeloPoint {
        x: r * elevation.cos() * azimuth.cos(),
        y: r * elevation.cos() * azimuth.sin(),
        z: r * elevation.sin(),
        reflectance: rng.random_range(0.0..0.3),
    }
}

/// Adds false returns, `share` of the scan's count, at random directions
/// and ranges; returns how many.
fn add_near_returns(
    scan: &mut Scan,
    rng: &mut impl Rng,
    share: f32,
    range_m: std::ops::Range<f32>,
) -> usize {
    let n = (scan.points.len() as f32 * share) as usize;
    for _ in 0..n {
        let p = random_point(rng, range_m.clone());
        scan.points.push(p);
    }
    n
}

/// The HDL-64E beam a point most likely came from: its elevation binned
/// over the sensor's +2..-24.9 degree span.
fn beam_of(p: &VeloPoint) -> u32 {
    let elevation = p.elevation().to_degrees();
    ((2.0 - elevation) / 26.9 * 64.0).clamp(0.0, 63.0) as u32
}

/// Calibration noise: the projection the network is given sees the points
/// through a slightly wrong extrinsic.
fn misalign(projection: &mut Projection, severity: u8, rng: &mut impl Rng) {
    let angle = at([0.5, 1.0, 1.5, 2.0, 2.5], severity).to_radians();
    let shift = at([0.02, 0.04, 0.06, 0.08, 0.10], severity);
    let axis = Vector3::new(gaussian(rng), gaussian(rng), gaussian(rng));
    let axis = if axis.norm() > 1e-6 {
        axis.normalize()
    } else {
        Vector3::z()
    };
    let rotation = Rotation3::from_scaled_axis(axis * angle).cast::<f64>();
    let mut error = Matrix4::identity();
    error
        .fixed_view_mut::<3, 3>(0, 0)
        .copy_from(rotation.matrix());
    let t = Vector3::new(gaussian(rng), gaussian(rng), gaussian(rng)) * shift / 3f32.sqrt();
    error
        .fixed_view_mut::<3, 1>(0, 3)
        .copy_from(&t.cast::<f64>());
    projection.pixel_from_velo *= error;
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip_and_unknown_names_are_listed() {
        for &c in Corruption::ALL {
            assert_eq!(c.name().parse::<Corruption>(), Ok(c));
        }
        let err = "smog".parse::<Corruption>().unwrap_err();
        assert!(
            err.starts_with("unknown corruption `smog`; known: brightness, darkness"),
            "{err}"
        );
        assert_eq!(Corruption::ALL.len(), 21);
    }
}
