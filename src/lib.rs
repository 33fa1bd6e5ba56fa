//! xpdcs: an actor-network emulator of the Yale XP/DCS transputer robot controller (1990),
//! as a command line you can extend with your own control laws.
//!
//! A user's binary crate depends on `xpdcs`, registers its laws by name and gets the whole
//! command line (`run`, `check`, `sweep`, `report`, `model`, `export`, `recover`), its laws
//! usable wherever the built-in `pd`, `nlct` and `anlct` are: `controller.law` in a config,
//! `--law`, a sweep's `laws`, and every isolation mode (process isolation starts the user's
//! own binary for each transputer).
//!
//! ```no_run
//! use xpdcs::{ConfigError, ControlInput, ControlLaw, LawSetup};
//!
//! /// tau = -k (q - q_d), with k from `[controller.params]`.
//! #[derive(Debug, Clone)]
//! struct Spring {
//!     k: f64,
//!     joints: usize,
//! }
//!
//! impl Spring {
//!     fn from_config(setup: &LawSetup) -> Result<Self, ConfigError> {
//!         let k = setup.params().number("k", &xpdcs::Bound::new(0.0, 1e6, "N m/rad", "stiffness"))?;
//!         Ok(Spring { k, joints: setup.dof() })
//!     }
//! }
//!
//! impl ControlLaw for Spring {
//!     fn dof(&self) -> usize {
//!         self.joints
//!     }
//!
//!     fn update(&mut self, input: &ControlInput, tau: &mut [f64]) {
//!         for (i, t) in tau.iter_mut().enumerate() {
//!             *t = -self.k * (input.q[i] - input.reference[i].position);
//!         }
//!     }
//!
//!     fn ops(&self) -> u64 {
//!         2 * self.joints as u64
//!     }
//! }
//!
//! fn main() -> std::process::ExitCode {
//!     xpdcs::App::new().law("spring", Spring::from_config).run()
//! }
//! ```
//!
//! The repository's `examples/` holds a whole user crate built this way, with a tutorial.

#![warn(missing_docs)]

#[macro_use]
mod commands;
mod cli;

use std::path::Path;
use std::process::ExitCode;

pub use xpdcs_control::ops;
pub use xpdcs_control::{
    Anlct, Bound, ConfigError, ControlInput, ControlLaw, Gains, LawParams, LawSetup, Laws, Nlct,
    Pd, Setpoint, Tracking,
};
pub use xpdcs_dynamics::{Gravity, Robot, Workspace, cost, nalgebra};

/// Call `f` with the [`LawSetup`] that the experiment file `config` gives its law, checked
/// as a run checks it: for a law's own tests, to build the law itself and look inside.
pub fn with_law_setup<T>(config: &Path, f: impl FnOnce(&LawSetup) -> T) -> Result<T, ConfigError> {
    xpdcs_runtime::Experiment::with_law_setup(config, f)
}

/// The xpdcs command line with the built-in laws and the ones registered with [`App::law`].
#[derive(Debug, Clone, Default)]
pub struct App {
    laws: Laws,
}

impl App {
    /// The command line with the paper's laws: `pd`, `nlct` and `anlct`.
    pub fn new() -> Self {
        App {
            laws: Laws::builtin(),
        }
    }

    /// Register a law under `name`, built by `build` from the experiment's `[controller]`
    /// (see [`LawSetup`]) for every run, check, sweep cell and transputer that uses it.
    ///
    /// # Panics
    /// If `name` is taken or is not lowercase letters, digits and '-' starting with a
    /// letter: a mistake in the program, found at its first start.
    pub fn law<L, F>(mut self, name: &str, build: F) -> Self
    where
        L: ControlLaw + 'static,
        F: Fn(&LawSetup) -> Result<L, ConfigError> + Send + Sync + 'static,
    {
        if let Err(e) = self.laws.register(name, build) {
            panic!("xpdcs::App::law: {e}");
        }
        self
    }

    /// The registered laws.
    pub fn laws(&self) -> &Laws {
        &self.laws
    }

    /// Parse the process's arguments and run the command: exit 0 on success, 2 on invalid
    /// input, 1 on a run that failed.
    pub fn run(self) -> ExitCode {
        cli::main(&self.laws)
    }
}
