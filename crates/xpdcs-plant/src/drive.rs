//! Drive and sensor models of one joint.
//!
//! A drive turns the commanded joint torque into the torque on the link. Direct drives
//! saturate, add torque ripple and lose torque to friction. A geared drive is a two-mass
//! system: the rotor (its inertia reflected through the gear, N^2 J_rotor) is driven by the
//! motor and loses torque to friction; the gear couples it to the link through a stiffness
//! and damping, with a dead zone of +/- backlash. All quantities are on the link side.

/// Parameters of one joint's drive, link-side units (N m, rad, kg m^2).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DriveParams {
    /// |tau| at the link is limited to this (motor limit x gear ratio). Infinite: none.
    pub torque_limit: f64,
    /// Gear ratio N (1 for direct drive); informs only the reflected inertia.
    pub gear_ratio: f64,
    /// Rotor inertia on the motor side, kg m^2. Reflected: N^2 times this.
    pub rotor_inertia: f64,
    /// Viscous friction, N m s/rad (on the rotor for geared drives, the link otherwise).
    pub viscous: f64,
    /// Coulomb friction, N m.
    pub coulomb: f64,
    /// Half-width of the gear's dead zone, rad at the link.
    pub backlash: f64,
    /// Gear stiffness, N m/rad at the link (geared drives).
    pub stiffness: f64,
    /// Gear damping, N m s/rad at the link (geared drives).
    pub damping: f64,
    /// Torque ripple as a fraction of the torque (variable-reluctance motors).
    pub ripple: f64,
    /// Ripple cycles per revolution of the joint.
    pub ripple_cycles: f64,
}

impl DriveParams {
    /// A perfect actuator: the link gets exactly the commanded torque.
    pub const IDEAL: DriveParams = DriveParams {
        torque_limit: f64::INFINITY,
        gear_ratio: 1.0,
        rotor_inertia: 0.0,
        viscous: 0.0,
        coulomb: 0.0,
        backlash: 0.0,
        stiffness: 0.0,
        damping: 0.0,
        ripple: 0.0,
        ripple_cycles: 0.0,
    };

    /// The paper's elbow ("link 0"): a Fanuc Model 1-0 brushless DC motor, 16 N m maximum,
    /// through a 47:1 spiroidal gear. The rotor inertia (5e-4 kg m^2, about 1.1 kg m^2
    /// reflected), friction, backlash (1 arcmin) and gear stiffness are assumptions for a
    /// drive of this class, not data from the paper.
    pub const FANUC_47: DriveParams = DriveParams {
        torque_limit: 16.0 * 47.0,
        gear_ratio: 47.0,
        rotor_inertia: 5.0e-4,
        viscous: 3.0,
        coulomb: 6.0,
        backlash: 2.9e-4,
        stiffness: 3.0e4,
        damping: 36.0,
        ripple: 0.0,
        ripple_cycles: 0.0,
    };

    /// The paper's shoulder ("link 1"): a 14" NSK direct-drive variable-reluctance motor
    /// with 250 N m static torque. Its torque ripple (5 % at 150 cycles per revolution) and
    /// bearing friction are assumptions.
    pub const NSK_DIRECT: DriveParams = DriveParams {
        torque_limit: 250.0,
        gear_ratio: 1.0,
        rotor_inertia: 0.0,
        viscous: 0.5,
        coulomb: 1.5,
        backlash: 0.0,
        stiffness: 0.0,
        damping: 0.0,
        ripple: 0.05,
        ripple_cycles: 150.0,
    };

    pub fn preset(name: &str) -> Option<DriveParams> {
        match name {
            "ideal" => Some(Self::IDEAL),
            "fanuc-47" => Some(Self::FANUC_47),
            "nsk-direct" => Some(Self::NSK_DIRECT),
            _ => None,
        }
    }

    pub const PRESETS: [&'static str; 3] = ["ideal", "fanuc-47", "nsk-direct"];

    /// Rotor inertia seen at the link.
    pub fn reflected_inertia(&self) -> f64 {
        self.gear_ratio * self.gear_ratio * self.rotor_inertia
    }

    /// A geared drive has a rotor state of its own.
    pub fn is_two_mass(&self) -> bool {
        self.reflected_inertia() > 0.0
    }

    /// Why these parameters cannot be integrated at substep `h`, if they cannot.
    pub fn check(&self, h: f64) -> Result<(), DriveError> {
        let finite_non_negative = [
            self.viscous,
            self.coulomb,
            self.backlash,
            self.stiffness,
            self.damping,
            self.ripple,
        ]
        .iter()
        .all(|v| v.is_finite() && *v >= 0.0);
        if !finite_non_negative
            || self.torque_limit.is_nan()
            || self.torque_limit <= 0.0
            || self.gear_ratio.is_nan()
            || self.gear_ratio < 1.0
            || self.rotor_inertia < 0.0
        {
            return Err(DriveError::OutOfRange);
        }
        if self.is_two_mass() {
            if self.stiffness <= 0.0 {
                return Err(DriveError::NoStiffness);
            }
            let omega = (self.stiffness / self.reflected_inertia()).sqrt();
            if omega * h > 0.5 {
                return Err(DriveError::TooStiff {
                    omega,
                    substep_s: h,
                    factor: (omega * h / 0.5).ceil(),
                });
            }
        }
        Ok(())
    }
}

/// Why a drive's parameters cannot be integrated.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum DriveError {
    /// A parameter is negative or not a number, the torque limit not positive, or the gear
    /// ratio below 1.
    OutOfRange,
    /// A geared drive with rotor inertia has no gear stiffness.
    NoStiffness,
    /// The gear's natural frequency `omega`, rad/s, is too fast for the substep: it needs
    /// `factor` times more substeps.
    TooStiff {
        /// The natural frequency, rad/s.
        omega: f64,
        /// The integration substep, s.
        substep_s: f64,
        /// How many times more substeps would resolve it.
        factor: f64,
    },
}

impl std::fmt::Display for DriveError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            DriveError::OutOfRange => f.write_str(
                "drive parameters must be non-negative (torque_limit > 0, gear_ratio >= 1)",
            ),
            DriveError::NoStiffness => f.write_str(
                "a geared drive with rotor inertia needs a gear stiffness (N m/rad at the link)",
            ),
            DriveError::TooStiff {
                omega,
                substep_s,
                factor,
            } => write!(
                f,
                "the gear's natural frequency {omega:.0} rad/s is too fast for the substep {substep_s:.2e} s: use at least {factor}x more substeps"
            ),
        }
    }
}

impl std::error::Error for DriveError {}

/// Coulomb friction smoothed over +/- 1 mrad/s, so that a joint at rest does not chatter.
fn coulomb(level: f64, velocity: f64) -> f64 {
    level * (velocity / 1e-3).tanh()
}

/// One joint's drive and its rotor state.
#[derive(Debug, Clone, PartialEq)]
pub struct Drive {
    pub params: DriveParams,
    /// Rotor angle and velocity, link side (geared drives).
    rotor_angle: f64,
    rotor_velocity: f64,
}

impl Drive {
    pub fn new(params: DriveParams, q: f64, qd: f64) -> Self {
        Drive {
            params,
            rotor_angle: q,
            rotor_velocity: qd,
        }
    }

    /// The commanded torque after the motor's limit.
    pub fn saturate(&self, command: f64) -> f64 {
        command.clamp(-self.params.torque_limit, self.params.torque_limit)
    }

    /// Advance by `h` with commanded torque `command` and the link at (q, qd); returns the
    /// torque on the link over this substep.
    pub fn step(&mut self, command: f64, q: f64, qd: f64, h: f64) -> f64 {
        let p = &self.params;
        let motor = self.saturate(command);
        if !p.is_two_mass() {
            let ripple = 1.0 + p.ripple * (p.ripple_cycles * q).sin();
            return motor * ripple - p.viscous * qd - coulomb(p.coulomb, qd);
        }
        let twist = self.rotor_angle - q;
        let gear = if twist.abs() > p.backlash {
            p.stiffness * (twist - p.backlash * twist.signum())
                + p.damping * (self.rotor_velocity - qd)
        } else {
            0.0 // inside the dead zone the teeth do not touch
        };
        let rotor = motor
            - gear
            - p.viscous * self.rotor_velocity
            - coulomb(p.coulomb, self.rotor_velocity);
        // Semi-implicit Euler: stable for the stiff gear at omega h < 0.5 (DriveParams::check).
        self.rotor_velocity += h * rotor / p.reflected_inertia();
        self.rotor_angle += h * self.rotor_velocity;
        gear
    }
}

/// Parameters of one joint's sensing.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SensorParams {
    /// Encoder counts per joint revolution (0: exact position).
    pub counts_per_rev: f64,
    /// Cut-off of the first-order filter on the finite-difference velocity (0: report the
    /// true velocity).
    pub velocity_cutoff_hz: f64,
    /// Age of a sample when the actuator reads it, s: the state latched exactly this long
    /// before the sampling instant.
    pub delay_s: f64,
}

impl SensorParams {
    pub const IDEAL: SensorParams = SensorParams {
        counts_per_rev: 0.0,
        velocity_cutoff_hz: 0.0,
        delay_s: 0.0,
    };

    /// Position quantized to the encoder's resolution.
    pub fn quantize(&self, q: f64) -> f64 {
        if self.counts_per_rev > 0.0 {
            let step = std::f64::consts::TAU / self.counts_per_rev;
            (q / step).round() * step
        } else {
            q
        }
    }
}

/// An actuator's estimate of its joint, from quantized samples.
#[derive(Debug, Clone, PartialEq)]
pub struct Sensor {
    pub params: SensorParams,
    last_position: Option<f64>,
    velocity: f64,
}

impl Sensor {
    pub fn new(params: SensorParams) -> Self {
        Sensor {
            params,
            last_position: None,
            velocity: 0.0,
        }
    }

    /// Measure from the (possibly delayed) true state, sampled every `period`.
    pub fn measure(&mut self, q: f64, qd: f64, period: f64) -> (f64, f64) {
        let position = self.params.quantize(q);
        if self.params.velocity_cutoff_hz <= 0.0 {
            return (position, qd);
        }
        let raw = self
            .last_position
            .map_or(qd, |last| (position - last) / period);
        let alpha = 1.0 - (-std::f64::consts::TAU * self.params.velocity_cutoff_hz * period).exp();
        self.velocity = match self.last_position {
            None => qd,
            Some(_) => self.velocity + alpha * (raw - self.velocity),
        };
        self.last_position = Some(position);
        (position, self.velocity)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ideal_drive_passes_the_command_through() {
        let mut d = Drive::new(DriveParams::IDEAL, 0.3, -1.0);
        assert_eq!(d.step(12.5, 0.3, -1.0, 1e-4), 12.5);
    }

    #[test]
    fn saturation_clips_at_the_limit() {
        let mut d = Drive::new(
            DriveParams {
                torque_limit: 10.0,
                ..DriveParams::IDEAL
            },
            0.0,
            0.0,
        );
        assert_eq!(d.step(25.0, 0.0, 0.0, 1e-4), 10.0);
        assert_eq!(d.step(-25.0, 0.0, 0.0, 1e-4), -10.0);
    }

    #[test]
    fn backlash_transmits_nothing_inside_the_dead_zone() {
        let mut d = Drive::new(DriveParams::FANUC_47, 0.0, 0.0);
        // The rotor starts aligned: the first substep's gear torque is zero.
        assert_eq!(d.step(100.0, 0.0, 0.0, 1.0 / 3200.0), 0.0);
        // Once the rotor has turned past the backlash, the gear pushes the link.
        let mut last = 0.0;
        for _ in 0..50 {
            last = d.step(100.0, 0.0, 0.0, 1.0 / 3200.0);
        }
        assert!(last > 0.0);
    }

    #[test]
    fn fanuc_preset_is_stable_at_the_default_substep() {
        assert!(DriveParams::FANUC_47.check(1.0 / 3200.0).is_ok());
        assert!(DriveParams::FANUC_47.check(1.0 / 100.0).is_err());
    }

    #[test]
    fn encoder_quantizes_to_its_counts() {
        let s = SensorParams {
            counts_per_rev: 4.0,
            ..SensorParams::IDEAL
        };
        assert_eq!(s.quantize(0.7), 0.0);
        assert!((s.quantize(1.0) - std::f64::consts::FRAC_PI_2).abs() < 1e-15);
    }
}
