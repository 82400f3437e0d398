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

use crate::geometry::{Aabb, Ray, V3};
use crate::light::Environment;
use crate::materials::Rgb;
use crate::noise::gaussian;
use crate::scene::{ConeBuffers, FrameScene, Hit, SweepBuffers, NO_OBJECT};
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

/// `x.round().clamp(0.0, 255.0) as u8` without the libm call that
/// `round` is on x86-64's baseline.
fn to_byte(x: f32) -> u8 {
    if x.is_nan() || x <= 0.0 {
        return 0;
    }
    if x >= 255.0 {
        return 255;
    }
    let whole = x as u8;
    if x - f32::from(whole) >= 0.5 {
        whole + 1
    } else {
        whole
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
    let view = View {
        camera,
        scene,
        env,
        rotation,
        origin,
    };
    radiance
        .par_chunks_mut(width * TILE)
        .zip(depth_m.par_chunks_mut(width * TILE))
        .zip(object_ids.par_chunks_mut(width * TILE))
        .enumerate()
        .for_each(|(band, ((colours, depths), ids))| {
            let mut tile = Tile::default();
            let rows = colours.len() / width;
            for u0 in (0..width).step_by(TILE) {
                let cols = TILE.min(width - u0);
                view.trace_tile(&mut tile, u0, band * TILE, cols, rows);
                for dv in 0..rows {
                    let at = dv * width + u0;
                    let traced = &tile.pixels[dv * TILE..dv * TILE + cols];
                    for (du, &(colour, depth, id)) in traced.iter().enumerate() {
                        colours[at + du] = colour;
                        depths[at + du] = depth;
                        ids[at + du] = id;
                    }
                }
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
                    out[u * 3 + k] = to_byte(noisy * 255.0);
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

/// Pixels are traced in square tiles: the scenery that a tile's rays may
/// meet, and that its shadow rays may meet, is gathered once for the tile.
const TILE: usize = 8;
/// Slack on a tile's cone, in metres at one metre: far above the rounding
/// of a ray direction (a pixel is about 1.4e-3).
const TILE_SLACK: f32 = 1e-4;

/// What a frame is seen from.
struct View<'a> {
    camera: &'a CameraModel,
    scene: &'a FrameScene<'a>,
    env: &'a Environment,
    rotation: Matrix3<f32>,
    /// The camera centre in the world.
    origin: V3,
}

/// A tile's working buffers, reused from tile to tile.
#[derive(Default)]
struct Tile {
    rays: Vec<Ray>,
    ego_rays: Vec<Ray>,
    cone: ConeBuffers,
    shadows: SweepBuffers,
    /// Colour, depth and object id per pixel, rows of [`TILE`].
    pixels: Vec<(Rgb, f32, u32)>,
}

impl View<'_> {
    fn world_ray(&self, u: usize, v: usize) -> (Ray, Ray) {
        let ego_ray = self.camera.ray(u as f32, v as f32);
        let ray = Ray {
            origin: self.origin,
            dir: self.rotation * ego_ray.dir,
        };
        (ray, ego_ray)
    }

    /// Traces the `cols` x `rows` pixels from (`u0`, `v0`) into `tile.pixels`.
    fn trace_tile(&self, tile: &mut Tile, u0: usize, v0: usize, cols: usize, rows: usize) {
        tile.rays.clear();
        tile.ego_rays.clear();
        for v in v0..v0 + rows {
            for u in u0..u0 + cols {
                let (ray, ego_ray) = self.world_ray(u, v);
                tile.rays.push(ray);
                tile.ego_rays.push(ego_ray);
            }
        }
        // The rays through a rectangle of the image plane fill the cone of
        // its corner rays; a tile one pixel wide or high has none.
        let corners = (cols > 1 && rows > 1).then(|| {
            let (u1, v1) = (u0 + cols - 1, v0 + rows - 1);
            [(u0, v0), (u1, v0), (u1, v1), (u0, v1)].map(|(u, v)| self.world_ray(u, v).0.dir)
        });
        let hits = self.scene.cast_cone(
            &tile.rays,
            corners,
            TILE_SLACK,
            CAMERA_RANGE_M,
            &mut tile.cone,
        );
        // The shadow rays of the sunlit-facing hits, gathered for the tile.
        let env = self.env;
        let shadow_ray = |hit: &Hit| {
            let facing_sun = env.sun[0] > 0.05 && hit.normal.dot(&env.sun_dir) > 0.0;
            facing_sun.then(|| Ray {
                origin: hit.point + hit.normal * SHADOW_OFFSET_M,
                dir: env.sun_dir,
            })
        };
        let origins = hits
            .iter()
            .flatten()
            .filter_map(shadow_ray)
            .fold(Aabb::empty(), |b, r| {
                b.union(&Aabb {
                    min: r.origin,
                    max: r.origin,
                })
            });
        let sweep = self
            .scene
            .sweep(&origins, &env.sun_dir, SHADOW_RANGE_M, &mut tile.shadows);
        tile.pixels
            .resize(TILE * TILE, ([0.0; 3], f32::INFINITY, NO_OBJECT));
        for (k, ((ray, ego_ray), hit)) in tile.rays.iter().zip(&tile.ego_rays).zip(hits).enumerate()
        {
            let sunlit = hit
                .as_ref()
                .and_then(shadow_ray)
                .is_some_and(|shadow| !self.scene.occluded_among(&shadow, SHADOW_RANGE_M, &sweep));
            tile.pixels[(k / cols) * TILE + k % cols] =
                shade_ray(env, ray, ego_ray, self.camera, hit, sunlit);
        }
    }
}

fn shade_ray(
    env: &Environment,
    ray: &Ray,
    ego_ray: &Ray,
    camera: &CameraModel,
    hit: Option<Hit>,
    sunlit: bool,
) -> (Rgb, f32, u32) {
    let glare = if env.glare > 0.0 {
        0.35 * env.glare * (-(1.0 - ray.dir.dot(&env.sun_dir)) / 0.015).exp()
    } else {
        0.0
    };
    let Some(hit) = hit else {
        let sky = env.through_haze(env.sky(&ray.dir), CAMERA_RANGE_M * 3.0);
        return (
            [0, 1, 2].map(|k| sky[k] + glare * env.sun[k]),
            f32::INFINITY,
            NO_OBJECT,
        );
    };
    let surface = hit.surface(&env.conditions);
    let lit = env.shade(&surface, &hit.point, &hit.normal, &ray.dir, sunlit);
    let colour = env.through_haze(lit, hit.t);
    let depth = camera.depth_of(&ego_ray.at(hit.t));
    (
        [0, 1, 2].map(|k| colour[k] + glare * env.sun[k]),
        depth,
        hit.object(),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bytes_round_as_round_does() {
        for i in -600..=140_000 {
            let x = i as f32 * 0.002 - 0.2;
            assert_eq!(to_byte(x), x.round().clamp(0.0, 255.0) as u8, "{x}");
        }
        for x in [
            0.49999997f32,
            0.5,
            1.5,
            254.5,
            254.49998,
            255.0,
            1e9,
            f32::NAN,
            -0.0,
        ] {
            assert_eq!(to_byte(x), x.round().clamp(0.0, 255.0) as u8, "{x}");
        }
    }
}
