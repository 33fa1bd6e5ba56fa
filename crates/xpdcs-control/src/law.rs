//! The control-law API: what a law of the emulated control transputer implements.
//!
//! A law is one control cycle (measured state and reference in, torques out) and the
//! operation count of that cycle, which sets its compute time on the emulated T800. The
//! emulator calls nothing else on the 800 Hz path. A law that adapts estimates may also show
//! them to the log and, if it can, run its adaptation on a transputer of its own (a split
//! controller); those methods have defaults that say "no estimates".
//!
//! ```
//! use xpdcs_control::{ControlInput, ControlLaw};
//!
//! /// tau = -k (q - q_d): a spring to the reference.
//! #[derive(Debug, Clone)]
//! struct Spring {
//!     k: f64,
//!     joints: usize,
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
//!         2 * self.joints as u64 // a subtraction and a product per joint
//!     }
//! }
//! ```

use std::fmt;

use crate::reference::Setpoint;

/// What a control law sees each cycle.
#[derive(Debug, Clone, Copy)]
pub struct ControlInput<'a> {
    /// Measured joint positions (rad, or m for a prismatic joint), in chain order.
    pub q: &'a [f64],
    /// Measured joint velocities.
    pub qd: &'a [f64],
    /// The reference at the sampling instant, one setpoint per joint.
    pub reference: &'a [Setpoint],
    /// Seconds since the law's previous evaluation: one period while the controller keeps
    /// up, more after a skipped cycle. Adaptive laws integrate their estimates over it.
    pub dt: f64,
}

/// A control law that runs on the emulated control transputer.
///
/// The emulator calls [`ControlLaw::update`] once a control cycle on the 800 Hz path, so it
/// must not allocate, lock or do I/O: keep scratch memory in the law, sized when it is
/// built. Laws are built once a run by the factory registered for their name (see
/// [`crate::Laws`]) and cloned for every transputer that runs them, so they must be `Clone`,
/// `Send` and `Sync` (a sweep shares built cells between its threads); a law's state is its
/// own, never shared between clones.
pub trait ControlLaw: fmt::Debug + Send + Sync + CloneLaw {
    /// Joints the law commands: the length of `q`, `qd`, `reference` and `tau`.
    fn dof(&self) -> usize;

    /// One control cycle: write every joint's torque (N m, or N for a prismatic joint) into
    /// `tau`. An adaptive law also advances its estimates by `input.dt`.
    fn update(&mut self, input: &ControlInput, tau: &mut [f64]);

    /// Floating-point operations of one [`ControlLaw::update`] (additions, multiplications,
    /// divisions and square roots; a sine or cosine as the law's author counts it). The
    /// emulator turns it into the cycle's compute time with the node's CPU model, and
    /// `check` into the cycle's budget. [`crate::ops::count`] checks it.
    fn ops(&self) -> u64;

    /// How many estimates [`ControlLaw::write_estimates`] writes (0: the law has none).
    fn estimate_count(&self) -> usize {
        0
    }

    /// Copy the law's current estimates into `out` (length [`ControlLaw::estimate_count`]),
    /// for the log's `/anlct/params` and for a split controller's estimate channel.
    fn write_estimates(&self, _out: &mut [f64]) {}

    /// What the estimates are and in which order, written once into the log.
    fn estimate_layout(&self) -> &str {
        "none"
    }

    /// The part of [`ControlLaw::ops`] that updates the estimates: what a split
    /// controller's adaptation node computes. 0 (the default) means the law cannot be split.
    fn adaptation_ops(&self) -> u64 {
        0
    }

    /// Stop adapting: from now on [`ControlLaw::update`] computes the torque from the
    /// current estimates only (a split controller's control node, whose estimates come
    /// from its adaptation node).
    fn freeze_adaptation(&mut self) {}

    /// Replace the estimates (the layout of [`ControlLaw::write_estimates`]).
    fn set_estimates(&mut self, _values: &[f64]) {}
}

/// Cloning a boxed law. Implemented for every `ControlLaw + Clone`: derive `Clone` on a law
/// and this comes with it.
pub trait CloneLaw {
    /// A copy of this law, boxed.
    fn clone_law(&self) -> Box<dyn ControlLaw>;
}

impl<L: ControlLaw + Clone + 'static> CloneLaw for L {
    fn clone_law(&self) -> Box<dyn ControlLaw> {
        Box::new(self.clone())
    }
}

impl Clone for Box<dyn ControlLaw> {
    fn clone(&self) -> Self {
        self.clone_law()
    }
}

/// A law ready to run, with the name it was registered under: what an experiment holds and
/// every transputer that runs the law clones.
#[derive(Debug, Clone)]
pub struct Controller {
    name: String,
    law: Box<dyn ControlLaw>,
}

impl Controller {
    /// `law` under `name` (the name configs and logs use).
    pub fn new(name: impl Into<String>, law: Box<dyn ControlLaw>) -> Self {
        Controller {
            name: name.into(),
            law,
        }
    }

    /// The law's registered name, e.g. `"nlct"`.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// The law itself.
    pub fn law(&self) -> &dyn ControlLaw {
        self.law.as_ref()
    }

    /// See [`ControlLaw::dof`].
    pub fn dof(&self) -> usize {
        self.law.dof()
    }

    /// See [`ControlLaw::update`].
    #[inline]
    pub fn update(&mut self, input: &ControlInput, tau: &mut [f64]) {
        self.law.update(input, tau);
    }

    /// See [`ControlLaw::ops`].
    pub fn ops(&self) -> u64 {
        self.law.ops()
    }

    /// See [`ControlLaw::adaptation_ops`].
    pub fn adaptation_ops(&self) -> u64 {
        self.law.adaptation_ops()
    }

    /// Whether a split controller can run this law's adaptation on a node of its own.
    pub fn splits(&self) -> bool {
        self.law.adaptation_ops() > 0
    }

    /// See [`ControlLaw::estimate_count`].
    pub fn estimate_count(&self) -> usize {
        self.law.estimate_count()
    }

    /// See [`ControlLaw::write_estimates`].
    pub fn write_estimates(&self, out: &mut [f64]) {
        self.law.write_estimates(out);
    }

    /// See [`ControlLaw::estimate_layout`].
    pub fn estimate_layout(&self) -> &str {
        self.law.estimate_layout()
    }

    /// See [`ControlLaw::freeze_adaptation`].
    pub fn freeze_adaptation(&mut self) {
        self.law.freeze_adaptation();
    }

    /// See [`ControlLaw::set_estimates`].
    pub fn set_estimates(&mut self, values: &[f64]) {
        self.law.set_estimates(values);
    }
}
