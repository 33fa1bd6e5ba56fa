//! The command line: one subcommand a command module, every law of the [`Laws`] it is given.

use std::process::ExitCode;

use clap::builder::PossibleValuesParser;
use clap::{CommandFactory, FromArgMatches, Parser, Subcommand};
use xpdcs_control::Laws;

use crate::commands;

/// Emulate the 1990 Yale XP/DCS transputer network that controlled a GMF A-500 SCARA arm:
/// a control node and one actuator node per joint, joined as a topology file says, driving a
/// rigid-body model of the arm at 800 Hz.
#[derive(Debug, Parser)]
#[command(name = "xpdcs", version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Inspect a robot: its chain, and M(q), C(q,qd)qd, g(q), RNEA at a state.
    ///
    /// Validates the URDF (links, chain, inertias) and prints the dynamics at the state given
    /// by --q/--qd/--qdd (zeros where omitted). Exits 2 on an invalid file or argument.
    Model(commands::model::ModelArgs),
    /// Validate a topology file; print its nodes, links, routes and the static model of one cycle.
    ///
    /// The static model follows one cycle under the emulator's rules (ARCHITECTURE.md): T800
    /// links (an 11-bit data packet plus a 2-bit acknowledge per byte, one message at a time),
    /// store-and-forward routing, the protocol's channels, the processors' costs at two
    /// priority levels and the control law's operation count, assuming the cycle before left
    /// the network idle. It says whether the cycle fits in the period (then `run` repeats it
    /// exactly) or deadlocks. With --config it also validates an experiment on the topology
    /// exactly as `run` does at its start, and refuses what `run` refuses with the same
    /// message. Exits 2 on an invalid file.
    Check(commands::check::CheckArgs),
    /// Emulate an experiment on a topology: every transputer an actor (over iceoryx2 in threads and processes).
    ///
    /// A discrete-event emulation in virtual time: each transputer runs its role's processes on
    /// its emulated CPU, messages cross links hop by hop as the protocol allows, and the arm
    /// (rapier or the RK4 oracle) applies each command exactly when it lands. Prints per-joint
    /// tracking (the paper's eq. 11 L2, RMS, max) and sample-to-motor delay, per channel the
    /// predicted, emulated and host wall-clock latency, link and CPU use, the achieved rate,
    /// late commands and unused samples. A deadlock is printed with its wait-for cycle and
    /// exits 1, as does any failed run; invalid input exits 2.
    Run(commands::run::RunArgs),
    /// Recompute a run's summary from its MCAP log alone (`xpdcs run --out`).
    ///
    /// Tracking norms come from the logged errors, late commands and overruns from the
    /// schedule, latency from the end-of-run records. The file's structure is checked before
    /// it is read. Exits 2 on a file that is not an xpdcs run log, or is damaged ("corrupted
    /// at byte N"), truncated or unfinished.
    Report(commands::report::ReportArgs),
    /// Run a grid of experiments in parallel and write up the paper's figures 4-6.
    ///
    /// The grid is the experiment file's [sweep] table: laws, omegas, durations,
    /// topologies, the network (rate_hz, link_mbps, protocol.channel/depth/exchange,
    /// node.NAME.cpu: topology keys overridden per cell) and variants (any keys of the
    /// file, e.g. drives, gains, payloads, topology.KEY). Each cell runs inline on its own
    /// core and deterministically. Writes results.csv, results.md and SVG figures (fig4:
    /// link 0's error against time per law; fig5/fig6: each law's L2 norm of link 0 / link 1
    /// against omega; for a network grid: error and achieved rate against the control rate,
    /// latency against link speed, the topologies side by side) into --out. Every cell is
    /// checked before any runs; a cell that deadlocks, falls behind or fails is a row with
    /// its outcome; SIGINT or SIGTERM stops the sweep and writes the finished cells.
    /// configs/network-study.toml is the network study (docs/CONFIG.md lists every key).
    /// On a cluster, --shard K/N runs one shard of the grid and `xpdcs sweep merge` puts the
    /// shards together, byte for byte the whole sweep (tools/slurm/ for Slurm job arrays).
    Sweep(commands::sweep::SweepArgs),
    /// Write a run log's messages as CSV, one file per topic and one row per message.
    ///
    /// Each row starts with time_s, the message's virtual time in seconds, and goes on
    /// with its fields flattened (objects by key, arrays by index: joints.0.position). A
    /// field a message lacks is an empty cell. The log's structure is checked first, as
    /// `report` does; exits 2 on a damaged log or a topic the log does not have.
    Export(commands::export::ExportArgs),
    /// Rebuild a finished, readable log from one a killed run left unfinished.
    ///
    /// A run killed with SIGKILL leaves its log as `.NAME.PID-N.partial`, without the
    /// summary that many readers start from. Every complete record before the first
    /// missing or damaged byte is kept (the logger closes a chunk each simulated second);
    /// `report` reads the result as a partial run.
    Recover(commands::recover::RecoverArgs),
    /// One transputer of a process-isolated run; `xpdcs run --isolation process` starts these.
    #[command(hide = true)]
    Node(commands::run::NodeArgs),
}

/// `--law` in the subcommands that take one, with the registered laws as its values (listed
/// in its help and in its error).
fn with_laws(command: clap::Command, laws: &Laws) -> clap::Command {
    let names: Vec<String> = laws.names().map(str::to_string).collect();
    let law = |arg: clap::Arg| arg.value_parser(PossibleValuesParser::new(names.clone()));
    ["run", "check", "sweep", "node"]
        .into_iter()
        .fold(command, |c, sub| {
            c.mut_subcommand(sub, |s| s.mut_arg("law", law))
        })
}

/// Parse the process's arguments and run the command with `laws`.
pub fn main(laws: &Laws) -> ExitCode {
    let matches = with_laws(Cli::command(), laws).get_matches();
    let cli = match Cli::from_arg_matches(&matches) {
        Ok(cli) => cli,
        Err(e) => e.exit(),
    };
    if cfg!(debug_assertions) && matches!(cli.command, Command::Run(_) | Command::Sweep(_)) {
        errln!(
            "warning: this xpdcs is a debug build: runs are about 100x slower and realtime pacing overruns nearly every cycle; use `cargo run --release` or `cargo install --path .`"
        );
    }
    let result = match cli.command {
        Command::Model(args) => commands::model::run(&args),
        Command::Check(args) => commands::check::run(&args, laws),
        Command::Run(args) => commands::run::run(&args, laws),
        Command::Node(args) => commands::run::node(&args, laws),
        Command::Report(args) => commands::report::run(&args),
        Command::Sweep(args) => commands::sweep::run(&args, laws),
        Command::Export(args) => commands::export::run(&args),
        Command::Recover(args) => commands::recover::run(&args),
    };
    // Output that could not be written is a failed command, even if its work succeeded.
    let result = result.and_then(|()| match commands::stdout_error() {
        Some(e) => Err(commands::CliError::Run(format!(
            "cannot write standard output: {e}"
        ))),
        None => Ok(()),
    });
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(err) => {
            errln!("error: {err}");
            ExitCode::from(err.exit_code())
        }
    }
}
