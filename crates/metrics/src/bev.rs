//! BEV IoU of the occupied classes, accumulated over frames.

use serde::Serialize;

/// Cell classes of the BEV grid (docs/targets.md).
pub const FREE: u8 = 0;
pub const STATIC: u8 = 1;
pub const DYNAMIC: u8 = 2;

#[derive(Clone, Debug, Default)]
pub struct BevIou {
    /// Intersection and union counts for static, dynamic and occupied (either).
    intersection: [u64; 3],
    union: [u64; 3],
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct BevIouSummary {
    pub static_iou: Option<f64>,
    pub dynamic_iou: Option<f64>,
    /// IoU of "occupied" = static or dynamic, the one class of data without object labels.
    pub occupied_iou: Option<f64>,
}

impl BevIou {
    /// Adds one frame's predicted and true class grids (same length).
    pub fn add(&mut self, predicted: &[u8], truth: &[u8]) {
        assert_eq!(predicted.len(), truth.len());
        for (&p, &t) in predicted.iter().zip(truth) {
            let tests = [p == STATIC, p == DYNAMIC, p != FREE];
            let truths = [t == STATIC, t == DYNAMIC, t != FREE];
            for k in 0..3 {
                self.intersection[k] += u64::from(tests[k] && truths[k]);
                self.union[k] += u64::from(tests[k] || truths[k]);
            }
        }
    }

    pub fn merge(&mut self, other: &BevIou) {
        for k in 0..3 {
            self.intersection[k] += other.intersection[k];
            self.union[k] += other.union[k];
        }
    }

    pub fn summary(&self) -> BevIouSummary {
        let iou = |k: usize| {
            (self.union[k] > 0).then(|| self.intersection[k] as f64 / self.union[k] as f64)
        };
        BevIouSummary {
            static_iou: iou(0),
            dynamic_iou: iou(1),
            occupied_iou: iou(2),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn iou_by_hand() {
        let truth = [FREE, STATIC, STATIC, DYNAMIC, FREE, DYNAMIC];
        let pred = [STATIC, STATIC, FREE, DYNAMIC, FREE, STATIC];
        let mut iou = BevIou::default();
        iou.add(&pred, &truth);
        let s = iou.summary();
        // static: pred {0,1,5}, truth {1,2} -> 1 / 4.
        assert_eq!(s.static_iou, Some(0.25));
        // dynamic: pred {3}, truth {3,5} -> 1 / 2.
        assert_eq!(s.dynamic_iou, Some(0.5));
        // occupied: pred {0,1,3,5}, truth {1,2,3,5} -> 3 / 5.
        assert_eq!(s.occupied_iou, Some(0.6));
    }
}
