//! The paper's augmentations (random horizontal flip, brightness-contrast,
//! point cloud rotation about z, scaling, jitter, dropout), applied to a
//! sample so that inputs and targets stay consistent: a flip mirrors the
//! image, negates y of points, waypoints, goal and motion and swaps left and
//! right; a rotation or scaling of the points moves the targets and the BEV
//! grid with them, and each frame's projection is updated so that points
//! still land on the pixels that show them.

use fusenav_core::nav::RelativePose;
use fusenav_core::Projection;
use fusenav_kitti::sidecar::{BevClass, BevGrid, BEV_COLS, BEV_ROWS};
use fusenav_kitti::Observation;
use image::RgbImage;
use nalgebra::{Matrix3, Matrix4, Vector3};
use rand::Rng;
use serde::{Deserialize, Serialize};

use crate::corrupt::{gaussian, Corruption, Target, SEVERITIES};
use crate::sample::{SampleData, SampleRun};
use crate::targets::Targets;

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct AugmentConfig {
    pub flip_prob: f64,
    pub brightness_contrast_prob: f64,
    /// Brightness shifts by up to this share of full scale.
    pub max_brightness_delta: f32,
    /// Contrast scales by a factor within 1 +- this.
    pub max_contrast_delta: f32,
    pub rotate_prob: f64,
    pub max_rotation_deg: f64,
    pub scale_prob: f64,
    /// Points scale by a factor within 1 +- this.
    pub max_scale_delta: f64,
    pub jitter_prob: f64,
    pub jitter_sigma_m: f32,
    pub dropout_prob: f64,
    /// Up to this share of the points is dropped.
    pub max_dropout: f64,
    /// The share of samples trained without the LiDAR motion prior, so that
    /// the network also learns to drive where registration fails or a scan
    /// is missing. Applied by the trainer, which computes the prior.
    pub prior_dropout_prob: f64,
    /// The share of samples trained under a corruption of the suite
    /// (docs/corruptions.md), drawn with a severity of 1..=5 and applied to
    /// every frame of the window, as a real fog lasts; the temporal
    /// corruptions, which read other frames, are not drawn.
    pub corruption_prob: f64,
    /// Corruptions never drawn in training, so that evaluation shows how the
    /// reliability weighting meets degradations it never saw.
    pub held_out_corruptions: Vec<Corruption>,
}

impl Default for AugmentConfig {
    fn default() -> Self {
        Self {
            flip_prob: 0.5,
            brightness_contrast_prob: 0.5,
            max_brightness_delta: 0.2,
            max_contrast_delta: 0.2,
            rotate_prob: 0.5,
            max_rotation_deg: 5.0,
            scale_prob: 0.5,
            max_scale_delta: 0.05,
            jitter_prob: 0.5,
            jitter_sigma_m: 0.01,
            dropout_prob: 0.5,
            max_dropout: 0.2,
            prior_dropout_prob: 0.1,
            corruption_prob: 0.3,
            held_out_corruptions: vec![
                Corruption::CameraSnow,
                Corruption::MotionBlur,
                Corruption::LidarSnow,
                Corruption::Crosstalk,
            ],
        }
    }
}

impl AugmentConfig {
    /// No augmentation at all (evaluation).
    pub fn none() -> Self {
        Self {
            flip_prob: 0.0,
            brightness_contrast_prob: 0.0,
            rotate_prob: 0.0,
            scale_prob: 0.0,
            jitter_prob: 0.0,
            dropout_prob: 0.0,
            prior_dropout_prob: 0.0,
            corruption_prob: 0.0,
            ..Self::default()
        }
    }
}

/// The augmentations drawn for a sample, or alike for the consecutive
/// samples of a run: their frames transformed once, each one's targets and
/// BEV grid as the frames.
#[derive(Clone, Debug, PartialEq)]
pub struct Augmentation {
    flip: bool,
    /// (brightness, contrast)
    shade: Option<(f32, f32)>,
    rotation: Option<f64>,
    scale: Option<f64>,
    jitter_sigma_m: Option<f32>,
    /// The share of the points kept.
    keep: Option<f64>,
}

impl Augmentation {
    /// Draws each augmentation with its probability, always with as many
    /// draws: generators in the same state draw the same augmentation, and
    /// what a sample's noise draws after it does not depend on the choices.
    pub fn draw(config: &AugmentConfig, rng: &mut impl Rng) -> Self {
        let mut chance = |p: f64| rng.random_bool(p.clamp(0.0, 1.0));
        let (flip, shade, turn, stretch, jitter, thin) = (
            chance(config.flip_prob),
            chance(config.brightness_contrast_prob),
            chance(config.rotate_prob),
            chance(config.scale_prob),
            chance(config.jitter_prob),
            chance(config.dropout_prob),
        );
        let mut unit = || rng.random_range(-1.0..=1.0);
        let brightness = unit() as f32 * config.max_brightness_delta;
        let contrast = 1.0 + unit() as f32 * config.max_contrast_delta;
        let angle = unit() * config.max_rotation_deg.to_radians();
        let factor = 1.0 + unit() * config.max_scale_delta;
        let keep = 1.0 - rng.random_range(0.0..=config.max_dropout.clamp(0.0, 1.0));
        Self {
            flip,
            shade: shade.then_some((brightness, contrast)),
            rotation: turn.then_some(angle),
            scale: stretch.then_some(factor),
            jitter_sigma_m: jitter.then_some(config.jitter_sigma_m),
            keep: thin.then_some(keep),
        }
    }

    /// Applies the augmentation to a sample's frames, targets and BEV grid.
    /// The geometric ones move every scan; the noise (jitter, dropout),
    /// drawn from `rng`, only those the input reads: a motion history
    /// already registered from the clean scans (the trainer's cache) does
    /// not read the scans before the window, and noise on them is a
    /// loader's work wasted. Run after [`corrupt`], which drops that motion
    /// where it corrupts the LiDAR.
    pub fn apply(&self, sample: &mut SampleData, rng: &mut impl Rng) {
        if self.flip {
            flip(sample);
        }
        if let Some((brightness, contrast)) = self.shade {
            for frame in &mut sample.history {
                if let Observation::Present(image) = &mut frame.image {
                    brightness_contrast(image, brightness, contrast);
                }
            }
        }
        if let Some(angle) = self.rotation {
            rotate_about_z(sample, angle);
        }
        if let Some(factor) = self.scale {
            scale(sample, factor);
        }
        if let Some(sigma) = self.jitter_sigma_m {
            for scan in sample
                .frames_read_mut()
                .iter_mut()
                .filter_map(|f| scan_mut(&mut f.scan))
            {
                for p in &mut scan.points {
                    p.x += sigma * gaussian(rng);
                    p.y += sigma * gaussian(rng);
                    p.z += sigma * gaussian(rng);
                }
            }
        }
        if let Some(keep) = self.keep {
            for scan in sample
                .frames_read_mut()
                .iter_mut()
                .filter_map(|f| scan_mut(&mut f.scan))
            {
                scan.points.retain(|_| rng.random_bool(keep));
            }
        }
    }

    /// The share of each scan's returns the dropout keeps (1 without it): the
    /// LiDAR's health is the share of its returns still true, so a thinned
    /// clean scan is as healthy as the point reduction that keeps as many.
    /// Labelled 1, the scans thinned by up to a fifth taught the scorer that
    /// the returns a fog takes do not matter.
    pub fn lidar_health_factor(&self) -> f32 {
        self.keep.map_or(1.0, |keep| keep as f32)
    }

    /// Applies the augmentation to a run's frames (its span) once, and moves
    /// each of its samples' targets and BEV grid as the frames.
    pub fn apply_to_run(&self, run: &mut SampleRun, rng: &mut impl Rng) {
        self.apply(&mut run.span, rng);
        for member in &mut run.members {
            self.apply_to_labels(&mut member.targets, &mut member.bev);
        }
    }

    /// Moves another sample's targets and BEV grid as [`Augmentation::apply`]
    /// moves the frames.
    fn apply_to_labels(&self, targets: &mut Targets, bev: &mut BevGrid) {
        if self.flip {
            mirror_labels(targets, bev);
        }
        if let Some(angle) = self.rotation {
            transform_labels(targets, bev, &rotation_about_z(angle));
        }
        if let Some(factor) = self.scale {
            transform_labels(targets, bev, &(Matrix3::identity() * factor));
        }
    }
}

/// Applies each augmentation with its probability ([`Augmentation`]).
pub fn augment(sample: &mut SampleData, config: &AugmentConfig, rng: &mut impl Rng) {
    Augmentation::draw(config, rng).apply(sample, rng);
}

/// Corrupts the whole history with the probability of the config, a
/// corruption and severity drawn among those trained on; returns the
/// health of (camera, LiDAR) at each frame of the history, the reliability
/// scores' target. Runs on the scans as recorded, before [`augment`].
pub fn corrupt(
    sample: &mut SampleData,
    config: &AugmentConfig,
    rng: &mut impl Rng,
) -> Vec<[f32; 2]> {
    let trained: Vec<Corruption> = Corruption::ALL
        .iter()
        .copied()
        .filter(|c| c.acts_on_frames() && !config.held_out_corruptions.contains(c))
        .collect();
    if trained.is_empty() || !rng.random_bool(config.corruption_prob.clamp(0.0, 1.0)) {
        return vec![[1.0, 1.0]; sample.history.len()];
    }
    let corruption = trained[rng.random_range(0..trained.len())];
    let severity = rng.random_range(SEVERITIES);
    let health = corruption.apply_to_window(&mut sample.history, severity, rng);
    if corruption.target() == Target::Lidar {
        sample.registered_motion = None;
    }
    health
}

fn scan_mut(scan: &mut Observation<fusenav_kitti::Scan>) -> Option<&mut fusenav_kitti::Scan> {
    match scan {
        Observation::Present(s) => Some(s),
        _ => None,
    }
}

/// The mirror image about the ego x-z plane.
pub fn flip(sample: &mut SampleData) {
    for frame in &mut sample.history {
        let width = match &mut frame.image {
            Observation::Present(image) => {
                image::imageops::flip_horizontal_in_place(image);
                Some(image.width())
            }
            _ => frame.projection.map(|p| p.size.width),
        };
        if let Some(scan) = scan_mut(&mut frame.scan) {
            for p in &mut scan.points {
                p.y = -p.y;
            }
        }
        if let (Some(projection), Some(width)) = (&mut frame.projection, width) {
            // u' = W - 1 - u in the pixel-centre convention, of the point (x, -y, z).
            let mirror_pixels = Matrix3::new(
                -1.0,
                0.0,
                f64::from(width) - 1.0,
                0.0,
                1.0,
                0.0,
                0.0,
                0.0,
                1.0,
            );
            let mirror_points =
                Matrix4::from_diagonal(&nalgebra::Vector4::new(1.0, -1.0, 1.0, 1.0));
            projection.pixel_from_velo = mirror_pixels * projection.pixel_from_velo * mirror_points;
        }
    }
    mirror_labels(&mut sample.targets, &mut sample.bev);
    sample.past_motion.iter_mut().for_each(mirror_motion);
    registered_motions(sample).for_each(mirror_motion);
}

/// Targets and a BEV grid seen in the mirror of [`flip`].
fn mirror_labels(t: &mut Targets, bev: &mut BevGrid) {
    for w in &mut t.waypoints {
        w[1] = -w[1];
    }
    t.goal[1] = -t.goal[1];
    mirror_motion(&mut t.relative_pose);
    t.command = t.command.mirrored();
    let old = bev.clone();
    for row in 0..BEV_ROWS {
        for col in 0..BEV_COLS {
            bev.set(row, col, old.get(row, BEV_COLS - 1 - col));
        }
    }
}

pub fn brightness_contrast(image: &mut RgbImage, brightness: f32, contrast: f32) {
    let n = (image.width() * image.height()).max(1) as f32;
    let sum: u64 = image.as_raw().iter().map(|&v| u64::from(v)).sum();
    let mean = sum as f32 / (3.0 * n);
    // One entry per byte value: the map is per value, and a table costs a
    // lookup a byte where the arithmetic and rounding cost several.
    let table: [u8; 256] = std::array::from_fn(|v| {
        let x = (v as f32 - mean) * contrast + mean + brightness * 255.0;
        x.round().clamp(0.0, 255.0) as u8
    });
    for v in image.iter_mut() {
        *v = table[usize::from(*v)];
    }
}

/// Applies the linear map `m` (a rotation about z, a uniform scaling) to the
/// points of every frame, to the targets and to the BEV grid.
fn transform_points(sample: &mut SampleData, m: Matrix3<f64>) {
    let Some(inverse) = m.try_inverse() else {
        return;
    };
    let mf = m.cast::<f32>();
    for frame in &mut sample.history {
        if let Some(scan) = scan_mut(&mut frame.scan) {
            for p in &mut scan.points {
                let q = mf * Vector3::new(p.x, p.y, p.z);
                (p.x, p.y, p.z) = (q.x, q.y, q.z);
            }
        }
        if let Some(projection) = &mut frame.projection {
            let mut h = Matrix4::identity();
            h.fixed_view_mut::<3, 3>(0, 0).copy_from(&inverse);
            *projection = Projection::new(projection.pixel_from_velo * h, projection.size);
        }
    }
    for motion in &mut sample.past_motion {
        transform_motion(&mf, motion);
    }
    registered_motions(sample).for_each(|motion| transform_motion(&mf, motion));
    transform_labels(&mut sample.targets, &mut sample.bev, &m);
}

/// Targets and a BEV grid moved with points mapped by `m`.
fn transform_labels(t: &mut Targets, bev: &mut BevGrid, m: &Matrix3<f64>) {
    let Some(inverse) = m.try_inverse() else {
        return;
    };
    let mf = m.cast::<f32>();
    let map2 = |v: [f32; 2]| {
        let q = mf * Vector3::new(v[0], v[1], 0.0);
        [q.x, q.y]
    };
    for w in &mut t.waypoints {
        *w = map2(*w);
    }
    t.goal = map2(t.goal);
    transform_motion(&mf, &mut t.relative_pose);
    *bev = resample_bev(bev, &inverse);
}

fn registered_motions(sample: &mut SampleData) -> impl Iterator<Item = &mut RelativePose> {
    sample.registered_motion.iter_mut().flatten().flatten()
}

/// A motion (translation, rotation vector) seen in a mirror: reflection by
/// diag(1, -1, 1) flips y of translations; rotation vectors, being axial,
/// become (-rx, ry, -rz).
fn mirror_motion(r: &mut RelativePose) {
    r[1] = -r[1];
    r[3] = -r[3];
    r[5] = -r[5];
}

/// A motion seen through the linear map `m` (a rotation about z, a uniform
/// scaling): the translation maps by m; conjugating a rotation by a rotation
/// turns its axis by it, and a scaling leaves it alone, so the axis maps by m
/// divided by m's scale.
fn transform_motion(m: &Matrix3<f32>, r: &mut RelativePose) {
    let translation = m * Vector3::new(r[0], r[1], r[2]);
    let scale = m.determinant().abs().cbrt().max(f32::EPSILON);
    let axis = m * Vector3::new(r[3], r[4], r[5]) / scale;
    *r = [
        translation.x,
        translation.y,
        translation.z,
        axis.x,
        axis.y,
        axis.z,
    ];
}

/// The grid seen after the points moved by m: each cell takes the class of
/// the old cell under `inverse` of its centre.
fn resample_bev(grid: &BevGrid, inverse: &Matrix3<f64>) -> BevGrid {
    let mut out = BevGrid::default();
    for row in 0..BEV_ROWS {
        for col in 0..BEV_COLS {
            let (x, y) = BevGrid::cell_center_m(row, col);
            let q = inverse * Vector3::new(f64::from(x), f64::from(y), 0.0);
            let class = BevGrid::cell_of(q.x as f32, q.y as f32)
                .map_or(BevClass::Free, |(r, c)| grid.get(r, c));
            out.set(row, col, class);
        }
    }
    out
}

pub fn rotate_about_z(sample: &mut SampleData, angle: f64) {
    transform_points(sample, rotation_about_z(angle));
}

fn rotation_about_z(angle: f64) -> Matrix3<f64> {
    *nalgebra::Rotation3::from_axis_angle(&Vector3::z_axis(), angle).matrix()
}

pub fn scale(sample: &mut SampleData, factor: f64) {
    transform_points(sample, Matrix3::identity() * factor);
}
