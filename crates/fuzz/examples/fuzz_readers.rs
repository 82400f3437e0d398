//! `cargo run --release -p fusenav-fuzz --example fuzz_readers -- --executions 1000000 --seed 1 [--reader NAME]...`
//!
//! Runs every reader (or those named) for the given count of executions
//! with the given seed and prints per reader: executions, panics, seconds.
//! Panicking inputs are saved to `target/fuzz/crashes/<reader>/<hash>`;
//! `--replay FILE --reader NAME` runs one of them again. Exit code 1 when
//! any reader panicked.

use std::path::PathBuf;
use std::time::Duration;

use fusenav_fuzz::runner::{install_panic_hook, replay, run_target, Watch};
use fusenav_fuzz::seeds::{repo_root, Seeds};
use fusenav_fuzz::targets;

struct Args {
    executions: u64,
    slow_executions: Option<u64>,
    seed: u64,
    readers: Vec<String>,
    crashes: PathBuf,
    timeout_secs: f64,
    replay: Option<PathBuf>,
    scratch: PathBuf,
    list: bool,
}

const USAGE: &str =
    "fuzz_readers [--executions N] [--slow-executions N] [--seed S] [--reader NAME]... \
[--crashes DIR] [--scratch DIR] [--timeout SECS] [--replay FILE --reader NAME] [--list]";

fn parse_args() -> Result<Args, String> {
    let mut args = Args {
        executions: 10_000,
        slow_executions: None,
        seed: 1,
        readers: Vec::new(),
        crashes: repo_root().join("target/fuzz/crashes"),
        timeout_secs: 20.0,
        replay: None,
        // The file trees and checkpoints are written per execution: on
        // tmpfs that is 20 times quicker than on a disk's file system.
        scratch: if std::path::Path::new("/dev/shm").is_dir() {
            PathBuf::from("/dev/shm")
        } else {
            std::env::temp_dir()
        },
        list: false,
    };
    let mut it = std::env::args().skip(1);
    while let Some(arg) = it.next() {
        let mut value = || {
            it.next()
                .ok_or_else(|| format!("{arg} needs a value\n{USAGE}"))
        };
        let number = |v: String| {
            v.replace('_', "")
                .parse::<u64>()
                .map_err(|e| format!("{v}: {e}"))
        };
        match arg.as_str() {
            "--executions" => args.executions = number(value()?)?,
            "--slow-executions" => args.slow_executions = Some(number(value()?)?),
            "--seed" => args.seed = number(value()?)?,
            "--reader" => args.readers.extend(value()?.split(',').map(String::from)),
            "--crashes" => args.crashes = PathBuf::from(value()?),
            "--timeout" => {
                let v = value()?;
                args.timeout_secs = v.parse().map_err(|e| format!("{v}: {e}"))?;
            }
            "--replay" => args.replay = Some(PathBuf::from(value()?)),
            "--scratch" => args.scratch = PathBuf::from(value()?),
            "--list" => args.list = true,
            "-h" | "--help" => return Err(USAGE.to_string()),
            other => return Err(format!("unknown argument {other}\n{USAGE}")),
        }
    }
    Ok(args)
}

fn main() {
    let args = match parse_args() {
        Ok(a) => a,
        Err(e) => {
            eprintln!("{e}");
            std::process::exit(2);
        }
    };
    let seeds = match Seeds::load() {
        Ok(s) => s,
        Err(e) => {
            eprintln!("fuzz_readers: cannot load the seeds: {e}");
            std::process::exit(2);
        }
    };
    let scratch = args
        .scratch
        .join(format!("fusenav-fuzz-{}", std::process::id()));
    let all = targets::all(&seeds, &scratch);
    if args.list {
        for t in &all {
            println!("{:<18} {}", t.name, t.about);
        }
        return;
    }
    let unknown: Vec<&String> = args
        .readers
        .iter()
        .filter(|r| !all.iter().any(|t| t.name == r.as_str()))
        .collect();
    if !unknown.is_empty() {
        eprintln!("unknown reader(s) {unknown:?}; --list names them");
        std::process::exit(2);
    }
    let chosen: Vec<&targets::Target> = all
        .iter()
        .filter(|t| args.readers.is_empty() || args.readers.iter().any(|r| r == t.name))
        .collect();
    if let Some(file) = &args.replay {
        let [target] = chosen.as_slice() else {
            eprintln!("--replay needs exactly one --reader");
            std::process::exit(2);
        };
        let input = std::fs::read(file).unwrap_or_else(|e| {
            eprintln!("{}: {e}", file.display());
            std::process::exit(2);
        });
        let outcome = replay(target, &input);
        let _ = std::fs::remove_dir_all(&scratch);
        let what = match outcome {
            None => "panicked",
            Some(true) => "no panic (accepted)",
            Some(false) => "no panic (an error)",
        };
        println!("{}: {what}", file.display());
        std::process::exit(if outcome.is_some() { 0 } else { 1 });
    }

    install_panic_hook();
    let watch = Watch::start(
        Duration::from_secs_f64(args.timeout_secs),
        args.crashes.clone(),
    );
    let slow = args
        .slow_executions
        .unwrap_or((args.executions / 100).max(1));
    println!(
        "fuzz_readers: seed {}, {} executions a reader ({} for slow readers); {}",
        args.seed,
        args.executions,
        slow,
        seeds.describe()
    );
    println!(
        "{:<18} {:>11} {:>7} {:>9} {:>9}",
        "reader", "executions", "panics", "seconds", "accepted"
    );
    let mut total = (0u64, 0u64, 0.0f64);
    for target in chosen {
        let n = if target.slow { slow } else { args.executions };
        let outcome = run_target(target, n, args.seed, &args.crashes, &watch);
        println!(
            "{:<18} {:>11} {:>7} {:>9.1} {:>8.1}%",
            outcome.reader,
            outcome.executions,
            outcome.panics,
            outcome.seconds,
            100.0 * outcome.accepted as f64 / outcome.executions.max(1) as f64
        );
        if let Some((message, path)) = &outcome.first_panic {
            println!(
                "  first panic: {message}\n  input saved: {}",
                path.display()
            );
        }
        total.0 += outcome.executions;
        total.1 += outcome.panics;
        total.2 += outcome.seconds;
    }
    println!(
        "{:<18} {:>11} {:>7} {:>9.1}",
        "total", total.0, total.1, total.2
    );
    let _ = std::fs::remove_dir_all(&scratch);
    if total.1 > 0 {
        std::process::exit(1);
    }
}
