//! The control-law API, the control laws of Whitcomb and Koditschek (1990), section 5.2,
//! their reference trajectories and tracking-error norms. Pure: no I/O except reading a
//! config file, no threads, and no allocation per control cycle.
//!
//! - [`law`]: the [`ControlLaw`] trait a law implements, built-in or a user's;
//! - [`registry`]: [`Laws`], the registered laws by name, and the [`LawSetup`] a law is
//!   built from (with its own located `[controller.params]`);
//! - [`laws`]: PD (eq. 2), NLCT (eq. 3) and ANLCT (eq. 6-8), the latter in the paper's
//!   planar form ([`planar`]) or, for any URDF arm, in the regressor form;
//! - [`ops`]: counting a cycle's operations, to check a law's declared [`ControlLaw::ops`];
//! - [`mod@reference`]: the paper's eq. 9-10 and 14-15, sums of sines, quintic moves;
//! - [`norms`]: eq. 11 exactly as printed and the RMS, named apart;
//! - [`config`]: the `[controller]` and `[reference]` TOML sections, with located errors.

pub mod config;
// The law API is a promise to users: every item documented.
#[warn(missing_docs)]
pub mod law;
#[warn(missing_docs)]
pub mod laws;
pub mod norms;
#[warn(missing_docs)]
pub mod ops;
pub mod planar;
pub mod reference;
#[warn(missing_docs)]
pub mod registry;

pub use law::{CloneLaw, ControlInput, ControlLaw, Controller};
pub use laws::{ANLCT, Adaptation, Anlct, Gains, InitialEstimate, NLCT, Nlct, PD, Pd, Tracking};
pub use norms::ErrorNorms;
pub use reference::{PAPER_FIG5_ALPHA, Reference, Setpoint};
pub use registry::{AdaptationSetup, LawParams, LawSetup, Laws, RegisterError};
pub use xpdcs_toml::{Bound, ConfigError};
