//! `xpdcs run`: an experiment on a topology, with every transputer an actor.

use std::path::{Path, PathBuf};

use clap::{Args, ValueEnum};
use xpdcs_control::Laws;
use xpdcs_runtime::{Experiment, IsolationMode, Pacing, Progress, RunError, RunOptions};
use xpdcs_topology::{BoundTopology, Topology};

use super::CliError;

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum IsolationArg {
    /// Every actor stepped in a fixed order on one thread.
    Inline,
    /// A thread per actor.
    Thread,
    /// An OS process per transputer (`xpdcs node`), supervised by this one.
    Process,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum PacingArg {
    /// As fast as the host allows.
    Fast,
    /// Sleep to absolute deadlines at the topology's rate; measure jitter and overruns.
    Realtime,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum LogEncodingArg {
    Protobuf,
    Json,
}

#[derive(Debug, Args)]
pub struct RunArgs {
    /// The topology file (see topologies/).
    pub topology: PathBuf,
    /// The experiment: robot, controller, reference, plant. Default: configs/fig4.toml, the
    /// paper's figure 4 experiment on the GMF A-500.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Replace the config's control law with a registered one (its gains stay: the paper
    /// compares laws at equal gains) [default: the config's law].
    #[arg(long, visible_alias = "controller")]
    pub law: Option<String>,
    /// Simulated seconds (default: the config's duration_s).
    #[arg(long, allow_negative_numbers = true)]
    pub duration: Option<f64>,
    /// How actors map onto the host.
    #[arg(long, value_enum, default_value_t = IsolationArg::Inline)]
    pub isolation: IsolationArg,
    /// Release cycles as fast as possible, or at the topology's rate in wall time (realtime:
    /// the run asks for SCHED_FIFO and locked memory, and its summary says what it got).
    #[arg(long, value_enum, default_value_t = PacingArg::Fast)]
    pub pacing: PacingArg,
    /// Replace the config's robot (a URDF file).
    #[arg(long)]
    pub robot: Option<PathBuf>,
    /// Write an MCAP log of the run (/joint_states: per sample, the joints' true and measured
    /// states, reference, tracking error, torques and the period's schedule; /tf and the
    /// robot description; the end-of-run summary) for Foxglove, Lichtblick or PlotJuggler.
    #[arg(long, value_name = "FILE.mcap")]
    pub out: Option<PathBuf>,
    /// Log only these of the high-rate topics: /joint_states, /tf, /net/messages (every delivered
    /// message, with its hops; not logged by default), /anlct/params, or the sets 'default'
    /// (/joint_states,/tf,/anlct/params) and 'all', e.g. default,/net/messages. The once-only and
    /// end-of-run topics are always written.
    #[arg(long, value_delimiter = ',', value_name = "TOPICS", requires = "out")]
    pub log_topics: Option<Vec<String>>,
    /// Log the high-rate topics' messages of every Nth cycle only (1 to 1000000) [default: 1].
    #[arg(
        long,
        value_name = "N",
        requires = "out",
        allow_negative_numbers = true
    )]
    pub log_every: Option<u64>,
    /// Log /tf (a viewer draws 60 frames a second) and /anlct/params (estimates that settle
    /// over seconds) at most at this rate of virtual time, Hz; the run's rate or more keeps
    /// every sample. /joint_states always has every sample [default: 100 for /tf, 10 for
    /// /anlct/params].
    #[arg(
        long,
        value_name = "HZ",
        requires = "out",
        allow_negative_numbers = true
    )]
    pub log_thin_hz: Option<f64>,
    /// How the log's messages are encoded: protobuf (compact, typed; the default) or json
    /// (readable, with a jsonschema per channel).
    #[arg(long, value_enum, default_value_t = LogEncodingArg::Protobuf, requires = "out")]
    pub log_encoding: LogEncodingArg,
    /// Serve the log's channels over the Foxglove WebSocket protocol while the run goes on
    /// (Foxglove: Open connection > Foxglove WebSocket, ws://ADDR). A slow viewer loses
    /// messages; the run never waits for it. Best with --pacing realtime.
    #[arg(
        long,
        value_name = "HOST:PORT",
        num_args = 0..=1,
        default_missing_value = xpdcs_log::live::DEFAULT_ADDRESS,
        requires = "out"
    )]
    pub live: Option<String>,
    /// Print the summary as one JSON object.
    #[arg(long)]
    pub json: bool,
    /// Thread and process isolation: seconds a transputer may leave a grant unanswered
    /// before the run ends naming it as stopped (0.1 to 3600).
    #[arg(long, value_name = "SECONDS", default_value_t = xpdcs_runtime::DEFAULT_STALL.as_secs_f64())]
    pub stall_timeout: f64,
}

/// The range of `--stall-timeout`, s.
const STALL_TIMEOUT_S: std::ops::RangeInclusive<f64> = 0.1..=3600.0;

pub const DEFAULT_CONFIG: &str = "configs/fig4.toml";

/// This binary as `xpdcs node` with the arguments that rebuild this run's experiment.
fn launcher(args: &RunArgs, config: &Path) -> Result<xpdcs_runtime::Launcher, CliError> {
    let program = std::env::current_exe().map_err(|e| {
        CliError::Run(format!(
            "cannot find this program to start transputers: {e}"
        ))
    })?;
    let mut node = vec![
        "node".to_string(),
        "--topology".into(),
        args.topology.display().to_string(),
        "--config".into(),
        config.display().to_string(),
    ];
    if let Some(d) = args.duration {
        node.extend(["--duration".into(), d.to_string()]);
    }
    if let Some(r) = &args.robot {
        node.extend(["--robot".into(), r.display().to_string()]);
    }
    if args.out.is_some() {
        // Every transputer's plan must agree on whether the controller reports to the log.
        node.push("--logging".into());
    }
    if let Some(l) = &args.law {
        node.extend(["--law".into(), l.clone()]);
    }
    Ok(xpdcs_runtime::Launcher {
        program,
        args: node,
    })
}

/// `xpdcs node`: one transputer of a process-isolated run (started by `xpdcs run`).
#[derive(Debug, Args)]
pub struct NodeArgs {
    #[arg(long)]
    pub topology: PathBuf,
    #[arg(long)]
    pub config: PathBuf,
    #[arg(long)]
    pub duration: Option<f64>,
    #[arg(long)]
    pub robot: Option<PathBuf>,
    #[arg(long)]
    pub law: Option<String>,
    /// The transputer to run (a node name of the topology).
    #[arg(long)]
    pub node: String,
    /// The run is logged (the controller reports its estimates to the plant).
    #[arg(long)]
    pub logging: bool,
    /// The run's iceoryx2 prefix and root directory, as the launcher made them.
    #[arg(long)]
    pub prefix: String,
    #[arg(long)]
    pub root: PathBuf,
    /// The run paces cycles in wall time (the launcher's `--pacing realtime`).
    #[arg(long)]
    pub paced: bool,
}

pub fn node(args: &NodeArgs, laws: &Laws) -> Result<(), CliError> {
    xpdcs_runtime::exit_with_launcher();
    let (experiment, bound) = load(
        &args.topology,
        &args.config,
        args.robot.as_deref(),
        args.law.as_deref(),
        laws,
    )?;
    let id = bound.topology.node_id(&args.node).ok_or_else(|| {
        CliError::Input(format!(
            "no node '{}' in {}",
            args.node,
            args.topology.display()
        ))
    })?;
    let duration = args.duration.unwrap_or(experiment.duration_s);
    let plan =
        xpdcs_runtime::plan(bound, &experiment, duration, args.logging).map_err(run_error)?;
    let isolation = xpdcs_runtime::Isolation {
        prefix: args.prefix.clone(),
        root: args.root.clone(),
        wake: true,
        paced: args.paced,
        actors: plan.lps(),
    };
    xpdcs_runtime::serve_node(&isolation, plan, id, &experiment)
        .map_err(|e| CliError::Run(format!("transputer '{}': {e}", args.node)))
}

/// A run's error as the CLI reports it: the user's input (exit 2) or the run (exit 1).
pub fn run_error(e: RunError) -> CliError {
    if e.is_input() {
        CliError::Input(e.to_string())
    } else {
        CliError::Run(e.to_string())
    }
}

/// The experiment and its topology bound to the robot: what `run`, `check --config` and
/// every `node` of a process-isolated run build alike, so they agree on the plan.
pub fn load(
    topology: &Path,
    config: &Path,
    robot: Option<&Path>,
    law: Option<&str>,
    laws: &Laws,
) -> Result<(Experiment, BoundTopology), CliError> {
    missing_topology_hint(topology)?;
    let experiment =
        Experiment::load(config, robot, law, laws).map_err(|e| CliError::Input(e.to_string()))?;
    let topology = Topology::load(topology).map_err(|e| CliError::Input(e.to_string()))?;
    let names: Vec<&str> = experiment.robot.joint_names().collect();
    let bound = topology
        .bind(&names)
        .map_err(|e| CliError::Input(e.to_string()))?;
    Ok((experiment, bound))
}

/// A topology named without its folder or extension (`run star`): say which file exists.
pub fn missing_topology_hint(topology: &Path) -> Result<(), CliError> {
    if topology.exists() {
        return Ok(());
    }
    let name = topology
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned());
    let shipped = name.map(|n| Path::new("topologies").join(format!("{n}.toml")));
    match shipped.filter(|p| p.is_file()) {
        Some(p) => Err(CliError::Input(format!(
            "{}: no such file\n  hint: did you mean {}?",
            topology.display(),
            p.display()
        ))),
        None => Ok(()), // the loader's own error says what is missing
    }
}

/// `--duration` within the bound of an experiment's `duration_s`.
pub fn check_duration(d: f64) -> Result<(), CliError> {
    let bound = xpdcs_runtime::DURATION_S;
    if bound.admits(d) {
        Ok(())
    } else {
        Err(CliError::Input(format!(
            "--duration {}: {} of simulated time",
            xpdcs_toml::readable(d),
            bound.describe()
        )))
    }
}

pub fn run(args: &RunArgs, laws: &Laws) -> Result<(), CliError> {
    // Before anything is created: a signal from here on ends the run with its log finished.
    xpdcs_runtime::catch_termination();
    let config = match &args.config {
        Some(c) => c.clone(),
        None => super::shipped(Path::new(DEFAULT_CONFIG), &args.topology).ok_or_else(|| {
            CliError::Input(format!(
                "{DEFAULT_CONFIG} not found here or beside {} (run from the repository, or pass --config FILE)",
                args.topology.display()
            ))
        })?,
    };
    if let Some(d) = args.duration {
        check_duration(d)?;
    }
    if !STALL_TIMEOUT_S.contains(&args.stall_timeout) {
        return Err(CliError::Input(format!(
            "--stall-timeout {}: allowed {} to {} s",
            xpdcs_toml::readable(args.stall_timeout),
            STALL_TIMEOUT_S.start(),
            STALL_TIMEOUT_S.end()
        )));
    }
    let (experiment, bound) = load(
        &args.topology,
        &config,
        args.robot.as_deref(),
        args.law.as_deref(),
        laws,
    )?;
    if let Some(out) = &args.out {
        let inputs = [args.topology.as_path(), &config, &experiment.robot_path];
        let writer = super::output::Writer {
            command: "run",
            flag: "--out",
            inputs: &inputs,
        };
        super::output::file(&writer, out)?;
    }
    let log_selection = xpdcs_log::selection::Selection::new(
        args.log_topics.as_deref(),
        args.log_every.unwrap_or(1),
        args.log_thin_hz,
    )
    .map_err(CliError::input)?;
    let live = args
        .live
        .as_deref()
        .map(xpdcs_log::LiveAddress::parse)
        .transpose()
        .map_err(CliError::input)?;
    let options = RunOptions {
        isolation: match args.isolation {
            IsolationArg::Inline => IsolationMode::Inline,
            IsolationArg::Thread => IsolationMode::Thread,
            IsolationArg::Process => IsolationMode::Process,
        },
        pacing: match args.pacing {
            PacingArg::Fast => Pacing::Fast,
            PacingArg::Realtime => Pacing::Realtime,
        },
        duration_s: args.duration,
        log: args.out.clone(),
        launcher: (args.isolation == IsolationArg::Process)
            .then(|| launcher(args, &config))
            .transpose()?,
        progress: Some(Progress::default()),
        stall: std::time::Duration::from_secs_f64(args.stall_timeout),
        log_selection,
        log_encoding: match args.log_encoding {
            LogEncodingArg::Protobuf => xpdcs_log::Encoding::Protobuf,
            LogEncodingArg::Json => xpdcs_log::Encoding::Json,
        },
        live,
    };
    // The run's own start-up checks, first: a refused run prints only its error.
    let duration = args.duration.unwrap_or(experiment.duration_s);
    let plan = xpdcs_runtime::plan(bound.clone(), &experiment, duration, args.out.is_some())
        .map_err(run_error)?;
    if !args.json {
        errln!(
            "running {} on {} for {duration} s ({} cycles, {} isolation, {} pacing)...",
            experiment.controller.name(),
            args.topology.display(),
            (duration * bound.topology.rate_hz).round(),
            options.isolation.as_str(),
            options.pacing.as_str()
        );
        if let Some(address) = &options.live {
            errln!("live view: ws://{address} (Foxglove: Open connection > Foxglove WebSocket)");
        }
    }
    let counters = [options.progress.clone().expect("set above")];
    let bar = super::progress::Bar {
        counters: &counters,
        runs: vec![(
            bound.topology.rate_hz,
            options.duration_s.unwrap_or(experiment.duration_s),
        )],
    };
    // A bar on a terminal only: `--json` output and logs stay clean.
    let outcome = if args.json {
        xpdcs_runtime::run_planned(plan, &experiment, options)
    } else {
        super::progress::with_bar(bar, || {
            xpdcs_runtime::run_planned(plan, &experiment, options)
        })
    };
    let outcome = match outcome {
        Ok(o) => o,
        Err(e) => {
            if args.json && !e.is_input() {
                // No summary: the outcome and why, so that a script still reads one object.
                let failed = serde_json::json!({
                    "outcome": xpdcs_runtime::Outcome::of_error(&e).as_str(),
                    "message": e.to_string(),
                });
                outln!("{failed:#}");
            }
            return Err(run_error(e));
        }
    };
    if args.json {
        outln!(
            "{}",
            serde_json::to_string_pretty(&outcome.summary).expect("a summary serializes")
        );
    } else {
        out!("{}", outcome.summary.to_text());
    }
    // A deadlock is the run's result, and a failure of the network: exit 1. A safe stop is
    // the monitor doing its job: the run completed, and the summary says so.
    match &outcome.summary.deadlock {
        Some(d) => Err(CliError::Run(d.describe())),
        None => Ok(()),
    }
}
