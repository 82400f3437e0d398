//! Measured quality of each modality, the evidence the reliability module
//! weighs: image clarity (variance of the Laplacian), brightness, contrast
//! and noise (Immerkaer's estimate); LiDAR point count, return ratio,
//! intensity and range statistics, and range noise along the rings.

use fusenav_kitti::VeloPoint;
use image::RgbImage;

pub const IMAGE_QUALITY_FEATURES: usize = 4;
pub const LIDAR_QUALITY_FEATURES: usize = 7;
/// The LiDAR features of networks created before the ring roughness: the
/// first six.
pub const EARLIER_LIDAR_QUALITY_FEATURES: usize = 6;

/// Returns a full HDL-64E sweep would give: 64 beams x about 2000 azimuths.
pub const EXPECTED_RETURNS: f32 = 64.0 * 2000.0;

/// The floor of the returns feature: 1/1024 of a sweep, 125 returns.
pub const FEWEST_HALVINGS: f32 = -10.0;

/// (scale, offset) per feature, from [`LidarQuality::features`] to the
/// 0..1 scales that networks trained before those features read (the log
/// of the count over that of a full sweep, then the ratio, the intensity
/// mean, twice its spread, range mean / 40 m and spread / 20 m).
pub const LIDAR_UNIT_SCALES: [(f32, f32); EARLIER_LIDAR_QUALITY_FEATURES] = [
    (
        std::f32::consts::LN_2 / 11.759_793, // ln(1 + EXPECTED_RETURNS)
        1.0,
    ),
    (0.25, 0.0),
    (0.2, 0.0),
    (0.5, 0.0),
    (0.25, 0.0),
    (0.25, 0.0),
];

/// Statistics of an image on a 0..1 grey scale.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ImageQuality {
    /// Variance of the 4-neighbour Laplacian: the clarity score (blur and
    /// darkness both lower it).
    pub laplacian_variance: f32,
    pub brightness: f32,
    /// Standard deviation of the grey levels.
    pub contrast: f32,
    /// Immerkaer's noise sigma: the mean absolute response of a kernel that
    /// cancels smooth structure.
    pub noise_sigma: f32,
}

impl ImageQuality {
    pub fn measure(image: &RgbImage) -> Self {
        let (w, h) = (image.width() as usize, image.height() as usize);
        let grey: Vec<f32> = image
            .pixels()
            .map(|p| {
                (0.299 * f32::from(p[0]) + 0.587 * f32::from(p[1]) + 0.114 * f32::from(p[2]))
                    / 255.0
            })
            .collect();
        let (brightness, contrast) = mean_std(grey.iter().copied());
        if w < 3 || h < 3 {
            return Self {
                brightness,
                contrast,
                ..Self::default()
            };
        }
        let (mut lap_sum, mut lap_sq, mut noise) = (0.0f64, 0.0f64, 0.0f64);
        for y in 1..h - 1 {
            let (up, row, down) = (
                &grey[(y - 1) * w..y * w],
                &grey[y * w..(y + 1) * w],
                &grey[(y + 1) * w..(y + 2) * w],
            );
            for x in 1..w - 1 {
                let lap = up[x] + down[x] + row[x - 1] + row[x + 1] - 4.0 * row[x];
                lap_sum += f64::from(lap);
                lap_sq += f64::from(lap * lap);
                let n = up[x - 1] + up[x + 1] + down[x - 1] + down[x + 1]
                    - 2.0 * (up[x] + down[x] + row[x - 1] + row[x + 1])
                    + 4.0 * row[x];
                noise += f64::from(n.abs());
            }
        }
        let inner = ((w - 2) * (h - 2)) as f64;
        let lap_mean = lap_sum / inner;
        Self {
            laplacian_variance: (lap_sq / inner - lap_mean * lap_mean).max(0.0) as f32,
            brightness,
            contrast,
            noise_sigma: ((std::f64::consts::FRAC_PI_2).sqrt() * noise / (6.0 * inner)) as f32,
        }
    }

    /// Network input: each statistic on a scale of about 0..1.
    pub fn features(&self) -> [f32; IMAGE_QUALITY_FEATURES] {
        [
            // A sharp KITTI frame has a Laplacian variance of about 1e-2.
            (1.0 + self.laplacian_variance * 1e3).ln() / 10f32.ln(),
            self.brightness,
            self.contrast * 4.0,
            self.noise_sigma * 20.0,
        ]
    }
}

/// Statistics of the returns of one sweep (after the range crop).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct LidarQuality {
    pub point_count: usize,
    /// Returns kept over `EXPECTED_RETURNS`.
    pub return_ratio: f32,
    pub intensity_mean: f32,
    pub intensity_std: f32,
    pub range_mean_m: f32,
    pub range_std_m: f32,
    /// [`ring_roughness`]: range noise, which the counts and means above
    /// do not see.
    pub roughness_m: f32,
}

impl LidarQuality {
    pub fn measure(points: &[VeloPoint]) -> Self {
        let (intensity_mean, intensity_std) = mean_std(points.iter().map(|p| p.reflectance));
        let (range_mean_m, range_std_m) = mean_std(points.iter().map(VeloPoint::range_m));
        Self {
            point_count: points.len(),
            return_ratio: points.len() as f32 / EXPECTED_RETURNS,
            intensity_mean,
            intensity_std,
            range_mean_m,
            range_std_m,
            roughness_m: ring_roughness(points),
        }
    }

    /// Network input, scaled so that what a degradation changes moves a
    /// feature by a unit or more: the reliability scorer has to learn a steep
    /// function of them, and on scales of 0..1 (a fog that took a third of
    /// the returns moved its input by 0.16) its small weights never did.
    /// The first is the returns in halvings below a full sweep (0 full, -1
    /// half, at most [`FEWEST_HALVINGS`] below).
    pub fn features(&self) -> [f32; LIDAR_QUALITY_FEATURES] {
        let halvings = ((1.0 + self.point_count as f32) / (1.0 + EXPECTED_RETURNS)).log2();
        [
            halvings.max(FEWEST_HALVINGS),
            self.return_ratio.min(1.5) * 4.0,
            self.intensity_mean * 5.0,
            self.intensity_std * 4.0,
            self.range_mean_m / 10.0,
            self.range_std_m / 5.0,
            self.roughness_m.min(MAX_ROUGHNESS_M) * 20.0,
        ]
    }
}

/// Consecutive returns whose rays lie within this angle are neighbours on
/// a ring (a 64-beam sweep steps 0.17-0.35 deg in azimuth).
const RING_NEIGHBOUR_COS: f32 = 0.999_945; // cos 0.6 deg
/// Farther apart in range, three neighbours straddle an edge.
const RING_EDGE_M: f32 = 1.0;
/// [`ring_roughness`] reads every this many triples.
const ROUGHNESS_STRIDE: usize = 8;
/// The roughness feature saturates here.
const MAX_ROUGHNESS_M: f32 = 0.25;

/// The median, over triples of consecutive returns that are neighbours on
/// a ring, of how far the middle one's range lies from the mean of its
/// neighbours': 1-2 cm on a clean generated or real sweep, about 5.5 cm
/// with 6 cm of noise per axis. A scan as KITTI stores it (and as the
/// generator writes it) runs along its rings; the crop, dropped returns and
/// the augmentations keep that order. 0 without such triples.
pub fn ring_roughness(points: &[VeloPoint]) -> f32 {
    let ray = |p: &VeloPoint| (p.xyz(), p.range_m());
    let neighbours = |(a, ra): &([f32; 3], f32), (b, rb): &([f32; 3], f32)| {
        a[0] * b[0] + a[1] * b[1] + a[2] * b[2] > RING_NEIGHBOUR_COS * ra * rb
            && (ra - rb).abs() < RING_EDGE_M
    };
    // A sample of the triples: the median of an eighth of a sweep's (some
    // 14,000 on a 64-beam sweep) is as steady, at an eighth of the cost.
    let mut deviations: Vec<f32> = points
        .windows(3)
        .step_by(ROUGHNESS_STRIDE)
        .filter_map(|w| {
            let [a, b, c] = [ray(&w[0]), ray(&w[1]), ray(&w[2])];
            (neighbours(&a, &b) && neighbours(&b, &c)).then(|| (b.1 - 0.5 * (a.1 + c.1)).abs())
        })
        .collect();
    if deviations.is_empty() {
        return 0.0;
    }
    let middle = deviations.len() / 2;
    *deviations.select_nth_unstable_by(middle, f32::total_cmp).1
}

/// Mean and standard deviation; zeros for no values.
fn mean_std(values: impl Iterator<Item = f32>) -> (f32, f32) {
    let (mut n, mut sum, mut sq) = (0usize, 0.0f64, 0.0f64);
    for v in values {
        n += 1;
        sum += f64::from(v);
        sq += f64::from(v) * f64::from(v);
    }
    if n == 0 {
        return (0.0, 0.0);
    }
    let mean = sum / n as f64;
    (
        mean as f32,
        (sq / n as f64 - mean * mean).max(0.0).sqrt() as f32,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A textured test card: stripes and a checkerboard of several frequencies.
    fn card() -> RgbImage {
        RgbImage::from_fn(200, 120, |x, y| {
            let v = if ((x / 4) + (y / 4)) % 2 == 0 {
                200
            } else {
                40
            };
            let s = if (x / 9) % 2 == 0 { 30 } else { 0 };
            image::Rgb([v + s / 2, v, v + s])
        })
    }

    #[test]
    fn blur_and_darkness_lower_the_clarity() {
        let sharp = ImageQuality::measure(&card());
        let blurred = ImageQuality::measure(&image::imageops::blur(&card(), 2.0));
        let mut dark = card();
        dark.pixels_mut().for_each(|p| p.0 = p.0.map(|c| c / 5));
        let dark = ImageQuality::measure(&dark);
        assert!(blurred.laplacian_variance < 0.5 * sharp.laplacian_variance);
        assert!(dark.laplacian_variance < 0.1 * sharp.laplacian_variance);
        assert!(dark.brightness < 0.3 * sharp.brightness);
        assert!(blurred.features()[0] < sharp.features()[0]);
    }

    #[test]
    fn noise_raises_the_noise_estimate_not_the_brightness() {
        let flat = RgbImage::from_pixel(100, 80, image::Rgb([128, 128, 128]));
        let mut noisy = flat.clone();
        for (i, p) in noisy.pixels_mut().enumerate() {
            let n = ((i * 2_654_435_761) % 41) as u8;
            p.0 = p.0.map(|c| c - 20 + n);
        }
        let (flat, noisy) = (ImageQuality::measure(&flat), ImageQuality::measure(&noisy));
        assert!(flat.noise_sigma < 1e-6);
        assert!(noisy.noise_sigma > 0.01);
        assert!((flat.brightness - noisy.brightness).abs() < 0.01);
    }

    #[test]
    fn an_empty_scan_has_the_fewest_returns_and_zero_statistics() {
        let q = LidarQuality::measure(&[]);
        assert_eq!(q.point_count, 0);
        let features = q.features();
        assert_eq!(features[0], FEWEST_HALVINGS);
        assert!(features[1..].iter().all(|f| *f == 0.0));
    }

    #[test]
    fn the_unit_scales_give_back_the_features_of_earlier_networks() {
        let points: Vec<VeloPoint> = (0..5000)
            .map(|i| VeloPoint {
                x: 3.0 + (i % 70) as f32,
                y: (i % 13) as f32 - 6.0,
                z: -1.5,
                reflectance: (i % 10) as f32 / 10.0,
            })
            .collect();
        let q = LidarQuality::measure(&points);
        let earlier = [
            (1.0 + q.point_count as f32).ln() / (1.0 + EXPECTED_RETURNS).ln(),
            q.return_ratio.min(1.5),
            q.intensity_mean,
            q.intensity_std * 2.0,
            q.range_mean_m / 40.0,
            q.range_std_m / 20.0,
        ];
        for ((f, (scale, offset)), e) in q.features().iter().zip(LIDAR_UNIT_SCALES).zip(earlier) {
            assert!((f * scale + offset - e).abs() < 1e-5, "{f} -> {e}");
        }
    }

    #[test]
    fn halving_the_returns_lowers_the_returns_feature_by_one() {
        let scan = |n: usize| -> Vec<VeloPoint> {
            (0..n)
                .map(|i| VeloPoint {
                    x: 10.0 + (i % 50) as f32,
                    y: 0.0,
                    z: -1.0,
                    reflectance: 0.3,
                })
                .collect()
        };
        let (full, half) = (
            LidarQuality::measure(&scan(60_000)).features(),
            LidarQuality::measure(&scan(30_000)).features(),
        );
        assert!((full[0] - half[0] - 1.0).abs() < 1e-3);
        assert!((full[1] - 2.0 * half[1]).abs() < 1e-3);
    }

    /// A ring of returns on a wall 10 m away, every 0.2 deg, with a range
    /// noise of `sigma` (a fixed pseudo-random sequence).
    fn ring(sigma: f32) -> Vec<VeloPoint> {
        (0..1800)
            .map(|i| {
                let azimuth = (i as f32 * 0.2).to_radians();
                let noise = sigma * (((i * 7919) % 201) as f32 / 100.0 - 1.0) * 1.7;
                let r = 10.0 + noise;
                VeloPoint {
                    x: r * azimuth.cos(),
                    y: r * azimuth.sin(),
                    z: 0.0,
                    reflectance: 0.3,
                }
            })
            .collect()
    }

    #[test]
    fn range_noise_along_a_ring_raises_its_roughness() {
        let clean = ring_roughness(&ring(0.0));
        let noisy = ring_roughness(&ring(0.05));
        assert!(clean < 1e-4, "{clean}");
        assert!((0.02..0.1).contains(&noisy), "{noisy}");
        // Neighbours in the order, not in space: shuffled, no ring is left.
        let mut shuffled = ring(0.05);
        for i in 0..shuffled.len() {
            shuffled.swap(i, (i * 7919) % 1800);
        }
        assert_eq!(ring_roughness(&shuffled), 0.0);
        let features = LidarQuality::measure(&ring(0.05)).features();
        assert!((features[6] - noisy * 20.0).abs() < 1e-6);
    }
}
