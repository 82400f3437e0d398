//! The training log: `metrics.jsonl` (one line an epoch) and `curves.png`.

use std::path::Path;

use fusenav_eval::charts::{line_chart, Panel, Series};
use serde::{Deserialize, Serialize};

use crate::error::{checkpoint, io, TrainError};

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EpochLog {
    pub epoch: usize,
    pub steps: usize,
    pub train_loss: f64,
    /// The parts of `LOSS_NAMES`, in order (logs written before the
    /// reliability part have five).
    pub train_parts: Vec<f64>,
    pub val_loss: f64,
    pub val_na: f64,
    pub val_ade_m: f64,
    pub val_fde_m: f64,
    pub val_lp1_m: Option<f64>,
    pub val_command_accuracy: f64,
    /// Share of the labelled validation frames whose light state the light
    /// head reads right, where the network has one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub val_light_accuracy: Option<f64>,
    pub learning_rate: f64,
    pub samples_per_sec: f64,
    /// Share of the epoch the step waited for data.
    pub data_wait_share: f64,
    pub seconds: f64,
}

/// `metrics.jsonl`, one line an epoch, rewritten whole (atomically) each epoch.
pub fn write_metrics(run_dir: &Path, history: &[EpochLog]) -> Result<(), TrainError> {
    let path = run_dir.join("metrics.jsonl");
    let mut text = String::new();
    for log in history {
        let line = serde_json::to_string(log).map_err(|e| checkpoint(&path, e))?;
        text.push_str(&line);
        text.push('\n');
    }
    fusenav_core::atomic::write(&path, text.as_bytes()).map_err(io(&path))
}

/// `curves.png`: the losses and the validation metrics by epoch.
pub fn write_curves(run_dir: &Path, history: &[EpochLog]) -> Result<(), TrainError> {
    let path = run_dir.join("curves.png");
    let series = |name: &str, value: &dyn Fn(&EpochLog) -> f64| Series {
        name: name.into(),
        points: history.iter().map(|e| (e.epoch as f64, value(e))).collect(),
    };
    let panel = |title: &str, y_label: &str, series: Vec<Series>| Panel {
        title: title.into(),
        x_label: "epoch".into(),
        y_label: y_label.into(),
        series,
    };
    let chart = line_chart(&[
        panel(
            "loss",
            "weighted total",
            vec![
                series("train", &|e| e.train_loss),
                series("validation", &|e| e.val_loss),
            ],
        ),
        panel(
            "validation waypoints",
            "metres",
            vec![
                series("ADE", &|e| e.val_ade_m),
                series("FDE", &|e| e.val_fde_m),
            ],
        ),
        panel(
            "validation accuracy",
            "%",
            std::iter::once(series("NA", &|e| 100.0 * e.val_na))
                .chain([series("command", &|e| 100.0 * e.val_command_accuracy)])
                .chain(light_series(history))
                .collect(),
        ),
    ])
    .map_err(|what| checkpoint(&path, what))?;
    fusenav_kitti::image::write_png(&path, &chart).map_err(|e| checkpoint(&path, e))
}

/// The light head's validation accuracy (%) at the epochs that have one.
fn light_series(history: &[EpochLog]) -> Option<Series> {
    let points: Vec<(f64, f64)> = history
        .iter()
        .filter_map(|e| Some((e.epoch as f64, 100.0 * e.val_light_accuracy?)))
        .collect();
    (!points.is_empty()).then(|| Series {
        name: "light state".into(),
        points,
    })
}

/// The epochs logged in a run folder.
pub fn read_metrics(run_dir: &Path) -> Result<Vec<EpochLog>, TrainError> {
    let path = run_dir.join("metrics.jsonl");
    let text = std::fs::read_to_string(&path).map_err(io(&path))?;
    text.lines()
        .filter(|l| !l.trim().is_empty())
        .map(|l| serde_json::from_str(l).map_err(|e| checkpoint(&path, e)))
        .collect()
}
