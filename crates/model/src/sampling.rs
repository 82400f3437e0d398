//! Projection of points into the (resized) image and bilinear sampling of
//! image features there, from tensor ops: the four corner rows are gathered
//! with `select`, whose backward is a scatter-add. `grid_sample_2d` is
//! avoided on purpose: under autodiff it is 7-12x slower (MEASUREMENTS.md).
//!
//! Pixel convention as in `fusenav-core`: `(0, 0)` is the centre of the
//! top-left pixel; a feature map of stride `s` has its cell `(i, j)` centred
//! on pixel `((j + 0.5) * s - 0.5, (i + 0.5) * s - 0.5)`.

use burn::prelude::*;
use fusenav_core::projection::MIN_DEPTH_M;

use crate::image_branch::ImageFeatures;
use crate::input::{IMAGE_HEIGHT, IMAGE_WIDTH};

/// Where points land in the image.
#[derive(Clone, Debug)]
pub struct PixelCoords {
    /// `[F, P]` pixels of the resized image.
    pub u: Tensor<2>,
    pub v: Tensor<2>,
    /// `[F, P]` 1 when the point is in front of the camera and inside the image.
    pub inside: Tensor<2>,
}

/// # Shapes
/// `xyz [F, P, 3]` ego metres, `pixel_from_velo [F, 3, 4]` -> `[F, P]` each
pub fn project_points(xyz: Tensor<3>, pixel_from_velo: Tensor<3>) -> PixelCoords {
    let [f, p, _] = xyz.dims();
    let device = xyz.device();
    let homogeneous = Tensor::cat(vec![xyz, Tensor::ones([f, p, 1], &device)], 2);
    let pixels = homogeneous.matmul(pixel_from_velo.swap_dims(1, 2)); // [F, P, 3]
    let depth = pixels.clone().slice([0..f, 0..p, 2..3]).reshape([f, p]);
    let in_front = depth.clone().greater_equal_elem(MIN_DEPTH_M);
    let depth = depth.clamp_min(MIN_DEPTH_M);
    let u = pixels.clone().slice([0..f, 0..p, 0..1]).reshape([f, p]) / depth.clone();
    let v = pixels.slice([0..f, 0..p, 1..2]).reshape([f, p]) / depth;
    let inside = in_front
        .bool_and(u.clone().greater_equal_elem(-0.5))
        .bool_and(u.clone().lower_elem(IMAGE_WIDTH as f64 - 0.5))
        .bool_and(v.clone().greater_equal_elem(-0.5))
        .bool_and(v.clone().lower_elem(IMAGE_HEIGHT as f64 - 0.5))
        .float();
    PixelCoords { u, v, inside }
}

/// Bilinear sample of `map` (stride `stride`) at pixels `(u, v)`, border
/// cells repeated past the edge.
///
/// # Shapes
/// `map [F, C, H, W]`, `u, v [F, P]` -> `[F, P, C]`
pub fn bilinear_sample(map: Tensor<4>, u: Tensor<2>, v: Tensor<2>, stride: usize) -> Tensor<3> {
    let [f, c, h, w] = map.dims();
    let [_, p] = u.dims();
    let device = map.device();
    let s = stride as f64;
    let x = ((u + 0.5) / s - 0.5).clamp(0.0, (w - 1) as f64);
    let y = ((v + 0.5) / s - 0.5).clamp(0.0, (h - 1) as f64);
    let (x0, y0) = (x.clone().floor(), y.clone().floor());
    let (wx, wy) = (x - x0.clone(), y - y0.clone());
    let (x1, y1) = (
        (x0.clone() + 1.0).clamp_max((w - 1) as f64),
        (y0.clone() + 1.0).clamp_max((h - 1) as f64),
    );
    let rows = map
        .reshape([f, c, h * w])
        .swap_dims(1, 2)
        .reshape([f * h * w, c]);
    let frame_offset =
        Tensor::<1, Int>::arange(0..f as i64, &device).reshape([f, 1]) * ((h * w) as i64);
    let corner = |xi: Tensor<2>, yi: Tensor<2>| {
        let index = (yi * (w as f64) + xi).int() + frame_offset.clone();
        rows.clone()
            .select(0, index.reshape([f * p]))
            .reshape([f, p, c])
    };
    let weight = |t: Tensor<2>| t.unsqueeze_dim::<3>(2);
    let (one_x, one_y) = (wx.clone().neg() + 1.0, wy.clone().neg() + 1.0);
    corner(x0.clone(), y0.clone()) * weight(one_x.clone() * one_y.clone())
        + corner(x1.clone(), y0) * weight(wx.clone() * one_y)
        + corner(x0, y1.clone()) * weight(one_x * wy.clone())
        + corner(x1, y1) * weight(wx * wy)
}

/// Image features at the points: every level sampled and combined with the
/// branch's learned level weights, zero outside the image or without one.
///
/// # Shapes
/// `xyz [F, P, 3]` -> features `[F, P, D]`, mask `[F, P]`
pub fn sample_image_features(
    image: &ImageFeatures,
    xyz: Tensor<3>,
    pixel_from_velo: Tensor<3>,
    image_present: Tensor<1>,
) -> (Tensor<3>, Tensor<2>) {
    let coords = project_points(xyz, pixel_from_velo);
    let mask = coords.inside.clone() * image_present.unsqueeze_dim(1);
    let features = image
        .levels
        .iter()
        .zip(&image.strides)
        .enumerate()
        .map(|(i, (level, &stride))| {
            let weight = image.level_weights.clone().narrow(0, i, 1).unsqueeze::<3>();
            bilinear_sample(level.clone(), coords.u.clone(), coords.v.clone(), stride) * weight
        })
        .reduce(|a, b| a + b);
    let features = match features {
        Some(f) => f * mask.clone().unsqueeze_dim(2),
        None => Tensor::zeros([mask.dims()[0], mask.dims()[1], 1], &mask.device()),
    };
    (features, mask)
}
