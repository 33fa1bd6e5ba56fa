//! The emulator's own processes: a child transputer dies with its launcher, a stopped one is
//! named at once, and what a killed run left behind is removed by the next.
//!
//! - **Liveness pipe.** A transputer process's stdin is a pipe whose only write end the
//!   launcher holds (Rust opens it close-on-exec, so no sibling inherits it). When the
//!   launcher dies, however it dies, the kernel closes that end, the child reads end of
//!   file, and it exits at once: no signal handling, no `unsafe`, no polling.
//! - **Stopped processes.** `/proc/<pid>/stat` says a process is stopped (`T`, SIGSTOP or
//!   SIGTSTP) or traced (`t`) the moment it is, long before any timeout.
//! - **Leftovers.** Every run's iceoryx2 prefix begins with its launcher's pid
//!   (`Isolation::unique`). A run removes the root directories and shared memory of every
//!   earlier prefix whose pid no longer exists.

use std::io::{Read, Write};

/// In a transputer process: exit as soon as the launcher is gone (stdin reaches its end).
pub fn exit_with_launcher() {
    let watcher = std::thread::Builder::new()
        .name("lifeline".into())
        .spawn(|| {
            let mut byte = [0u8; 1];
            // The launcher never writes: any return means its end was closed.
            let _ = std::io::stdin().read(&mut byte);
            // The launcher's end of stderr may be gone too: a failed write must not keep
            // this process alive by panicking the watcher.
            let _ = writeln!(
                std::io::stderr(),
                "xpdcs node: the launching run is gone; this transputer exits"
            );
            std::process::exit(1);
        });
    if let Err(e) = watcher {
        let _ = writeln!(
            std::io::stderr(),
            "xpdcs node: cannot watch the launcher ({e}); exiting with it is not assured"
        );
    }
}

/// Whether process `pid` is stopped or traced (Linux `/proc`; false where unknown).
pub fn stopped(pid: u32) -> bool {
    let Ok(stat) = std::fs::read_to_string(format!("/proc/{pid}/stat")) else {
        return false;
    };
    // "pid (comm) S ...": comm may hold spaces and parentheses, the state follows the last ')'.
    stat.rsplit_once(')')
        .and_then(|(_, rest)| rest.trim_start().chars().next())
        .is_some_and(|state| state == 'T' || state == 't')
}

/// Whether a process with this pid exists.
fn alive(pid: u32) -> bool {
    std::path::Path::new(&format!("/proc/{pid}")).exists()
}

/// The launcher pid of an iceoryx2 prefix made by `Isolation::unique` ("x<pid>_<run>_...").
fn prefix_pid(name: &str) -> Option<u32> {
    name.strip_prefix('x')?.split('_').next()?.parse().ok()
}

/// Remove the run roots under `runs` and the shared memory under `/dev/shm` of every run
/// whose launcher no longer exists (one killed with SIGKILL cleans up nothing).
pub fn remove_leftovers(runs: &std::path::Path) {
    let dead = |name: &str| prefix_pid(name).is_some_and(|pid| !alive(pid));
    if let Ok(entries) = std::fs::read_dir(runs) {
        for entry in entries.flatten() {
            if dead(&entry.file_name().to_string_lossy()) {
                let _ = std::fs::remove_dir_all(entry.path());
            }
        }
    }
    if let Ok(entries) = std::fs::read_dir("/dev/shm") {
        for entry in entries.flatten() {
            if dead(&entry.file_name().to_string_lossy()) {
                let _ = std::fs::remove_file(entry.path());
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn prefixes_name_their_launcher() {
        assert_eq!(prefix_pid("x1234_0_5678_"), Some(1234));
        assert_eq!(prefix_pid("x1234_0_5678_iox2_abc"), Some(1234));
        assert_eq!(prefix_pid("iox2_other"), None);
        assert_eq!(prefix_pid("xenon"), None);
    }

    #[test]
    fn this_process_runs_and_exists() {
        let me = std::process::id();
        assert!(alive(me));
        assert!(!stopped(me));
        assert!(!stopped(u32::MAX));
    }
}
