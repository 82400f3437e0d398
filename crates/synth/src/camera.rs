//! The colour camera image_2: one ray per pixel through the calibrated
//! projection (so rendered pixels and projected points agree exactly),
//! shaded with sun shadows, lamps and headlights, hazed, rained or snowed
//! on, then exposed, noised and quantised to 8 bits.

use fusenav_core::{ImageSize, Pose};
use fusenav_kitti::calib::LEFT_COLOUR_CAMERA;
use fusenav_kitti::Calibration;
use image::RgbImage;
use nalgebra::{Matrix3, Vector3};
use rayon::prelude::*;

use crate::geometry::{Ray, V3};
use crate::light::Environment;
use crate::materials::Rgb;
use crate::noise::gaussian;
use crate::scene::{FrameScene, NO_OBJECT};
use crate::weather::precipitation;

/// Farther than this the camera sees sky.
const CAMERA_RANGE_M: f32 = 600.0;
/// Shadow rays start this far off the surface, against self-shadowing.
const SHADOW_OFFSET_M: f32 = 0.02;
const SHADOW_RANGE_M: f32 = 300.0;

/// Rays of the camera in the Velodyne (ego) frame, from its calibration.
#[derive(Clone, Debug)]
pub struct CameraModel {
    pub size: ImageSize,
    /// The camera centre in the ego frame.
    origin: V3,
    /// Ego-frame direction of the ray through pixel (u, v): `m_inv * (u, v, 1)`.
    m_inv: Matrix3<f32>,
    /// Depth along the optical axis: `depth_row . (x, y, z, 1)`.
    depth_row: [f32; 4],
}

impl CameraModel {
    pub fn new(calib: &Calibration, size: ImageSize) -> Option<Self> {
        let projection = calib.projection(LEFT_COLOUR_CAMERA, size);
        let p = projection.pixel_from_velo;
        let m = p.fixed_view::<3, 3>(0, 0).into_owned();
        let m_inv = m.try_inverse()?;
        let origin = -(m_inv * Vector3::new(p[(0, 3)], p[(1, 3)], p[(2, 3)]));
        Some(Self {
            size,
            origin: origin.cast::<f32>(),
            m_inv: m_inv.cast::<f32>(),
            depth_row: [
                p[(2, 0)] as f32,
                p[(2, 1)] as f32,
                p[(2, 2)] as f32,
                p[(2, 3)] as f32,
            ],
        })
    }

    /// The ego-frame ray through the centre of pixel (u, v).
    pub fn ray(&self, u: f32, v: f32) -> Ray {
        Ray::new(self.origin, self.m_inv * V3::new(u, v, 1.0))
    }

    pub fn depth_of(&self, p: &V3) -> f32 {
        let r = &self.depth_row;
        r[0] * p.x + r[1] * p.y + r[2] * p.z + r[3]
    }
}

/// Display gamma (1/2.2) by table with linear interpolation: powf per
/// channel per pixel was a visible share of a frame's time.
struct GammaTable(Vec<f32>);

const GAMMA_STEPS: usize = 1 << 12;

impl GammaTable {
    fn new() -> Self {
        Self(
            (0..=GAMMA_STEPS)
                .map(|i| (i as f32 / GAMMA_STEPS as f32).powf(1.0 / 2.2))
                .collect(),
        )
    }

    /// `x^(1/2.2)` for `x` in [0, 1]; the steep start is computed exactly.
    fn encode(&self, x: f32) -> f32 {
        let f = x.clamp(0.0, 1.0) * GAMMA_STEPS as f32;
        if f < 16.0 {
            return x.max(0.0).powf(1.0 / 2.2);
        }
        let i = (f as usize).min(GAMMA_STEPS - 1);
        self.0[i] + (self.0[i + 1] - self.0[i]) * (f - i as f32)
    }
}

/// A rendered frame with what tests check it against.
pub struct Render {
    pub image: RgbImage,
    /// Depth along the optical axis of the surface seen in each pixel
    /// (infinite for sky), row-major.
    pub depth_m: Vec<f32>,
    /// Object id seen in each pixel ([`NO_OBJECT`] for ground and sky).
    pub object_ids: Vec<u32>,
}

/// The ego pose as f32 rotation and translation.
pub fn world_from_ego(pose: &Pose) -> (Matrix3<f32>, V3) {
    let r = pose
        .rotation
        .to_rotation_matrix()
        .into_inner()
        .cast::<f32>();
    (r, pose.translation.vector.cast::<f32>())
}

pub fn render(
    camera: &CameraModel,
    scene: &FrameScene,
    env: &Environment,
    ego_pose: &Pose,
    noise: f32,
    seed: u64,
) -> Render {
    let (width, height) = (camera.size.width as usize, camera.size.height as usize);
    let (rotation, translation) = world_from_ego(ego_pose);
    let origin = rotation * camera.origin + translation;
    let mut radiance = vec![[0.0f32; 3]; width * height];
    let mut depth_m = vec![f32::INFINITY; width * height];
    let mut object_ids = vec![NO_OBJECT; width * height];
    radiance
        .par_chunks_mut(width)
        .zip(depth_m.par_chunks_mut(width))
        .zip(object_ids.par_chunks_mut(width))
        .enumerate()
        .for_each(|(v, ((row, depths), ids))| {
            for u in 0..width {
                let ego_ray = camera.ray(u as f32, v as f32);
                let ray = Ray {
                    origin,
                    dir: rotation * ego_ray.dir,
                };
                let (colour, depth, id) = shade_ray(scene, env, &ray, &ego_ray, camera);
                row[u] = colour;
                depths[u] = depth;
                ids[u] = id;
            }
        });
    precipitation(&mut radiance, width, height, env, seed);
    let sd = env.noise_levels * noise / 255.0;
    let exposure = env.exposure;
    let gamma = GammaTable::new();
    let mut pixels = vec![0u8; width * height * 3];
    pixels
        .par_chunks_mut(width * 3)
        .zip(radiance.par_chunks(width))
        .enumerate()
        .for_each(|(v, (out, row))| {
            for (u, c) in row.iter().enumerate() {
                let index = (v * width + u) as u64;
                for k in 0..3 {
                    let toned = gamma.encode(1.0 - (-exposure * c[k]).exp());
                    let noisy = toned + sd * gaussian(seed, index, k as u64);
                    out[u * 3 + k] = (noisy * 255.0).round().clamp(0.0, 255.0) as u8;
                }
            }
        });
    let image =
        RgbImage::from_raw(camera.size.width, camera.size.height, pixels).unwrap_or_default();
    Render {
        image,
        depth_m,
        object_ids,
    }
}

fn shade_ray(
    scene: &FrameScene,
    env: &Environment,
    ray: &Ray,
    ego_ray: &Ray,
    camera: &CameraModel,
) -> (Rgb, f32, u32) {
    let glare = if env.glare > 0.0 {
        0.35 * env.glare * (-(1.0 - ray.dir.dot(&env.sun_dir)) / 0.015).exp()
    } else {
        0.0
    };
    let Some(hit) = scene.cast(ray, CAMERA_RANGE_M) else {
        let sky = env.through_haze(env.sky(&ray.dir), CAMERA_RANGE_M * 3.0);
        return (
            [0, 1, 2].map(|k| sky[k] + glare * env.sun[k]),
            f32::INFINITY,
            NO_OBJECT,
        );
    };
    let surface = hit.surface(&env.conditions);
    let facing_sun = env.sun[0] > 0.05 && hit.normal.dot(&env.sun_dir) > 0.0;
    let sunlit = facing_sun
        && !scene.occluded(
            &Ray {
                origin: hit.point + hit.normal * SHADOW_OFFSET_M,
                dir: env.sun_dir,
            },
            SHADOW_RANGE_M,
        );
    let lit = env.shade(&surface, &hit.point, &hit.normal, &ray.dir, sunlit);
    let colour = env.through_haze(lit, hit.t);
    let depth = camera.depth_of(&ego_ray.at(hit.t));
    (
        [0, 1, 2].map(|k| colour[k] + glare * env.sun[k]),
        depth,
        hit.object(),
    )
}
