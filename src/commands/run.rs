//! `xpdcs run`: an experiment on a topology, with every transputer an actor.

use std::path::{Path, PathBuf};

use clap::{Args, ValueEnum};
use xpdcs_runtime::config::LawName;
use xpdcs_runtime::{Experiment, IsolationMode, Pacing, RunOptions};
use xpdcs_topology::Topology;

use super::CliError;
use super::check::LawArg;

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum IsolationArg {
    /// Every actor stepped in a fixed order on one thread.
    Inline,
    /// A thread per actor.
    Thread,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum PacingArg {
    /// As fast as the host allows.
    Fast,
    /// Sleep to absolute deadlines at the topology's rate; measure jitter and overruns.
    Realtime,
}

#[derive(Debug, Args)]
pub struct RunArgs {
    /// The topology file (see topologies/).
    pub topology: PathBuf,
    /// The experiment: robot, controller, reference, plant. Default: configs/fig4.toml, the
    /// paper's figure 4 experiment on the GMF A-500.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Replace the config's control law (its gains stay: the paper compares at equal gains).
    #[arg(long, value_enum)]
    pub controller: Option<LawArg>,
    /// Simulated seconds (default: the config's duration_s).
    #[arg(long, allow_negative_numbers = true)]
    pub duration: Option<f64>,
    /// How actors map onto the host.
    #[arg(long, value_enum, default_value_t = IsolationArg::Inline)]
    pub isolation: IsolationArg,
    /// Release cycles as fast as possible, or at the topology's rate in wall time.
    #[arg(long, value_enum, default_value_t = PacingArg::Fast)]
    pub pacing: PacingArg,
    /// Replace the config's robot (a URDF file).
    #[arg(long)]
    pub robot: Option<PathBuf>,
    /// Print the summary as one JSON object.
    #[arg(long)]
    pub json: bool,
}

const DEFAULT_CONFIG: &str = "configs/fig4.toml";

pub fn run(args: &RunArgs) -> Result<(), CliError> {
    let config = args
        .config
        .clone()
        .unwrap_or_else(|| PathBuf::from(DEFAULT_CONFIG));
    if args.config.is_none() && !Path::new(DEFAULT_CONFIG).exists() {
        return Err(CliError::Input(format!(
            "{DEFAULT_CONFIG} not found (run from the repository root, or pass --config FILE)"
        )));
    }
    if let Some(d) = args.duration
        && !(d.is_finite() && d > 0.0)
    {
        return Err(CliError::Input(format!(
            "--duration must be a positive number of seconds, got {d}"
        )));
    }
    let law = args.controller.map(|l| match l {
        LawArg::Pd => LawName::Pd,
        LawArg::Nlct => LawName::Nlct,
        LawArg::Anlct => LawName::Anlct,
    });
    let experiment = Experiment::load(&config, args.robot.as_deref(), law)
        .map_err(|e| CliError::Input(e.to_string()))?;
    let topology = Topology::load(&args.topology).map_err(|e| CliError::Input(e.to_string()))?;
    let names: Vec<&str> = experiment.robot.joint_names().collect();
    let bound = topology
        .bind(&names)
        .map_err(|e| CliError::Input(e.to_string()))?;
    let options = RunOptions {
        isolation: match args.isolation {
            IsolationArg::Inline => IsolationMode::Inline,
            IsolationArg::Thread => IsolationMode::Thread,
        },
        pacing: match args.pacing {
            PacingArg::Fast => Pacing::Fast,
            PacingArg::Realtime => Pacing::Realtime,
        },
        duration_s: args.duration,
    };
    if !args.json {
        let duration = args.duration.unwrap_or(experiment.duration_s);
        eprintln!(
            "running {} on {} for {duration} s ({} cycles, {} isolation, {} pacing)...",
            experiment.controller.kind().as_str(),
            args.topology.display(),
            (duration * bound.topology.rate_hz).round(),
            options.isolation.as_str(),
            options.pacing.as_str()
        );
    }
    let outcome = xpdcs_runtime::run(bound, &experiment, options)
        .map_err(|e| CliError::Run(e.to_string()))?;
    if args.json {
        println!(
            "{}",
            serde_json::to_string_pretty(&outcome.summary).expect("a summary serializes")
        );
    } else {
        print!("{}", outcome.summary.to_text());
    }
    Ok(())
}
