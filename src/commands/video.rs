//! `fusenav run --video DIR`: one PNG a frame of what the network saw and
//! decided. Top: the camera image with the LiDAR points and the predicted
//! (red) and true (green, where the sequence has poses) paths. Bottom: the
//! bird's-eye view with the predicted BEV grid, the points, both paths and
//! the goal (blue), and the time series of each sensor's reliability and
//! fusion weight so far. Frames are re-read and drawn on the policy's
//! thread, so a run with pictures is slower: measure FPS without them.

use std::path::{Path, PathBuf};

use anyhow::Context;
use fusenav_core::Pose;
use fusenav_data::targets::{goal_at, targets_at};
use fusenav_data::Command;
use fusenav_eval::charts::{line_chart_sized, Panel, Series};
use fusenav_eval::draw::{bird_view, camera_view, tile};
use fusenav_kitti::sequence::Sequence;
use fusenav_kitti::sidecar::{BevClass, BevGrid};
use fusenav_runtime::{read_frame, FrameOutput};
use image::{Rgb, RgbImage};

/// The picture of a frame without an image: KITTI's colour image size.
const BLANK_SIZE: (u32, u32) = (1242, 375);

pub struct Video<'a> {
    dir: PathBuf,
    sequence: &'a Sequence,
    ego_poses: Option<Vec<Pose>>,
    default_goal: [f32; 2],
    history: Vec<Shares>,
}

/// A decided frame's time (s), reliability and fusion weights (camera, LiDAR).
type Shares = (f64, [f32; 2], [f32; 2]);

impl<'a> Video<'a> {
    pub fn new(dir: &Path, sequence: &'a Sequence, default_goal: [f32; 2]) -> anyhow::Result<Self> {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
        Ok(Self {
            dir: dir.to_path_buf(),
            sequence,
            ego_poses: sequence.velo_poses(),
            default_goal,
            history: Vec::new(),
        })
    }

    /// Writes `NNNNNN.png` for `output`'s frame.
    pub fn frame(&mut self, output: &FrameOutput) -> anyhow::Result<()> {
        let (data, _) = read_frame(self.sequence, output.index);
        let truth = self
            .ego_poses
            .as_ref()
            .and_then(|poses| targets_at(poses, output.index))
            .map(|t| t.waypoints.to_vec())
            .unwrap_or_default();
        let goal = self
            .ego_poses
            .as_ref()
            .map_or(self.default_goal, |poses| goal_at(poses, output.index));
        let decision = output.decision.as_ref();
        let predicted = decision.map(|d| d.waypoints.to_vec()).unwrap_or_default();
        let camera = camera_view(&data, &truth, &predicted)
            .unwrap_or_else(|| RgbImage::from_pixel(BLANK_SIZE.0, BLANK_SIZE.1, Rgb([20, 20, 24])));
        let grid = decision
            .and_then(|d| d.bev.as_ref())
            .and_then(|cells| {
                let cells: Option<Vec<BevClass>> =
                    cells.iter().map(|&c| BevClass::from_index(c)).collect();
                cells.map(|cells| BevGrid { cells })
            })
            .unwrap_or_default();
        let bird = bird_view(&data, &grid, &truth, &predicted, goal);
        if let Some(d) = decision {
            self.history
                .push((output.stamp_secs, d.reliability, d.fusion_weights));
        }
        let command = decision
            .and_then(|d| Command::from_index(d.command))
            .map_or("-".to_string(), |c| format!("{c:?}").to_lowercase());
        let title = format!(
            "frame {} ({:?}), command {command}",
            output.index, output.status
        );
        let chart = line_chart_sized(
            &[self.weights_panel(title)],
            camera.width().saturating_sub(bird.width()).max(320),
            bird.height(),
        )
        .map_err(anyhow::Error::msg)?;
        let picture = tile(&[&camera, &tile(&[&bird, &chart], true)], false);
        let path = self.dir.join(format!("{:06}.png", output.index));
        fusenav_kitti::image::write_png(&path, &picture)?;
        Ok(())
    }

    fn weights_panel(&self, title: String) -> Panel {
        let series = |name: &str, value: &dyn Fn(&Shares) -> f32| Series {
            name: name.into(),
            points: self
                .history
                .iter()
                .map(|h| (h.0, f64::from(value(h))))
                .collect(),
        };
        Panel {
            title,
            x_label: "time (s)".into(),
            y_label: "share".into(),
            series: vec![
                series("camera reliability", &|h| h.1[0]),
                series("LiDAR reliability", &|h| h.1[1]),
                series("camera weight", &|h| h.2[0]),
                series("LiDAR weight", &|h| h.2[1]),
            ],
        }
    }
}
