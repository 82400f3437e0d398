//! What `fusenav run` shows of each frame: `--video DIR` writes a PNG a
//! frame, `--rrd FILE` (built with the `rerun` feature) a Rerun recording.
//! The PNG: on top the camera image with the LiDAR points and the predicted
//! (red) and true (green, where the sequence has poses) paths; below the
//! bird's-eye view with the predicted BEV grid, the points, both paths and
//! the goal (blue), and the time series of each sensor's reliability and
//! fusion weight so far. Frames are re-read and drawn on the policy's
//! thread, so a run with pictures is slower: measure FPS without them.

use std::path::{Path, PathBuf};

use anyhow::Context;
use fusenav_core::Pose;
use fusenav_data::targets::{goal_at, targets_at};
use fusenav_data::{Command, FrameData};
use fusenav_eval::charts::{line_chart_sized, Panel, Series};
use fusenav_eval::draw::{bird_view, camera_view, tile};
use fusenav_kitti::sequence::Sequence;
use fusenav_kitti::sidecar::{BevClass, BevGrid};
use fusenav_runtime::{read_frame, FrameOutput};
use image::{Rgb, RgbImage};

/// The picture of a frame without an image: KITTI's colour image size.
const BLANK_SIZE: (u32, u32) = (1242, 375);

/// A frame as the pictures and the recording show it.
pub struct Scene {
    pub data: FrameData,
    /// Empty where the sequence has no poses.
    pub truth: Vec<[f32; 2]>,
    /// Empty where the frame has no decision.
    pub predicted: Vec<[f32; 2]>,
    /// The predicted BEV grid (all free without a decision).
    pub grid: BevGrid,
    pub goal: [f32; 2],
}

/// Builds the [`Scene`] of each output frame.
pub struct Scenes<'a> {
    sequence: &'a Sequence,
    ego_poses: Option<Vec<Pose>>,
    default_goal: [f32; 2],
}

impl<'a> Scenes<'a> {
    pub fn new(sequence: &'a Sequence, default_goal: [f32; 2]) -> Self {
        Self {
            sequence,
            ego_poses: sequence.velo_poses(),
            default_goal,
        }
    }

    pub fn scene(&self, output: &FrameOutput) -> Scene {
        let (data, _) = read_frame(self.sequence, output.index);
        let poses = self.ego_poses.as_ref();
        let truth = poses
            .and_then(|poses| targets_at(poses, output.index))
            .map(|t| t.waypoints.to_vec())
            .unwrap_or_default();
        let goal = poses.map_or(self.default_goal, |poses| goal_at(poses, output.index));
        let decision = output.decision.as_ref();
        let grid = decision
            .and_then(|d| d.bev.as_ref())
            .and_then(|cells| {
                let cells: Option<Vec<BevClass>> =
                    cells.iter().map(|&c| BevClass::from_index(c)).collect();
                cells.map(|cells| BevGrid { cells })
            })
            .unwrap_or_default();
        Scene {
            data,
            truth,
            predicted: decision.map(|d| d.waypoints.to_vec()).unwrap_or_default(),
            grid,
            goal,
        }
    }
}

impl Scene {
    pub fn camera_picture(&self) -> RgbImage {
        camera_view(&self.data, &self.truth, &self.predicted)
            .unwrap_or_else(|| RgbImage::from_pixel(BLANK_SIZE.0, BLANK_SIZE.1, Rgb([20, 20, 24])))
    }

    pub fn bird_picture(&self) -> RgbImage {
        bird_view(
            &self.data,
            &self.grid,
            &self.truth,
            &self.predicted,
            self.goal,
        )
    }
}

/// A decided frame's time (s), reliability and fusion weights (camera, LiDAR).
type Shares = (f64, [f32; 2], [f32; 2]);

pub struct Video {
    dir: PathBuf,
    history: Vec<Shares>,
}

impl Video {
    pub fn new(dir: &Path) -> anyhow::Result<Self> {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
        Ok(Self {
            dir: dir.to_path_buf(),
            history: Vec::new(),
        })
    }

    /// Writes `NNNNNN.png` for `output`'s frame, whose scene is `scene`.
    pub fn frame(&mut self, output: &FrameOutput, scene: &Scene) -> anyhow::Result<()> {
        let decision = output.decision.as_ref();
        if let Some((reliability, weights)) =
            decision.and_then(|d| d.reliability.zip(d.fusion_weights))
        {
            self.history.push((output.stamp_secs, reliability, weights));
        }
        let command = decision
            .and_then(|d| Command::from_index(d.command))
            .map_or("-".to_string(), |c| format!("{c:?}").to_lowercase());
        let title = format!(
            "frame {} ({:?}), command {command}",
            output.index, output.status
        );
        let (camera, bird) = (scene.camera_picture(), scene.bird_picture());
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
