pub mod convert;
pub mod curves;
pub mod demo;
pub mod drive;
pub mod eval;
pub mod inspect;
pub mod model;
#[cfg(feature = "rerun")]
pub mod recording;
pub mod run;
pub mod synth;
pub mod train;
pub mod video;

use std::path::{Path, PathBuf};

use anyhow::Context;
use burn::prelude::Device;
use clap::builder::{PossibleValuesParser, TypedValueParser};
use fusenav_kitti::dataset::{Part, Split};

/// `--device`, as `train`, `eval`, `run` and `demo` take it.
#[derive(clap::Args, Clone, Debug)]
pub struct DeviceArg {
    /// cpu (burn's flex backend), or wgpu[:N] / cuda[:N] when built with
    /// that feature.
    #[arg(long, default_value = "cpu")]
    pub device: String,
}

impl DeviceArg {
    /// Every device of a comma-separated list (`cuda:0,cuda:1`).
    pub fn devices(&self) -> anyhow::Result<Vec<Device>> {
        self.device
            .split(',')
            .map(|name| device(name.trim()))
            .collect()
    }

    /// The one device named; a list is an error.
    pub fn device(&self) -> anyhow::Result<Device> {
        anyhow::ensure!(
            !self.device.contains(','),
            "--device {}: this command runs on one device; only `fusenav train` takes a list",
            self.device
        );
        device(self.device.trim())
    }
}

/// The compute device named on the command line: `cpu` (burn's flex
/// backend), and in builds with the feature, `wgpu[:N]` (discrete GPU N,
/// default 0) or `cuda[:N]`.
pub fn device(name: &str) -> anyhow::Result<Device> {
    let (kind, index) = match name.split_once(':') {
        Some((kind, index)) => (
            kind,
            index
                .parse::<usize>()
                .map_err(|_| anyhow::anyhow!("device `{name}`: `{index}` is not a GPU index"))?,
        ),
        None => (name, 0),
    };
    match kind {
        "cpu" => Ok(Device::flex()),
        #[cfg(feature = "wgpu")]
        "wgpu" => Ok(Device::wgpu(burn::tensor::DeviceKind::DiscreteGpu(index))),
        #[cfg(feature = "cuda")]
        "cuda" => Ok(Device::cuda(index)),
        other => {
            let _ = index;
            anyhow::bail!(
                "device `{other}` is not built in: this build has {}; GPU backends need \
                 `cargo build --release --features wgpu` (or `cuda`)",
                BUILT_DEVICES.join(", ")
            )
        }
    }
}

/// The devices [`device`] accepts in this build.
const BUILT_DEVICES: &[&str] = &[
    "cpu",
    #[cfg(feature = "wgpu")]
    "wgpu[:N]",
    #[cfg(feature = "cuda")]
    "cuda[:N]",
];

/// `--split`: the named splits (a custom split is written in a config).
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum SplitName {
    Gt,
    Paper,
}

impl From<SplitName> for Split {
    fn from(name: SplitName) -> Self {
        match name {
            SplitName::Gt => Split::Gt,
            SplitName::Paper => Split::Paper,
        }
    }
}

/// `--part`: a part of the split.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum PartName {
    Train,
    Val,
    Test,
}

impl From<PartName> for Part {
    fn from(name: PartName) -> Self {
        match name {
            PartName::Train => Part::Train,
            PartName::Val => Part::Val,
            PartName::Test => Part::Test,
        }
    }
}

/// A value parser for one of `all`, each known by `name`: clap lists the
/// names in the help and in its error for any other value.
pub fn one_of<T: Clone + Send + Sync + 'static>(
    all: &'static [T],
    name: fn(&T) -> &'static str,
) -> impl TypedValueParser<Value = T> {
    PossibleValuesParser::new(all.iter().map(name)).map(move |chosen| {
        all.iter()
            .find(|value| name(value) == chosen)
            .cloned()
            .expect("clap passes only the possible values")
    })
}

/// The repository this binary was built from, which holds `configs/` and
/// `models/`.
pub const REPOSITORY: &str = env!("CARGO_MANIFEST_DIR");

/// An input path (a config, a model folder, a dataset root, a path inside a
/// config): as given when it is absolute or exists from the working
/// directory, else from the repository root, so that the defaults work from
/// any folder; an error naming both places when neither has it.
pub fn resolve(path: &Path) -> anyhow::Result<PathBuf> {
    let working_dir = std::env::current_dir().context("reading the working directory")?;
    resolve_from(path, &working_dir, Path::new(REPOSITORY))
}

/// [`resolve`] from `working_dir` (the path is returned as given when it is
/// found there) and `repository`.
pub fn resolve_from(path: &Path, working_dir: &Path, repository: &Path) -> anyhow::Result<PathBuf> {
    let here = working_dir.join(path);
    if path.is_absolute() || here.exists() {
        return Ok(path.to_path_buf());
    }
    let in_repository = repository.join(path);
    if in_repository.exists() {
        return Ok(in_repository);
    }
    anyhow::bail!(
        "{}: no such file or folder, neither from the working directory ({}) nor from the repository ({})",
        path.display(),
        here.display(),
        in_repository.display()
    )
}

/// Writes `out/name` atomically, naming the file in the error.
pub fn write_file(out: &Path, name: &str, bytes: &[u8]) -> anyhow::Result<()> {
    let path = out.join(name);
    fusenav_core::atomic::write(&path, bytes).with_context(|| format!("writing {}", path.display()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn inputs_resolve_from_the_working_directory_then_the_repository() {
        let elsewhere = tempfile::tempdir().unwrap();
        let config = Path::new(synth::DEFAULT_CONFIG);
        // From the repository, the path stays as given.
        assert_eq!(
            resolve_from(config, Path::new(REPOSITORY), Path::new(REPOSITORY)).unwrap(),
            config
        );
        // From another folder, synth's default config is the repository's.
        let found = resolve_from(config, elsewhere.path(), Path::new(REPOSITORY)).unwrap();
        assert_eq!(found, Path::new(REPOSITORY).join(config));
        assert!(found.is_file());
        // A file of the working directory comes first.
        std::fs::create_dir(elsewhere.path().join("configs")).unwrap();
        std::fs::write(elsewhere.path().join(config), "").unwrap();
        assert_eq!(
            resolve_from(config, elsewhere.path(), Path::new(REPOSITORY)).unwrap(),
            config
        );
        // Absolute paths are taken as they are, found or not.
        let absolute = elsewhere.path().join("nowhere");
        assert_eq!(
            resolve_from(&absolute, Path::new(REPOSITORY), Path::new(REPOSITORY)).unwrap(),
            absolute
        );
    }

    #[test]
    fn a_missing_input_names_both_places_tried() {
        let elsewhere = tempfile::tempdir().unwrap();
        let err = resolve_from(
            Path::new("configs/nowhere.toml"),
            elsewhere.path(),
            Path::new(REPOSITORY),
        )
        .unwrap_err()
        .to_string();
        assert!(
            err.contains(
                &elsewhere
                    .path()
                    .join("configs/nowhere.toml")
                    .display()
                    .to_string()
            ),
            "{err}"
        );
        assert!(
            err.contains(
                &Path::new(REPOSITORY)
                    .join("configs/nowhere.toml")
                    .display()
                    .to_string()
            ),
            "{err}"
        );
    }

    #[test]
    fn device_lists_are_for_training_only() {
        let arg = |device: &str| DeviceArg {
            device: device.into(),
        };
        assert_eq!(arg("cpu, cpu").devices().unwrap().len(), 2);
        assert!(arg("cpu").device().is_ok());
        let err = arg("cpu,cpu").device().unwrap_err().to_string();
        assert!(err.contains("only `fusenav train` takes a list"), "{err}");
        assert!(arg("tpu").device().is_err());
    }
}
