//! What to generate: [`SynthConfig`], read from TOML (every field but the
//! sequences has a default; unknown fields are errors).
//! [`SynthConfig::default_dataset`] is the default dataset,
//! `configs/synth_default.toml`.

use std::collections::HashSet;
use std::path::{Path, PathBuf};

use fusenav_kitti::sidecar::{Light, Traffic, Weather};
use serde::{Deserialize, Serialize};

use crate::error::{Result, SynthError};

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SynthConfig {
    pub seed: u64,
    /// The KITTI odometry root whose `poses/NN.txt` and `sequences/NN/times.txt`
    /// the `kitti` sequences drive. Relative paths are relative to the working
    /// directory; a caller may set it (the command line, the fixtures).
    pub kitti_odometry: Option<PathBuf>,
    /// Who times the ego along its route.
    pub driver: Driver,
    pub camera: CameraConfig,
    pub lidar: LidarConfig,
    pub lights: LightsConfig,
    #[serde(rename = "sequence")]
    pub sequences: Vec<SequenceConfig>,
}

/// How the traffic lights' cycles meet the expert's drive.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LightsConfig {
    /// The share of the lights whose cycle is set so that they turn amber
    /// as the ego approaches, its front `onset_distance_m` from the stop
    /// line (the others keep a random cycle). A light that changes in
    /// front of the ego is the decision only the camera can see: a random
    /// cycle mostly shows the ego a light that was red from afar, which
    /// it was already braking for.
    pub onset_share: f64,
    /// The range, from which each onset light draws its distance.
    pub onset_distance_m: [f32; 2],
}

impl Default for LightsConfig {
    fn default() -> Self {
        Self {
            onset_share: 0.0,
            onset_distance_m: [10.0, 60.0],
        }
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CameraConfig {
    /// Image size as a factor of KITTI's 1242x375 (the calibration follows).
    pub scale: f64,
    /// Factor on the sensor noise of each light condition (0 for none).
    pub noise: f32,
}

impl Default for CameraConfig {
    fn default() -> Self {
        Self {
            scale: 1.0,
            noise: 1.0,
        }
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LidarConfig {
    /// Beams, spread as the HDL-64E's two blocks over +2..-24.9 degrees.
    pub beams: usize,
    /// Firings per revolution. The HDL-64E at 10 Hz fires about 2000 times;
    /// the default is half that, which halves the dataset on disk (about 65k
    /// points a scan, still four times the network's largest point budget).
    pub azimuth_steps: usize,
    pub max_range_m: f32,
    /// Standard deviation of the range noise in clear air.
    pub range_noise_m: f32,
}

impl Default for LidarConfig {
    fn default() -> Self {
        Self {
            beams: 64,
            azimuth_steps: 1024,
            max_range_m: 120.0,
            range_noise_m: 0.02,
        }
    }
}

#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Driver {
    /// The expert driver (`expert`): the route's geometry, its speed from
    /// what is on the road (limits, curves, vehicles, lights, crossings).
    #[default]
    Expert,
    /// The source's own timing: the human's for KITTI slices (whose stops
    /// have no cause in the generated world), the simple procedural driver's.
    Replay,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum TrajectorySource {
    /// A slice of a real KITTI odometry trajectory.
    Kitti,
    /// A seeded road and driver.
    Procedural,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SequenceConfig {
    /// The output sequence, `sequences/{id}`.
    pub id: String,
    pub source: TrajectorySource,
    /// The KITTI sequence driven (defaults to `id`).
    pub kitti_sequence: Option<String>,
    /// First frame of the slice of the KITTI trajectory.
    pub start_frame: usize,
    pub frames: usize,
    /// Scenario changes, in frame order, the first at frame 0.
    #[serde(rename = "scenario")]
    pub scenarios: Vec<ScenarioChange>,
    /// The recovery data: the expert swerves off its line now and then and
    /// steers back ([`crate::trajectory::Swerve`]), so that a model learns
    /// to come back once it has drifted.
    pub swerves: bool,
}

impl Default for SequenceConfig {
    fn default() -> Self {
        Self {
            id: "00".into(),
            source: TrajectorySource::Kitti,
            kitti_sequence: None,
            start_frame: 0,
            frames: 200,
            scenarios: vec![ScenarioChange::default()],
            swerves: false,
        }
    }
}

/// Light, weather and traffic from frame `from_frame` on.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ScenarioChange {
    pub from_frame: usize,
    pub light: Light,
    pub weather: Weather,
    /// 1..=5 for fog, rain and snow; ignored (0) for clear weather.
    pub severity: u8,
    pub traffic: Traffic,
}

impl Default for ScenarioChange {
    fn default() -> Self {
        Self {
            from_frame: 0,
            light: Light::Day,
            weather: Weather::Clear,
            severity: 0,
            traffic: Traffic::Normal,
        }
    }
}

/// The conditions of one frame.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Scenario {
    pub light: Light,
    pub weather: Weather,
    pub severity: u8,
    pub traffic: Traffic,
}

impl SequenceConfig {
    pub fn kitti_sequence(&self) -> &str {
        self.kitti_sequence.as_deref().unwrap_or(&self.id)
    }

    /// The scenario in force at `frame`.
    pub fn scenario_at(&self, frame: usize) -> Scenario {
        let change = self
            .scenarios
            .iter()
            .rev()
            .find(|c| c.from_frame <= frame)
            .copied()
            .unwrap_or_default();
        let severity = if change.weather == Weather::Clear {
            0
        } else {
            change.severity.clamp(1, 5)
        };
        Scenario {
            light: change.light,
            weather: change.weather,
            severity,
            traffic: change.traffic,
        }
    }
}

/// The default dataset's config, `configs/synth_default.toml`.
const DEFAULT_DATASET: &str = include_str!("../../../configs/synth_default.toml");

impl Default for SynthConfig {
    /// Every setting at its default, and no sequences.
    fn default() -> Self {
        Self {
            seed: 2012,
            kitti_odometry: None,
            driver: Driver::default(),
            camera: CameraConfig::default(),
            lidar: LidarConfig::default(),
            lights: LightsConfig::default(),
            sequences: Vec::new(),
        }
    }
}

impl SynthConfig {
    /// The default dataset (`configs/synth_default.toml`), its KITTI
    /// trajectories' folder left for the caller to set.
    pub fn default_dataset() -> Self {
        let mut config = Self::from_toml(Path::new("configs/synth_default.toml"), DEFAULT_DATASET)
            .expect("the default dataset's config is valid");
        config.kitti_odometry = None;
        config
    }

    /// Parses and checks a TOML config; `path` names it in errors.
    pub fn from_toml(path: &Path, text: &str) -> Result<Self> {
        let config: Self = toml::from_str(text).map_err(|e| SynthError::Config {
            path: path.to_path_buf(),
            what: e.to_string(),
        })?;
        config.validate().map_err(|what| SynthError::Config {
            path: path.to_path_buf(),
            what,
        })?;
        Ok(config)
    }

    pub fn read(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path).map_err(|e| SynthError::io(path, e))?;
        Self::from_toml(path, &text)
    }

    /// Checks what serde cannot: sizes, ids, scenario order.
    pub fn validate(&self) -> std::result::Result<(), String> {
        if !(0.05..=4.0).contains(&self.camera.scale) {
            return Err(format!(
                "camera.scale {} is outside 0.05..=4",
                self.camera.scale
            ));
        }
        if self.lidar.beams == 0 || self.lidar.azimuth_steps == 0 || self.lidar.max_range_m <= 1.0 {
            return Err("lidar needs beams > 0, azimuth_steps > 0 and max_range_m > 1".into());
        }
        let [near, far] = self.lights.onset_distance_m;
        let valid = (0.0..=1.0).contains(&self.lights.onset_share) && 0.0 < near && near < far;
        if !valid {
            return Err(format!(
                "lights.onset_share {} is outside 0..=1, or onset_distance_m {:?} is not \
                 an increasing pair of positive distances",
                self.lights.onset_share, self.lights.onset_distance_m
            ));
        }
        if self.sequences.is_empty() {
            return Err("no [[sequence]] to generate".into());
        }
        let mut ids = HashSet::new();
        for s in &self.sequences {
            if s.id.is_empty()
                || !s.id.chars().all(|c| c.is_ascii_alphanumeric())
                || !ids.insert(&s.id)
            {
                return Err(format!(
                    "sequence id `{}` is empty, not alphanumeric or used twice",
                    s.id
                ));
            }
            if s.frames < 2 {
                return Err(format!("sequence {}: needs at least 2 frames", s.id));
            }
            let ordered = s
                .scenarios
                .windows(2)
                .all(|w| w[0].from_frame < w[1].from_frame);
            if s.scenarios.first().is_none_or(|c| c.from_frame != 0) || !ordered {
                return Err(format!(
                    "sequence {}: scenarios must start at frame 0 and come in frame order",
                    s.id
                ));
            }
            if s.scenarios.iter().any(|c| c.severity > 5) {
                return Err(format!("sequence {}: severity is 0..=5", s.id));
            }
        }
        Ok(())
    }

    pub fn total_frames(&self) -> usize {
        self.sequences.iter().map(|s| s.frames).sum()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn repo_config(name: &str) -> PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../../configs")
            .join(name)
    }

    #[test]
    fn the_repository_configs_read() {
        let config = SynthConfig::read(&repo_config("synth_default.toml")).unwrap();
        assert!(config
            .kitti_odometry
            .as_ref()
            .is_some_and(|p| p.is_relative()));
        assert_eq!(config.sequences, SynthConfig::default_dataset().sequences);
        let quick = SynthConfig::read(&repo_config("synth_quick.toml")).unwrap();
        assert!(
            quick.total_frames() < 200 && quick.kitti_odometry.is_some_and(|p| p.is_relative())
        );
    }

    #[test]
    fn rejects_unknown_fields_and_bad_scenarios() {
        let err = SynthConfig::from_toml(Path::new("c.toml"), "seed = 1\ncolour = 3\n")
            .unwrap_err()
            .to_string();
        assert!(
            err.starts_with("c.toml: ") && err.contains("colour"),
            "{err}"
        );
        let text = "[[sequence]]\nid = \"00\"\n[[sequence.scenario]]\nfrom_frame = 5\n";
        let err = SynthConfig::from_toml(Path::new("c.toml"), text)
            .unwrap_err()
            .to_string();
        assert!(err.contains("must start at frame 0"), "{err}");
    }

    #[test]
    fn scenarios_change_at_their_frames() {
        let config = SynthConfig::default_dataset();
        let s = &config.sequences[0];
        assert_eq!(s.scenario_at(99).weather, Weather::Clear);
        assert_eq!(s.scenario_at(100).weather, Weather::Rain);
        assert_eq!(s.scenario_at(100).severity, 3);
    }
}
