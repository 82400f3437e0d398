pub mod convert;
pub mod demo;
pub mod eval;
pub mod inspect;
pub mod model;
#[cfg(feature = "rerun")]
pub mod recording;
pub mod run;
pub mod synth;
pub mod train;
pub mod video;

/// The compute device named on the command line: `cpu` (burn's flex
/// backend), and in builds with the feature, `wgpu[:N]` (discrete GPU N,
/// default 0) or `cuda[:N]`.
pub fn device(name: &str) -> anyhow::Result<burn::prelude::Device> {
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
        "cpu" => Ok(burn::prelude::Device::flex()),
        #[cfg(feature = "wgpu")]
        "wgpu" => Ok(burn::prelude::Device::wgpu(
            burn::tensor::DeviceKind::DiscreteGpu(index),
        )),
        #[cfg(feature = "cuda")]
        "cuda" => Ok(burn::prelude::Device::cuda(index)),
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

pub fn parse_split(name: &str) -> anyhow::Result<fusenav_kitti::dataset::Split> {
    use fusenav_kitti::dataset::Split;
    match name {
        "gt" => Ok(Split::Gt),
        "paper" => Ok(Split::Paper),
        other => anyhow::bail!("unknown split `{other}`; known: gt, paper"),
    }
}

pub fn parse_part(name: &str) -> anyhow::Result<fusenav_kitti::dataset::Part> {
    use fusenav_kitti::dataset::Part;
    match name {
        "train" => Ok(Part::Train),
        "val" => Ok(Part::Val),
        "test" => Ok(Part::Test),
        other => anyhow::bail!("unknown part `{other}`; known: train, val, test"),
    }
}

/// Writes `out/name` atomically, naming the file in the error.
pub fn write_file(out: &std::path::Path, name: &str, bytes: &[u8]) -> anyhow::Result<()> {
    use anyhow::Context;
    let path = out.join(name);
    fusenav_core::atomic::write(&path, bytes).with_context(|| format!("writing {}", path.display()))
}
