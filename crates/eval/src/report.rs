//! Markdown tables of evaluation summaries.

use std::fmt::Write as _;

use crate::evaluate::Summary;

fn metres(v: Option<f64>) -> String {
    v.map_or("-".into(), |v| format!("{v:.3}"))
}

/// One row a (name, summary): NA, ADE, FDE, command accuracy and F1, LP,
/// LP@1, BEV IoU, camera / LiDAR fusion weights, frames.
pub fn summary_table(rows: &[(String, Summary)]) -> String {
    let mut out = String::from(
        "| | NA (%) | ADE (m) | FDE (m) | command acc. (%) | command F1 | LP (m) | LP@1 (m) | BEV IoU occ. | weights cam / LiDAR | frames |\n\
         |---|---|---|---|---|---|---|---|---|---|---|\n",
    );
    for (name, s) in rows {
        let iou = s
            .bev
            .as_ref()
            .and_then(|b| b.occupied_iou)
            .map_or("-".into(), |v| format!("{v:.3}"));
        let weights = s
            .fusion_weights
            .map_or("-".into(), |w| format!("{:.2} / {:.2}", w[0], w[1]));
        let n = &s.navigation;
        let _ = writeln!(
            out,
            "| {name} | {:.1} | {:.2} | {:.2} | {:.1} | {:.3} | {} | {} | {iou} | {weights} | {} |",
            100.0 * n.na,
            n.ade_m,
            n.fde_m,
            100.0 * n.command_accuracy,
            n.command_macro_f1,
            metres(s.lp_m),
            metres(s.lp1_m),
            n.frames
        );
    }
    out
}

/// The paper's Table I, quoted (not measured here).
pub const PAPER_TABLE_I: &str = "| method (quoted from the paper) | NA (%) | LP (m) | FPS | RI |\n\
|---|---|---|---|---|\n\
| TransFuser | 85.2 | 0.15 | 25 | 0.82 |\n\
| MMFusion | 86.5 | 0.13 | 28 | 0.85 |\n\
| Ours (paper) | 88.7 | 0.11 | 30 | 0.89 |\n";
