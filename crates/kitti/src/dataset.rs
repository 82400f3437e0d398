//! The dataset index: which sequences make up the train / val / test parts of
//! a named split, and which frames of them are samples, i.e. have the `T`
//! frames of history and the future horizon that the targets of docs/targets.md need.

use std::ops::RangeInclusive;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::error::{KittiError, Result};
use crate::sequence::{open_odometry_sequence, Sequence};

/// A named split of KITTI odometry sequences.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Split {
    /// The paper's: train 00-07 and 09-15, val 08, test 16-20. KITTI
    /// publishes ground truth for 00-10 only, so 11-20 cannot be scored.
    Paper,
    /// Every part with ground truth: train 00-07, val 08, test 09-10; in a
    /// dataset that has more sequences with poses, numbered from 11 on (the
    /// generated one; KITTI's own 11-21 have none), training reads those too.
    Gt,
    /// Sequences named part by part, for other datasets:
    /// `split = { custom = { train = ["00"], val = ["01"], test = ["02"] } }`.
    Custom(CustomSplit),
}

#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CustomSplit {
    pub train: Vec<String>,
    pub val: Vec<String>,
    pub test: Vec<String>,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Part {
    Train,
    Val,
    Test,
}

impl std::fmt::Display for Part {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Part::Train => "train",
            Part::Val => "val",
            Part::Test => "test",
        })
    }
}

impl Split {
    pub fn sequences(&self, part: Part) -> Vec<String> {
        let ids: Vec<u32> = match (self, part) {
            (Split::Custom(custom), part) => {
                return match part {
                    Part::Train => custom.train.clone(),
                    Part::Val => custom.val.clone(),
                    Part::Test => custom.test.clone(),
                }
            }
            (Split::Paper, Part::Train) => (0..=7).chain(9..=15).collect(),
            (Split::Paper, Part::Val) | (Split::Gt, Part::Val) => vec![8],
            (Split::Paper, Part::Test) => (16..=20).collect(),
            (Split::Gt, Part::Train) => (0..=7).collect(),
            (Split::Gt, Part::Test) => vec![9, 10],
        };
        ids.iter().map(|i| format!("{i:02}")).collect()
    }
}

impl Split {
    /// The sequences of `part` in the dataset under `root`: those of
    /// [`sequences`](Self::sequences), and for `gt`'s training part also
    /// every sequence numbered from 11 on with poses under `root/poses`.
    pub fn sequences_in(&self, part: Part, root: &Path) -> Result<Vec<String>> {
        let mut ids = self.sequences(part);
        if let (Split::Gt, Part::Train) = (self, part) {
            let poses = root.join("poses");
            if poses.is_dir() {
                let entries = std::fs::read_dir(&poses).map_err(|e| KittiError::io(&poses, e))?;
                let mut extra: Vec<(u32, String)> = entries
                    .filter_map(|entry| {
                        let name = entry.ok()?.file_name().into_string().ok()?;
                        let id = name.strip_suffix(".txt")?.to_string();
                        let number: u32 = id.parse().ok()?;
                        (number >= 11 && root.join("sequences").join(&id).is_dir())
                            .then_some((number, id))
                    })
                    .collect();
                extra.sort();
                ids.extend(extra.into_iter().map(|(_, id)| id));
            }
        }
        Ok(ids)
    }
}

impl std::fmt::Display for Split {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Split::Paper => "paper",
            Split::Gt => "gt",
            Split::Custom(_) => "custom",
        })
    }
}

/// How many frames around a sample its inputs and targets reach (docs/targets.md).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct WindowConfig {
    /// Frames t-T+1..t fed to the temporal module.
    pub history: usize,
    /// Frames after t the targets need: waypoints at t+2k (k = 1..10) and the
    /// command over t..t+20.
    pub horizon: usize,
    /// Take every `stride`-th valid frame as a sample.
    pub stride: usize,
}

impl Default for WindowConfig {
    fn default() -> Self {
        Self {
            history: 4,
            horizon: 20,
            stride: 1,
        }
    }
}

impl WindowConfig {
    /// The frames of a sequence of `len` frames that can be samples.
    pub fn valid_frames(&self, len: usize) -> impl Iterator<Item = usize> {
        let first = self.history.saturating_sub(1);
        let end = len.saturating_sub(self.horizon);
        (first..end).step_by(self.stride.max(1))
    }

    /// The history frames of sample `t`.
    pub fn history_of(&self, t: usize) -> RangeInclusive<usize> {
        (t + 1 - self.history.max(1))..=t
    }
}

/// The `[dataset]` table of a config file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DatasetConfig {
    /// A KITTI odometry root (`sequences/`, `poses/`). Relative paths are
    /// relative to the working directory; the command line may override it.
    pub root: PathBuf,
    #[serde(default = "default_split")]
    pub split: Split,
    #[serde(default)]
    pub window: WindowConfig,
}

fn default_split() -> Split {
    Split::Gt
}

impl DatasetConfig {
    /// Parses the `[dataset]` table of a TOML file.
    pub fn from_toml(path: &Path, text: &str) -> Result<Self> {
        #[derive(Deserialize)]
        struct File {
            dataset: DatasetConfig,
        }
        toml::from_str::<File>(text)
            .map(|f| f.dataset)
            .map_err(|e| KittiError::Config {
                path: path.to_path_buf(),
                what: e.to_string(),
            })
    }
}

/// One training / evaluation sample: frame `frame` of `sequences[sequence]`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Sample {
    pub sequence: usize,
    pub frame: usize,
}

/// The sequences of one part of a split and their samples.
#[derive(Debug)]
pub struct DatasetIndex {
    pub part: Part,
    pub sequences: Vec<Sequence>,
    pub samples: Vec<Sample>,
}

impl DatasetIndex {
    /// Opens the sequences of `part` under `config.root`; each must exist and
    /// have ground-truth poses and a calibration, since targets come from them.
    pub fn open(config: &DatasetConfig, part: Part) -> Result<Self> {
        let mut sequences = Vec::new();
        for id in config.split.sequences_in(part, &config.root)? {
            let dir = config.root.join("sequences").join(&id);
            if !dir.is_dir() {
                return Err(KittiError::layout(
                    &dir,
                    format!(
                        "sequence {id} of split `{}` ({part}) is not there",
                        config.split
                    ),
                ));
            }
            let sequence = open_odometry_sequence(&dir)?;
            if sequence.cam0_poses.is_none() {
                return Err(KittiError::layout(
                    &config.root.join("poses").join(format!("{id}.txt")),
                    format!(
                        "sequence {id} has no ground-truth poses (KITTI publishes them for 00-10 only; split `gt` uses just those)"
                    ),
                ));
            }
            if sequence.calibration(0).is_none() {
                return Err(KittiError::layout(
                    &dir.join("calib.txt"),
                    "missing: sequence has no calibration",
                ));
            }
            sequences.push(sequence);
        }
        Ok(Self::from_sequences(part, sequences, &config.window))
    }

    pub fn from_sequences(part: Part, sequences: Vec<Sequence>, window: &WindowConfig) -> Self {
        let samples = sequences
            .iter()
            .enumerate()
            .flat_map(|(s, seq)| {
                window
                    .valid_frames(seq.len())
                    .map(move |frame| Sample { sequence: s, frame })
            })
            .collect();
        Self {
            part,
            sequences,
            samples,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn splits_match_the_paper_and_the_ground_truth() {
        assert_eq!(Split::Paper.sequences(Part::Train).len(), 15);
        assert!(!Split::Paper
            .sequences(Part::Train)
            .contains(&"08".to_string()));
        assert_eq!(
            Split::Paper.sequences(Part::Test),
            ["16", "17", "18", "19", "20"]
        );
        assert_eq!(
            Split::Gt.sequences(Part::Train),
            ["00", "01", "02", "03", "04", "05", "06", "07"]
        );
        assert_eq!(Split::Gt.sequences(Part::Val), ["08"]);
        assert_eq!(Split::Gt.sequences(Part::Test), ["09", "10"]);
    }

    #[test]
    fn gt_trains_on_every_later_sequence_with_poses() {
        let root = tempfile::tempdir().unwrap();
        std::fs::create_dir_all(root.path().join("poses")).unwrap();
        for id in ["00", "08", "12", "11", "13", "x1"] {
            std::fs::write(root.path().join(format!("poses/{id}.txt")), "").unwrap();
        }
        for id in ["11", "12", "x1"] {
            std::fs::create_dir_all(root.path().join("sequences").join(id)).unwrap();
        }
        let train = Split::Gt.sequences_in(Part::Train, root.path()).unwrap();
        assert_eq!(&train[8..], ["11", "12"]);
        assert_eq!(train.len(), 10);
        assert_eq!(
            Split::Gt.sequences_in(Part::Val, root.path()).unwrap(),
            ["08"]
        );
        assert_eq!(
            Split::Paper.sequences_in(Part::Train, root.path()).unwrap(),
            Split::Paper.sequences(Part::Train)
        );
    }

    #[test]
    fn windows_leave_room_for_history_and_horizon() {
        let w = WindowConfig::default();
        let frames: Vec<usize> = w.valid_frames(30).collect();
        assert_eq!(frames, (3..10).collect::<Vec<_>>());
        assert_eq!(w.history_of(3), 0..=3);
        assert_eq!(w.valid_frames(23).count(), 0);
        let strided = WindowConfig { stride: 3, ..w };
        assert_eq!(strided.valid_frames(30).collect::<Vec<_>>(), vec![3, 6, 9]);
    }

    #[test]
    fn config_chooses_the_split_by_name() {
        let path = Path::new("configs/x.toml");
        let c = DatasetConfig::from_toml(path, "[dataset]\nroot = \"data\"\nsplit = \"paper\"\n")
            .unwrap();
        assert_eq!(c.split, Split::Paper);
        assert_eq!(c.window, WindowConfig::default());
        let err = DatasetConfig::from_toml(path, "[dataset]\nroot = \"data\"\nsplit = \"mine\"\n")
            .unwrap_err();
        assert!(err.to_string().starts_with("configs/x.toml: "), "{err}");
        assert!(err.to_string().contains("unknown variant `mine`"), "{err}");
        let c = DatasetConfig::from_toml(
            path,
            "[dataset]\nroot = \"d\"\nsplit = { custom = { train = [\"00\", \"01\"], val = [\"02\"], test = [] } }\n",
        )
        .unwrap();
        assert_eq!(c.split.sequences(Part::Train), ["00", "01"]);
        assert!(c.split.sequences(Part::Test).is_empty());
    }
}
