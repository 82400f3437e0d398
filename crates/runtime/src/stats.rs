//! Latency statistics: percentiles of per-frame stage times.

use serde::Serialize;

#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct Percentiles {
    pub p50_ms: f64,
    pub p99_ms: f64,
    pub mean_ms: f64,
    pub samples: usize,
}

/// Nearest-rank percentiles of `values` (milliseconds).
pub fn percentiles(values: &[f64]) -> Percentiles {
    if values.is_empty() {
        return Percentiles::default();
    }
    let mut sorted = values.to_vec();
    sorted.sort_by(f64::total_cmp);
    let rank =
        |q: f64| sorted[((q * sorted.len() as f64).ceil() as usize).clamp(1, sorted.len()) - 1];
    Percentiles {
        p50_ms: rank(0.5),
        p99_ms: rank(0.99),
        mean_ms: sorted.iter().sum::<f64>() / sorted.len() as f64,
        samples: sorted.len(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nearest_rank() {
        let v: Vec<f64> = (1..=100).map(f64::from).collect();
        let p = percentiles(&v);
        assert_eq!((p.p50_ms, p.p99_ms, p.mean_ms), (50.0, 99.0, 50.5));
        assert_eq!(percentiles(&[]).samples, 0);
    }
}
