//! One transputer's CPU in virtual time: the T800's two priority levels.
//!
//! - A high-priority job (link handling, forwarding, driving a motor) runs as soon as no
//!   other high-priority job is running, and runs to completion: on a T800 a high-priority
//!   process is never descheduled by another.
//! - A low-priority job (sampling, computing a control law, starting an output) runs only
//!   when no high-priority job is ready; a high-priority arrival preempts it, and it resumes
//!   with what was left once the high-priority queue is empty.
//! - Each level is served first come, first served. (The T800 also time-slices its
//!   low-priority processes about every millisecond; every low-priority job here is far
//!   shorter than a slice, so that is not modeled.)
//!
//! Both the emulator and the static model of `check` drive this one state machine, so they
//! charge CPU time identically.

use std::collections::VecDeque;

use xpdcs_time::Ns;

#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Priority {
    High,
    Low,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Job<T> {
    tag: T,
    priority: Priority,
    remaining: Ns,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Running<T> {
    job: Job<T>,
    since: Ns,
}

/// A job that has just got the CPU: `tag`, and when it will end if nothing preempts it (a
/// high-priority job's end is certain).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Started<T> {
    pub tag: T,
    pub priority: Priority,
    pub end: Ns,
}

/// A CPU with jobs tagged `T` (what to do when each finishes).
#[derive(Debug, Clone)]
pub struct Cpu<T> {
    running: Option<Running<T>>,
    high: VecDeque<Job<T>>,
    low: VecDeque<Job<T>>,
    busy: Ns,
}

impl<T: Copy> Default for Cpu<T> {
    fn default() -> Self {
        Cpu {
            running: None,
            high: VecDeque::new(),
            low: VecDeque::new(),
            busy: 0,
        }
    }
}

impl<T: Copy> Cpu<T> {
    /// A CPU with room for `jobs` queued jobs before it allocates.
    pub fn with_capacity(jobs: usize) -> Self {
        Cpu {
            running: None,
            high: VecDeque::with_capacity(jobs),
            low: VecDeque::with_capacity(jobs),
            busy: 0,
        }
    }

    /// Queue a job of `duration` at `now`; returns the job that got the CPU because of it
    /// (this one, or nothing if it has to wait).
    pub fn submit(
        &mut self,
        now: Ns,
        priority: Priority,
        duration: Ns,
        tag: T,
    ) -> Option<Started<T>> {
        let job = Job {
            tag,
            priority,
            remaining: duration,
        };
        match self.running {
            None => Some(self.start(now, job)),
            Some(r) if priority == Priority::High && r.job.priority == Priority::Low => {
                // Preempt: the low-priority job keeps its place at the head of its queue.
                let done = now - r.since;
                self.busy += done;
                let mut rest = r.job;
                rest.remaining -= done;
                self.low.push_front(rest);
                Some(self.start(now, job))
            }
            Some(_) => {
                match priority {
                    Priority::High => self.high.push_back(job),
                    Priority::Low => self.low.push_back(job),
                }
                None
            }
        }
    }

    fn start(&mut self, now: Ns, job: Job<T>) -> Started<T> {
        self.running = Some(Running { job, since: now });
        Started {
            tag: job.tag,
            priority: job.priority,
            end: now + job.remaining,
        }
    }

    /// When the running job ends, if one runs.
    pub fn next_completion(&self) -> Option<Ns> {
        self.running.map(|r| r.since + r.job.remaining)
    }

    /// Finish the running job (at its [`Cpu::next_completion`]); returns its tag and the
    /// job that gets the CPU next, if any.
    pub fn complete(&mut self) -> Option<(T, Option<Started<T>>)> {
        let r = self.running.take()?;
        let now = r.since + r.job.remaining;
        self.busy += r.job.remaining;
        let next = self.high.pop_front().or_else(|| self.low.pop_front());
        Some((r.job.tag, next.map(|job| self.start(now, job))))
    }

    /// Whether nothing runs and nothing waits.
    pub fn idle(&self) -> bool {
        self.running.is_none()
    }

    /// CPU time spent on jobs so far (up to the last preemption or completion), ns.
    pub fn busy_ns(&self) -> Ns {
        self.busy
    }

    /// Busy time including the running job's progress up to `now`.
    pub fn busy_until(&self, now: Ns) -> Ns {
        self.busy
            + self
                .running
                .map_or(0, |r| now.saturating_sub(r.since).min(r.job.remaining))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn levels_are_first_come_first_served() {
        let mut cpu = Cpu::default();
        assert_eq!(cpu.submit(0, Priority::Low, 10, 'a').unwrap().end, 10);
        assert!(cpu.submit(2, Priority::Low, 5, 'b').is_none());
        assert_eq!(cpu.next_completion(), Some(10));
        let (done, next) = cpu.complete().unwrap();
        assert_eq!((done, next.unwrap().tag, next.unwrap().end), ('a', 'b', 15));
        assert_eq!(cpu.complete().unwrap(), ('b', None));
        assert_eq!(cpu.busy_ns(), 15);
    }

    #[test]
    fn high_priority_preempts_low_and_low_resumes() {
        let mut cpu = Cpu::default();
        cpu.submit(0, Priority::Low, 10, 'c');
        // At 4 a high-priority job arrives: it runs 4..7, the low one resumes 7..13.
        let s = cpu.submit(4, Priority::High, 3, 'f').unwrap();
        assert_eq!((s.tag, s.end), ('f', 7));
        let (done, next) = cpu.complete().unwrap();
        assert_eq!(done, 'f');
        assert_eq!(next.unwrap().end, 13);
        // A second high-priority job waits for the first: no preemption among them.
        let mut cpu = Cpu::default();
        cpu.submit(0, Priority::High, 5, 1);
        assert!(cpu.submit(1, Priority::High, 5, 2).is_none());
        assert!(cpu.submit(2, Priority::Low, 5, 3).is_none());
        let (_, next) = cpu.complete().unwrap();
        assert_eq!(next.unwrap().tag, 2, "high before low");
    }
}
