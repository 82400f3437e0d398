//! Deterministic pseudo-random numbers that depend only on their inputs, not
//! on the order they are asked for: per-pixel sensor noise and per-ray
//! weather effects stay identical whatever rayon's scheduling.

/// A 64-bit mix of the inputs (SplitMix64's finaliser over a running state).
pub fn hash(seed: u64, a: u64, b: u64) -> u64 {
    let mut z =
        seed ^ a.wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ b.wrapping_mul(0xC2B2_AE3D_27D4_EB4F);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// A uniform number in [0, 1) from the hash of the inputs.
pub fn unit(seed: u64, a: u64, b: u64) -> f32 {
    (hash(seed, a, b) >> 40) as f32 / (1u64 << 24) as f32
}

/// A roughly Gaussian number (mean 0, sd 1): the sum of four uniforms.
pub fn gaussian(seed: u64, a: u64, b: u64) -> f32 {
    let h = hash(seed, a, b);
    let sum: f32 = (0..4)
        .map(|i| ((h >> (16 * i)) & 0xFFFF) as f32 / 65536.0)
        .sum();
    (sum - 2.0) * 1.732_050_8
}

/// `x.floor()` without the libm call it is on x86-64's baseline: exact,
/// since floats of magnitude 2^23 and more (and NaN) are their own floor.
pub fn floor(x: f32) -> f32 {
    if x.is_nan() || x.abs() >= 8_388_608.0 {
        return x;
    }
    let truncated = x as i32 as f32;
    if truncated > x {
        truncated - 1.0
    } else {
        truncated
    }
}

/// Smooth value noise in [0, 1) over the plane, one lattice cell per unit.
pub fn value_2d(seed: u64, x: f32, y: f32) -> f32 {
    let (xf, yf) = (floor(x), floor(y));
    let (ix, iy) = (xf as i64 as u64, yf as i64 as u64);
    let (fx, fy) = (x - xf, y - yf);
    let (sx, sy) = (fx * fx * (3.0 - 2.0 * fx), fy * fy * (3.0 - 2.0 * fy));
    let corner = |dx: u64, dy: u64| unit(seed, ix.wrapping_add(dx), iy.wrapping_add(dy));
    let top = corner(0, 0) + (corner(1, 0) - corner(0, 0)) * sx;
    let bottom = corner(0, 1) + (corner(1, 1) - corner(0, 1)) * sx;
    top + (bottom - top) * sy
}

/// Two octaves of value noise: texture at `scale` and at a third of it.
pub fn texture_2d(seed: u64, x: f32, y: f32, scale: f32) -> f32 {
    0.65 * value_2d(seed, x / scale, y / scale)
        + 0.35 * value_2d(seed ^ 1, 3.0 * x / scale, 3.0 * y / scale)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn floor_is_the_floor() {
        for x in [
            -3.5f32,
            -3.0,
            -0.25,
            -0.0,
            0.0,
            0.75,
            2.0,
            1e7,
            -1e7,
            1e20,
            -1e20,
            8_388_607.5,
        ] {
            assert_eq!(floor(x), x.floor(), "{x}");
        }
        assert!(floor(f32::NAN).is_nan());
        assert_eq!(floor(f32::NEG_INFINITY), f32::NEG_INFINITY);
    }

    #[test]
    fn uniforms_and_gaussians_have_their_moments() {
        let n = 20_000;
        let u: Vec<f32> = (0..n).map(|i| unit(3, i, 0)).collect();
        let g: Vec<f32> = (0..n).map(|i| gaussian(3, i, 1)).collect();
        let mean = |v: &[f32]| v.iter().sum::<f32>() / v.len() as f32;
        assert!((mean(&u) - 0.5).abs() < 0.01);
        assert!(u.iter().all(|&x| (0.0..1.0).contains(&x)));
        assert!(mean(&g).abs() < 0.03);
        let var = g.iter().map(|x| x * x).sum::<f32>() / n as f32;
        assert!((var - 1.0).abs() < 0.05, "{var}");
    }
}
