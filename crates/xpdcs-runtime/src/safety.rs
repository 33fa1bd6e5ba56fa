//! The actuator's safety monitor and the controller's policy for a missing input: the
//! `[safety]` table of an experiment, resolved against the robot, and the events the
//! monitor records.
//!
//! ```toml
//! [safety]
//! limits = "urdf"            # urdf (default): effort saturates, position/velocity safe-stop | off
//! watchdog_periods = 4       # a command older than this many periods trips the watchdog; 0: off
//! on_watchdog = "brake"      # hold | zero | brake
//! missing_state = "wait"     # the controller: wait | last | extrapolate | skip
//! state_timeout_periods = 2  # how long it waits for a cycle's inputs before that policy
//! max_error_rad = 10.0       # a tracking error beyond this is a diverged run
//! estop = true               # a safe stop sends an e-stop to every other actuator
//! ```
//!
//! `brake` is dynamic braking: the drive shorts its motor, and the link feels
//! tau = -b qd with b = effort / (0.1 x velocity limit) (the rated torque at a tenth of the
//! rated speed), never more than the rated effort, and never more than 0.5 M_jj / h for the
//! plant's step h (`xpdcs_plant::Plant::brake`). It damps the arm to rest; it does not hold
//! it against gravity.

use serde::{Deserialize, Serialize};
use xpdcs_dynamics::Robot;
use xpdcs_toml::{Bound, ConfigError, Source, Spanned, span_of};

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum LimitsMode {
    #[default]
    Urdf,
    Off,
}

/// What an actuator does when its watchdog trips.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum WatchdogAction {
    /// Keep the last command (what a motor does without a new one).
    Hold,
    /// Command zero torque.
    Zero,
    /// Dynamic braking (see the module's header).
    #[default]
    Brake,
}

impl WatchdogAction {
    pub fn as_str(self) -> &'static str {
        match self {
            WatchdogAction::Hold => "hold",
            WatchdogAction::Zero => "zero",
            WatchdogAction::Brake => "brake",
        }
    }
}

/// What the controller does when a cycle's inputs have not all come `state_timeout_periods`
/// after it began to wait for them (a lost, late or crashed sender).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum MissingState {
    /// Wait for them: the occam process as written, no timeout.
    #[default]
    Wait,
    /// Compute with the last state (and reference, estimates) received.
    Last,
    /// Compute with the last state moved on to the cycle's tick by its velocity.
    Extrapolate,
    /// Compute nothing this cycle: the motors hold their commands.
    Skip,
}

/// At least a period: a controller that gave up on its states sooner would start cycles
/// faster than its samples come (it ran at the timeout's rate).
pub const STATE_TIMEOUT_PERIODS: Bound = Bound::new(
    1.0,
    1e5,
    "periods",
    "how long from the start of its inputs the controller waits for a cycle's states; at least one period",
);

pub const WATCHDOG_PERIODS: Bound = Bound::new(
    0.0,
    1e5,
    "periods",
    "0 turns the watchdog off; 2 to 10 periods is usual",
);
pub const MAX_ERROR_RAD: Bound = Bound::new(
    1e-6,
    1e6,
    "rad",
    "a tracking error beyond this ends the run as diverged",
);

/// The `[safety]` table.
#[derive(Debug, Clone, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct SafetyTable {
    #[serde(default)]
    pub limits: LimitsMode,
    pub watchdog_periods: Option<Spanned<f64>>,
    #[serde(default)]
    pub on_watchdog: WatchdogAction,
    #[serde(default)]
    pub missing_state: MissingState,
    pub state_timeout_periods: Option<Spanned<f64>>,
    pub max_error_rad: Option<Spanned<f64>>,
    pub estop: Option<bool>,
}

/// One joint's limits as the monitor enforces them (infinite where there is none).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointLimits {
    pub lower: f64,
    pub upper: f64,
    pub effort: f64,
    pub velocity: f64,
    /// Dynamic braking's damping, N m s/rad (or N s/m).
    pub brake_damping: f64,
}

/// Damping when a joint states no usable effort or velocity limit, N m s/rad.
pub const FALLBACK_BRAKE_DAMPING: f64 = 100.0;

impl JointLimits {
    const NONE: JointLimits = JointLimits {
        lower: f64::NEG_INFINITY,
        upper: f64::INFINITY,
        effort: f64::INFINITY,
        velocity: f64::INFINITY,
        brake_damping: FALLBACK_BRAKE_DAMPING,
    };

    /// The dynamic-braking torque at velocity `qd`.
    pub fn brake_torque(&self, qd: f64) -> f64 {
        (-self.brake_damping * qd).clamp(-self.effort, self.effort)
    }
}

/// The resolved `[safety]` settings.
#[derive(Debug, Clone, PartialEq)]
pub struct Safety {
    pub limits: Vec<JointLimits>,
    pub enforce_limits: bool,
    /// 0: off.
    pub watchdog_periods: f64,
    pub on_watchdog: WatchdogAction,
    pub missing_state: MissingState,
    pub state_timeout_periods: f64,
    pub max_error_rad: f64,
    /// The actuators have e-stop channels to each other (`Channel::EStop`).
    pub estop: bool,
}

impl Safety {
    /// The defaults for `robot`: its URDF limits enforced, no watchdog.
    pub fn defaults(robot: &Robot) -> Safety {
        Safety::build(&SafetyTable::default(), None, robot).expect("the defaults are valid")
    }

    fn build(t: &SafetyTable, src: Option<&Source>, robot: &Robot) -> Result<Safety, ConfigError> {
        let value =
            |key: &str, v: &Option<Spanned<f64>>, bound: &Bound, default: f64| match (v, src) {
                (Some(v), Some(src)) => src.within(&format!("safety.{key}"), v, bound),
                _ => Ok(default),
            };
        let limits = robot
            .joints
            .iter()
            .map(|j| match &j.limits {
                None => JointLimits::NONE,
                Some(l) => {
                    let positive = |v: f64| (v.is_finite() && v > 0.0).then_some(v);
                    let (effort, velocity) = (positive(l.effort), positive(l.velocity));
                    JointLimits {
                        lower: l.lower,
                        upper: l.upper,
                        effort: effort.unwrap_or(f64::INFINITY),
                        velocity: velocity.unwrap_or(f64::INFINITY),
                        brake_damping: match (effort, velocity) {
                            (Some(e), Some(v)) => e / (0.1 * v),
                            _ => FALLBACK_BRAKE_DAMPING,
                        },
                    }
                }
            })
            .collect();
        let watchdog_periods = value(
            "watchdog_periods",
            &t.watchdog_periods,
            &WATCHDOG_PERIODS,
            0.0,
        )?;
        // Commands come once a period: a shorter watchdog trips on every one (and one that
        // rounds to 0 ns would silently turn it off).
        if watchdog_periods > 0.0
            && watchdog_periods < 1.0
            && let (Some(src), Some(v)) = (src, &t.watchdog_periods)
        {
            return Err(src.error(
                span_of(v),
                "safety.watchdog_periods",
                format!(
                    "{} is less than a period: commands come once a period, so it would trip on every one",
                    xpdcs_toml::readable(watchdog_periods)
                ),
                "0 turns the watchdog off; otherwise give at least 1 period (2 to 10 is usual)",
            ));
        }
        Ok(Safety {
            limits,
            enforce_limits: t.limits == LimitsMode::Urdf,
            watchdog_periods,
            on_watchdog: t.on_watchdog,
            missing_state: t.missing_state,
            state_timeout_periods: value(
                "state_timeout_periods",
                &t.state_timeout_periods,
                &STATE_TIMEOUT_PERIODS,
                2.0,
            )?,
            max_error_rad: value("max_error_rad", &t.max_error_rad, &MAX_ERROR_RAD, 10.0)?,
            estop: t.estop.unwrap_or(true),
        })
    }

    /// The file's `[safety]` table, checked, for `robot`.
    pub fn from_table(t: &SafetyTable, src: &Source, robot: &Robot) -> Result<Safety, ConfigError> {
        Safety::build(t, Some(src), robot)
    }
}

/// What the monitor saw.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SafetyEvent {
    /// No fresh command for `watchdog_periods`.
    Watchdog,
    /// Commands came again after the watchdog tripped.
    CommandResumed,
    PositionLimit,
    VelocityLimit,
    /// A command that is not a finite number (a corrupted packet).
    InvalidCommand,
    /// Another actuator's monitor stopped its joint and sent an e-stop.
    EStop,
}

impl SafetyEvent {
    pub const ALL: [SafetyEvent; 6] = [
        SafetyEvent::Watchdog,
        SafetyEvent::CommandResumed,
        SafetyEvent::PositionLimit,
        SafetyEvent::VelocityLimit,
        SafetyEvent::InvalidCommand,
        SafetyEvent::EStop,
    ];

    pub fn as_str(self) -> &'static str {
        match self {
            SafetyEvent::Watchdog => "watchdog",
            SafetyEvent::CommandResumed => "command-resumed",
            SafetyEvent::PositionLimit => "position-limit",
            SafetyEvent::VelocityLimit => "velocity-limit",
            SafetyEvent::InvalidCommand => "invalid-command",
            SafetyEvent::EStop => "e-stop",
        }
    }
}

/// What the monitor did.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SafetyAction {
    Hold,
    Zero,
    Brake,
    /// Braking for the rest of the run, commands ignored.
    SafeStop,
    /// Back to the controller's commands.
    Resume,
}

impl SafetyAction {
    pub const ALL: [SafetyAction; 5] = [
        SafetyAction::Hold,
        SafetyAction::Zero,
        SafetyAction::Brake,
        SafetyAction::SafeStop,
        SafetyAction::Resume,
    ];

    pub fn as_str(self) -> &'static str {
        match self {
            SafetyAction::Hold => "hold",
            SafetyAction::Zero => "zero",
            SafetyAction::Brake => "brake",
            SafetyAction::SafeStop => "safe-stop",
            SafetyAction::Resume => "resume",
        }
    }
}

impl From<WatchdogAction> for SafetyAction {
    fn from(a: WatchdogAction) -> Self {
        match a {
            WatchdogAction::Hold => SafetyAction::Hold,
            WatchdogAction::Zero => SafetyAction::Zero,
            WatchdogAction::Brake => SafetyAction::Brake,
        }
    }
}

/// One action of a monitor, as the summary and the `/safety` topic give it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SafetyRecord {
    pub time_s: f64,
    pub node: String,
    pub joint: String,
    pub event: String,
    pub action: String,
    /// The measured value that tripped a limit (rad, rad/s), or the command's age (s); 0
    /// for a value that was not finite (an invalid command, a corrupted reading).
    pub value: f64,
}
