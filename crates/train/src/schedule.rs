//! The learning rate: linear warm-up, then cosine annealing.

/// The rate at optimiser step `step` (0-based) of `total` steps.
pub fn learning_rate(step: usize, total: usize, base: f64, min: f64, warmup: usize) -> f64 {
    if step < warmup {
        let start = base / 10.0;
        return start + (base - start) * step as f64 / warmup as f64;
    }
    let span = total.saturating_sub(warmup).max(1) as f64;
    let progress = ((step - warmup) as f64 / span).min(1.0);
    min + 0.5 * (base - min) * (1.0 + (std::f64::consts::PI * progress).cos())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn warms_up_then_anneals() {
        let lr = |s| learning_rate(s, 1100, 1e-3, 1e-5, 100);
        assert!((lr(0) - 1e-4).abs() < 1e-12);
        assert!((lr(50) - 5.5e-4).abs() < 1e-12);
        assert!((lr(100) - 1e-3).abs() < 1e-12);
        assert!((lr(600) - (1e-5 + 0.5 * (1e-3 - 1e-5))).abs() < 1e-12);
        assert!((lr(1100) - 1e-5).abs() < 1e-12);
        assert!(lr(5000) >= 1e-5);
    }
}
