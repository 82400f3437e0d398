//! Runs a target for a number of executions: each under `catch_unwind`, a
//! panic saved to `crashes/<reader>/<hash>`; a watchdog saves an input that
//! runs longer than the time limit (`hang-<hash>`) and stops the process.

use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex, RwLock};
use std::time::{Duration, Instant};

use crate::rng::{fnv1a, Rng};
use crate::targets::Target;

/// At most this many panicking inputs are saved per reader.
const SAVED_PER_READER: usize = 50;

#[derive(Clone, Debug)]
pub struct Outcome {
    pub reader: &'static str,
    pub executions: u64,
    pub panics: u64,
    /// Executions whose input the reader accepted (parsed without error).
    pub accepted: u64,
    pub seconds: f64,
    /// The first panic's message and where its input was saved.
    pub first_panic: Option<(String, PathBuf)>,
}

static LAST_PANIC: Mutex<Option<String>> = Mutex::new(None);
static QUIET: AtomicBool = AtomicBool::new(false);

/// Panics are recorded, not printed, while a target runs (a million of
/// them would flood the terminal); the report prints the first.
pub fn install_panic_hook() {
    let default = std::panic::take_hook();
    std::panic::set_hook(Box::new(move |info| {
        if QUIET.load(Ordering::Relaxed) {
            *LAST_PANIC.lock().unwrap_or_else(|e| e.into_inner()) = Some(info.to_string());
        } else {
            default(info);
        }
    }));
}

/// The input being run, for the watchdog.
pub struct Watch {
    executions: AtomicU64,
    reader: Mutex<&'static str>,
    input: RwLock<Vec<u8>>,
    running: AtomicBool,
}

impl Watch {
    /// Starts the watchdog thread: an execution running longer than
    /// `limit` has its input saved under `crashes` and ends the process.
    pub fn start(limit: Duration, crashes: PathBuf) -> Arc<Self> {
        let watch = Arc::new(Self {
            executions: AtomicU64::new(0),
            reader: Mutex::new(""),
            input: RwLock::new(Vec::new()),
            running: AtomicBool::new(false),
        });
        let w = watch.clone();
        std::thread::spawn(move || {
            let mut last = (u64::MAX, Instant::now());
            loop {
                std::thread::sleep(Duration::from_millis(250));
                let n = w.executions.load(Ordering::Relaxed);
                if n != last.0 || !w.running.load(Ordering::Relaxed) {
                    last = (n, Instant::now());
                    continue;
                }
                if last.1.elapsed() > limit {
                    let reader = *w.reader.lock().unwrap_or_else(|e| e.into_inner());
                    let input = w.input.read().unwrap_or_else(|e| e.into_inner()).clone();
                    let path = save(&crashes, reader, "hang-", &input);
                    eprintln!(
                        "{reader}: one execution ran over {} s; its input is saved as {}",
                        limit.as_secs_f64(),
                        path.display()
                    );
                    std::process::exit(3);
                }
            }
        });
        watch
    }
}

fn save(crashes: &Path, reader: &str, prefix: &str, input: &[u8]) -> PathBuf {
    let dir = crashes.join(reader);
    let path = dir.join(format!("{prefix}{:016x}", fnv1a(input)));
    let _ = std::fs::create_dir_all(&dir);
    let _ = std::fs::write(&path, input);
    path
}

/// The stream of inputs of `reader` under run seed `seed`.
pub fn reader_rng(seed: u64, reader: &str) -> Rng {
    Rng::new(seed ^ fnv1a(reader.as_bytes()))
}

pub fn run_target(
    target: &Target,
    executions: u64,
    seed: u64,
    crashes: &Path,
    watch: &Watch,
) -> Outcome {
    let mut rng = reader_rng(seed, target.name);
    let mut outcome = Outcome {
        reader: target.name,
        executions: 0,
        panics: 0,
        accepted: 0,
        seconds: 0.0,
        first_panic: None,
    };
    let mut saved = 0;
    *watch.reader.lock().unwrap_or_else(|e| e.into_inner()) = target.name;
    watch.running.store(true, Ordering::Relaxed);
    let started = Instant::now();
    for _ in 0..executions {
        let input = (target.generate)(&mut rng);
        *watch.input.write().unwrap_or_else(|e| e.into_inner()) = input;
        let input = watch.input.read().unwrap_or_else(|e| e.into_inner());
        QUIET.store(true, Ordering::Relaxed);
        let result = catch_unwind(AssertUnwindSafe(|| (target.run)(&input)));
        QUIET.store(false, Ordering::Relaxed);
        outcome.executions += 1;
        watch.executions.fetch_add(1, Ordering::Relaxed);
        if let Ok(accepted) = result {
            outcome.accepted += u64::from(accepted);
        } else {
            outcome.panics += 1;
            if saved < SAVED_PER_READER {
                saved += 1;
                let path = save(crashes, target.name, "", &input);
                if outcome.first_panic.is_none() {
                    let message = LAST_PANIC
                        .lock()
                        .unwrap_or_else(|e| e.into_inner())
                        .take()
                        .unwrap_or_default();
                    outcome.first_panic = Some((message, path));
                }
            }
        }
    }
    outcome.seconds = started.elapsed().as_secs_f64();
    watch.running.store(false, Ordering::Relaxed);
    outcome
}

/// Runs one saved input, panics printed as usual.
/// Runs one saved input, panics printed as usual: None when it panicked,
/// else whether the reader accepted it.
pub fn replay(target: &Target, input: &[u8]) -> Option<bool> {
    catch_unwind(AssertUnwindSafe(|| (target.run)(input))).ok()
}
