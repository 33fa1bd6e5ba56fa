//! The `[controller]` and `[reference]` sections of experiment configs (TOML), and their
//! binding to a robot. Configs name joints, never chain indices or the paper's link numbers.
//!
//! ```toml
//! [controller]
//! law = "anlct"                                   # pd | nlct | anlct | a registered law
//! gains.shoulder = { kp = 2500.0, kd = 200.0 }
//! gains.elbow = { kp = 500.0, kd = 30.0 }
//! model = { mass_scale = 0.8 }                    # the controller's model of the arm
//! adaptation = { gamma_m = 2.0, gamma_c = 2.0, epsilon = 5.0, initial = "zero" }
//! params = { ki = 40.0 }                          # a user law's own keys (crate::LawParams)
//!
//! [reference]
//! kind = "paper-fig5"                             # paper-fig4 | paper-fig5 | joints
//! omega = 8.0
//! ```

use std::collections::BTreeMap;
use std::path::Path;

use serde::Deserialize;
use xpdcs_dynamics::Robot;
use xpdcs_dynamics::nalgebra::{DMatrix, Vector3};
use xpdcs_toml::{Bound, Spanned, span_of, unspanned};
pub use xpdcs_toml::{ConfigError, Source};

use crate::law::Controller;
use crate::laws::{Adaptation, Gains, InitialEstimate};
use crate::reference::{JointReference, PaperJoints, Quintic, Reference, Sine};
pub use crate::registry::FormName;
use crate::registry::{AdaptationSetup, LawSetup, Laws};

/// A feedback gain (kp in N m/rad, kd in N m s/rad), diagonal or a gain matrix's entry.
pub const GAIN: Bound = Bound::new(1e-6, 1e9, "", "the paper's gains are tens to thousands");
/// `controller.model.mass_scale`.
pub const MASS_SCALE: Bound = Bound::new(
    1e-2,
    1e2,
    "",
    "1 is the true model; 0.8 a 20 % underestimate",
);
/// `controller.model.payload_kg`.
pub const MODEL_PAYLOAD_KG: Bound = Bound::new(
    0.0,
    1e4,
    "kg",
    "the payload the model knows about; 0 for none",
);
/// `controller.model.payload_xyz`, each coordinate.
pub const MODEL_PAYLOAD_XYZ_M: Bound =
    Bound::new(-100.0, 100.0, "m", "a position in the last link's frame");
/// ANLCT's adaptation gains and epsilon.
pub const ADAPTATION: Bound = Bound::new(
    1e-9,
    1e6,
    "",
    "the paper's example uses gamma 2 and epsilon 5",
);
/// A reference frequency, rad/s.
pub const OMEGA: Bound = Bound::new(1e-3, 1e4, "rad/s", "the paper sweeps omega 2 to 8 rad/s");
/// A sine term's frequency, rad/s (0 is a constant; a negative one is a reversed sine).
pub const SINE_OMEGA: Bound = Bound::new(-1e4, 1e4, "rad/s", "a sine term's frequency in rad/s");
/// A reference position or amplitude (rad, or m for a prismatic joint).
pub const POSITION: Bound = Bound::new(
    -1e3,
    1e3,
    "",
    "joint positions in rad (m for prismatic joints)",
);
/// A time within the run, s.
pub const TIME_S: Bound = Bound::new(0.0, 1e6, "s", "seconds from the run's start");
/// A motion's duration, s.
pub const MOTION_S: Bound = Bound::new(1e-3, 1e6, "s", "how long the quintic moves");

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct JointGains {
    pub kp: Spanned<f64>,
    pub kd: Spanned<f64>,
}

/// The controller's model of the arm: the robot file with a chosen error.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModelConfig {
    /// Multiplies every link's mass and inertia (0.8 = a 20 % underestimate).
    #[serde(default = "one")]
    pub mass_scale: Spanned<f64>,
    /// A payload the model knows about, at `payload_xyz` in the last link's frame.
    #[serde(default = "zero")]
    pub payload_kg: Spanned<f64>,
    #[serde(default = "origin")]
    pub payload_xyz: Spanned<[f64; 3]>,
}

fn zero() -> Spanned<f64> {
    unspanned(0.0)
}

fn origin() -> Spanned<[f64; 3]> {
    unspanned([0.0; 3])
}

impl Default for ModelConfig {
    fn default() -> Self {
        ModelConfig {
            mass_scale: one(),
            payload_kg: zero(),
            payload_xyz: origin(),
        }
    }
}

fn one() -> Spanned<f64> {
    unspanned(1.0)
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum InitialName {
    /// Estimates start at zero: the controller knows nothing of the inertias.
    #[default]
    Zero,
    /// Estimates start at the true robot file, ignoring `[controller.model]`.
    True,
    /// Estimates start at the controller's model, with its chosen error.
    Model,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AdaptationConfig {
    #[serde(default = "default_gamma")]
    pub gamma_m: Spanned<f64>,
    #[serde(default = "default_gamma")]
    pub gamma_c: Spanned<f64>,
    #[serde(default = "default_epsilon")]
    pub epsilon: Spanned<f64>,
    #[serde(default)]
    pub initial: InitialName,
    #[serde(default)]
    pub form: FormName,
}

fn default_gamma() -> Spanned<f64> {
    unspanned(2.0)
}

fn default_epsilon() -> Spanned<f64> {
    unspanned(5.0)
}

impl Default for AdaptationConfig {
    fn default() -> Self {
        AdaptationConfig {
            gamma_m: default_gamma(),
            gamma_c: default_gamma(),
            epsilon: default_epsilon(),
            initial: InitialName::default(),
            form: FormName::default(),
        }
    }
}

/// `[controller]`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ControllerConfig {
    /// The law's registered name ([`Laws`]).
    pub law: Spanned<String>,
    /// Diagonal gains per joint name.
    #[serde(default)]
    pub gains: BTreeMap<String, JointGains>,
    /// Full gain matrices instead, rows and columns in chain order.
    pub kp_matrix: Option<Spanned<Vec<Vec<f64>>>>,
    pub kd_matrix: Option<Spanned<Vec<Vec<f64>>>>,
    #[serde(default)]
    pub model: ModelConfig,
    #[serde(default)]
    pub adaptation: AdaptationConfig,
    /// The law's own parameters, read by its factory ([`crate::LawParams`]).
    #[serde(default)]
    pub params: BTreeMap<String, Spanned<toml::Value>>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ReferenceKind {
    /// Eq. 9-10: the paper's link 0 holds 0, link 1 follows 1.0 sin(pi t).
    PaperFig4,
    /// Eq. 14-15 at `omega`.
    PaperFig5,
    /// One `[[reference.joint]]` per joint.
    Joints,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SineConfig {
    pub amplitude: Spanned<f64>,
    pub omega: Spanned<f64>,
    #[serde(default = "zero")]
    pub phase: Spanned<f64>,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct QuinticConfig {
    pub from: Spanned<f64>,
    pub to: Spanned<f64>,
    pub start: Spanned<f64>,
    pub duration: Spanned<f64>,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct JointReferenceConfig {
    pub name: Spanned<String>,
    #[serde(default = "zero")]
    pub offset: Spanned<f64>,
    #[serde(default)]
    pub sines: Vec<SineConfig>,
    pub quintic: Option<QuinticConfig>,
}

/// `[reference]`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ReferenceConfig {
    pub kind: ReferenceKind,
    pub omega: Option<Spanned<f64>>,
    /// The joint the paper calls link 0 (its geared elbow).
    #[serde(default = "elbow")]
    pub paper_link0: Spanned<String>,
    /// The joint the paper calls link 1 (its direct-drive shoulder).
    #[serde(default = "shoulder")]
    pub paper_link1: Spanned<String>,
    #[serde(default)]
    pub joint: Vec<JointReferenceConfig>,
}

fn elbow() -> Spanned<String> {
    unspanned("elbow".into())
}

fn shoulder() -> Spanned<String> {
    unspanned("shoulder".into())
}

/// A file holding just the control sections: what `configs/` experiments share.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ControlConfig {
    pub controller: ControllerConfig,
    pub reference: ReferenceConfig,
}

fn joint_list(robot: &Robot) -> String {
    robot.joint_names().collect::<Vec<_>>().join(", ")
}

fn resolve_joint(
    src: &Source,
    robot: &Robot,
    key: &str,
    name: &Spanned<String>,
) -> Result<usize, ConfigError> {
    robot.joint_index(name.get_ref()).ok_or_else(|| {
        src.error(
            span_of(name),
            key,
            format!("robot '{}' has no joint '{}'", robot.name, name.get_ref()),
            format!("name one of its joints: {}", joint_list(robot)),
        )
    })
}

impl ControllerConfig {
    /// The feedback gains `[controller]` gives for `robot`: per joint name, or full matrices.
    pub fn gains(&self, src: &Source, robot: &Robot) -> Result<Gains, ConfigError> {
        let n = robot.dof();
        match (&self.kp_matrix, &self.kd_matrix) {
            (Some(kp), Some(kd)) => {
                let matrix = |key: &str,
                              m: &Spanned<Vec<Vec<f64>>>|
                 -> Result<DMatrix<f64>, ConfigError> {
                    let rows = m.get_ref();
                    if rows.len() != n || rows.iter().any(|r| r.len() != n) {
                        let shape: Vec<usize> = rows.iter().map(Vec::len).collect();
                        return Err(src.error(
                            span_of(m),
                            key,
                            format!("must be {n} rows of {n} (one per joint: {}), found rows of lengths {shape:?}", joint_list(robot)),
                            "write one row per joint, in chain order",
                        ));
                    }
                    for v in rows.iter().flatten() {
                        if !(v.is_finite() && v.abs() <= GAIN.max) {
                            return Err(src.error(
                                span_of(m),
                                key,
                                format!(
                                    "entry {v} is out of range: allowed magnitudes up to {:e}",
                                    GAIN.max
                                ),
                                GAIN.hint,
                            ));
                        }
                    }
                    let out = DMatrix::from_fn(n, n, |i, j| rows[i][j]);
                    let eig = (&out + out.transpose()).scale(0.5).symmetric_eigenvalues();
                    if eig.iter().any(|v| !(v.is_finite() && *v > 0.0)) {
                        return Err(src.error(
                            span_of(m),
                            key,
                            "must be positive definite",
                            "use a symmetric matrix with positive eigenvalues",
                        ));
                    }
                    Ok(out)
                };
                if !self.gains.is_empty() {
                    return Err(src.error(
                        span_of(kp),
                        "controller.kp_matrix",
                        "give either gains.<joint> or kp_matrix/kd_matrix, not both",
                        "delete one of them",
                    ));
                }
                Ok(Gains::full(
                    matrix("controller.kp_matrix", kp)?,
                    matrix("controller.kd_matrix", kd)?,
                ))
            }
            (Some(m), None) | (None, Some(m)) => Err(src.error(
                span_of(m),
                "controller",
                "kp_matrix and kd_matrix go together",
                "give both, or per-joint gains.<joint> = { kp, kd }",
            )),
            (None, None) => {
                let (mut kp, mut kd) = (vec![f64::NAN; n], vec![f64::NAN; n]);
                for (name, g) in &self.gains {
                    let key = format!("controller.gains.{name}");
                    let i = robot.joint_index(name).ok_or_else(|| {
                        src.error(
                            span_of(&g.kp),
                            &key,
                            format!("robot '{}' has no joint '{name}'", robot.name),
                            format!("gains are per joint name: {}", joint_list(robot)),
                        )
                    })?;
                    kp[i] = src.within(&format!("{key}.kp"), &g.kp, &GAIN)?;
                    kd[i] = src.within(&format!("{key}.kd"), &g.kd, &GAIN)?;
                }
                if let Some(i) = kp.iter().position(|v| v.is_nan()) {
                    let name = &robot.joints[i].name;
                    return Err(src.error(
                        None,
                        "controller.gains",
                        format!("joint '{name}' has no gains"),
                        format!("add gains.{name} = {{ kp = .., kd = .. }}"),
                    ));
                }
                Ok(Gains::diagonal(&kp, &kd))
            }
        }
    }

    /// The controller's model: the robot with the configured error.
    pub fn model(&self, src: &Source, robot: &Robot) -> Result<Robot, ConfigError> {
        let scale = src.within(
            "controller.model.mass_scale",
            &self.model.mass_scale,
            &MASS_SCALE,
        )?;
        let m = &self.model;
        let payload_kg = src.within(
            "controller.model.payload_kg",
            &m.payload_kg,
            &MODEL_PAYLOAD_KG,
        )?;
        for v in m.payload_xyz.get_ref() {
            src.bounded(
                "controller.model.payload_xyz",
                span_of(&m.payload_xyz),
                *v,
                &MODEL_PAYLOAD_XYZ_M,
            )?;
        }
        let scaled = robot.with_scaled_inertia(scale);
        Ok(if payload_kg > 0.0 {
            scaled.with_payload(payload_kg, &Vector3::from(*m.payload_xyz.get_ref()))
        } else {
            scaled
        })
    }

    /// Bind to `robot`: resolve joint names, check every value, build the law `law` (the
    /// file's own where `None`) from `laws`.
    pub fn build(
        &self,
        src: &Source,
        robot: &Robot,
        laws: &Laws,
        law: Option<&str>,
    ) -> Result<Controller, ConfigError> {
        let name = law.unwrap_or(self.law.get_ref());
        if !laws.contains(name) {
            let span = if law.is_none() {
                span_of(&self.law)
            } else {
                None
            };
            return Err(src.error(
                span,
                "controller.law",
                format!("unknown law '{name}'"),
                laws.unknown_hint(),
            ));
        }
        self.with_setup(src, robot, |setup| laws.build(name, setup, law.is_none()))?
    }

    /// Check every value of the section for `robot` and call `f` with the setup a law's
    /// factory is given: how [`ControllerConfig::build`] builds, and how a law's own tests
    /// build it from a config file.
    pub fn with_setup<T>(
        &self,
        src: &Source,
        robot: &Robot,
        f: impl FnOnce(&LawSetup) -> T,
    ) -> Result<T, ConfigError> {
        let gains = self.gains(src, robot)?;
        let model = self.model(src, robot)?;
        // Checked whatever the law: `--law anlct` or a sweep's laws may use them.
        let a = &self.adaptation;
        let adaptation = AdaptationSetup {
            adaptation: Adaptation {
                gamma_m: src.within("controller.adaptation.gamma_m", &a.gamma_m, &ADAPTATION)?,
                gamma_c: src.within("controller.adaptation.gamma_c", &a.gamma_c, &ADAPTATION)?,
                epsilon: src.within("controller.adaptation.epsilon", &a.epsilon, &ADAPTATION)?,
                initial: match a.initial {
                    InitialName::Zero => InitialEstimate::Zero,
                    InitialName::True | InitialName::Model => InitialEstimate::Model,
                },
            },
            from_true_robot: a.initial == InitialName::True,
            form: a.form,
        };
        let setup = LawSetup::new(*src, robot, &model, &gains, &adaptation, &self.params);
        Ok(f(&setup))
    }
}

impl ReferenceConfig {
    pub fn build(&self, src: &Source, robot: &Robot) -> Result<Reference, ConfigError> {
        let n = robot.dof();
        let paper = || -> Result<PaperJoints, ConfigError> {
            let link0 = resolve_joint(src, robot, "reference.paper_link0", &self.paper_link0)?;
            let link1 = resolve_joint(src, robot, "reference.paper_link1", &self.paper_link1)?;
            if link0 == link1 {
                return Err(src.error(
                    span_of(&self.paper_link1),
                    "reference.paper_link1",
                    "names the same joint as paper_link0",
                    "the paper's links 0 and 1 are two joints",
                ));
            }
            Ok(PaperJoints { link0, link1 })
        };
        let no_joints = |kind: &str| -> Result<(), ConfigError> {
            match self.joint.first() {
                Some(j) => Err(src.error(
                    span_of(&j.name),
                    "reference.joint",
                    format!("kind = \"{kind}\" takes no [[reference.joint]]"),
                    "use kind = \"joints\" for per-joint references",
                )),
                None => Ok(()),
            }
        };
        match self.kind {
            ReferenceKind::PaperFig4 => {
                no_joints("paper-fig4")?;
                if let Some(o) = &self.omega {
                    return Err(src.error(
                        span_of(o),
                        "reference.omega",
                        "figure 4's reference has no omega",
                        "remove omega, or use kind = \"paper-fig5\"",
                    ));
                }
                Ok(Reference::paper_fig4(n, paper()?))
            }
            ReferenceKind::PaperFig5 => {
                no_joints("paper-fig5")?;
                let omega = self.omega.as_ref().ok_or_else(|| {
                    src.error(
                        None,
                        "reference.omega",
                        "kind = \"paper-fig5\" needs omega",
                        "the paper uses omega = 2, 4, 6 and 8 rad/s",
                    )
                })?;
                let omega = src.within("reference.omega", omega, &OMEGA)?;
                Ok(Reference::paper_fig5(n, paper()?, omega))
            }
            ReferenceKind::Joints => {
                let mut joints: Vec<Option<JointReference>> = vec![None; n];
                for j in &self.joint {
                    let i = resolve_joint(src, robot, "reference.joint.name", &j.name)?;
                    if joints[i].is_some() {
                        return Err(src.error(
                            span_of(&j.name),
                            "reference.joint.name",
                            format!("joint '{}' has two references", j.name.get_ref()),
                            "give each joint one [[reference.joint]]",
                        ));
                    }
                    joints[i] = Some(match (&j.quintic, j.sines.is_empty()) {
                        (Some(_), false) => {
                            return Err(src.error(
                                span_of(&j.name),
                                "reference.joint",
                                "give sines or quintic, not both",
                                "split the motion into two experiments",
                            ));
                        }
                        (Some(m), true) => {
                            let key = "reference.joint.quintic";
                            JointReference::Quintic(Quintic {
                                from: src.within(&format!("{key}.from"), &m.from, &POSITION)?,
                                to: src.within(&format!("{key}.to"), &m.to, &POSITION)?,
                                start: src.within(&format!("{key}.start"), &m.start, &TIME_S)?,
                                duration: src.within(
                                    &format!("{key}.duration"),
                                    &m.duration,
                                    &MOTION_S,
                                )?,
                            })
                        }
                        (None, _) => JointReference::Sines {
                            offset: src.within("reference.joint.offset", &j.offset, &POSITION)?,
                            terms: j
                                .sines
                                .iter()
                                .map(|s| {
                                    let key = "reference.joint.sines";
                                    Ok(Sine {
                                        amplitude: src.within(
                                            &format!("{key}.amplitude"),
                                            &s.amplitude,
                                            &POSITION,
                                        )?,
                                        omega: src.within(
                                            &format!("{key}.omega"),
                                            &s.omega,
                                            &SINE_OMEGA,
                                        )?,
                                        phase: src.within(
                                            &format!("{key}.phase"),
                                            &s.phase,
                                            &POSITION,
                                        )?,
                                    })
                                })
                                .collect::<Result<_, ConfigError>>()?,
                        },
                    });
                }
                // A joint without a reference holds zero.
                Ok(Reference {
                    joints: joints
                        .into_iter()
                        .map(|j| j.unwrap_or(JointReference::constant(0.0)))
                        .collect(),
                })
            }
        }
    }
}

/// A control config file bound to a robot.
#[derive(Debug, Clone)]
pub struct ControlSetup {
    pub controller: Controller,
    pub reference: Reference,
}

impl ControlConfig {
    /// Read `path` and bind it to `robot`, building its law from `laws`.
    pub fn load(path: &Path, robot: &Robot, laws: &Laws) -> Result<ControlSetup, ConfigError> {
        let text = xpdcs_toml::read(path, "experiment configs ship in configs/")?;
        let src = Source { path, text: &text };
        let cfg: ControlConfig = src.parse()?;
        Ok(ControlSetup {
            controller: cfg.controller.build(&src, robot, laws, None)?,
            reference: cfg.reference.build(&src, robot)?,
        })
    }
}
