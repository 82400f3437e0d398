//! A fuzz driver for every reader of fusenav on stable Rust (no
//! cargo-fuzz, no nightly): seeded mutations of the real KITTI fixtures,
//! of the repository's configs and checkpoints and of fusenav's own
//! formats, and arbitrary bytes, fed to each reader under `catch_unwind`.
//! A panic is a failure whose input is saved; an abort (an allocation
//! failure) ends the process, which is why the readers cap what they
//! allocate. The command line is the example `fuzz_readers`
//! (bench/README.md, Fuzzing).

pub mod container;
pub mod mutate;
pub mod rng;
pub mod runner;
pub mod seeds;
pub mod targets;
pub mod tree;
