//! The physical arm of the emulator: a rigid-body model integrated from event to event in
//! virtual time, with drive and sensor models per joint. Actuator actors read its sensors and
//! drive its motors.
//!
//! Time is integer nanoseconds ([`xpdcs_time`]), so every instant is exact and a run is
//! reproducible bit for bit. A torque command takes effect exactly at its instant and is
//! held until the next one (zero-order hold). [`Plant::advance_to`] splits the integration
//! step there; [`Plant::advance_through`], given the commands of a span ahead, folds them
//! into rapier's steps instead, one evaluation a step however many land in it. Between
//! events the arm is integrated in equal steps no longer than `period / substeps`, so the
//! substeps set the integration accuracy and nothing else. A delayed sensor reads the state
//! latched exactly `delay_s` before its sample.
//!
//! ```
//! use xpdcs_plant::{Plant, PlantSettings};
//! # let urdf = concat!(env!("CARGO_MANIFEST_DIR"), "/../../configs/robots/gmf_a500.urdf");
//! let robot = xpdcs_dynamics::Robot::from_urdf_file(urdf).unwrap();
//! let mut plant = Plant::new(&robot, &PlantSettings::ideal(robot.dof()), 800.0).unwrap();
//! plant.command(0, 5.0); // 5 N m on the shoulder from now (t = 0)
//! plant.advance_to(93_000);
//! plant.command(1, -2.0); // -2 N m on the elbow from 93 us
//! plant.advance_period();
//! assert!(plant.true_velocity()[0] > 0.0 && plant.true_velocity()[1] < 0.0);
//! ```

mod arm;
mod drive;

pub use arm::{AnalyticArm, Arm, ArmModel, RapierArm};
pub use drive::{Drive, DriveError, DriveParams, Sensor, SensorParams};

use std::collections::VecDeque;

use xpdcs_dynamics::Robot;
use xpdcs_dynamics::nalgebra::Vector3;
use xpdcs_time::{Clock, Ns, ns, seconds};

/// Substeps per control period unless configured: the longest integration step is
/// `period / substeps`. At 800 Hz one step per period on rapier's dynamics keeps every
/// settled error of figures 4 and 5 within 0.006 % of the RK4 oracle's at 64 (EXPERIMENTS.md,
/// "Plant accuracy and cost"). A stiffer gear may need more: a plant refuses a step its
/// drives cannot resolve, and says how many substeps would do.
pub const DEFAULT_SUBSTEPS: usize = 1;

/// A mass picked up by the tool during the run (the paper's gripper that "instantly
/// compromises" NLCT's model).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Payload {
    pub mass_kg: f64,
    /// Where it sits, in the frame of the last moving link.
    pub position: Vector3<f64>,
    /// When it is attached, s.
    pub attach_s: f64,
}

/// How to build a plant.
#[derive(Debug, Clone, PartialEq)]
pub struct PlantSettings {
    pub model: ArmModel,
    pub substeps: usize,
    pub gravity: bool,
    /// One per joint, chain order.
    pub drives: Vec<DriveParams>,
    pub sensors: Vec<SensorParams>,
    pub payload: Option<Payload>,
}

impl PlantSettings {
    /// Rapier, ideal drives and sensors, gravity on.
    pub fn ideal(dof: usize) -> Self {
        PlantSettings {
            model: ArmModel::Rapier,
            substeps: DEFAULT_SUBSTEPS,
            gravity: true,
            drives: vec![DriveParams::IDEAL; dof],
            sensors: vec![SensorParams::IDEAL; dof],
            payload: None,
        }
    }
}

/// A plant that cannot be built as configured.
#[derive(Debug, Clone, PartialEq)]
pub enum PlantError {
    /// The settings do not give one drive and one sensor per joint.
    Counts {
        /// Drives given.
        drives: usize,
        /// Sensors given.
        sensors: usize,
        /// The robot's joints.
        joints: usize,
    },
    /// The substeps or the rate are not positive.
    Rate,
    /// A joint's drive cannot be integrated.
    Drive {
        /// The joint's name.
        joint: String,
        /// Why.
        error: DriveError,
    },
}

impl std::fmt::Display for PlantError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            PlantError::Counts {
                drives,
                sensors,
                joints,
            } => write!(
                f,
                "{drives} drives and {sensors} sensors for {joints} joints"
            ),
            PlantError::Rate => f.write_str("substeps and the rate must be positive"),
            PlantError::Drive { joint, error } => write!(f, "drive of joint '{joint}': {error}"),
        }
    }
}

impl std::error::Error for PlantError {}

/// What a drive is told to do.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Action {
    /// Hold this torque, N m (N on a prismatic joint).
    Torque(f64),
    /// Brake dynamically ([`Plant::brake`]).
    Brake {
        /// The damping, N m s / rad.
        damping: f64,
        /// The largest braking torque, N m.
        limit: f64,
    },
}

/// A drive's command at its instant, for [`Plant::advance_through`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TimedCommand {
    /// When it takes effect, ns.
    pub at: Ns,
    /// Which joint's drive.
    pub joint: usize,
    /// What it does.
    pub action: Action,
}

/// A delayed sensor's latched states: (tick, q, qd), oldest first.
#[derive(Debug, Clone)]
struct Latch {
    delay: Ns,
    /// The next tick whose state is still to be latched, at t_k - delay.
    next_tick: u64,
    states: VecDeque<(u64, f64, f64)>,
}

/// The arm with its drives and sensors, and the plant's clock.
#[derive(Debug)]
pub struct Plant {
    robot: Robot,
    arm: Arm,
    clock: Clock,
    /// The longest integration step, ns (a fraction: the period need not divide).
    max_step_ns: f64,
    now: Ns,
    drives: Vec<Drive>,
    sensors: Vec<Sensor>,
    commanded: Vec<f64>,
    /// Per joint, while its drive brakes dynamically: (damping, torque limit).
    braking: Vec<Option<(f64, f64)>>,
    link_torque: Vec<f64>,
    q: Vec<f64>,
    qd: Vec<f64>,
    latches: Vec<Option<Latch>>,
    payload: Option<Payload>,
    steps: u64,
    /// Commands inside a step enter the arm's one evaluation (rapier's dynamics with
    /// drives that hold no state); otherwise each splits the step.
    folds: bool,
    /// Scratch of a folded step: the link torques of each segment, and its start (s).
    segment_torques: Vec<f64>,
    segment_starts: Vec<f64>,
}

impl Plant {
    pub fn new(robot: &Robot, settings: &PlantSettings, rate_hz: f64) -> Result<Plant, PlantError> {
        let n = robot.dof();
        if settings.drives.len() != n || settings.sensors.len() != n {
            return Err(PlantError::Counts {
                drives: settings.drives.len(),
                sensors: settings.sensors.len(),
                joints: n,
            });
        }
        if settings.substeps == 0 || !rate_hz.is_finite() || rate_hz <= 0.0 {
            return Err(PlantError::Rate);
        }
        let clock = Clock::new(rate_hz);
        let period = 1.0 / rate_hz;
        let h = period / settings.substeps as f64;
        for (joint, d) in robot.joints.iter().zip(&settings.drives) {
            d.check(h).map_err(|error| PlantError::Drive {
                joint: joint.name.clone(),
                error,
            })?;
        }
        let latches = settings
            .sensors
            .iter()
            .map(|s| {
                let delay = ns(s.delay_s);
                (delay > 0).then(|| Latch {
                    delay,
                    next_tick: 0,
                    // Latched states wait at most delay / period + 1 ticks.
                    states: VecDeque::with_capacity((s.delay_s / period).ceil() as usize + 2),
                })
            })
            .collect();
        let mut plant = Plant {
            arm: Arm::new(settings.model, robot, settings.gravity, h),
            robot: robot.clone(),
            clock,
            max_step_ns: clock.period_ns() / settings.substeps as f64,
            now: 0,
            drives: settings
                .drives
                .iter()
                .map(|p| Drive::new(*p, 0.0, 0.0))
                .collect(),
            sensors: settings.sensors.iter().map(|p| Sensor::new(*p)).collect(),
            commanded: vec![0.0; n],
            braking: vec![None; n],
            link_torque: vec![0.0; n],
            q: vec![0.0; n],
            qd: vec![0.0; n],
            latches,
            payload: settings.payload,
            steps: 0,
            folds: false,
            segment_torques: Vec::with_capacity(8 * n),
            segment_starts: Vec::with_capacity(8),
        };
        plant.folds = plant.arm.folds() && settings.drives.iter().all(|d| !d.is_two_mass());
        plant.set_state(&vec![0.0; n], &vec![0.0; n]);
        Ok(plant)
    }

    pub fn dof(&self) -> usize {
        self.q.len()
    }

    pub fn robot(&self) -> &Robot {
        &self.robot
    }

    /// Put the arm (and the rotors of its drives) at rest or in motion at (q, qd).
    pub fn set_state(&mut self, q: &[f64], qd: &[f64]) {
        self.arm.set_state(q, qd);
        self.arm.state(&mut self.q, &mut self.qd);
        for (i, d) in self.drives.iter_mut().enumerate() {
            *d = Drive::new(d.params, q[i], qd[i]);
        }
    }

    /// The plant's clock, s.
    pub fn time(&self) -> f64 {
        seconds(self.now)
    }

    /// The plant's clock, ns.
    pub fn time_ns(&self) -> Ns {
        self.now
    }

    /// Integration steps taken so far.
    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// Command `torque` on `joint` from now on (ending any braking).
    pub fn command(&mut self, joint: usize, torque: f64) {
        self.braking[joint] = None;
        self.commanded[joint] = torque;
    }

    /// Brake `joint` dynamically from now on: its motor commands -damping x qd, within
    /// +/- `limit`, at every integration step, until the next command. The damping is
    /// capped at 0.5 M_jj / h (the joint's inertia now, the longest step), so that the
    /// explicit torque can never overshoot rest and chatter. (Braking is rare: the mass
    /// matrix it needs is computed here, with a workspace of its own.)
    pub fn brake(&mut self, joint: usize, damping: f64, limit: f64) {
        let n = self.dof();
        let mut ws = self.robot.workspace();
        let mut m = xpdcs_dynamics::nalgebra::DMatrix::zeros(n, n);
        self.robot.mass_matrix(&mut ws, &self.q, &mut m);
        let h = self.max_step_ns * 1e-9;
        let stable = 0.5 * m[(joint, joint)] / h;
        self.braking[joint] = Some((damping.min(stable), limit));
    }

    /// Apply `command` now.
    pub fn apply(&mut self, command: &TimedCommand) {
        match command.action {
            Action::Torque(torque) => self.command(command.joint, torque),
            Action::Brake { damping, limit } => self.brake(command.joint, damping, limit),
        }
    }

    /// Integrate to `end` (ns), each of `commands` (in time order, at instants from now to
    /// `end`) taking effect exactly at its instant: the same motion as [`Plant::advance_to`]
    /// to each command's instant and [`Plant::apply`] there. On rapier's dynamics with
    /// stateless drives the commands inside a step do not split it: the step costs one
    /// evaluation however many land in it ([`RapierArm::step_folded`]). A command at `end`
    /// takes effect after it.
    pub fn advance_through(&mut self, end: Ns, commands: &[TimedCommand]) {
        if !self.folds {
            for command in commands {
                self.advance_to(command.at);
                self.apply(command);
            }
            self.advance_to(end);
            return;
        }
        let mut next = 0;
        self.due();
        while self.now < end {
            while let Some(c) = commands.get(next).filter(|c| c.at <= self.now) {
                self.apply(c);
                next += 1;
            }
            let until = self.next_break(end);
            let inside = commands[next..].iter().take_while(|c| c.at < until).count();
            self.integrate_folded(until, &commands[next..next + inside]);
            next += inside;
            self.due();
        }
        for command in &commands[next..] {
            self.apply(command);
        }
    }

    /// From now to `end` in equal steps no longer than the maximum step, `changes` (inside
    /// the span, in order) folded into the steps they land in.
    fn integrate_folded(&mut self, end: Ns, changes: &[TimedCommand]) {
        let n = self.dof();
        let span = (end - self.now) as f64;
        let steps = ((span / self.max_step_ns) - 1e-9).ceil().max(1.0) as u64;
        let h_ns = span / steps as f64;
        let h = h_ns * 1e-9;
        let start = seconds(self.now);
        let mut next = 0;
        for i in 0..steps {
            self.attach_payload_due(start + i as f64 * h);
            // Offsets in ns from the span's start, as f64: a step's ends are fractions.
            let (s0, s1) = (i as f64 * h_ns, (i + 1) as f64 * h_ns);
            let from = self.now;
            let offset = |c: &TimedCommand| (c.at - from) as f64;
            while let Some(c) = changes.get(next).filter(|c| offset(c) <= s0) {
                self.apply(c);
                next += 1;
            }
            self.segment_torques.clear();
            self.segment_starts.clear();
            self.segment_starts.push(0.0);
            self.push_segment_torques(h);
            while let Some(&c) = changes.get(next).filter(|c| offset(c) < s1) {
                self.apply(&c);
                next += 1;
                let at = (offset(&c) - s0) * 1e-9;
                // Commands of one instant make one segment.
                if self.segment_starts.last() == Some(&at) {
                    self.segment_torques
                        .truncate(self.segment_torques.len() - n);
                } else {
                    self.segment_starts.push(at);
                }
                self.push_segment_torques(h);
            }
            let (torques, starts) = (&self.segment_torques, &self.segment_starts);
            self.arm.step_folded(torques, starts, h);
            let last = &self.segment_torques[self.segment_torques.len() - n..];
            self.link_torque.copy_from_slice(last);
            self.arm.state(&mut self.q, &mut self.qd);
        }
        self.steps += steps;
        self.now = end;
    }

    /// Attach the payload if it is due at `t` (s), the start of a step.
    fn attach_payload_due(&mut self, t: f64) {
        if let Some(payload) = self.payload
            && t >= payload.attach_s
        {
            self.arm
                .attach_payload(payload.mass_kg, &payload.position, &self.robot);
            self.payload = None;
        }
    }

    /// The link torques the drives put on now, at the step's starting state, appended to
    /// the segments' (a stateless drive's torque does not depend on the step).
    fn push_segment_torques(&mut self, h: f64) {
        for (j, drive) in self.drives.iter_mut().enumerate() {
            if let Some((damping, limit)) = self.braking[j] {
                self.commanded[j] = (-damping * self.qd[j]).clamp(-limit, limit);
            }
            let torque = drive.step(self.commanded[j], self.q[j], self.qd[j], h);
            self.segment_torques.push(torque);
        }
    }

    /// When joint `joint`'s sensor latches the state of tick `k`: `delay` before it.
    fn latch_at(&self, latch: &Latch) -> Ns {
        self.clock
            .tick_ns(latch.next_tick)
            .saturating_sub(latch.delay)
    }

    /// The next instant something happens before `end`: a sensor's latch. (Commands come
    /// at their instants from the caller, which advances the plant to each.)
    fn next_break(&self, end: Ns) -> Ns {
        let mut at = end;
        for latch in self.latches.iter().flatten() {
            at = at.min(self.latch_at(latch));
        }
        at
    }

    /// Take the latches that are due now.
    fn due(&mut self) {
        for j in 0..self.latches.len() {
            while let Some(latch) = &self.latches[j]
                && self.latch_at(latch) <= self.now
            {
                let (q, qd) = (self.q[j], self.qd[j]);
                let latch = self.latches[j].as_mut().expect("checked above");
                latch.states.push_back((latch.next_tick, q, qd));
                latch.next_tick += 1;
            }
        }
    }

    /// Integrate to the instant `end` (ns), stopping at every sensor latch on the way.
    pub fn advance_to(&mut self, end: Ns) {
        self.due();
        while self.now < end {
            let next = self.next_break(end);
            self.integrate(next);
            self.due();
        }
    }

    /// Advance to the next sampling instant.
    pub fn advance_period(&mut self) {
        let next = self.clock.tick_ns(self.clock.tick_of(self.now) + 1);
        self.advance_to(next);
    }

    /// From now to `end` in equal steps no longer than the maximum step.
    fn integrate(&mut self, end: Ns) {
        let span = (end - self.now) as f64;
        // The tolerance keeps a span of exactly k steps at k.
        let steps = ((span / self.max_step_ns) - 1e-9).ceil().max(1.0) as u64;
        let h = span / steps as f64 * 1e-9;
        let start = seconds(self.now);
        for i in 0..steps {
            self.attach_payload_due(start + i as f64 * h);
            for (j, drive) in self.drives.iter_mut().enumerate() {
                if let Some((damping, limit)) = self.braking[j] {
                    self.commanded[j] = (-damping * self.qd[j]).clamp(-limit, limit);
                }
                self.link_torque[j] = drive.step(self.commanded[j], self.q[j], self.qd[j], h);
            }
            self.arm.step(&self.link_torque, h);
            self.arm.state(&mut self.q, &mut self.qd);
        }
        self.steps += steps;
        self.now = end;
    }

    /// What joint `joint`'s actuator measures now: encoder position and estimated velocity,
    /// of the true state now, or of the state latched `delay` before this sampling instant.
    pub fn sample(&mut self, joint: usize) -> (f64, f64) {
        self.due();
        let (q, qd) = match &mut self.latches[joint] {
            None => (self.q[joint], self.qd[joint]),
            Some(latch) => {
                let tick = self.clock.tick_of(self.now);
                while latch.states.len() > 1 && latch.states[0].0 < tick {
                    latch.states.pop_front();
                }
                let &(_, q, qd) = latch.states.front().expect("a latch precedes its sample");
                (q, qd)
            }
        };
        self.sensors[joint].measure(q, qd, 1.0 / self.clock.rate_hz)
    }

    pub fn true_position(&self) -> &[f64] {
        &self.q
    }

    pub fn true_velocity(&self) -> &[f64] {
        &self.qd
    }

    /// The torque command each drive currently holds.
    pub fn commanded_torque(&self) -> &[f64] {
        &self.commanded
    }

    /// The torque each drive put on its link over the last step.
    pub fn applied_torque(&self) -> &[f64] {
        &self.link_torque
    }
}
