//! What realtime pacing asks of the OS: `SCHED_FIFO` for the run's threads (the calling
//! thread's policy is inherited by every thread and transputer process it starts), and every
//! page of the process locked in memory. Where that is not permitted the run goes on as an
//! ordinary process, and its summary says so. Measured: EXPERIMENTS.md, "Realtime pacing".

use iceoryx2_bb_posix::memory_lock::{LockMode, MemoryLock};
use iceoryx2_bb_posix::process::{Process, ProcessId};
use iceoryx2_bb_posix::scheduler::Scheduler;

/// The calling thread, to the scheduler: on Linux `sched_setscheduler` with the process's
/// id sets only its main thread, and the run may be on another one.
fn calling_thread() -> Process {
    Process::from_pid(ProcessId::new(0))
}

/// The scheduling a realtime run got; restores the caller's when dropped.
pub(crate) struct RealtimeScheduling {
    /// The calling thread's policy before, when `SCHED_FIFO` was granted.
    former: Option<Scheduler>,
    locked: bool,
    /// What the run got, for its summary: "SCHED_FIFO, memory locked", or what was refused.
    pub description: String,
}

impl RealtimeScheduling {
    /// Ask for `SCHED_FIFO` and locked memory, for the calling thread and everything it
    /// starts from now on.
    pub fn acquire() -> Self {
        let former = calling_thread().set_scheduler(Scheduler::Fifo);
        // MCL_CURRENT then MCL_FUTURE: the second keeps what the first locked.
        let locked = MemoryLock::lock_all(LockMode::LockAllPagesCurrentlyMapped)
            .and_then(|()| MemoryLock::lock_all(LockMode::LockAllPagesThatBecomeMapped));
        let scheduling = match &former {
            Ok(_) => "SCHED_FIFO".to_string(),
            Err(e) => format!(
                "SCHED_OTHER (SCHED_FIFO refused: {e:?}; run as root, or grant CAP_SYS_NICE or an rtprio limit)"
            ),
        };
        let memory = match &locked {
            Ok(()) => "memory locked".to_string(),
            Err(e) => {
                format!("memory not locked (mlockall refused: {e:?}; raise the memlock limit)")
            }
        };
        RealtimeScheduling {
            former: former.ok(),
            locked: locked.is_ok(),
            description: format!("{scheduling}, {memory}"),
        }
    }
}

impl Drop for RealtimeScheduling {
    fn drop(&mut self) {
        if let Some(former) = self.former.take() {
            let _ = calling_thread().set_scheduler(former);
        }
        if self.locked {
            MemoryLock::unlock_all();
        }
    }
}
