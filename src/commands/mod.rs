pub mod convert;
pub mod demo;
pub mod eval;
pub mod inspect;
pub mod model;
pub mod run;
pub mod synth;
pub mod train;

/// The compute device named on the command line.
pub fn device(name: &str) -> anyhow::Result<burn::prelude::Device> {
    match name {
        "cpu" => Ok(burn::prelude::Device::flex()),
        other => anyhow::bail!(
            "device `{other}` is not built in: this build has `cpu`; GPU backends need \
             `cargo build --release --features wgpu` (or `cuda`)"
        ),
    }
}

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
