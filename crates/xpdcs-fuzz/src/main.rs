//! `xpdcs-fuzz`: fuzz every target (or those named) for a while, each in a worker process
//! under a memory limit; any panic, abort or hang saves its input and fails the run.

use std::collections::HashSet;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Command, ExitCode};
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};

use xpdcs_fuzz::mutate::Rng;
use xpdcs_fuzz::{Target, exec};

/// An input that runs longer than this is a hang.
const HANG: Duration = Duration::from_secs(10);

/// A worker's address space: a request for terabytes fails at once instead of swapping.
const MEMORY_KIB: u64 = 8 << 20;

/// The longest mutated input (larger than every seed, and than any size limit's test).
const MAX_INPUT: u64 = 8 << 20;

/// Inputs kept to mutate further: each was the first to reach an outcome.
const CORPUS: usize = 4096;

const USAGE: &str =
    "usage: xpdcs-fuzz [--seconds N] [--seed N] [--jobs N] [--crashes DIR] [TARGET...]
  Fuzz the URDF loader, the topology and experiment parsers and the log reader (targets:
  urdf, topology, experiment, sweep, log; default: all) for N seconds each (default 60), N jobs at
  once (default 2). A crash's input is saved into DIR (default target/fuzz-crashes); keep
  it as a regression under tests/fixtures/fuzz/<target>/.";

#[derive(Debug, Clone)]
struct Args {
    seconds: f64,
    seed: u64,
    jobs: usize,
    crashes: PathBuf,
    targets: Vec<Target>,
    worker: bool,
}

fn parse(args: &[String]) -> Result<Args, String> {
    let mut out = Args {
        seconds: 60.0,
        seed: 1,
        jobs: 2,
        crashes: PathBuf::from("target/fuzz-crashes"),
        targets: Vec::new(),
        worker: false,
    };
    let mut it = args.iter();
    while let Some(a) = it.next() {
        let mut value = |what: &str| it.next().cloned().ok_or(format!("{a} needs {what}"));
        match a.as_str() {
            "--seconds" => {
                out.seconds = value("a number")?
                    .parse()
                    .ok()
                    .filter(|s: &f64| s.is_finite() && *s > 0.0 && *s <= 86_400.0)
                    .ok_or("--seconds: give 0 to 86400 seconds")?;
            }
            "--seed" => out.seed = value("a number")?.parse().map_err(|_| "--seed: a number")?,
            "--jobs" => {
                out.jobs = value("a number")?
                    .parse()
                    .ok()
                    .filter(|j| *j > 0)
                    .ok_or("--jobs: at least 1")?;
            }
            "--crashes" => out.crashes = PathBuf::from(value("a directory")?),
            "--worker" => out.worker = true,
            "-h" | "--help" => return Err(USAGE.into()),
            name => out
                .targets
                .push(Target::named(name).ok_or(format!("unknown target '{name}'\n{USAGE}"))?),
        }
    }
    if out.targets.is_empty() {
        out.targets = Target::ALL.to_vec();
    }
    Ok(out)
}

fn fnv(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325, |h, b| {
        (h ^ u64::from(*b)).wrapping_mul(0x0100_0000_01b3)
    })
}

fn save(crashes: &Path, target: Target, kind: &str, input: &[u8]) -> PathBuf {
    let _ = std::fs::create_dir_all(crashes);
    let path = crashes.join(format!("{}-{kind}-{:016x}", target.name(), fnv(input)));
    let _ = std::fs::write(&path, input);
    path
}

/// The input being executed, kept on disk so that the supervisor can save it if the
/// worker dies (an abort leaves nothing else behind).
fn current(crashes: &Path, target: Target) -> PathBuf {
    crashes.join(format!(".current-{}", target.name()))
}

/// One target, in this process, until its time is up; prints its counts.
fn worker(args: &Args, target: Target) -> ExitCode {
    let _ = std::fs::create_dir_all(&args.crashes);
    let seeds = target.seeds();
    if seeds.is_empty() {
        eprintln!("{}: no seeds found", target.name());
        return ExitCode::FAILURE;
    }
    let current_path = current(&args.crashes, target);
    let started_ms = std::sync::Arc::new(AtomicU64::new(0));
    let epoch = Instant::now();
    {
        let (started_ms, crashes, current_path) = (
            started_ms.clone(),
            args.crashes.clone(),
            current_path.clone(),
        );
        std::thread::spawn(move || {
            loop {
                std::thread::sleep(Duration::from_millis(200));
                let at = started_ms.load(Ordering::Relaxed);
                let now = epoch.elapsed().as_millis() as u64;
                if at != 0 && now.saturating_sub(at) > HANG.as_millis() as u64 {
                    let input = std::fs::read(&current_path).unwrap_or_default();
                    let saved = save(&crashes, target, "hang", &input);
                    eprintln!(
                        "{}: HANG (over {HANG:?}), input saved to {}",
                        target.name(),
                        saved.display()
                    );
                    std::process::exit(3);
                }
            }
        });
    }
    // Panics are the harness's to report: one line each, not a backtrace per input.
    let last_panic = std::sync::Arc::new(std::sync::Mutex::new(String::new()));
    {
        let last_panic = last_panic.clone();
        std::panic::set_hook(Box::new(move |info| {
            if let Ok(mut p) = last_panic.lock() {
                *p = info.to_string();
            }
        }));
    }
    let mut rng = Rng::new(args.seed ^ fnv(target.name().as_bytes()));
    let mut corpus = seeds.clone();
    let mut outcomes: HashSet<String> = HashSet::new();
    let (mut execs, mut crashes, mut accepted) = (0u64, 0u64, 0u64);
    let deadline = Instant::now() + Duration::from_secs_f64(args.seconds);
    // Seeds first, as they are; then mutations of the corpus.
    let mut pending: Vec<Vec<u8>> = seeds.into_iter().rev().collect();
    while Instant::now() < deadline {
        let input = match pending.pop() {
            Some(seed) => seed,
            None => {
                let mut input = rng.pick(&corpus).clone();
                let other = rng.pick(&corpus).clone();
                // Mostly one mutation: an input a step from a valid one goes deepest.
                let mutations = if rng.below(4) == 0 {
                    2 + rng.below(4)
                } else {
                    1
                };
                for _ in 0..mutations {
                    target.mutate(&mut rng, &mut input, &other);
                }
                // Just past the read limit is enough to test it; more only slows the run.
                input.truncate(target.max_bytes().min(MAX_INPUT) as usize + 1);
                input
            }
        };
        if std::fs::write(&current_path, &input).is_err() {
            eprintln!("{}: cannot write {}", target.name(), current_path.display());
            return ExitCode::FAILURE;
        }
        started_ms.store(epoch.elapsed().as_millis().max(1) as u64, Ordering::Relaxed);
        let result = std::panic::catch_unwind(|| exec(target, &input));
        started_ms.store(0, Ordering::Relaxed);
        execs += 1;
        match result {
            Ok(outcome) => {
                let passed = xpdcs_fuzz::targets::ACCEPTED.contains(&outcome.as_str());
                accepted += u64::from(passed);
                // New ways to fail, and inputs that pass, are what the corpus grows from.
                if outcomes.insert(outcome) || passed {
                    if corpus.len() < CORPUS {
                        corpus.push(input);
                    } else {
                        let slot = rng.below(CORPUS);
                        corpus[slot] = input;
                    }
                }
            }
            Err(_) => {
                crashes += 1;
                let saved = save(&args.crashes, target, "panic", &input);
                let message = last_panic.lock().map(|p| p.clone()).unwrap_or_default();
                eprintln!(
                    "{}: PANIC {message}\n  input saved to {}",
                    target.name(),
                    saved.display()
                );
            }
        }
    }
    let _ = std::fs::remove_file(&current_path);
    xpdcs_fuzz::targets::remove_scratch();
    println!(
        "{}: {execs} execs, {crashes} crashes, {accepted} accepted (parsed, and run or read), {} distinct outcomes, {:.0} s",
        target.name(),
        outcomes.len(),
        args.seconds
    );
    let _ = std::io::stdout().flush();
    if crashes == 0 {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    }
}

/// Run each target in a worker process, `jobs` at once; an abnormal exit saves the input.
fn supervise(args: &Args) -> ExitCode {
    let program = match std::env::current_exe() {
        Ok(p) => p,
        Err(e) => {
            eprintln!("cannot find this program: {e}");
            return ExitCode::FAILURE;
        }
    };
    let mut failed = false;
    for batch in args.targets.chunks(args.jobs) {
        let children: Vec<_> = batch
            .iter()
            .map(|&target| {
                // The shell sets the memory limit for the worker alone.
                let command = format!(
                    "ulimit -v {MEMORY_KIB} && exec \"$0\" --worker --seconds {} --seed {} --crashes \"$1\" {}",
                    args.seconds,
                    args.seed,
                    target.name()
                );
                let child = Command::new("sh")
                    .args(["-c", &command])
                    .arg(&program)
                    .arg(&args.crashes)
                    .spawn();
                (target, child)
            })
            .collect();
        for (target, child) in children {
            let status = child.and_then(|mut c| c.wait());
            match status {
                Ok(s) if s.success() => {}
                Ok(s) if s.code() == Some(1) || s.code() == Some(3) => failed = true,
                Ok(s) => {
                    // Killed by a signal (an abort) or the OOM killer: its input is on disk.
                    failed = true;
                    let input = std::fs::read(current(&args.crashes, target)).unwrap_or_default();
                    let saved = save(&args.crashes, target, "abort", &input);
                    eprintln!(
                        "{}: ABORT ({s}), input saved to {}",
                        target.name(),
                        saved.display()
                    );
                }
                Err(e) => {
                    failed = true;
                    eprintln!("{}: cannot start its worker: {e}", target.name());
                }
            }
        }
    }
    if failed {
        ExitCode::FAILURE
    } else {
        ExitCode::SUCCESS
    }
}

fn main() -> ExitCode {
    let raw: Vec<String> = std::env::args().skip(1).collect();
    let args = match parse(&raw) {
        Ok(a) => a,
        Err(e) => {
            eprintln!("{e}");
            return ExitCode::from(2);
        }
    };
    if args.worker {
        match args.targets.as_slice() {
            [target] => worker(&args, *target),
            _ => {
                eprintln!("--worker runs one target");
                ExitCode::from(2)
            }
        }
    } else {
        supervise(&args)
    }
}
