//! The laws a build of xpdcs knows, by name: the one vocabulary of law names.
//!
//! Configs (`controller.law`), `--law`, a sweep's `laws` and the log all name a law by the
//! name it is registered under here. [`Laws::builtin`] holds the paper's three; a user's
//! crate adds its own with [`Laws::register`] (or `xpdcs::App::law`), each with a factory
//! that builds the law from its [`LawSetup`]: the robot, the controller's model, the gains
//! and the law's own `[controller.params]`.

use std::cell::RefCell;
use std::collections::{BTreeMap, BTreeSet};
use std::fmt;
use std::sync::Arc;

use xpdcs_dynamics::Robot;
use xpdcs_toml::{Bound, ConfigError, Source, Spanned, span_of};

use crate::law::{ControlLaw, Controller};
use crate::laws::{ANLCT, Adaptation, Anlct, Gains, NLCT, Nlct, PD, Pd};

/// What a factory builds a law from: everything `[controller]` says, checked.
#[derive(Debug)]
pub struct LawSetup<'a> {
    src: Source<'a>,
    robot: &'a Robot,
    model: &'a Robot,
    gains: &'a Gains,
    adaptation: &'a AdaptationSetup,
    params: LawParams<'a>,
}

/// `[controller.adaptation]`, checked: what an adaptive law may use.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AdaptationSetup {
    /// The gains, epsilon and where the estimates start.
    pub adaptation: Adaptation,
    /// `initial = "true"`: the estimates start at the true robot file, not the model.
    pub from_true_robot: bool,
    /// ANLCT's factorization.
    pub form: FormName,
}

/// ANLCT's factorization, as `[controller.adaptation] form` names it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum FormName {
    /// Planar form where the robot is a planar chain, regressor form otherwise.
    #[default]
    Auto,
    /// The planar form; the robot must be a planar chain.
    Planar,
    /// The regressor form, for any chain.
    Regressor,
}

impl<'a> LawSetup<'a> {
    /// A setup for the file `src` (whose text locates errors in `params`).
    pub fn new(
        src: Source<'a>,
        robot: &'a Robot,
        model: &'a Robot,
        gains: &'a Gains,
        adaptation: &'a AdaptationSetup,
        params: &'a BTreeMap<String, Spanned<toml::Value>>,
    ) -> Self {
        LawSetup {
            src,
            robot,
            model,
            gains,
            adaptation,
            params: LawParams {
                src,
                values: params,
                robot,
                read: RefCell::new(BTreeSet::new()),
            },
        }
    }

    /// The arm as its robot file says (what the plant simulates).
    pub fn robot(&self) -> &Robot {
        self.robot
    }

    /// The controller's model of the arm: the robot with `[controller.model]`'s chosen error.
    pub fn model(&self) -> &Robot {
        self.model
    }

    /// Joints of the arm, in chain order: the length of every vector a law sees.
    pub fn dof(&self) -> usize {
        self.robot.dof()
    }

    /// `[controller.gains]` (or `kp_matrix`/`kd_matrix`): the feedback gains, one per joint.
    pub fn gains(&self) -> &Gains {
        self.gains
    }

    /// `[controller.adaptation]`.
    pub fn adaptation(&self) -> &AdaptationSetup {
        self.adaptation
    }

    /// The law's own `[controller.params]`.
    pub fn params(&self) -> &LawParams<'a> {
        &self.params
    }

    /// An error about the controller, for what the law refuses (e.g. an arm it cannot
    /// drive): the file, `controller.KEY` (or `controller` for an empty key), the message and
    /// how to fix it.
    pub fn error(
        &self,
        key: &str,
        message: impl Into<String>,
        hint: impl Into<String>,
    ) -> ConfigError {
        let key = if key.is_empty() {
            "controller".to_string()
        } else {
            format!("controller.{key}")
        };
        self.src.error(None, key, message, hint)
    }
}

/// A law's `[controller.params]`: every value is read with a [`Bound`], so a wrong one is a
/// located error (file:line:col, the key, the allowed range, a hint), as for built-in keys.
/// A key the law never reads is an error too, naming the keys it does read.
#[derive(Debug)]
pub struct LawParams<'a> {
    src: Source<'a>,
    values: &'a BTreeMap<String, Spanned<toml::Value>>,
    robot: &'a Robot,
    read: RefCell<BTreeSet<String>>,
}

/// A parameter's value, as the file wrote it.
enum Written<'v> {
    Absent,
    Number(f64, &'v Spanned<toml::Value>),
    Joints(&'v toml::Table, &'v Spanned<toml::Value>),
    Other(&'v Spanned<toml::Value>),
}

fn number(v: &toml::Value) -> Option<f64> {
    match v {
        toml::Value::Float(x) => Some(*x),
        toml::Value::Integer(i) => Some(*i as f64),
        _ => None,
    }
}

impl LawParams<'_> {
    fn written(&self, key: &str) -> Written<'_> {
        self.read.borrow_mut().insert(key.to_string());
        match self.values.get(key) {
            None => Written::Absent,
            Some(v) => match v.get_ref() {
                toml::Value::Table(t) => Written::Joints(t, v),
                other => match number(other) {
                    Some(x) => Written::Number(x, v),
                    None => Written::Other(v),
                },
            },
        }
    }

    fn full_key(key: &str) -> String {
        format!("controller.params.{key}")
    }

    fn checked(
        &self,
        key: &str,
        at: &Spanned<toml::Value>,
        value: f64,
        bound: &Bound,
    ) -> Result<f64, ConfigError> {
        self.src
            .bounded(&Self::full_key(key), span_of(at), value, bound)
    }

    fn not_a_number(&self, key: &str, at: &Spanned<toml::Value>, wanted: &str) -> ConfigError {
        self.src.error(
            span_of(at),
            Self::full_key(key),
            format!("must be {wanted}, found {}", at.get_ref().type_str()),
            "write a number such as 1.0",
        )
    }

    fn missing(&self, key: &str, bound: &Bound) -> ConfigError {
        self.src.error(
            None,
            Self::full_key(key),
            format!("this law needs it ({})", bound.describe()),
            format!(
                "add {key} = <number> under [controller.params]; {}",
                bound.hint
            ),
        )
    }

    /// The number `key`, which the file must give.
    pub fn number(&self, key: &str, bound: &Bound) -> Result<f64, ConfigError> {
        match self.written(key) {
            Written::Absent => Err(self.missing(key, bound)),
            Written::Number(x, at) => self.checked(key, at, x, bound),
            Written::Joints(_, at) | Written::Other(at) => {
                Err(self.not_a_number(key, at, "a number"))
            }
        }
    }

    /// The number `key`, or `default` where the file gives none.
    pub fn number_or(&self, key: &str, default: f64, bound: &Bound) -> Result<f64, ConfigError> {
        match self.written(key) {
            Written::Absent => Ok(default),
            _ => self.number(key, bound),
        }
    }

    /// One number per joint, in chain order: `key = 2.0` for every joint, or
    /// `key = { shoulder = 2.0, elbow = 1.0 }` naming each joint. The file must give it.
    pub fn per_joint(&self, key: &str, bound: &Bound) -> Result<Vec<f64>, ConfigError> {
        let joints = || self.robot.joint_names().collect::<Vec<_>>().join(", ");
        match self.written(key) {
            Written::Absent => Err(self.missing(key, bound)),
            Written::Number(x, at) => Ok(vec![self.checked(key, at, x, bound)?; self.robot.dof()]),
            Written::Other(at) => {
                Err(self.not_a_number(key, at, "a number or a table of one number per joint"))
            }
            Written::Joints(table, at) => {
                let mut out = vec![f64::NAN; self.robot.dof()];
                for (name, v) in table {
                    let joint_key = format!("{key}.{name}");
                    let i = self.robot.joint_index(name).ok_or_else(|| {
                        self.src.error(
                            span_of(at),
                            Self::full_key(&joint_key),
                            format!("robot '{}' has no joint '{name}'", self.robot.name),
                            format!("name one of its joints: {}", joints()),
                        )
                    })?;
                    let x = number(v).ok_or_else(|| {
                        self.src.error(
                            span_of(at),
                            Self::full_key(&joint_key),
                            format!("must be a number, found {}", v.type_str()),
                            "write a number such as 1.0",
                        )
                    })?;
                    out[i] = self.checked(&joint_key, at, x, bound)?;
                }
                if let Some(i) = out.iter().position(|v| v.is_nan()) {
                    let name = &self.robot.joints[i].name;
                    return Err(self.src.error(
                        span_of(at),
                        Self::full_key(key),
                        format!("joint '{name}' has no value"),
                        format!(
                            "give every joint a value ({}), or one number for all",
                            joints()
                        ),
                    ));
                }
                Ok(out)
            }
        }
    }

    /// [`LawParams::per_joint`], or `default` for every joint where the file gives none.
    pub fn per_joint_or(
        &self,
        key: &str,
        default: f64,
        bound: &Bound,
    ) -> Result<Vec<f64>, ConfigError> {
        match self.written(key) {
            Written::Absent => Ok(vec![default; self.robot.dof()]),
            _ => self.per_joint(key, bound),
        }
    }

    /// The first key of the file that the law did not read, as an error listing those it did.
    fn unread(&self, law: &str) -> Result<(), ConfigError> {
        let read = self.read.borrow();
        match self.values.iter().find(|(k, _)| !read.contains(*k)) {
            None => Ok(()),
            Some((key, at)) => {
                let known = if read.is_empty() {
                    format!("law '{law}' reads no [controller.params]: delete the table")
                } else {
                    let keys: Vec<&str> = read.iter().map(String::as_str).collect();
                    format!(
                        "law '{law}' reads {}: remove the key or correct its spelling",
                        keys.join(", ")
                    )
                };
                Err(self
                    .src
                    .error(span_of(at), Self::full_key(key), "unknown parameter", known))
            }
        }
    }
}

/// How a law is built from its setup.
type Factory = dyn Fn(&LawSetup) -> Result<Box<dyn ControlLaw>, ConfigError> + Send + Sync;

/// Why a law could not be registered.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum RegisterError {
    /// Two laws under one name.
    #[error("a law named '{0}' is registered already")]
    Duplicate(String),
    /// A name that is not lowercase letters, digits and '-', starting with a letter.
    #[error(
        "law name '{0}' must be lowercase letters, digits and '-', starting with a letter (e.g. \"pid-ff\")"
    )]
    InvalidName(String),
}

/// The registered laws, in registration order.
#[derive(Clone)]
pub struct Laws {
    entries: Vec<(String, Arc<Factory>)>,
}

impl fmt::Debug for Laws {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_list().entries(self.names()).finish()
    }
}

impl Default for Laws {
    fn default() -> Self {
        Laws::builtin()
    }
}

fn valid_name(name: &str) -> bool {
    name.starts_with(|c: char| c.is_ascii_lowercase())
        && name
            .chars()
            .all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '-')
        && name.len() <= 64
}

impl Laws {
    /// No laws at all.
    pub fn empty() -> Self {
        Laws {
            entries: Vec::new(),
        }
    }

    /// The paper's three laws: `pd`, `nlct` and `anlct`, registered as a user's law is.
    pub fn builtin() -> Self {
        let mut laws = Laws::empty();
        let registered = [
            laws.register(PD, |s: &LawSetup| Ok(Pd::new(s.gains().clone()))),
            laws.register(NLCT, |s: &LawSetup| {
                Ok(Nlct::new(s.model().clone(), s.gains().clone()))
            }),
            laws.register(ANLCT, anlct),
        ];
        for r in registered {
            r.expect("the built-in names are valid and distinct");
        }
        laws
    }

    /// Register `build` under `name`: `controller.law = "NAME"`, `--law NAME` and a sweep's
    /// `laws` then build the law with it, for every run, check, sweep and transputer.
    pub fn register<L, F>(&mut self, name: &str, build: F) -> Result<(), RegisterError>
    where
        L: ControlLaw + 'static,
        F: Fn(&LawSetup) -> Result<L, ConfigError> + Send + Sync + 'static,
    {
        self.register_boxed(
            name,
            Arc::new(move |s: &LawSetup| Ok(Box::new(build(s)?) as _)),
        )
    }

    fn register_boxed(&mut self, name: &str, build: Arc<Factory>) -> Result<(), RegisterError> {
        if !valid_name(name) {
            return Err(RegisterError::InvalidName(name.into()));
        }
        if self.contains(name) {
            return Err(RegisterError::Duplicate(name.into()));
        }
        self.entries.push((name.to_string(), build));
        Ok(())
    }

    /// The registered names, in registration order.
    pub fn names(&self) -> impl Iterator<Item = &str> {
        self.entries.iter().map(|(n, _)| n.as_str())
    }

    /// The names as a person reads them: "pd, nlct, anlct".
    pub fn listed(&self) -> String {
        self.names().collect::<Vec<_>>().join(", ")
    }

    /// The hint of an error naming an unknown law: the laws this build knows, and where
    /// others come from.
    pub fn unknown_hint(&self) -> String {
        format!(
            "this xpdcs knows: {} (a law of your own runs through your binary: xpdcs::App::new().law(\"name\", ..))",
            self.listed()
        )
    }

    /// Whether a law goes by `name`.
    pub fn contains(&self, name: &str) -> bool {
        self.names().any(|n| n == name)
    }

    /// Build the law `name` from `setup`. `check_params`: a key of `[controller.params]` the
    /// law does not read is an error (off when the file's law was replaced, e.g. by `--law`:
    /// its params were written for another law).
    pub fn build(
        &self,
        name: &str,
        setup: &LawSetup,
        check_params: bool,
    ) -> Result<Controller, ConfigError> {
        let (_, build) = self
            .entries
            .iter()
            .find(|(n, _)| n == name)
            .ok_or_else(|| {
                setup.error("law", format!("unknown law '{name}'"), self.unknown_hint())
            })?;
        let law = build(setup)?;
        if check_params {
            setup.params.unread(name)?;
        }
        if law.dof() != setup.dof() {
            return Err(setup.error(
                "law",
                format!(
                    "law '{name}' was built for {} joints, but the robot has {}",
                    law.dof(),
                    setup.dof()
                ),
                "the law's factory must size it from LawSetup::dof",
            ));
        }
        Ok(Controller::new(name, law))
    }
}

/// ANLCT in the form `[controller.adaptation]` asks for.
fn anlct(s: &LawSetup) -> Result<Anlct, ConfigError> {
    let a = s.adaptation();
    let estimate_model = if a.from_true_robot {
        s.robot()
    } else {
        s.model()
    };
    let gains = s.gains().clone();
    let planar = || Anlct::planar(estimate_model, gains.clone(), a.adaptation);
    let regressor = || Anlct::regressor(estimate_model.clone(), gains.clone(), a.adaptation);
    Ok(match a.form {
        FormName::Planar => planar().map_err(|e| {
            s.error(
                "adaptation.form",
                e.to_string(),
                "use form = \"regressor\" (or \"auto\") for this robot",
            )
        })?,
        FormName::Regressor => regressor(),
        FormName::Auto => planar().unwrap_or_else(|_| regressor()),
    })
}
