//! The experiment file: which robot, how long, the controller, the reference and the plant.
//!
//! ```toml
//! robot = "robots/gmf_a500.urdf"      # relative to this file
//! duration_s = 10.0
//! [controller]                        # see xpdcs_control::config
//! [reference]
//! [plant]
//! model = "rapier"                    # rapier | analytic (RK4 oracle)
//! substeps = 4
//! gravity = true
//! drives.elbow = "fanuc-47"           # a preset (ideal, fanuc-47, nsk-direct) or a table
//! sensors.elbow = { counts_per_rev = 376000.0, velocity_cutoff_hz = 200.0 }
//! payload = { mass_kg = 2.0, attach_s = 5.0 }
//! [safety]                            # see crate::safety
//! [[fault]]                           # see crate::faults
//! ```

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::Deserialize;
use xpdcs_control::config::{ControllerConfig, ReferenceConfig};
use xpdcs_control::{Controller, LawSetup, Laws, Reference};
use xpdcs_dynamics::Robot;
use xpdcs_dynamics::nalgebra::Vector3;
use xpdcs_plant::{ArmModel, DEFAULT_SUBSTEPS, DriveParams, Payload, PlantSettings, SensorParams};
use xpdcs_toml::{Bound, ConfigError, Source, Spanned, span_of};

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum ModelName {
    /// rapier's multibody dynamics, integrated at second order with one rapier evaluation a
    /// step (`xpdcs_plant::arm`).
    #[default]
    Rapier,
    /// rapier's own step (semi-implicit Euler, first order).
    #[serde(rename = "rapier-euler")]
    RapierEuler,
    /// RK4 on the dynamics crate: the oracle.
    Analytic,
}

/// A drive parameter's key and its allowed range (link-side units, as in
/// `xpdcs_plant::DriveParams`).
type DriveKey = (&'static str, Bound);

pub const DRIVE_KEYS: [DriveKey; 10] = [
    (
        "torque_limit",
        Bound::new(
            1e-3,
            1e7,
            "N m",
            "the link-side torque limit; inf (the default) for none",
        ),
    ),
    (
        "gear_ratio",
        Bound::new(1.0, 1e4, "", "N:1, 1 for direct drive"),
    ),
    (
        "rotor_inertia",
        Bound::new(
            0.0,
            10.0,
            "kg m^2",
            "motor-side rotor inertia; needs a stiffness when geared",
        ),
    ),
    (
        "viscous",
        Bound::new(0.0, 1e5, "N m s/rad", "viscous friction"),
    ),
    ("coulomb", Bound::new(0.0, 1e5, "N m", "Coulomb friction")),
    (
        "backlash",
        Bound::new(0.0, 0.1, "rad", "half-width of the gear's dead zone"),
    ),
    (
        "stiffness",
        Bound::new(0.0, 1e9, "N m/rad", "gear stiffness at the link"),
    ),
    (
        "damping",
        Bound::new(0.0, 1e6, "N m s/rad", "gear damping at the link"),
    ),
    (
        "ripple",
        Bound::new(0.0, 0.5, "", "torque ripple as a fraction of the torque"),
    ),
    (
        "ripple_cycles",
        Bound::new(
            0.0,
            1e4,
            "per rev",
            "ripple cycles per revolution of the joint",
        ),
    ),
];

/// A drive's table: a preset to start from, then any of [`DRIVE_KEYS`] over it.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DriveTable {
    #[serde(default)]
    pub preset: Option<Spanned<String>>,
    pub torque_limit: Option<Spanned<f64>>,
    pub gear_ratio: Option<Spanned<f64>>,
    pub rotor_inertia: Option<Spanned<f64>>,
    pub viscous: Option<Spanned<f64>>,
    pub coulomb: Option<Spanned<f64>>,
    pub backlash: Option<Spanned<f64>>,
    pub stiffness: Option<Spanned<f64>>,
    pub damping: Option<Spanned<f64>>,
    pub ripple: Option<Spanned<f64>>,
    pub ripple_cycles: Option<Spanned<f64>>,
}

/// A drive: a preset's name, or a table (optionally starting from a preset).
#[derive(Debug, Clone)]
pub enum DriveSpec {
    Preset(String),
    Table(Box<DriveTable>),
}

impl<'de> Deserialize<'de> for DriveSpec {
    // By hand rather than `untagged`, so that a table's own errors (an unknown key, a string
    // for a number) reach the user instead of "did not match any variant".
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct Spec;
        impl<'de> serde::de::Visitor<'de> for Spec {
            type Value = DriveSpec;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                write!(
                    f,
                    "a drive preset ({}) or a table of drive parameters",
                    DriveParams::PRESETS.join(", ")
                )
            }
            fn visit_str<E: serde::de::Error>(self, v: &str) -> Result<DriveSpec, E> {
                Ok(DriveSpec::Preset(v.to_string()))
            }
            fn visit_map<A: serde::de::MapAccess<'de>>(
                self,
                map: A,
            ) -> Result<DriveSpec, A::Error> {
                DriveTable::deserialize(serde::de::value::MapAccessDeserializer::new(map))
                    .map(|t| DriveSpec::Table(Box::new(t)))
            }
        }
        d.deserialize_any(Spec)
    }
}

/// Encoder counts per revolution: 0 is exact.
pub const COUNTS_PER_REV: Bound = Bound::new(
    0.0,
    1e9,
    "counts/rev",
    "0 is exact; an encoder has at least 1 count per revolution",
);
pub const VELOCITY_CUTOFF_HZ: Bound = Bound::new(0.0, 1e6, "Hz", "0 is the true velocity");
pub const SENSOR_DELAY_S: Bound = Bound::new(0.0, 1.0, "s", "0 is no delay");

#[derive(Debug, Clone, Deserialize)]
#[serde(
    deny_unknown_fields,
    expecting = "a sensor table, e.g. { counts_per_rev = 376000.0, velocity_cutoff_hz = 200.0, delay_s = 0.0 }"
)]
pub struct SensorTable {
    pub counts_per_rev: Option<Spanned<f64>>,
    pub velocity_cutoff_hz: Option<Spanned<f64>>,
    pub delay_s: Option<Spanned<f64>>,
}

pub const PAYLOAD_MASS_KG: Bound = Bound::new(1e-3, 1e4, "kg", "the payload's mass");
pub const PAYLOAD_ATTACH_S: Bound = Bound::new(
    0.0,
    1e6,
    "s",
    "when the tool picks it up, from the run's start",
);
pub const PAYLOAD_XYZ_M: Bound = Bound::new(
    -100.0,
    100.0,
    "m",
    "a position in the last moving link's frame",
);

#[derive(Debug, Clone, Deserialize)]
#[serde(
    deny_unknown_fields,
    expecting = "a payload table, e.g. { mass_kg = 2.0, attach_s = 5.0 }"
)]
pub struct PayloadTable {
    pub mass_kg: Spanned<f64>,
    pub attach_s: Spanned<f64>,
    /// In the last moving link's frame; default: the tool frame (the last URDF link).
    pub link_xyz: Option<Spanned<[f64; 3]>>,
}

/// Integration substeps per control period.
pub const SUBSTEPS: std::ops::RangeInclusive<usize> = 1..=1000;

/// Simulated seconds of a run (its memory is checked against the topology's rate too).
pub const DURATION_S: Bound = Bound::new(1e-3, 1e6, "s", "a run's simulated seconds");

/// `[plant]`.
#[derive(Debug, Clone, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct PlantConfig {
    #[serde(default)]
    pub model: ModelName,
    pub substeps: Option<Spanned<usize>>,
    pub gravity: Option<bool>,
    #[serde(default)]
    pub drives: BTreeMap<String, Spanned<DriveSpec>>,
    #[serde(default)]
    pub sensors: BTreeMap<String, Spanned<SensorTable>>,
    pub payload: Option<PayloadTable>,
}

/// The whole experiment file.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ExperimentConfig {
    /// The URDF, relative to the experiment file.
    pub robot: Option<Spanned<String>>,
    pub duration_s: Option<Spanned<f64>>,
    pub controller: ControllerConfig,
    pub reference: ReferenceConfig,
    #[serde(default)]
    pub plant: PlantConfig,
    /// The actuators' safety monitor and the controller's policy for a missing state.
    #[serde(default)]
    pub safety: crate::safety::SafetyTable,
    /// The fault schedule, `[[fault]]` tables.
    #[serde(default)]
    pub fault: Vec<crate::faults::FaultTable>,
    /// A grid of variations for `xpdcs sweep`: accepted here so that a sweep's file is an
    /// experiment too; xpdcs-sweep reads it from the file itself, a run ignores it.
    #[expect(dead_code, reason = "parsed to be accepted, read by xpdcs-sweep")]
    pub sweep: Option<toml::Table>,
}

/// An experiment bound to its robot: everything a run needs besides the topology.
#[derive(Debug, Clone)]
pub struct Experiment {
    pub source: PathBuf,
    pub robot_path: PathBuf,
    pub robot: Robot,
    pub duration_s: f64,
    pub controller: Controller,
    pub reference: Reference,
    pub plant: PlantSettings,
    pub safety: crate::safety::Safety,
    /// Checked against their bounds; the plan resolves their targets.
    pub faults: Vec<crate::faults::FaultSpec>,
    /// The file's text, kept for the log's attachments (and the plan's located errors).
    pub text: String,
}

fn joint_index(
    src: &Source,
    robot: &Robot,
    key: &str,
    name: &str,
    span: Option<std::ops::Range<usize>>,
) -> Result<usize, ConfigError> {
    robot.joint_index(name).ok_or_else(|| {
        src.error(
            span,
            key,
            format!("robot '{}' has no joint '{name}'", robot.name),
            format!(
                "name one of: {}",
                robot.joint_names().collect::<Vec<_>>().join(", ")
            ),
        )
    })
}

impl PlantConfig {
    pub fn build(&self, src: &Source, robot: &Robot) -> Result<PlantSettings, ConfigError> {
        let n = robot.dof();
        let mut settings = PlantSettings::ideal(n);
        settings.model = match self.model {
            ModelName::Rapier => ArmModel::Rapier,
            ModelName::RapierEuler => ArmModel::RapierEuler,
            ModelName::Analytic => ArmModel::Analytic,
        };
        if let Some(s) = &self.substeps {
            if !SUBSTEPS.contains(s.get_ref()) {
                return Err(src.error(
                    span_of(s),
                    "plant.substeps",
                    format!(
                        "{} is out of range: allowed {} to {}",
                        s.get_ref(),
                        SUBSTEPS.start(),
                        SUBSTEPS.end()
                    ),
                    format!("{DEFAULT_SUBSTEPS} is the measured default"),
                ));
            }
            settings.substeps = *s.get_ref();
        }
        settings.gravity = self.gravity.unwrap_or(true);
        for (name, spec) in &self.drives {
            let key = format!("plant.drives.{name}");
            let j = joint_index(src, robot, &key, name, span_of(spec))?;
            settings.drives[j] = drive(src, &key, spec)?;
        }
        for (name, table) in &self.sensors {
            let key = format!("plant.sensors.{name}");
            let j = joint_index(src, robot, &key, name, span_of(table))?;
            let t = table.get_ref();
            let value = |field: &str, v: &Option<Spanned<f64>>, bound: &Bound| match v {
                Some(v) => src.within(&format!("{key}.{field}"), v, bound),
                None => Ok(0.0),
            };
            let counts_per_rev = value("counts_per_rev", &t.counts_per_rev, &COUNTS_PER_REV)?;
            if counts_per_rev > 0.0 && counts_per_rev < 1.0 {
                let span = t.counts_per_rev.as_ref().and_then(span_of);
                return Err(src.error(
                    span,
                    format!("{key}.counts_per_rev"),
                    format!(
                        "{} counts per revolution is less than one count",
                        xpdcs_toml::readable(counts_per_rev)
                    ),
                    COUNTS_PER_REV.hint,
                ));
            }
            settings.sensors[j] = SensorParams {
                counts_per_rev,
                velocity_cutoff_hz: value(
                    "velocity_cutoff_hz",
                    &t.velocity_cutoff_hz,
                    &VELOCITY_CUTOFF_HZ,
                )?,
                delay_s: value("delay_s", &t.delay_s, &SENSOR_DELAY_S)?,
            };
        }
        if let Some(p) = &self.payload {
            let mass = src.within("plant.payload.mass_kg", &p.mass_kg, &PAYLOAD_MASS_KG)?;
            let attach_s = src.within("plant.payload.attach_s", &p.attach_s, &PAYLOAD_ATTACH_S)?;
            let position = match &p.link_xyz {
                Some(xyz) => {
                    for v in xyz.get_ref() {
                        src.bounded("plant.payload.link_xyz", span_of(xyz), *v, &PAYLOAD_XYZ_M)?;
                    }
                    Vector3::from(*xyz.get_ref())
                }
                None => tool_position(robot),
            };
            settings.payload = Some(Payload {
                mass_kg: mass,
                position,
                attach_s,
            });
        }
        Ok(settings)
    }
}

/// One joint's drive: a preset, or a table of parameters over a preset, each in its range.
fn drive(src: &Source, key: &str, spec: &Spanned<DriveSpec>) -> Result<DriveParams, ConfigError> {
    let preset = |p: &str, span| {
        DriveParams::preset(p).ok_or_else(|| {
            src.error(
                span,
                key,
                format!("unknown drive preset '{p}'"),
                format!("use one of: {}", DriveParams::PRESETS.join(", ")),
            )
        })
    };
    let t = match spec.get_ref() {
        DriveSpec::Preset(p) => return preset(p, span_of(spec)),
        DriveSpec::Table(t) => t,
    };
    let mut d = match &t.preset {
        Some(p) => preset(p.get_ref(), span_of(p))?,
        None => DriveParams::IDEAL,
    };
    let fields = [
        (&t.torque_limit, &mut d.torque_limit),
        (&t.gear_ratio, &mut d.gear_ratio),
        (&t.rotor_inertia, &mut d.rotor_inertia),
        (&t.viscous, &mut d.viscous),
        (&t.coulomb, &mut d.coulomb),
        (&t.backlash, &mut d.backlash),
        (&t.stiffness, &mut d.stiffness),
        (&t.damping, &mut d.damping),
        (&t.ripple, &mut d.ripple),
        (&t.ripple_cycles, &mut d.ripple_cycles),
    ];
    for ((value, slot), (name, bound)) in fields.into_iter().zip(&DRIVE_KEYS) {
        if let Some(v) = value {
            // inf is how a file says "no torque limit".
            let unlimited = *name == "torque_limit" && *v.get_ref() == f64::INFINITY;
            *slot = if unlimited {
                f64::INFINITY
            } else {
                src.within(&format!("{key}.{name}"), v, bound)?
            };
        }
    }
    if d.is_two_mass() && d.stiffness <= 0.0 {
        return Err(src.error(
            span_of(spec),
            key,
            "a geared drive with rotor inertia needs a gear stiffness",
            "add stiffness = <N m/rad at the link>, e.g. 3.0e4 as in the fanuc-47 preset, or set rotor_inertia = 0.0",
        ));
    }
    Ok(d)
}

/// The last URDF link's origin in the last moving body's frame (the tool flange).
pub fn tool_position(robot: &Robot) -> Vector3<f64> {
    let last_body = robot.dof() - 1;
    robot
        .links
        .iter()
        .rev()
        .find(|l| l.body == Some(last_body))
        .map_or(Vector3::zeros(), |l| l.offset.translation.vector)
}

/// The shipped robot with `joints` joints, for files that name none.
pub fn default_robot_file(joints: usize) -> Option<&'static str> {
    match joints {
        2 => Some("gmf_a500.urdf"),
        3 => Some("planar3.urdf"),
        6 => Some("puma560.urdf"),
        _ => None,
    }
}

impl Experiment {
    /// Read an experiment file; `robot_override` replaces its `robot`, `law` its
    /// controller's law (keeping the gains: the paper compares laws at equal gains). Laws are
    /// built from `laws`, which must know the file's law and `law`.
    pub fn load(
        path: &Path,
        robot_override: Option<&Path>,
        law: Option<&str>,
        laws: &Laws,
    ) -> Result<Experiment, ConfigError> {
        let text = xpdcs_toml::read(path, "experiment configs ship in configs/")?;
        Experiment::parse(path, text, robot_override, law, laws)
    }

    /// An experiment from `text`, as if read from `path` (which places its robot).
    pub fn parse(
        path: &Path,
        text: String,
        robot_override: Option<&Path>,
        law: Option<&str>,
        laws: &Laws,
    ) -> Result<Experiment, ConfigError> {
        let src = Source { path, text: &text };
        let cfg: ExperimentConfig = src.parse().map_err(|e| {
            if src.has_top_level(&["node", "link", "protocol"]) {
                src.error(
                    None,
                    "",
                    "this is a topology file, not an experiment config",
                    "give it as the first argument, and an experiment (see configs/) with --config",
                )
            } else {
                e
            }
        })?;
        let (robot_path, robot) = cfg.robot(path, &src, robot_override)?;
        let duration_s = match &cfg.duration_s {
            Some(d) => src.within("duration_s", d, &DURATION_S)?,
            None => 10.0,
        };
        Ok(Experiment {
            source: path.to_path_buf(),
            controller: cfg.controller.build(&src, &robot, laws, law)?,
            reference: cfg.reference.build(&src, &robot)?,
            plant: cfg.plant.build(&src, &robot)?,
            safety: crate::safety::Safety::from_table(&cfg.safety, &src, &robot)?,
            faults: crate::faults::specs(&cfg.fault, &src)?,
            duration_s,
            robot_path,
            robot,
            text,
        })
    }

    /// Call `f` with the [`LawSetup`] that the experiment file at `path` gives its law: what
    /// the law's factory sees in a run. For a law's own tests (e.g. to build it directly and
    /// count its operations).
    pub fn with_law_setup<T>(
        path: &Path,
        f: impl FnOnce(&LawSetup) -> T,
    ) -> Result<T, ConfigError> {
        let text = xpdcs_toml::read(path, "experiment configs ship in configs/")?;
        let src = Source { path, text: &text };
        let cfg: ExperimentConfig = src.parse()?;
        let (_, robot) = cfg.robot(path, &src, None)?;
        cfg.controller.with_setup(&src, &robot, f)
    }
}

impl ExperimentConfig {
    /// The robot file (relative to the experiment's `path`, or `robot_override`), loaded.
    fn robot(
        &self,
        path: &Path,
        src: &Source,
        robot_override: Option<&Path>,
    ) -> Result<(PathBuf, Robot), ConfigError> {
        let cfg = self;
        let dir = path.parent().unwrap_or(Path::new("."));
        let robot_path = match (robot_override, &cfg.robot) {
            (Some(p), _) => p.to_path_buf(),
            (None, Some(r)) => dir.join(r.get_ref()),
            (None, None) => dir.join("robots").join("gmf_a500.urdf"),
        };
        let robot = Robot::from_urdf_file(&robot_path).map_err(|e| {
            let span = cfg.robot.as_ref().and_then(span_of);
            src.error(
                span,
                "robot",
                e.to_string(),
                "robot is a URDF path relative to this file",
            )
        })?;
        // A robot given on the command line whose joints are not the file's: say that first,
        // rather than the first joint without gains.
        if let Some(path) = robot_override {
            let written: Vec<&str> = cfg.controller.gains.keys().map(String::as_str).collect();
            let mut joints: Vec<&str> = robot.joint_names().collect();
            joints.sort_unstable();
            if written != joints {
                return Err(src.error(
                    None,
                    "",
                    format!(
                        "--robot {} has the joints {}, but this experiment is written for {}",
                        path.display(),
                        robot.joint_names().collect::<Vec<_>>().join(", "),
                        written.join(", ")
                    ),
                    "--robot replaces the arm of an experiment written for the same joint names; give a config for that robot with --config",
                ));
            }
        }
        Ok((robot_path, robot))
    }
}
