//! Pinhole projection of Velodyne points into a camera image, for any resize of
//! that image.
//!
//! Pixel convention: `(u, v) = (0, 0)` is the centre of the top-left pixel, so
//! the image covers `u` in `[-0.5, width - 0.5)`; pixel `(i, j)` is the one at
//! `(u.round(), v.round())`. Resizing by `s` maps `u` to `(u + 0.5) * s - 0.5`,
//! the convention of bilinear resampling without corner alignment.

use nalgebra::{Matrix3, Matrix3x4, Vector4};

/// Points nearer than this in front of the camera (metres along its optical
/// axis) are treated as behind it: their projection is unstable.
pub const MIN_DEPTH_M: f64 = 0.1;

#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct ImageSize {
    pub width: u32,
    pub height: u32,
}

impl ImageSize {
    pub fn new(width: u32, height: u32) -> Self {
        Self { width, height }
    }
}

impl std::fmt::Display for ImageSize {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}x{}", self.width, self.height)
    }
}

/// Pixels of an image resized from `from` to `to`, from its pixels at
/// `from` (pixel-centre convention, see the module docs).
pub fn resize_pixels(from: ImageSize, to: ImageSize) -> Matrix3<f64> {
    let sx = f64::from(to.width) / f64::from(from.width);
    let sy = f64::from(to.height) / f64::from(from.height);
    Matrix3::new(
        sx,
        0.0,
        0.5 * sx - 0.5,
        0.0,
        sy,
        0.5 * sy - 0.5,
        0.0,
        0.0,
        1.0,
    )
}

/// Where a point lands: pixel coordinates, depth along the optical axis, and
/// whether it is in front of the camera and inside the image.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ProjectedPoint {
    pub u: f32,
    pub v: f32,
    pub depth_m: f32,
    pub inside: bool,
}

/// `pixel_from_velo`: the 3x4 matrix taking homogeneous Velodyne points to
/// homogeneous pixels of an image of `size` (for KITTI raw data
/// `P_rect_02 * R_rect_00 * [R|T]velo_to_cam`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Projection {
    pub pixel_from_velo: Matrix3x4<f64>,
    pub size: ImageSize,
}

impl Projection {
    pub fn new(pixel_from_velo: Matrix3x4<f64>, size: ImageSize) -> Self {
        Self {
            pixel_from_velo,
            size,
        }
    }

    /// The same camera seen through the image resized to `size`.
    pub fn resized(&self, size: ImageSize) -> Self {
        Self::new(resize_pixels(self.size, size) * self.pixel_from_velo, size)
    }

    /// Projects one point given in the Velodyne frame.
    pub fn project(&self, xyz: [f32; 3]) -> ProjectedPoint {
        let p = self.pixel_from_velo
            * Vector4::new(f64::from(xyz[0]), f64::from(xyz[1]), f64::from(xyz[2]), 1.0);
        let depth = p.z;
        if depth < MIN_DEPTH_M {
            return ProjectedPoint {
                u: f32::NAN,
                v: f32::NAN,
                depth_m: depth as f32,
                inside: false,
            };
        }
        let (u, v) = (p.x / depth, p.y / depth);
        let inside = u >= -0.5
            && u < f64::from(self.size.width) - 0.5
            && v >= -0.5
            && v < f64::from(self.size.height) - 0.5;
        ProjectedPoint {
            u: u as f32,
            v: v as f32,
            depth_m: depth as f32,
            inside,
        }
    }

    /// Projects many points; the `inside` field of each result is its mask.
    pub fn project_all<I>(&self, points: I) -> Vec<ProjectedPoint>
    where
        I: IntoIterator<Item = [f32; 3]>,
    {
        points.into_iter().map(|p| self.project(p)).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A camera looking along Velodyne x, focal 100 px, principal point at the
    /// centre of a 200x100 image (cam z = velo x, cam x = -velo y, cam y = -velo z).
    fn toy() -> Projection {
        let k = Matrix3::new(100.0, 0.0, 99.5, 0.0, 100.0, 49.5, 0.0, 0.0, 1.0);
        let cam_from_velo =
            Matrix3x4::new(0.0, -1.0, 0.0, 0.0, 0.0, 0.0, -1.0, 0.0, 1.0, 0.0, 0.0, 0.0);
        Projection::new(k * cam_from_velo, ImageSize::new(200, 100))
    }

    #[test]
    fn projects_the_optical_axis_to_the_principal_point() {
        let p = toy().project([10.0, 0.0, 0.0]);
        assert!(p.inside);
        assert!((p.u - 99.5).abs() < 1e-5 && (p.v - 49.5).abs() < 1e-5);
        assert!((p.depth_m - 10.0).abs() < 1e-6);
    }

    #[test]
    fn points_behind_or_beside_the_camera_are_outside() {
        let cam = toy();
        assert!(!cam.project([-5.0, 0.0, 0.0]).inside);
        // Past 45 degrees to the left: u = 99.5 - 101 < -0.5.
        assert!(!cam.project([10.0, 10.1, 0.0]).inside);
        // Just inside the left edge.
        assert!(cam.project([10.0, 9.9, 0.0]).inside);
    }

    #[test]
    fn resizing_scales_pixel_centres() {
        let cam = toy();
        let half = cam.resized(ImageSize::new(100, 50));
        for xyz in [[10.0, 3.0, 1.0], [20.0, -5.0, -2.0], [7.0, 0.5, 0.3]] {
            let full = cam.project(xyz);
            let small = half.project(xyz);
            assert!(((full.u + 0.5) * 0.5 - 0.5 - small.u).abs() < 1e-4);
            assert!(((full.v + 0.5) * 0.5 - 0.5 - small.v).abs() < 1e-4);
            assert_eq!(full.inside, small.inside);
        }
    }
}
