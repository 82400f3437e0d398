//! The fusenav sidecar: what a synthetic sequence knows that KITTI lacks,
//! stored beside the KITTI layout so that the same readers still read it.
//!
//! Layout inside `sequences/NN/`:
//! - `fusenav/sequence.json`: one JSON object, [`SequenceInfo`]: the
//!   generator, its version, the seed and the options the sequence was made
//!   with (an opaque JSON value owned by the generator).
//! - `fusenav/frames.jsonl`: one JSON object a line, one line a frame in
//!   frame order, [`FrameRecord`]: the frame index, the scenario tags (light,
//!   weather, severity 0..=5 with 0 for clear, traffic density), the number
//!   of moving objects within [`NEARBY_RADIUS_M`] of the ego, and the boxes of
//!   cars, cyclists and pedestrians within [`OBJECT_RADIUS_M`].
//! - `fusenav/bev/%06d.png`: the BEV ground truth (docs/targets.md), an 8-bit
//!   grey PNG of [`BEV_ROWS`] x [`BEV_COLS`] cells, each holding a
//!   [`BevClass`] index (0 free, 1 static obstacle, 2 dynamic obstacle).
//!   Row 0 is the farthest ahead (x from 48 m down to 0 m as rows increase),
//!   column 0 the farthest left (y from +24 m down to -24 m as columns
//!   increase): the PNG reads as a map with the driving direction up.
//!
//! Object boxes are in the ego (Velodyne) frame of their frame: `center_m` is
//! the box centre, `size_m` is (length along the heading, width, height),
//! `yaw_rad` the heading about z from the ego x axis, and `velocity_mps` the
//! object's velocity over the ground, expressed in the ego frame's axes (not
//! relative to the moving ego). A cell is an obstacle when something stands
//! in it between 0.3 m and 2.0 m above the ground.

use std::io::Write;
use std::path::{Path, PathBuf};

use fusenav_core::nav::BEV;
use image::{GrayImage, ImageFormat};
use serde::{Deserialize, Serialize};

use crate::error::{read_text, KittiError, Result};

/// Cells of the BEV grid along x (ahead), rows of its PNG.
pub const BEV_ROWS: usize = BEV.cells;
/// Cells of the BEV grid along y (sideways), columns of its PNG.
pub const BEV_COLS: usize = BEV.cells;
pub const BEV_CELL_M: f32 = BEV.cell_m;
/// Moving objects nearer than this count in [`FrameRecord::dynamic_nearby`].
pub const NEARBY_RADIUS_M: f32 = 40.0;
/// Objects nearer than this are listed in [`FrameRecord::objects`].
pub const OBJECT_RADIUS_M: f32 = 80.0;

#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Light {
    Day,
    /// Dusk or dawn: a low sun.
    Dusk,
    Night,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Weather {
    Clear,
    Fog,
    Rain,
    Snow,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Traffic {
    Normal,
    /// The "dense dynamic traffic" scenario of docs/metrics.md.
    Dense,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ObjectClass {
    Car,
    Cyclist,
    Pedestrian,
}

impl ObjectClass {
    /// The name the sidecar files write.
    pub fn name(self) -> &'static str {
        match self {
            ObjectClass::Car => "car",
            ObjectClass::Cyclist => "cyclist",
            ObjectClass::Pedestrian => "pedestrian",
        }
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObjectBox {
    /// Stable over the sequence; also the object's id in rendered id buffers.
    pub id: u32,
    pub class: ObjectClass,
    /// False for parked cars.
    pub moving: bool,
    pub center_m: [f32; 3],
    pub size_m: [f32; 3],
    pub yaw_rad: f32,
    pub velocity_mps: [f32; 3],
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FrameRecord {
    pub index: usize,
    pub light: Light,
    pub weather: Weather,
    /// 0 for clear weather, else 1 (light) ..= 5 (extreme).
    pub severity: u8,
    pub traffic: Traffic,
    pub dynamic_nearby: usize,
    pub objects: Vec<ObjectBox>,
    /// What the expert driver did at this frame and why; absent in
    /// sequences generated before the expert existed.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub expert: Option<ExpertRecord>,
    /// The ego is swerving off its line on purpose (the recovery data): no
    /// sample whose future holds such a frame is an example to learn from.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub swerving: bool,
}

/// Why the expert driver drives as it does at a frame.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum DriveReason {
    /// Cruising at the speed limit.
    Free,
    /// Slower for a curve ahead.
    Curve,
    /// Slowing for a lower speed limit, posted on a sign ahead.
    SpeedLimit,
    /// Keeping its distance to a vehicle ahead.
    Following,
    /// Stopping or stopped for a red (or amber) light.
    RedLight,
    /// Yielding to a pedestrian or cyclist on a crossing.
    Yielding,
    /// Slowing for an obstacle in or near its lane.
    Obstacle,
    /// Standing still with nothing in the way (the end of the route).
    Stopped,
}

impl DriveReason {
    pub const ALL: [DriveReason; 8] = [
        DriveReason::Free,
        DriveReason::Curve,
        DriveReason::SpeedLimit,
        DriveReason::Following,
        DriveReason::RedLight,
        DriveReason::Yielding,
        DriveReason::Obstacle,
        DriveReason::Stopped,
    ];

    /// The name in the sidecar and in reports.
    pub fn name(self) -> &'static str {
        match self {
            DriveReason::Free => "free",
            DriveReason::Curve => "curve",
            DriveReason::SpeedLimit => "speed_limit",
            DriveReason::Following => "following",
            DriveReason::RedLight => "red_light",
            DriveReason::Yielding => "yielding",
            DriveReason::Obstacle => "obstacle",
            DriveReason::Stopped => "stopped",
        }
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum LightState {
    Green,
    Amber,
    Red,
}

/// The expert's state and reason at a frame (privileged: from the world,
/// not from the sensors).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ExpertRecord {
    pub reason: DriveReason,
    pub speed_mps: f32,
    /// The speed the road allows here (limit and curves ahead).
    pub road_speed_mps: f32,
    /// The speed the road allows every [`ROAD_AHEAD_STEP_M`] ahead of the
    /// ego, from the ego on (the route's map); empty in older sequences.
    #[serde(default)]
    pub road_speed_ahead_mps: Vec<f32>,
    /// The next traffic light ahead within [`EXPERT_LOOKAHEAD_M`]: its state
    /// and the distance from the ego to its stop line.
    pub light: Option<(LightState, f32)>,
    /// The next speed limit sign ahead within [`EXPERT_LOOKAHEAD_M`]: the
    /// limit it posts (m/s) and the distance from the ego's front to it;
    /// absent in older sequences.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub speed_sign: Option<(f32, f32)>,
    /// The vehicle ahead in the ego lane within [`EXPERT_LOOKAHEAD_M`]: the
    /// gap from the ego's front to its back, and its speed.
    pub lead: Option<(f32, f32)>,
    /// Where the ego must stop now (a red light's stop line, a crossing with
    /// someone on it): the distance from its front.
    pub stop_m: Option<f32>,
    /// The expert's plan from where another driver brought the ego (data
    /// that a closed-loop drive recorded, as DAgger asks); absent where the
    /// expert drove the sequence itself.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub plan: Option<ExpertPlan>,
}

/// What the expert would drive from a frame: the frame's targets where the
/// sequence's own poses are another driver's.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ExpertPlan {
    /// Ego-frame (x m, y m, yaw rad) of each of the next frames.
    pub path: Vec<[f32; 3]>,
    /// The ego-frame (x, y) of the route a goal distance ahead, as the
    /// drive gave it.
    pub goal: [f32; 2],
}

/// How far ahead the expert's labels look, metres.
pub const EXPERT_LOOKAHEAD_M: f32 = 80.0;
/// Spacing and count of [`ExpertRecord::road_speed_ahead_mps`].
pub const ROAD_AHEAD_STEP_M: f32 = 5.0;
pub const ROAD_AHEAD_SAMPLES: usize = 13;

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SequenceInfo {
    pub generator: String,
    pub version: String,
    pub seed: u64,
    pub options: serde_json::Value,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[repr(u8)]
pub enum BevClass {
    Free = 0,
    Static = 1,
    Dynamic = 2,
}

/// A BEV ground-truth grid, row-major as described in the module docs.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct BevGrid {
    pub cells: Vec<BevClass>,
}

impl Default for BevGrid {
    fn default() -> Self {
        Self {
            cells: vec![BevClass::Free; BEV_ROWS * BEV_COLS],
        }
    }
}

impl BevClass {
    /// The class of a cell value of the sidecar PNG (and of predictions).
    pub fn from_index(value: u8) -> Option<Self> {
        match value {
            0 => Some(BevClass::Free),
            1 => Some(BevClass::Static),
            2 => Some(BevClass::Dynamic),
            _ => None,
        }
    }
}

impl BevGrid {
    /// The ego-frame (x, y) of the centre of cell (row, col).
    pub fn cell_center_m(row: usize, col: usize) -> (f32, f32) {
        BEV.cell_centre(row, col)
    }

    /// The cell holding ego-frame (x, y), if the grid covers it.
    pub fn cell_of(x_m: f32, y_m: f32) -> Option<(usize, usize)> {
        BEV.cell_of(x_m, y_m)
    }

    pub fn get(&self, row: usize, col: usize) -> BevClass {
        self.cells[row * BEV_COLS + col]
    }

    pub fn set(&mut self, row: usize, col: usize, class: BevClass) {
        self.cells[row * BEV_COLS + col] = class;
    }

    pub fn count(&self, class: BevClass) -> usize {
        self.cells.iter().filter(|&&c| c == class).count()
    }
}

pub fn sidecar_dir(sequence_dir: &Path) -> PathBuf {
    sequence_dir.join("fusenav")
}

pub fn sequence_info_path(sequence_dir: &Path) -> PathBuf {
    sidecar_dir(sequence_dir).join("sequence.json")
}

pub fn frames_path(sequence_dir: &Path) -> PathBuf {
    sidecar_dir(sequence_dir).join("frames.jsonl")
}

pub fn bev_path(sequence_dir: &Path, index: usize) -> PathBuf {
    sidecar_dir(sequence_dir)
        .join("bev")
        .join(format!("{index:06}.png"))
}

fn json_error(path: &Path, line: usize, e: serde_json::Error) -> KittiError {
    KittiError::syntax(path, line, e.to_string())
}

/// The text of `frames.jsonl` for these records.
pub fn frames_to_text(path: &Path, frames: &[FrameRecord]) -> Result<String> {
    let mut text = String::new();
    for (i, frame) in frames.iter().enumerate() {
        text.push_str(&serde_json::to_string(frame).map_err(|e| json_error(path, i + 1, e))?);
        text.push('\n');
    }
    Ok(text)
}

/// Writes `frames.jsonl` atomically.
pub fn write_frames(path: &Path, frames: &[FrameRecord]) -> Result<()> {
    let text = frames_to_text(path, frames)?;
    fusenav_core::atomic::write(path, text.as_bytes()).map_err(|e| KittiError::io(path, e))
}

/// Reads `frames.jsonl`; records must come in frame order 0, 1, 2, ...
pub fn read_frames(path: &Path) -> Result<Vec<FrameRecord>> {
    parse_frames(path, &read_text(path)?)
}

/// Parses the text of `frames.jsonl`; `path` names it in errors.
pub fn parse_frames(path: &Path, text: &str) -> Result<Vec<FrameRecord>> {
    let mut frames = Vec::new();
    for (i, line) in text.lines().enumerate() {
        if line.trim().is_empty() {
            continue;
        }
        let frame: FrameRecord =
            serde_json::from_str(line).map_err(|e| json_error(path, i + 1, e))?;
        if frame.index != frames.len() {
            return Err(KittiError::syntax(
                path,
                i + 1,
                format!(
                    "frame index {} where {} was expected",
                    frame.index,
                    frames.len()
                ),
            ));
        }
        frames.push(frame);
    }
    Ok(frames)
}

/// The pretty-printed text of `sequence.json`, newline-terminated.
pub fn sequence_info_to_text(path: &Path, info: &SequenceInfo) -> Result<String> {
    let mut text = serde_json::to_string_pretty(info).map_err(|e| json_error(path, 1, e))?;
    text.push('\n');
    Ok(text)
}

pub fn write_sequence_info(path: &Path, info: &SequenceInfo) -> Result<()> {
    let text = sequence_info_to_text(path, info)?;
    fusenav_core::atomic::write(path, text.as_bytes()).map_err(|e| KittiError::io(path, e))
}

pub fn read_sequence_info(path: &Path) -> Result<SequenceInfo> {
    parse_sequence_info(path, &read_text(path)?)
}

/// Parses the text of `sequence.json`; `path` names it in errors.
pub fn parse_sequence_info(path: &Path, text: &str) -> Result<SequenceInfo> {
    serde_json::from_str(text).map_err(|e| json_error(path, e.line(), e))
}

/// Writes a BEV grid as a grey PNG of class indices, atomically.
pub fn write_bev(path: &Path, grid: &BevGrid) -> Result<()> {
    let pixels: Vec<u8> = grid.cells.iter().map(|&c| c as u8).collect();
    let image = GrayImage::from_raw(BEV_COLS as u32, BEV_ROWS as u32, pixels)
        .ok_or_else(|| KittiError::layout(path, "BEV grid of the wrong size"))?;
    fusenav_core::atomic::write_with(path, |out| {
        image
            .write_to(out, ImageFormat::Png)
            .map_err(std::io::Error::other)
            .and_then(|()| out.flush())
    })
    .map_err(|e| KittiError::io(path, e))
}

/// Reads a BEV grid written by [`write_bev`], checking its size and classes.
pub fn read_bev(path: &Path) -> Result<BevGrid> {
    parse_bev(path, &crate::image::read_png_bytes(path)?)
}

/// Decodes the PNG bytes of a BEV grid, checking its size (from the header,
/// before anything is decoded) and its classes; `path` names it in errors.
pub fn parse_bev(path: &Path, bytes: &[u8]) -> Result<BevGrid> {
    let size = crate::image::png_size(path, bytes)?;
    if (size.width, size.height) != (BEV_COLS as u32, BEV_ROWS as u32) {
        return Err(KittiError::layout(
            path,
            format!("BEV grid is {size}, expected {BEV_COLS}x{BEV_ROWS}"),
        ));
    }
    let image = crate::image::decode_png_any(path, bytes)?.into_luma8();
    if image.dimensions() != (BEV_COLS as u32, BEV_ROWS as u32) {
        return Err(KittiError::layout(
            path,
            format!(
                "BEV grid is {}x{}, expected {BEV_COLS}x{BEV_ROWS}",
                image.width(),
                image.height()
            ),
        ));
    }
    let cells = image
        .as_raw()
        .iter()
        .map(|&v| {
            BevClass::from_index(v).ok_or_else(|| {
                KittiError::layout(
                    path,
                    format!("BEV cell value {v} is no class (0 free, 1 static, 2 dynamic)"),
                )
            })
        })
        .collect::<Result<Vec<_>>>()?;
    Ok(BevGrid { cells })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_class_is_named_as_the_sidecar_writes_it() {
        for class in [
            ObjectClass::Car,
            ObjectClass::Cyclist,
            ObjectClass::Pedestrian,
        ] {
            let written = serde_json::to_string(&class).unwrap();
            assert_eq!(written, format!("\"{}\"", class.name()));
        }
    }

    fn record(index: usize) -> FrameRecord {
        FrameRecord {
            index,
            light: Light::Dusk,
            weather: Weather::Rain,
            severity: 3,
            traffic: Traffic::Dense,
            dynamic_nearby: 1,
            objects: vec![ObjectBox {
                id: 7,
                class: ObjectClass::Cyclist,
                moving: true,
                center_m: [10.0, -2.0, -0.9],
                size_m: [1.8, 0.6, 1.7],
                yaw_rad: 0.1,
                velocity_mps: [5.0, 0.2, 0.0],
            }],
            expert: (index % 2 == 1).then_some(ExpertRecord {
                reason: DriveReason::RedLight,
                speed_mps: 2.5,
                road_speed_mps: 11.0,
                road_speed_ahead_mps: vec![11.0, 10.0, 8.5],
                light: Some((LightState::Amber, 12.5)),
                speed_sign: (index == 1).then_some((8.3, 40.0)),
                lead: None,
                stop_m: Some(12.5),
                plan: (index == 3).then(|| ExpertPlan {
                    path: vec![[1.0, 0.1, 0.02], [2.0, 0.3, 0.04]],
                    goal: [30.0, 2.0],
                }),
            }),
            swerving: index == 2,
        }
    }

    #[test]
    fn frames_and_grids_round_trip() {
        let dir = tempfile::tempdir().unwrap();
        let seq = dir.path().join("sequences/00");
        let frames = vec![record(0), record(1)];
        write_frames(&frames_path(&seq), &frames).unwrap();
        assert_eq!(read_frames(&frames_path(&seq)).unwrap(), frames);

        let mut grid = BevGrid::default();
        let (row, col) = BevGrid::cell_of(47.9, 23.9).unwrap();
        assert_eq!((row, col), (0, 0));
        grid.set(row, col, BevClass::Dynamic);
        grid.set(BEV_ROWS - 1, BEV_COLS - 1, BevClass::Static);
        write_bev(&bev_path(&seq, 3), &grid).unwrap();
        assert_eq!(read_bev(&bev_path(&seq, 3)).unwrap(), grid);
    }

    #[test]
    fn cell_centres_map_back_to_their_cells() {
        for (row, col) in [(0, 0), (5, 60), (63, 31), (32, 32)] {
            let (x, y) = BevGrid::cell_center_m(row, col);
            assert_eq!(BevGrid::cell_of(x, y), Some((row, col)));
        }
        assert_eq!(BevGrid::cell_of(-0.1, 0.0), None);
        assert_eq!(BevGrid::cell_of(48.0, 0.0), None);
        assert_eq!(BevGrid::cell_of(10.0, 24.0), None);
        assert_eq!(
            BevGrid::cell_of(0.0, -24.0),
            Some((BEV_ROWS - 1, BEV_COLS - 1))
        );
    }

    #[test]
    fn names_the_line_of_a_frame_out_of_order() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("frames.jsonl");
        let text = frames_to_text(&path, &[record(0), record(2)]).unwrap();
        std::fs::write(&path, text).unwrap();
        let err = read_frames(&path).unwrap_err().to_string();
        assert!(
            err.ends_with("frames.jsonl:2: frame index 2 where 1 was expected"),
            "{err}"
        );
    }
}
