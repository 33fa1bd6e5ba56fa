//! The physical arm of the emulator: a rigid-body model stepped between control events, with
//! drive and sensor models per joint. Actuator actors read its sensors and drive its motors.
//!
//! Time is counted in substeps of `period / substeps`, so every instant is an exact integer
//! and a run is reproducible bit for bit. A torque command takes effect at the substep
//! boundary nearest its arrival time (the runtime's timing model says when that is) and is
//! held until the next command (zero-order hold).
//!
//! ```
//! use xpdcs_plant::{Plant, PlantSettings};
//! # let urdf = concat!(env!("CARGO_MANIFEST_DIR"), "/../../configs/robots/gmf_a500.urdf");
//! let robot = xpdcs_dynamics::Robot::from_urdf_file(urdf).unwrap();
//! let mut plant = Plant::new(&robot, &PlantSettings::ideal(robot.dof()), 800.0).unwrap();
//! plant.command(0, 5.0, 0.0); // 5 N m on the shoulder from t = 0
//! plant.advance_period();
//! assert!(plant.true_velocity()[0] > 0.0);
//! ```

mod arm;
mod drive;

pub use arm::{AnalyticArm, Arm, ArmModel, RapierArm};
pub use drive::{Drive, DriveParams, Sensor, SensorParams};

use xpdcs_dynamics::Robot;
use xpdcs_dynamics::nalgebra::Vector3;

/// Substeps per control period unless configured: at 800 Hz, 4 substeps keep rapier's
/// tracking error within 2e-4 rad of the RK4 oracle's under NLCT, and resolve the stiffest
/// shipped gear (the Fanuc preset) with margin.
pub const DEFAULT_SUBSTEPS: usize = 4;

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
pub struct PlantError(pub String);

impl std::fmt::Display for PlantError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for PlantError {}

#[derive(Debug, Clone, Copy, PartialEq)]
struct Pending {
    substep: u64,
    joint: usize,
    torque: f64,
}

/// The arm with its drives and sensors, and the plant's clock.
#[derive(Debug)]
pub struct Plant {
    robot: Robot,
    arm: Arm,
    h: f64,
    period: f64,
    substeps_per_period: u64,
    substep: u64,
    drives: Vec<Drive>,
    sensors: Vec<Sensor>,
    commanded: Vec<f64>,
    link_torque: Vec<f64>,
    pending: Vec<Pending>,
    q: Vec<f64>,
    qd: Vec<f64>,
    /// Past true states for delayed sensors: ring of `history_len` substeps, n values each.
    history_q: Vec<f64>,
    history_qd: Vec<f64>,
    history_len: usize,
    delay_substeps: Vec<usize>,
    payload: Option<Payload>,
}

impl Plant {
    pub fn new(robot: &Robot, settings: &PlantSettings, rate_hz: f64) -> Result<Plant, PlantError> {
        let n = robot.dof();
        if settings.drives.len() != n || settings.sensors.len() != n {
            return Err(PlantError(format!(
                "{} drives and {} sensors for {n} joints",
                settings.drives.len(),
                settings.sensors.len()
            )));
        }
        if settings.substeps == 0 || rate_hz.is_nan() || rate_hz <= 0.0 {
            return Err(PlantError("substeps and the rate must be positive".into()));
        }
        let period = 1.0 / rate_hz;
        let h = period / settings.substeps as f64;
        for (joint, d) in robot.joints.iter().zip(&settings.drives) {
            d.check(h)
                .map_err(|e| PlantError(format!("drive of joint '{}': {e}", joint.name)))?;
        }
        let delay_substeps: Vec<usize> = settings
            .sensors
            .iter()
            .map(|s| (s.delay_s / h).round().max(0.0) as usize)
            .collect();
        let history_len = delay_substeps.iter().copied().max().unwrap_or(0) + 1;
        let mut plant = Plant {
            arm: Arm::new(settings.model, robot, settings.gravity, h),
            robot: robot.clone(),
            h,
            period,
            substeps_per_period: settings.substeps as u64,
            substep: 0,
            drives: settings
                .drives
                .iter()
                .map(|p| Drive::new(*p, 0.0, 0.0))
                .collect(),
            sensors: settings.sensors.iter().map(|p| Sensor::new(*p)).collect(),
            commanded: vec![0.0; n],
            link_torque: vec![0.0; n],
            pending: Vec::with_capacity(8 * n),
            q: vec![0.0; n],
            qd: vec![0.0; n],
            history_q: vec![0.0; history_len * n],
            history_qd: vec![0.0; history_len * n],
            history_len,
            delay_substeps,
            payload: settings.payload,
        };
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
        for slot in 0..self.history_len {
            self.record(slot);
        }
    }

    fn record(&mut self, slot: usize) {
        let n = self.q.len();
        self.history_q[slot * n..(slot + 1) * n].copy_from_slice(&self.q);
        self.history_qd[slot * n..(slot + 1) * n].copy_from_slice(&self.qd);
    }

    /// The plant's clock, s.
    pub fn time(&self) -> f64 {
        self.substep as f64 * self.h
    }

    pub fn substep_duration(&self) -> f64 {
        self.h
    }

    /// Command `torque` on `joint` from virtual time `at` on: from the first substep boundary
    /// at or after `at`, so a command never acts before it arrives (a time already past
    /// applies at the next substep).
    pub fn command(&mut self, joint: usize, torque: f64, at: f64) {
        // The tolerance keeps a time that is a boundary up to rounding on that boundary.
        let boundary = (at / self.h - 1e-9).ceil().max(0.0) as u64;
        let substep = boundary.max(self.substep);
        // Keep the queue ordered by substep, then by arrival: a stable insertion.
        let index = self.pending.partition_point(|p| p.substep <= substep);
        self.pending.insert(
            index,
            Pending {
                substep,
                joint,
                torque,
            },
        );
    }

    /// Advance to the next control instant.
    pub fn advance_period(&mut self) {
        let end = (self.substep / self.substeps_per_period + 1) * self.substeps_per_period;
        while self.substep < end {
            self.advance_substep();
        }
    }

    fn advance_substep(&mut self) {
        let due = self.pending.partition_point(|p| p.substep <= self.substep);
        for p in self.pending.drain(..due) {
            self.commanded[p.joint] = p.torque;
        }
        if let Some(payload) = self.payload
            && self.time() >= payload.attach_s
        {
            self.arm
                .attach_payload(payload.mass_kg, &payload.position, &self.robot);
            self.payload = None;
        }
        for (j, drive) in self.drives.iter_mut().enumerate() {
            self.link_torque[j] = drive.step(self.commanded[j], self.q[j], self.qd[j], self.h);
        }
        self.arm.step(&self.link_torque);
        self.arm.state(&mut self.q, &mut self.qd);
        self.substep += 1;
        let slot = (self.substep % self.history_len as u64) as usize;
        self.record(slot);
    }

    /// What joint `joint`'s actuator measures now: encoder position and estimated velocity,
    /// from the true state `delay` ago.
    pub fn sample(&mut self, joint: usize) -> (f64, f64) {
        let n = self.q.len();
        let age = self.delay_substeps[joint].min(self.substep as usize);
        let slot = ((self.substep - age as u64) % self.history_len as u64) as usize;
        let (q, qd) = (
            self.history_q[slot * n + joint],
            self.history_qd[slot * n + joint],
        );
        self.sensors[joint].measure(q, qd, self.period)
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

    /// The torque each drive put on its link over the last substep.
    pub fn applied_torque(&self) -> &[f64] {
        &self.link_torque
    }
}
