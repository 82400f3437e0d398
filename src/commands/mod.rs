pub mod convert;
pub mod demo;
pub mod inspect;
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
