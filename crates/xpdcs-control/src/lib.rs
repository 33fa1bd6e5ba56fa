//! The control laws of Whitcomb and Koditschek (1990), section 5.2, their reference
//! trajectories and tracking-error norms. Pure: no I/O except reading a config file, no
//! threads, and no allocation per control cycle.
//!
//! - [`laws::Controller`]: PD (eq. 2), NLCT (eq. 3) and ANLCT (eq. 6-8), the latter in the
//!   paper's planar form ([`planar`]) or, for any URDF arm, in the regressor form;
//! - [`reference`]: the paper's eq. 9-10 and 14-15, sums of sines, quintic moves;
//! - [`norms`]: eq. 11 exactly as printed and the RMS, named apart;
//! - [`config`]: the `[controller]` and `[reference]` TOML sections, with located errors.

pub mod config;
pub mod laws;
pub mod norms;
pub mod planar;
pub mod reference;

pub use laws::{Adaptation, ControlInput, Controller, Gains, InitialEstimate, LawKind};
pub use norms::ErrorNorms;
pub use reference::{PAPER_FIG5_ALPHA, Reference, Setpoint};
