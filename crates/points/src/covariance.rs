//! Covariances of point sets and their eigen-analysis in closed form, where
//! an iterative solver per neighbourhood costs more than the rest of the
//! neighbourhood's work.

use crate::grid::Xyz;

/// A symmetric 3x3 matrix as `[xx, yy, zz, xy, xz, yz]`.
pub type Symmetric3 = [f64; 6];

/// A point set's count, sum and sum of outer products, in f64.
#[derive(Clone, Copy, Debug, Default)]
pub struct Moments {
    pub count: u32,
    sum: [f64; 3],
    outer: Symmetric3,
}

impl Moments {
    pub fn add(&mut self, p: &Xyz) {
        let [x, y, z] = p.map(f64::from);
        self.count += 1;
        self.sum[0] += x;
        self.sum[1] += y;
        self.sum[2] += z;
        self.outer[0] += x * x;
        self.outer[1] += y * y;
        self.outer[2] += z * z;
        self.outer[3] += x * y;
        self.outer[4] += x * z;
        self.outer[5] += y * z;
    }

    /// The (biased) covariance; zeros for an empty set.
    pub fn covariance(&self) -> Symmetric3 {
        let n = f64::from(self.count.max(1));
        let [mx, my, mz] = self.sum.map(|s| s / n);
        let o = &self.outer;
        [
            o[0] / n - mx * mx,
            o[1] / n - my * my,
            o[2] / n - mz * mz,
            o[3] / n - mx * my,
            o[4] / n - mx * mz,
            o[5] / n - my * mz,
        ]
    }
}

/// Ascending eigenvalues of the symmetric matrix `[xx, yy, zz, xy, xz, yz]`
/// in closed form (the trigonometric solution of the characteristic cubic).
pub fn symmetric_eigenvalues([xx, yy, zz, xy, xz, yz]: Symmetric3) -> [f64; 3] {
    let off = xy * xy + xz * xz + yz * yz;
    if off <= 1e-18 {
        let mut d = [xx, yy, zz];
        d.sort_by(f64::total_cmp);
        return d;
    }
    let q = (xx + yy + zz) / 3.0;
    let p = (((xx - q).powi(2) + (yy - q).powi(2) + (zz - q).powi(2) + 2.0 * off) / 6.0).sqrt();
    let b = [
        (xx - q) / p,
        (yy - q) / p,
        (zz - q) / p,
        xy / p,
        xz / p,
        yz / p,
    ];
    let det_b = b[0] * (b[1] * b[2] - b[5] * b[5]) - b[3] * (b[3] * b[2] - b[5] * b[4])
        + b[4] * (b[3] * b[5] - b[1] * b[4]);
    let phi = (det_b / 2.0).clamp(-1.0, 1.0).acos() / 3.0;
    let largest = q + 2.0 * p * phi.cos();
    let smallest = q + 2.0 * p * (phi + 2.0 * std::f64::consts::FRAC_PI_3).cos();
    [smallest, 3.0 * q - largest - smallest, largest]
}

/// The unit eigenvector of `m` for its eigenvalue `value` (sign
/// arbitrary): the rows of `m - value I` are orthogonal to it, so the
/// longest cross product of two of them points along it. None when the
/// eigenvalue is not simple (no unique direction).
pub fn eigenvector([xx, yy, zz, xy, xz, yz]: Symmetric3, value: f64) -> Option<[f64; 3]> {
    let rows = [
        [xx - value, xy, xz],
        [xy, yy - value, yz],
        [xz, yz, zz - value],
    ];
    let cross = |a: &[f64; 3], b: &[f64; 3]| {
        [
            a[1] * b[2] - a[2] * b[1],
            a[2] * b[0] - a[0] * b[2],
            a[0] * b[1] - a[1] * b[0],
        ]
    };
    let norm2 = |v: &[f64; 3]| v[0] * v[0] + v[1] * v[1] + v[2] * v[2];
    let best = [
        cross(&rows[0], &rows[1]),
        cross(&rows[0], &rows[2]),
        cross(&rows[1], &rows[2]),
    ]
    .into_iter()
    .max_by(|a, b| norm2(a).total_cmp(&norm2(b)))?;
    let scale2 = rows.iter().map(norm2).fold(0.0, f64::max);
    let length2 = norm2(&best);
    // Rows of rank < 2 (a repeated eigenvalue): every cross product vanishes.
    (length2 > 1e-12 * scale2 * scale2 && length2 > 0.0).then(|| best.map(|c| c / length2.sqrt()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn closed_form_eigenvalues_match_nalgebra() {
        let m = nalgebra::Matrix3::new(4.0, 1.0, 0.5, 1.0, 3.0, 0.2, 0.5, 0.2, 1.0);
        let mut expected: Vec<f64> = m.symmetric_eigenvalues().iter().copied().collect();
        expected.sort_by(f64::total_cmp);
        let got = symmetric_eigenvalues([4.0, 3.0, 1.0, 1.0, 0.5, 0.2]);
        for (g, e) in got.iter().zip(&expected) {
            assert!((g - e).abs() < 1e-9, "{got:?} vs {expected:?}");
        }
    }

    #[test]
    fn eigenvector_matches_nalgebra_up_to_sign() {
        let m = nalgebra::Matrix3::new(4.0, 1.0, 0.5, 1.0, 3.0, 0.2, 0.5, 0.2, 1.0);
        let eigen = m.symmetric_eigen();
        for (k, &value) in eigen.eigenvalues.iter().enumerate() {
            let v = eigenvector([4.0, 3.0, 1.0, 1.0, 0.5, 0.2], value).expect("simple eigenvalue");
            let expected = eigen.eigenvectors.column(k);
            let dot: f64 = (0..3).map(|a| v[a] * expected[a]).sum();
            assert!((dot.abs() - 1.0).abs() < 1e-9, "{v:?} vs {expected:?}");
        }
    }

    #[test]
    fn a_repeated_eigenvalue_has_no_unique_eigenvector() {
        // Points along a line: two zero eigenvalues.
        let line = [1.0, 0.0, 0.0, 0.0, 0.0, 0.0];
        assert!(eigenvector(line, 0.0).is_none());
        assert!(eigenvector(line, 1.0).is_some());
    }
}
