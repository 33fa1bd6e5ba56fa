//! How a run is carried out: isolation, pacing, duration, log, progress.

/// How actors are mapped onto the host.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum IsolationMode {
    /// Every actor on one thread, stepped by one global event queue (the reference).
    Inline,
    /// A thread per transputer, synchronised conservatively by the engine.
    Thread,
    /// An OS process per transputer (`xpdcs node`), iceoryx2 ipc services between them.
    Process,
}

impl IsolationMode {
    pub fn as_str(self) -> &'static str {
        match self {
            IsolationMode::Inline => "inline",
            IsolationMode::Thread => "thread",
            IsolationMode::Process => "process",
        }
    }
}

/// How virtual time relates to wall time.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Pacing {
    /// As fast as the host allows.
    Fast,
    /// Every sampling instant released at its absolute deadline in wall time.
    Realtime,
}

impl Pacing {
    pub fn as_str(self) -> &'static str {
        match self {
            Pacing::Fast => "fast",
            Pacing::Realtime => "realtime",
        }
    }
}

/// A run's completed cycles, readable from another thread while it runs.
pub type Progress = std::sync::Arc<std::sync::atomic::AtomicU64>;

/// How to start a transputer process.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Launcher {
    pub program: std::path::PathBuf,
    pub args: Vec<String>,
}

#[derive(Debug, Clone)]
pub struct RunOptions {
    pub isolation: IsolationMode,
    pub pacing: Pacing,
    /// Overrides the experiment's duration.
    pub duration_s: Option<f64>,
    /// Write an MCAP log of the run here.
    pub log: Option<std::path::PathBuf>,
    /// Which messages of the log's high-rate topics to keep (all by default).
    pub log_selection: xpdcs_log::selection::Selection,
    /// How the log's messages are encoded (protobuf by default).
    pub log_encoding: xpdcs_log::Encoding,
    /// Serve the log's channels to Foxglove viewers over WebSocket while the run goes on.
    pub live: Option<xpdcs_log::LiveAddress>,
    /// Process isolation: how to start one transputer (the program and the arguments that
    /// rebuild this run's experiment); `--node`, `--prefix` and `--root` are appended.
    pub launcher: Option<Launcher>,
    /// Cycles completed so far, stored every 64 cycles for a progress display.
    pub progress: Option<Progress>,
    /// Thread and process isolation: a transputer that does not answer a grant within this
    /// wall time has stopped responding, and the run ends naming it.
    pub stall: std::time::Duration,
}

/// The default of [`RunOptions::stall`]: a round takes microseconds, so two seconds of
/// silence is a stuck actor even on a loaded two-core host.
pub const DEFAULT_STALL: std::time::Duration = std::time::Duration::from_secs(2);

impl RunOptions {
    /// Inline, fast, the experiment's duration, no log.
    pub fn new(isolation: IsolationMode) -> Self {
        RunOptions {
            isolation,
            pacing: Pacing::Fast,
            duration_s: None,
            log: None,
            log_selection: Default::default(),
            log_encoding: Default::default(),
            live: None,
            launcher: None,
            progress: None,
            stall: DEFAULT_STALL,
        }
    }
}
