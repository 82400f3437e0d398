//! Pictures of one frame for reports and `fusenav run --video`: the camera
//! image with the LiDAR points and the true and predicted paths projected
//! into it, and a bird's-eye view with a BEV grid (ground truth or
//! predicted), the points and both paths.

use fusenav_core::nav::{BEV, SENSOR_HEIGHT_M};
use fusenav_data::FrameData;
use fusenav_kitti::sidecar::{BevClass, BevGrid, BEV_CELL_M, BEV_COLS, BEV_ROWS};
use image::{Rgb, RgbImage};

use crate::bev_colours::{class_colour, range_colour};

pub const TRUTH: Rgb<u8> = Rgb([40, 220, 60]);
pub const PREDICTED: Rgb<u8> = Rgb([240, 40, 40]);
/// Where the road is, in the ego frame.
pub const GROUND_Z_M: f32 = -SENSOR_HEIGHT_M;
/// Pixels a BEV cell is drawn with.
const BEV_PIXELS_PER_CELL: u32 = 6;

fn disc(image: &mut RgbImage, x: f32, y: f32, radius: f32, colour: Rgb<u8>) {
    let r = radius.ceil() as i64;
    let (cx, cy) = (x.round() as i64, y.round() as i64);
    for dy in -r..=r {
        for dx in -r..=r {
            let (px, py) = (cx + dx, cy + dy);
            if (dx * dx + dy * dy) as f32 <= radius * radius
                && px >= 0
                && py >= 0
                && (px as u32) < image.width()
                && (py as u32) < image.height()
            {
                image.put_pixel(px as u32, py as u32, colour);
            }
        }
    }
}

fn line(image: &mut RgbImage, from: (f32, f32), to: (f32, f32), width: f32, colour: Rgb<u8>) {
    let steps = ((to.0 - from.0).hypot(to.1 - from.1).ceil() as usize).clamp(1, 10_000);
    for i in 0..=steps {
        let t = i as f32 / steps as f32;
        disc(
            image,
            from.0 + t * (to.0 - from.0),
            from.1 + t * (to.1 - from.1),
            width / 2.0,
            colour,
        );
    }
}

fn polyline(image: &mut RgbImage, points: &[(f32, f32)], width: f32, colour: Rgb<u8>) {
    for w in points.windows(2) {
        line(image, w[0], w[1], width, colour);
    }
}

/// The camera image with points coloured by range and both paths on the road.
pub fn camera_view(
    frame: &FrameData,
    truth: &[[f32; 2]],
    predicted: &[[f32; 2]],
) -> Option<RgbImage> {
    let mut image = frame.image.present()?.clone();
    let projection = frame.projection?;
    if let Some(scan) = frame.scan.present() {
        for p in scan.points.iter().step_by(3) {
            let hit = projection.project(p.xyz());
            if hit.inside {
                disc(&mut image, hit.u, hit.v, 1.0, range_colour(p.range_m()));
            }
        }
    }
    for (path, colour) in [(truth, TRUTH), (predicted, PREDICTED)] {
        // From just ahead of the car, where the camera starts to see the road.
        let pixels: Vec<(f32, f32)> = std::iter::once([3.0, 0.0])
            .chain(path.iter().copied())
            .map(|[x, y]| projection.project([x, y, GROUND_Z_M]))
            .filter(|hit| hit.depth_m > 1.0 && hit.u.is_finite())
            .map(|hit| (hit.u, hit.v))
            .collect();
        polyline(&mut image, &pixels, 3.0, colour);
    }
    Some(image)
}

/// Pixel of ego (x, y) in the bird's-eye view (driving direction up).
fn bev_pixel(x: f32, y: f32) -> (f32, f32) {
    let scale = BEV_PIXELS_PER_CELL as f32 / BEV_CELL_M;
    ((BEV.y_max_m() - y) * scale, (BEV.x_max_m() - x) * scale)
}

/// A BEV grid, the points, both paths and the goal.
pub fn bird_view(
    frame: &FrameData,
    bev: &BevGrid,
    truth: &[[f32; 2]],
    predicted: &[[f32; 2]],
    goal: [f32; 2],
) -> RgbImage {
    let (w, h) = (
        BEV_COLS as u32 * BEV_PIXELS_PER_CELL,
        BEV_ROWS as u32 * BEV_PIXELS_PER_CELL,
    );
    let mut image = RgbImage::from_pixel(w, h, Rgb([20, 20, 24]));
    for row in 0..BEV_ROWS {
        for col in 0..BEV_COLS {
            let class = bev.get(row, col);
            if class != BevClass::Free {
                for dy in 0..BEV_PIXELS_PER_CELL {
                    for dx in 0..BEV_PIXELS_PER_CELL {
                        let (px, py) = (
                            col as u32 * BEV_PIXELS_PER_CELL + dx,
                            row as u32 * BEV_PIXELS_PER_CELL + dy,
                        );
                        image.put_pixel(px, py, class_colour(class));
                    }
                }
            }
        }
    }
    if let Some(scan) = frame.scan.present() {
        for p in &scan.points {
            let (px, py) = bev_pixel(p.x, p.y);
            if px >= 0.0 && py >= 0.0 && (px as u32) < w && (py as u32) < h {
                image.put_pixel(px as u32, py as u32, range_colour(p.range_m()));
            }
        }
    }
    for (path, colour) in [(truth, TRUTH), (predicted, PREDICTED)] {
        let pixels: Vec<(f32, f32)> = std::iter::once([0.0, 0.0])
            .chain(path.iter().copied())
            .map(|[x, y]| bev_pixel(x, y))
            .collect();
        polyline(&mut image, &pixels, 3.0, colour);
    }
    let (gx, gy) = bev_pixel(goal[0], goal[1]);
    disc(&mut image, gx, gy, 5.0, Rgb([60, 140, 255]));
    image
}

/// A closed outline of ego-frame (x, y) corners on a [`bird_view`].
pub fn bird_view_outline(image: &mut RgbImage, corners: &[[f32; 2]], colour: Rgb<u8>) {
    let pixels: Vec<(f32, f32)> = corners
        .iter()
        .chain(corners.first())
        .map(|&[x, y]| bev_pixel(x, y))
        .collect();
    polyline(image, &pixels, 2.0, colour);
}

/// A filled disc at ego-frame (x, y) on a [`bird_view`].
pub fn bird_view_mark(image: &mut RgbImage, at: [f32; 2], radius: f32, colour: Rgb<u8>) {
    let (px, py) = bev_pixel(at[0], at[1]);
    disc(image, px, py, radius, colour);
}

/// A frame of `width` pixels around the image (an event's mark).
pub fn border(image: &mut RgbImage, width: u32, colour: Rgb<u8>) {
    let (w, h) = image.dimensions();
    for (x, y, pixel) in image.enumerate_pixels_mut() {
        if x < width || y < width || x + width >= w || y + width >= h {
            *pixel = colour;
        }
    }
}

/// Images one after the other, left to right (`horizontal`) or top to
/// bottom, on a dark background where their sizes differ.
pub fn tile(images: &[&RgbImage], horizontal: bool) -> RgbImage {
    let along = |i: &RgbImage| if horizontal { i.width() } else { i.height() };
    let across = |i: &RgbImage| if horizontal { i.height() } else { i.width() };
    let length: u32 = images.iter().map(|i| along(i)).sum();
    let breadth = images.iter().map(|i| across(i)).max().unwrap_or(0);
    let (w, h) = if horizontal {
        (length, breadth)
    } else {
        (breadth, length)
    };
    let mut out = RgbImage::from_pixel(w.max(1), h.max(1), Rgb([20, 20, 24]));
    let mut offset = 0;
    for image in images {
        let (x, y) = if horizontal { (offset, 0) } else { (0, offset) };
        image::imageops::replace(&mut out, *image, i64::from(x), i64::from(y));
        offset += along(image);
    }
    out
}
