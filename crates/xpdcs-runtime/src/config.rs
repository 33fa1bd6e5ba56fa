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
//! ```

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::Deserialize;
pub use xpdcs_control::config::LawName;
use xpdcs_control::config::{ControllerConfig, ReferenceConfig};
use xpdcs_control::{Controller, Reference};
use xpdcs_dynamics::Robot;
use xpdcs_dynamics::nalgebra::Vector3;
use xpdcs_plant::{ArmModel, DEFAULT_SUBSTEPS, DriveParams, Payload, PlantSettings, SensorParams};
use xpdcs_toml::{ConfigError, Source, Spanned, span_of};

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum ModelName {
    #[default]
    Rapier,
    Analytic,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DriveTable {
    #[serde(default)]
    pub preset: Option<String>,
    pub torque_limit: Option<f64>,
    pub gear_ratio: Option<f64>,
    pub rotor_inertia: Option<f64>,
    pub viscous: Option<f64>,
    pub coulomb: Option<f64>,
    pub backlash: Option<f64>,
    pub stiffness: Option<f64>,
    pub damping: Option<f64>,
    pub ripple: Option<f64>,
    pub ripple_cycles: Option<f64>,
}

/// A drive: a preset's name, or a table (optionally starting from a preset).
#[derive(Debug, Clone, Deserialize)]
#[serde(untagged)]
pub enum DriveSpec {
    Preset(String),
    Table(DriveTable),
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SensorTable {
    #[serde(default)]
    pub counts_per_rev: f64,
    #[serde(default)]
    pub velocity_cutoff_hz: f64,
    #[serde(default)]
    pub delay_s: f64,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PayloadTable {
    pub mass_kg: Spanned<f64>,
    pub attach_s: f64,
    /// In the last moving link's frame; default: the tool frame (the last URDF link).
    pub link_xyz: Option<[f64; 3]>,
}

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
    /// A grid of variations for `xpdcs sweep` (read by xpdcs-sweep; a run ignores it).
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
    /// The file's text, kept for the log's attachments.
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
            ModelName::Analytic => ArmModel::Analytic,
        };
        if let Some(s) = &self.substeps {
            if *s.get_ref() == 0 {
                return Err(src.error(
                    span_of(s),
                    "plant.substeps",
                    "must be at least 1",
                    format!("{DEFAULT_SUBSTEPS} is the measured default"),
                ));
            }
            settings.substeps = *s.get_ref();
        }
        settings.gravity = self.gravity.unwrap_or(true);
        for (name, spec) in &self.drives {
            let key = format!("plant.drives.{name}");
            let j = joint_index(src, robot, &key, name, span_of(spec))?;
            let preset = |p: &str| {
                DriveParams::preset(p).ok_or_else(|| {
                    src.error(
                        span_of(spec),
                        &key,
                        format!("unknown drive preset '{p}'"),
                        format!("use one of: {}", DriveParams::PRESETS.join(", ")),
                    )
                })
            };
            settings.drives[j] = match spec.get_ref() {
                DriveSpec::Preset(p) => preset(p)?,
                DriveSpec::Table(t) => {
                    let mut d = match &t.preset {
                        Some(p) => preset(p)?,
                        None => DriveParams::IDEAL,
                    };
                    let fields = [
                        (t.torque_limit, &mut d.torque_limit),
                        (t.gear_ratio, &mut d.gear_ratio),
                        (t.rotor_inertia, &mut d.rotor_inertia),
                        (t.viscous, &mut d.viscous),
                        (t.coulomb, &mut d.coulomb),
                        (t.backlash, &mut d.backlash),
                        (t.stiffness, &mut d.stiffness),
                        (t.damping, &mut d.damping),
                        (t.ripple, &mut d.ripple),
                        (t.ripple_cycles, &mut d.ripple_cycles),
                    ];
                    for (value, slot) in fields {
                        if let Some(v) = value {
                            *slot = v;
                        }
                    }
                    d
                }
            };
        }
        for (name, table) in &self.sensors {
            let key = format!("plant.sensors.{name}");
            let j = joint_index(src, robot, &key, name, span_of(table))?;
            let t = table.get_ref();
            if [t.counts_per_rev, t.velocity_cutoff_hz, t.delay_s]
                .iter()
                .any(|v| !v.is_finite() || *v < 0.0)
            {
                return Err(src.error(
                    span_of(table),
                    &key,
                    "sensor values must be >= 0",
                    "0 means exact (no quantization, true velocity, no delay)",
                ));
            }
            settings.sensors[j] = SensorParams {
                counts_per_rev: t.counts_per_rev,
                velocity_cutoff_hz: t.velocity_cutoff_hz,
                delay_s: t.delay_s,
            };
        }
        if let Some(p) = &self.payload {
            let mass = src.positive("plant.payload.mass_kg", &p.mass_kg)?;
            let position = match p.link_xyz {
                Some(xyz) => Vector3::from(xyz),
                None => tool_position(robot),
            };
            settings.payload = Some(Payload {
                mass_kg: mass,
                position,
                attach_s: p.attach_s,
            });
        }
        Ok(settings)
    }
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
    /// controller's law (keeping the gains: the paper compares laws at equal gains).
    pub fn load(
        path: &Path,
        robot_override: Option<&Path>,
        law: Option<LawName>,
    ) -> Result<Experiment, ConfigError> {
        let text = xpdcs_toml::read(path, "experiment configs ship in configs/")?;
        Experiment::parse(path, text, robot_override, law)
    }

    /// An experiment from `text`, as if read from `path` (which places its robot).
    pub fn parse(
        path: &Path,
        text: String,
        robot_override: Option<&Path>,
        law: Option<LawName>,
    ) -> Result<Experiment, ConfigError> {
        let src = Source { path, text: &text };
        let mut cfg: ExperimentConfig = src.parse()?;
        if let Some(law) = law {
            cfg.controller.law = law;
        }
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
        let duration_s = match &cfg.duration_s {
            Some(d) => src.positive("duration_s", d)?,
            None => 10.0,
        };
        Ok(Experiment {
            source: path.to_path_buf(),
            controller: cfg.controller.build(&src, &robot)?,
            reference: cfg.reference.build(&src, &robot)?,
            plant: cfg.plant.build(&src, &robot)?,
            duration_s,
            robot_path,
            robot,
            text,
        })
    }
}
