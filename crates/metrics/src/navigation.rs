//! Navigation metrics: waypoint ADE / FDE and NA (the share of frames whose
//! ADE is under 0.5 m), command accuracy and macro-F1.

use serde::Serialize;

/// A frame's waypoints count as correct when their ADE is under this (the
/// paper's "deviating less than 0.5 meters from the human-annotated path").
pub const NA_THRESHOLD_M: f64 = 0.5;

/// Mean distance between predicted and true waypoints (ego x, y).
pub fn ade(predicted: &[[f32; 2]], truth: &[[f32; 2]]) -> f64 {
    assert_eq!(predicted.len(), truth.len());
    if truth.is_empty() {
        return 0.0;
    }
    predicted
        .iter()
        .zip(truth)
        .map(|(p, t)| distance(p, t))
        .sum::<f64>()
        / truth.len() as f64
}

/// Distance between the last predicted and true waypoints.
pub fn fde(predicted: &[[f32; 2]], truth: &[[f32; 2]]) -> f64 {
    match (predicted.last(), truth.last()) {
        (Some(p), Some(t)) => distance(p, t),
        _ => 0.0,
    }
}

fn distance(a: &[f32; 2], b: &[f32; 2]) -> f64 {
    f64::from(a[0] - b[0]).hypot(f64::from(a[1] - b[1]))
}

/// Accumulates frames, then reports NA, ADE, FDE and the command scores.
#[derive(Clone, Debug, Default)]
pub struct NavigationScores {
    ades: Vec<f64>,
    fdes: Vec<f64>,
    /// `confusion[truth][predicted]`.
    confusion: [[u64; 4]; 4],
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct NavigationSummary {
    pub frames: usize,
    /// Share of frames with ADE < 0.5 m, in [0, 1].
    pub na: f64,
    pub ade_m: f64,
    pub fde_m: f64,
    pub command_accuracy: f64,
    pub command_macro_f1: f64,
}

impl NavigationScores {
    pub fn add(
        &mut self,
        predicted: &[[f32; 2]],
        truth: &[[f32; 2]],
        command_pred: usize,
        command_true: usize,
    ) {
        self.ades.push(ade(predicted, truth));
        self.fdes.push(fde(predicted, truth));
        self.confusion[command_true.min(3)][command_pred.min(3)] += 1;
    }

    pub fn merge(&mut self, other: &NavigationScores) {
        self.ades.extend_from_slice(&other.ades);
        self.fdes.extend_from_slice(&other.fdes);
        for (row, other_row) in self.confusion.iter_mut().zip(&other.confusion) {
            for (c, o) in row.iter_mut().zip(other_row) {
                *c += o;
            }
        }
    }

    pub fn frames(&self) -> usize {
        self.ades.len()
    }

    pub fn confusion(&self) -> &[[u64; 4]; 4] {
        &self.confusion
    }

    pub fn summary(&self) -> Option<NavigationSummary> {
        let n = self.ades.len();
        if n == 0 {
            return None;
        }
        let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
        let correct = self.ades.iter().filter(|&&a| a < NA_THRESHOLD_M).count();
        let diagonal: u64 = (0..4).map(|c| self.confusion[c][c]).sum();
        Some(NavigationSummary {
            frames: n,
            na: correct as f64 / n as f64,
            ade_m: mean(&self.ades),
            fde_m: mean(&self.fdes),
            command_accuracy: diagonal as f64 / n as f64,
            command_macro_f1: macro_f1(&self.confusion),
        })
    }
}

/// Mean F1 over the classes that occur in the truth or the predictions.
pub fn macro_f1(confusion: &[[u64; 4]; 4]) -> f64 {
    let mut scores = Vec::new();
    for c in 0..4 {
        let tp = confusion[c][c] as f64;
        let actual: u64 = confusion[c].iter().sum();
        let predicted: u64 = confusion.iter().map(|row| row[c]).sum();
        if actual + predicted == 0 {
            continue;
        }
        scores.push(2.0 * tp / (actual + predicted) as f64);
    }
    if scores.is_empty() {
        0.0
    } else {
        scores.iter().sum::<f64>() / scores.len() as f64
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn path() -> Vec<[f32; 2]> {
        (1..=10).map(|k| [k as f32 * 1.5, 0.1 * k as f32]).collect()
    }

    #[test]
    fn offsets_of_0_4_m_are_correct_and_of_0_6_m_wrong() {
        let truth = path();
        let near: Vec<[f32; 2]> = truth.iter().map(|w| [w[0] + 0.4, w[1]]).collect();
        let far: Vec<[f32; 2]> = truth.iter().map(|w| [w[0], w[1] - 0.6]).collect();
        let mut scores = NavigationScores::default();
        scores.add(&near, &truth, 0, 0);
        scores.add(&far, &truth, 1, 2);
        let s = scores.summary().unwrap();
        assert_eq!(s.na, 0.5);
        assert!((s.ade_m - 0.5).abs() < 1e-6 && (s.fde_m - 0.5).abs() < 1e-6);
        assert_eq!(s.command_accuracy, 0.5);
    }

    #[test]
    fn macro_f1_by_hand() {
        // truth straight x3, left x1; predicted straight, straight, left, left.
        let mut confusion = [[0u64; 4]; 4];
        confusion[0][0] = 2;
        confusion[0][1] = 1;
        confusion[1][1] = 1;
        // straight: tp 2, actual 3, predicted 2 -> 0.8; left: tp 1, actual 1, predicted 2 -> 2/3.
        assert!((macro_f1(&confusion) - (0.8 + 2.0 / 3.0) / 2.0).abs() < 1e-12);
    }
}
