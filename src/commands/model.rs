//! `xpdcs model`: print a robot's chain and its dynamics at one state.

use std::fmt::Write as _;
use std::path::PathBuf;

use clap::{Args, ValueEnum};
use serde_json::json;
use xpdcs_dynamics::{Gravity, PARAMETERS_PER_BODY, Robot};

use super::{CliError, JointVector, parse_vector};

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum OnOff {
    On,
    Off,
}

#[derive(Debug, Args)]
pub struct ModelArgs {
    /// The robot's URDF file (plain URDF; expand xacro first).
    pub urdf: PathBuf,
    /// Joint positions, comma-separated, in chain order (rad or m). Default: zeros.
    #[arg(long, value_parser = parse_vector, allow_hyphen_values = true)]
    pub q: Option<JointVector>,
    /// Joint velocities, comma-separated. Default: zeros.
    #[arg(long, value_parser = parse_vector, allow_hyphen_values = true)]
    pub qd: Option<JointVector>,
    /// Joint accelerations for the RNEA torque, comma-separated. Default: zeros.
    #[arg(long, value_parser = parse_vector, allow_hyphen_values = true)]
    pub qdd: Option<JointVector>,
    /// Include gravity (0, 0, -9.80665) m/s^2 in the base frame.
    #[arg(long, value_enum, default_value_t = OnOff::On)]
    pub gravity: OnOff,
    /// Print one JSON object instead of tables.
    #[arg(long)]
    pub json: bool,
}

/// The dynamics of one state, computed once and printed as text or JSON.
struct Evaluation {
    q: Vec<f64>,
    qd: Vec<f64>,
    qdd: Vec<f64>,
    mass_matrix: Vec<Vec<f64>>,
    bias: Vec<f64>,
    gravity: Vec<f64>,
    rnea: Vec<f64>,
    regressor_shape: (usize, usize),
}

fn state_vector(
    robot: &Robot,
    flag: &str,
    given: &Option<JointVector>,
) -> Result<Vec<f64>, CliError> {
    let n = robot.dof();
    match given {
        None => Ok(vec![0.0; n]),
        Some(JointVector(v)) if v.len() == n => Ok(v.clone()),
        Some(JointVector(v)) => Err(CliError::Input(format!(
            "--{flag} has {} value(s) but robot '{}' has {n} joints ({}); give one value per joint in that order",
            v.len(),
            robot.name,
            robot.joint_names().collect::<Vec<_>>().join(", ")
        ))),
    }
}

fn evaluate(robot: &Robot, args: &ModelArgs) -> Result<Evaluation, CliError> {
    let n = robot.dof();
    let q = state_vector(robot, "q", &args.q)?;
    let qd = state_vector(robot, "qd", &args.qd)?;
    let qdd = state_vector(robot, "qdd", &args.qdd)?;
    let gravity = match args.gravity {
        OnOff::On => Gravity::On,
        OnOff::Off => Gravity::Off,
    };
    let mut ws = robot.workspace();
    let mut m = xpdcs_dynamics::nalgebra::DMatrix::zeros(n, n);
    robot.mass_matrix(&mut ws, &q, &mut m);
    let mut bias = vec![0.0; n];
    robot.bias_torques(&mut ws, &q, &qd, &mut bias);
    let mut g = vec![0.0; n];
    if gravity == Gravity::On {
        robot.gravity_torques(&mut ws, &q, &mut g);
    }
    let mut rnea = vec![0.0; n];
    robot.rnea(&mut ws, &q, &qd, &qdd, gravity, &mut rnea);
    Ok(Evaluation {
        mass_matrix: (0..n)
            .map(|i| (0..n).map(|j| m[(i, j)]).collect())
            .collect(),
        q,
        qd,
        qdd,
        bias,
        gravity: g,
        rnea,
        regressor_shape: (n, PARAMETERS_PER_BODY * n),
    })
}

pub fn run(args: &ModelArgs) -> Result<(), CliError> {
    let robot = Robot::from_urdf_file(&args.urdf)?;
    let eval = evaluate(&robot, args)?;
    let mut results = [&eval.bias, &eval.gravity, &eval.rnea]
        .into_iter()
        .flatten()
        .chain(eval.mass_matrix.iter().flatten());
    if results.any(|v| !v.is_finite()) {
        return Err(CliError::Run(format!(
            "the dynamics of '{}' at this state are not finite (its masses, lengths or the state overflow double precision); nothing is printed",
            robot.name
        )));
    }
    if args.json {
        outln!("{}", to_json(&robot, &eval, args.gravity == OnOff::On));
    } else {
        out!("{}", to_text(&robot, &eval, args.gravity == OnOff::On));
    }
    Ok(())
}

fn finite_or_null(v: f64) -> serde_json::Value {
    if v.is_finite() {
        json!(v)
    } else {
        serde_json::Value::Null
    }
}

fn to_json(robot: &Robot, e: &Evaluation, gravity_on: bool) -> String {
    let chain: Vec<_> = robot
        .joints
        .iter()
        .map(|j| {
            json!({
                "name": j.name,
                "type": j.kind.as_str(),
                "parent_link": j.parent_link,
                "child_link": j.child_link,
                "axis": [j.axis.x, j.axis.y, j.axis.z],
                "lower": j.limits.map(|l| finite_or_null(l.lower)),
                "upper": j.limits.map(|l| finite_or_null(l.upper)),
                "effort": j.limits.map(|l| l.effort),
                "velocity": j.limits.map(|l| l.velocity),
                "body_mass": j.body_mass(),
            })
        })
        .collect();
    let doc = json!({
        "robot": robot.name,
        "file": robot.source.display().to_string(),
        "dof": robot.dof(),
        "joints": robot.joint_names().collect::<Vec<_>>(),
        "chain": chain,
        "links": robot.links.iter().map(|l| l.name.as_str()).collect::<Vec<_>>(),
        "moving_mass": robot.moving_mass(),
        "gravity_enabled": gravity_on,
        "q": e.q,
        "qd": e.qd,
        "qdd": e.qdd,
        "mass_matrix": e.mass_matrix,
        "bias": e.bias,
        "gravity": e.gravity,
        "rnea": e.rnea,
        "regressor": { "rows": e.regressor_shape.0, "cols": e.regressor_shape.1,
                       "parameters_per_body": PARAMETERS_PER_BODY },
    });
    serde_json::to_string_pretty(&doc).expect("a JSON value always serializes")
}

fn row(values: &[f64]) -> String {
    let cells: Vec<String> = values.iter().map(|v| format!("{v:>12.6}")).collect();
    format!("[{} ]", cells.join(""))
}

fn to_text(robot: &Robot, e: &Evaluation, gravity_on: bool) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "robot '{}' from {}: {} DoF, moving mass {:.3} kg, base link '{}'",
        robot.name,
        robot.source.display(),
        robot.dof(),
        robot.moving_mass(),
        robot.base_link
    );
    let _ = writeln!(
        s,
        "\n  #  {:<12} {:<11} {:<22} {:<22} {:>9} {:>9} {:>10}",
        "joint", "type", "axis", "limits", "effort", "velocity", "body mass"
    );
    for (i, j) in robot.joints.iter().enumerate() {
        let unit = if j.kind.is_rotational() { "rad" } else { "m" };
        let (limits, effort, velocity) = match j.limits {
            Some(l) if l.lower.is_finite() => (
                format!("[{:.3}, {:.3}] {unit}", l.lower, l.upper),
                format!("{:.1}", l.effort),
                format!("{:.2}", l.velocity),
            ),
            Some(l) => (
                "unbounded".into(),
                format!("{:.1}", l.effort),
                format!("{:.2}", l.velocity),
            ),
            None => ("unbounded".into(), "-".into(), "-".into()),
        };
        let axis = format!("({:.3}, {:.3}, {:.3})", j.axis.x, j.axis.y, j.axis.z);
        let _ = writeln!(
            s,
            "  {i}  {:<12} {:<11} {:<22} {:<22} {:>9} {:>9} {:>7.3} kg",
            j.name,
            j.kind.as_str(),
            axis,
            limits,
            effort,
            velocity,
            j.body_mass()
        );
    }
    let names: Vec<&str> = robot.links.iter().map(|l| l.name.as_str()).collect();
    let _ = writeln!(s, "\n  links: {}", names.join(" -> "));
    let _ = writeln!(
        s,
        "\nstate (gravity {}):\n  q   = {}\n  qd  = {}\n  qdd = {}",
        if gravity_on { "on" } else { "off" },
        row(&e.q),
        row(&e.qd),
        row(&e.qdd)
    );
    let _ = writeln!(s, "\nM(q), kg m^2:");
    for r in &e.mass_matrix {
        let _ = writeln!(s, "  {}", row(r));
    }
    let _ = writeln!(s, "\nC(q,qd) qd  = {}", row(&e.bias));
    let _ = writeln!(s, "g(q)        = {}", row(&e.gravity));
    let _ = writeln!(s, "RNEA torque = {}   (M qdd + C qd + g)", row(&e.rnea));
    let _ = writeln!(
        s,
        "\nregressor Y(q,qd,qdd): {} x {} ({} inertial parameters per body, tau = Y theta)",
        e.regressor_shape.0, e.regressor_shape.1, PARAMETERS_PER_BODY
    );
    s
}
