//! The robustness index from evaluation results: the generator's scenarios
//! against normal frames of the same run, and corruptions against the clean run.

use fusenav_metrics::robustness::{robustness_index, ConditionScore, Robustness};

use crate::conditions::Scenario;
use crate::evaluate::{EvalResult, Summary};

fn score(condition: String, summary: &Summary) -> ConditionScore {
    ConditionScore {
        condition,
        na: summary.navigation.na,
        lp_m: summary.lp_m,
    }
}

fn in_scenario(result: &EvalResult, scenario: Scenario) -> Option<Summary> {
    result.summary(|f| f.tags.as_ref().is_some_and(|t| scenario.holds(t)))
}

/// RI over the adverse scenarios present in the result's frames.
pub fn scenario_robustness(result: &EvalResult) -> Option<Robustness> {
    let normal = in_scenario(result, Scenario::Normal)?;
    let adverse: Vec<ConditionScore> = Scenario::ADVERSE
        .iter()
        .filter_map(|&s| {
            in_scenario(result, s).map(|summary| score(s.name().to_string(), &summary))
        })
        .collect();
    robustness_index(&score("normal".into(), &normal), &adverse)
}

/// RI over corrupted runs (each a corruption at a severity) against the clean run.
pub fn corruption_robustness(clean: &EvalResult, corrupted: &[EvalResult]) -> Option<Robustness> {
    let reference = clean.overall()?;
    let adverse: Vec<ConditionScore> = corrupted
        .iter()
        .filter_map(|r| {
            let (name, severity) = r.corruption.as_ref()?;
            Some(score(format!("{name}@{severity}"), &r.overall()?))
        })
        .collect();
    robustness_index(&score("clean".into(), &reference), &adverse)
}
