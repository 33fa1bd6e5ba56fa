//! Realtime pacing, measured: `xpdcs run topologies/star.toml --law nlct --pacing realtime`
//! in each isolation mode, its overruns and release jitter, beside this machine's floor
//! measured in the same run: four threads (a plant and, in a ring, two actuators and a
//! controller) handing a token round through futexes (`thread::park`) once a period, the
//! plant sleeping to 200 us before each deadline and spinning the rest; once as ordinary
//! threads and once under `SCHED_FIFO`, which realtime runs ask for.
//!
//! `cargo bench --bench realtime` (60 s per mode by default; `XPDCS_REALTIME_S=20` for a
//! quicker look). Needs the release binary (`cargo build --release`); `XPDCS_BIN=a:b`
//! measures other builds too, one after the other in the same run (a previous commit's,
//! to compare). Run it on an idle machine: it measures the host as much as xpdcs.

use std::path::Path;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::{Duration, Instant};

use iceoryx2_bb_posix::process::{Process, ProcessId};
use iceoryx2_bb_posix::scheduler::Scheduler;
// iceoryx2's logger, which iceoryx2-bb-posix reports through, comes with the runtime.
use xpdcs_runtime as _;

const PERIOD: Duration = Duration::from_micros(1250);
const SPIN: Duration = Duration::from_micros(200);

/// (overruns, release lateness p50 and p99, s) of the floor over `cycles` periods.
fn floor(cycles: u64) -> (u64, f64, f64) {
    let stop = Arc::new(AtomicBool::new(false));
    let lap = Arc::new(AtomicU64::new(0));
    // The ring: plant -> act0 -> ctrl -> act1 -> plant, each waking the next.
    let main = std::thread::current();
    let mut next = main.clone();
    let mut ring = Vec::new();
    for _ in 0..3 {
        let (stop, lap, wake) = (stop.clone(), lap.clone(), next.clone());
        let seen = lap.load(Ordering::Acquire);
        let t = std::thread::spawn(move || {
            let mut seen = seen;
            while !stop.load(Ordering::Acquire) {
                let now = lap.load(Ordering::Acquire);
                if now == seen {
                    std::thread::park();
                    continue;
                }
                seen = now;
                wake.unpark();
            }
        });
        next = t.thread().clone();
        ring.push(t);
    }
    let first = next;
    let start = Instant::now() + PERIOD;
    let mut late = Vec::with_capacity(cycles as usize);
    let mut overruns = 0;
    for k in 0..cycles {
        let deadline = start + PERIOD * k as u32;
        let now = Instant::now();
        if now > deadline {
            overruns += 1;
        } else {
            if deadline - now > SPIN {
                std::thread::sleep(deadline - now - SPIN);
            }
            while Instant::now() < deadline {
                std::hint::spin_loop();
            }
        }
        late.push(
            Instant::now()
                .saturating_duration_since(deadline)
                .as_secs_f64(),
        );
        // Hand the token round and wait for it to come back.
        lap.fetch_add(1, Ordering::AcqRel);
        first.unpark();
        std::thread::park_timeout(PERIOD);
    }
    stop.store(true, Ordering::Release);
    lap.fetch_add(1, Ordering::AcqRel);
    for t in &ring {
        t.thread().unpark();
    }
    for t in ring {
        let _ = t.join();
    }
    late.sort_by(f64::total_cmp);
    let at = |p: f64| late[((late.len() - 1) as f64 * p).round() as usize];
    (overruns, at(0.5), at(0.99))
}

fn main() {
    if std::env::args().any(|a| a == "--list") {
        return; // `cargo test --benches` asks; there is nothing to list
    }
    let seconds: f64 = std::env::var("XPDCS_REALTIME_S")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(60.0);
    let cycles = (seconds * 800.0).round() as u64;
    let here = Path::new(env!("CARGO_MANIFEST_DIR")).join("target/release/xpdcs");
    let mut builds = vec![here];
    if let Ok(others) = std::env::var("XPDCS_BIN") {
        builds.extend(others.split(':').map(std::path::PathBuf::from));
    }
    println!("realtime pacing, star, NLCT, 800 Hz, {seconds} s per mode ({cycles} cycles)");
    println!(
        "{:28} {:>10} {:>10} {:>12} {:>12}",
        "", "overruns", "of cycles", "jitter p50", "jitter p99"
    );
    let row = |name: &str, overruns: u64, p50: f64, p99: f64| {
        println!(
            "{name:28} {overruns:>10} {:>9.2}% {:>9.1} us {:>9.1} us",
            100.0 * overruns as f64 / cycles as f64,
            p50 * 1e6,
            p99 * 1e6
        );
    };
    let (o, p50, p99) = floor(cycles);
    row("floor (4 threads, futexes)", o, p50, p99);
    // The same under SCHED_FIFO: the ring's threads inherit it from this one.
    let this_thread = || Process::from_pid(ProcessId::new(0));
    match this_thread().set_scheduler(Scheduler::Fifo) {
        Ok(former) => {
            let (o, p50, p99) = floor(cycles);
            row("floor, SCHED_FIFO", o, p50, p99);
            let _ = this_thread().set_scheduler(former);
        }
        Err(e) => println!("floor, SCHED_FIFO: not permitted ({e:?})"),
    }
    for exe in &builds {
        if !exe.exists() {
            println!("(no {}: cargo build --release, then again)", exe.display());
            continue;
        }
        println!("{}", exe.display());
        modes(exe, seconds, &row);
    }
}

fn modes(exe: &Path, seconds: f64, row: &dyn Fn(&str, u64, f64, f64)) {
    for mode in ["inline", "thread", "process"] {
        let out = std::process::Command::new(exe)
            .args([
                "run",
                "topologies/star.toml",
                "--law",
                "nlct",
                "--pacing",
                "realtime",
            ])
            .args([
                "--duration",
                &seconds.to_string(),
                "--isolation",
                mode,
                "--json",
            ])
            .current_dir(env!("CARGO_MANIFEST_DIR"))
            .output()
            .expect("the xpdcs binary runs");
        let Ok(s) = serde_json::from_slice::<serde_json::Value>(&out.stdout) else {
            println!("{mode}: {}", String::from_utf8_lossy(&out.stderr));
            continue;
        };
        let number = |k: &str| s[k].as_f64().unwrap_or(f64::NAN);
        if mode == "inline" {
            println!(
                "  ({})",
                s["scheduling"]
                    .as_str()
                    .unwrap_or("scheduling not reported")
            );
        }
        row(
            &format!("  {mode}"),
            s["overruns"].as_u64().unwrap_or(0),
            number("jitter_p50_s"),
            number("jitter_p99_s"),
        );
    }
}
