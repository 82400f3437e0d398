//! Colours of the report pictures.

use fusenav_kitti::sidecar::BevClass;
use image::Rgb;

pub fn class_colour(class: BevClass) -> Rgb<u8> {
    match class {
        BevClass::Free => Rgb([20, 20, 24]),
        BevClass::Static => Rgb([95, 95, 110]),
        BevClass::Dynamic => Rgb([230, 150, 30]),
    }
}

/// Near points warm, far points cold.
pub fn range_colour(range_m: f32) -> Rgb<u8> {
    let t = (range_m / 50.0).clamp(0.0, 1.0);
    Rgb([
        (255.0 * (1.0 - t)) as u8,
        (255.0 * (1.0 - (2.0 * t - 1.0).abs())) as u8,
        (255.0 * t) as u8,
    ])
}
