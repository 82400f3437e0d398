//! A real kill and resume: `fusenav train` on a tiny generated dataset,
//! killed with SIGKILL part-way through an epoch, its checkpoint folder then
//! left as a crash inside the checkpoint swap leaves it (the last complete
//! checkpoint renamed aside, a torn one being written), resumed with
//! `--resume`: its final weights equal, bit for bit, those of a run that was
//! never interrupted, and so do its losses. (The checkpoint files
//! themselves differ: burn gives every parameter a random id.)

use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use burn::module::{Module, ModuleVisitor, Param};
use burn::prelude::*;
use fusenav_model::Network;

// The training tests' tiny generated dataset (three procedural sequences of
// 27 frames; its CONFIG below splits them as those tests do).
#[path = "../crates/train/tests/common/mod.rs"]
mod common;

const CONFIG: &str = r#"
[model]
kind = "fusion"
variant = "full"

[dataset]
root = "data"
split = { custom = { train = ["00", "01"], val = ["02"], test = [] } }

[recipe]
batch_size = 2
max_epochs = 3
warmup_steps = 2
workers = 1
"#;

/// `fusenav train` of the tiny config into `run`, on one thread so that
/// every reduction runs in one order.
fn train(dir: &Path, run: &Path, resume: bool) -> Command {
    let mut command = Command::new(env!("CARGO_BIN_EXE_fusenav"));
    command
        .current_dir(dir)
        .args(["train", "--config", "tiny.toml", "--run"])
        .arg(run)
        .env("RAYON_NUM_THREADS", "1")
        .stdout(Stdio::null())
        .stderr(Stdio::piped());
    if resume {
        command.arg("--resume");
    }
    command
}

fn finish(mut command: Command) {
    let out = command.output().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

fn wait_for(path: &Path, limit: Duration) {
    let start = Instant::now();
    while !path.exists() {
        assert!(start.elapsed() < limit, "{} never appeared", path.display());
        std::thread::sleep(Duration::from_millis(5));
    }
}

/// Every float parameter of a network, by its path, as bits.
#[derive(Default)]
struct Weights {
    path: Vec<String>,
    values: Vec<(String, Vec<u32>)>,
}

impl ModuleVisitor for Weights {
    fn enter_module(&mut self, name: &str, _container: &str) {
        self.path.push(name.to_string());
    }

    fn exit_module(&mut self, _name: &str, _container: &str) {
        self.path.pop();
    }

    fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
        let values = param.val().into_data().try_to_vec::<f32>().unwrap();
        self.values.push((
            self.path.join("."),
            values.iter().map(|v| v.to_bits()).collect(),
        ));
    }
}

/// The weights of a run's last checkpoint.
fn last_weights(run: &Path) -> Vec<(String, Vec<u32>)> {
    let network = Network::load(&run.join("checkpoints/last"), &Device::flex()).unwrap();
    let mut weights = Weights::default();
    match network {
        Network::Fusion { model, .. } => model.visit(&mut weights),
        Network::Transfuser { model, .. } => model.visit(&mut weights),
    }
    weights.values
}

/// The losses of every epoch of a run, as bits.
fn losses(run: &Path) -> Vec<(u64, u64)> {
    fusenav_train::log::read_metrics(run)
        .unwrap()
        .iter()
        .map(|e| (e.train_loss.to_bits(), e.val_loss.to_bits()))
        .collect()
}

#[test]
fn a_killed_run_resumes_to_the_same_weights() {
    let dir = tempfile::tempdir().unwrap();
    common::tiny_dataset(&dir.path().join("data"));
    std::fs::write(dir.path().join("tiny.toml"), CONFIG).unwrap();
    let (whole, killed) = (dir.path().join("whole"), dir.path().join("killed"));

    let start = Instant::now();
    finish(train(dir.path(), &whole, false));
    let run_time = start.elapsed();

    // Killed part-way through the second epoch: once the first epoch's
    // checkpoint is there, after a sixth of the whole run's time.
    let mut child = train(dir.path(), &killed, false).spawn().unwrap();
    let last = killed.join("checkpoints/last");
    wait_for(
        &last.join("state.json"),
        run_time * 4 + Duration::from_secs(60),
    );
    std::thread::sleep(run_time / 6);
    child.kill().unwrap();
    let status = child.wait().unwrap();
    assert!(!status.success(), "the run ended before it was killed");

    // As a kill inside the checkpoint swap leaves it: the last complete
    // checkpoint renamed aside, the next one half written.
    let aside = last.with_extension("old");
    if last.exists() {
        if aside.exists() {
            std::fs::remove_dir_all(&aside).unwrap();
        }
        std::fs::rename(&last, &aside).unwrap();
    }
    let torn = last.with_extension("partial");
    std::fs::create_dir_all(&torn).unwrap();
    let weights = std::fs::read(aside.join("model.bpk")).unwrap();
    std::fs::write(torn.join("model.bpk"), &weights[..weights.len() / 2]).unwrap();
    std::fs::write(torn.join("state.json"), "{\"next_epoch\": 9").unwrap();

    let first_epoch = std::fs::read_to_string(killed.join("metrics.jsonl")).unwrap();
    assert_eq!(first_epoch.lines().count(), 1, "{first_epoch}");

    finish(train(dir.path(), &killed, true));
    // It went on from the checkpoint set aside: the first epoch's log line
    // (its timings included) is the one written before the kill, and the
    // torn checkpoint is gone.
    let metrics = std::fs::read_to_string(killed.join("metrics.jsonl")).unwrap();
    assert!(
        metrics.starts_with(&first_epoch),
        "before:\n{first_epoch}\nafter:\n{metrics}"
    );
    assert!(!torn.exists() && !aside.exists() && last.exists());
    let (a, b) = (last_weights(&whole), last_weights(&killed));
    assert!(a.len() > 50, "{} parameters", a.len());
    assert_eq!(a.len(), b.len());
    for ((name, x), (_, y)) in a.iter().zip(&b) {
        assert!(
            x == y,
            "{name} differs between the whole run and the killed one"
        );
    }
    assert_eq!(losses(&whole), losses(&killed));
    assert_eq!(losses(&killed).len(), 3);
}
