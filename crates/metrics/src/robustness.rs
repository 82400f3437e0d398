//! The robustness index: for each adverse condition c, NA(c) / NA(normal),
//! averaged over conditions; the LP ratios LP(normal) / LP(c) beside it.

use serde::Serialize;

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ConditionScore {
    pub condition: String,
    pub na: f64,
    pub lp_m: Option<f64>,
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Robustness {
    /// Mean over conditions of NA(c) / NA(normal).
    pub ri: f64,
    pub na_ratios: Vec<(String, f64)>,
    /// LP(normal) / LP(c) where both are known and non-zero.
    pub lp_ratios: Vec<(String, f64)>,
}

/// `None` when NA(normal) is 0 (no ratio is defined) or no condition is given.
pub fn robustness_index(normal: &ConditionScore, adverse: &[ConditionScore]) -> Option<Robustness> {
    if normal.na <= 0.0 || adverse.is_empty() {
        return None;
    }
    let na_ratios: Vec<(String, f64)> = adverse
        .iter()
        .map(|c| (c.condition.clone(), c.na / normal.na))
        .collect();
    let lp_ratios = adverse
        .iter()
        .filter_map(|c| match (normal.lp_m, c.lp_m) {
            (Some(n), Some(a)) if a > 0.0 => Some((c.condition.clone(), n / a)),
            _ => None,
        })
        .collect();
    Some(Robustness {
        ri: na_ratios.iter().map(|(_, r)| r).sum::<f64>() / na_ratios.len() as f64,
        na_ratios,
        lp_ratios,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn score(name: &str, na: f64, lp: f64) -> ConditionScore {
        ConditionScore {
            condition: name.into(),
            na,
            lp_m: Some(lp),
        }
    }

    #[test]
    fn ri_is_the_mean_ratio() {
        let normal = score("normal", 0.8, 0.1);
        let r =
            robustness_index(&normal, &[score("fog", 0.6, 0.2), score("night", 0.8, 0.1)]).unwrap();
        assert!((r.ri - (0.75 + 1.0) / 2.0).abs() < 1e-12);
        assert_eq!(r.lp_ratios[0].1, 0.5);
        assert!(robustness_index(&score("normal", 0.0, 0.1), &[score("fog", 0.1, 0.1)]).is_none());
    }
}
