//! What each fuzz target feeds its input to: the same functions the CLI calls, from the
//! parser through what a run does with what the parser accepts.

use std::path::{Path, PathBuf};

use xpdcs_dynamics::Robot;
use xpdcs_runtime::{Experiment, IsolationMode, RunOptions};
use xpdcs_topology::{BoundTopology, Topology};

use crate::mutate::{self, Rng};

/// The repository, for the shipped files that seed the targets.
pub fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Target {
    Urdf,
    Topology,
    Experiment,
    /// A sweep file: its `[sweep]` table with network dimensions, every cell built.
    Sweep,
    Log,
}

impl Target {
    pub const ALL: [Target; 5] = [
        Target::Urdf,
        Target::Topology,
        Target::Experiment,
        Target::Sweep,
        Target::Log,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Target::Urdf => "urdf",
            Target::Topology => "topology",
            Target::Experiment => "experiment",
            Target::Sweep => "sweep",
            Target::Log => "log",
        }
    }

    pub fn named(name: &str) -> Option<Target> {
        Target::ALL.into_iter().find(|t| t.name() == name)
    }

    /// Where this target's regression inputs live: every input that ever crashed it.
    pub fn fixtures(self) -> PathBuf {
        repo().join("tests/fixtures/fuzz").join(self.name())
    }

    /// The shipped files of this kind, the defective fixtures, and the regressions.
    pub fn seeds(self) -> Vec<Vec<u8>> {
        let repo = repo();
        let dirs: Vec<(PathBuf, &str)> = match self {
            Target::Urdf => vec![
                (repo.join("configs/robots"), "urdf"),
                (repo.join("tests/fixtures/bad-urdf"), "urdf"),
            ],
            Target::Topology => vec![
                (repo.join("topologies"), "toml"),
                (repo.join("tests/fixtures/bad-topology"), "toml"),
            ],
            Target::Experiment => vec![
                (repo.join("configs"), "toml"),
                (repo.join("tests/fixtures/bad-config"), "toml"),
            ],
            // Written where the shipped configs are, so that their relative paths resolve.
            Target::Sweep => vec![
                (repo.join("configs"), "toml"),
                (repo.join("tests/fixtures/bad-sweep"), "toml"),
            ],
            Target::Log => Vec::new(),
        };
        let mut seeds: Vec<Vec<u8>> = dirs
            .iter()
            .flat_map(|(dir, ext)| files(dir, Some(ext)))
            .filter_map(|p| std::fs::read(p).ok())
            .collect();
        if self == Target::Log {
            seeds.extend(log_seeds());
        }
        seeds.extend(
            files(&self.fixtures(), None)
                .into_iter()
                .filter_map(|p| std::fs::read(p).ok()),
        );
        seeds
    }

    /// The largest input the CLI reads for this target: larger ones never reach a parser.
    pub fn max_bytes(self) -> u64 {
        match self {
            Target::Urdf => xpdcs_files::MAX_URDF_BYTES,
            Target::Topology | Target::Experiment | Target::Sweep => xpdcs_files::MAX_TOML_BYTES,
            Target::Log => xpdcs_files::MAX_LOG_BYTES,
        }
    }

    pub fn mutate(self, rng: &mut Rng, input: &mut Vec<u8>, other: &[u8]) {
        match self {
            Target::Log => mutate::log(rng, input),
            _ => mutate::text(rng, input, other),
        }
    }
}

/// The files of `dir` (with extension `ext`), sorted so that seeds are deterministic.
pub fn files(dir: &Path, ext: Option<&str>) -> Vec<PathBuf> {
    let mut out: Vec<PathBuf> = std::fs::read_dir(dir)
        .into_iter()
        .flatten()
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.is_file() && ext.is_none_or(|x| p.extension().is_some_and(|e| e == x)))
        .collect();
    out.sort();
    out
}

/// Logs of short runs: a PD run on the star (protobuf), and ANLCT on the star with a host
/// (estimates; JSON), so that both decoders meet mutated messages.
fn log_seeds() -> Vec<Vec<u8>> {
    let repo = repo();
    let dir = std::env::temp_dir().join(format!("xpdcs-fuzz-seeds-{}", std::process::id()));
    let _ = std::fs::create_dir_all(&dir);
    let mut out = Vec::new();
    let cases = [
        ("star", None, xpdcs_log::Encoding::Protobuf),
        ("star-host", Some("anlct"), xpdcs_log::Encoding::Json),
    ];
    for (topology, law, log_encoding) in cases {
        let laws = xpdcs_control::Laws::builtin();
        let Ok(experiment) = Experiment::load(&repo.join("configs/fig4.toml"), None, law, &laws)
        else {
            continue;
        };
        let Some(bound) = bind(
            &repo.join(format!("topologies/{topology}.toml")),
            &experiment,
        ) else {
            continue;
        };
        let log = dir.join(format!("{topology}.mcap"));
        let options = RunOptions {
            duration_s: Some(0.1),
            log: Some(log.clone()),
            log_encoding,
            ..RunOptions::new(IsolationMode::Inline)
        };
        if xpdcs_runtime::run(bound, &experiment, options).is_ok()
            && let Ok(bytes) = std::fs::read(&log)
        {
            out.push(bytes);
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
    out
}

fn bind(topology: &Path, experiment: &Experiment) -> Option<BoundTopology> {
    let names: Vec<&str> = experiment.robot.joint_names().collect();
    Topology::load(topology).ok()?.bind(&names).ok()
}

/// A few cycles of what passed validation: a run is where accepted input does its damage.
fn run_briefly(bound: BoundTopology, experiment: &Experiment) -> String {
    let options = RunOptions {
        duration_s: Some(0.01),
        ..RunOptions::new(IsolationMode::Inline)
    };
    match xpdcs_runtime::run(bound, experiment, options) {
        Ok(out) => match out.summary.non_finite() {
            Some(field) => panic!("a run printed as a result has a non-finite {field}"),
            None => "ran".into(),
        },
        Err(e) => outcome(&e.to_string()),
    }
}

/// The outcomes of inputs that were accepted all the way (the rest are errors).
pub const ACCEPTED: [&str; 5] = ["ran", "read", "loaded", "valid", "built"];

/// An error's first words: distinct ones are distinct paths through the validation.
fn outcome(message: &str) -> String {
    let text = message.split_once(": ").map_or(message, |(_, rest)| rest);
    text.chars()
        .filter(|c| !c.is_ascii_digit())
        .take(48)
        .collect()
}

/// The experiment every topology of the robot's joint count is run with.
fn experiment_for(dof: usize) -> Option<&'static Experiment> {
    use std::sync::OnceLock;
    static FIG4: OnceLock<Option<Experiment>> = OnceLock::new();
    (dof == 2)
        .then(|| {
            FIG4.get_or_init(|| {
                Experiment::load(
                    &repo().join("configs/fig4.toml"),
                    None,
                    None,
                    &xpdcs_control::Laws::builtin(),
                )
                .ok()
            })
            .as_ref()
        })
        .flatten()
}

/// Feed `input` to `target`; returns a name for what happened (its outcome class). A panic
/// escaping this is a crash; so is an abort or a hang, which the supervisor sees.
pub fn exec(target: Target, input: &[u8]) -> String {
    if input.len() as u64 > target.max_bytes() {
        return "too large to read".into();
    }
    let text = String::from_utf8_lossy(input);
    match target {
        Target::Urdf => match Robot::from_urdf_str(&text, "fuzz.urdf") {
            Err(e) => outcome(&e.message),
            Ok(robot) => {
                let n = robot.dof();
                let mut ws = robot.workspace();
                let mut m = xpdcs_dynamics::nalgebra::DMatrix::zeros(n, n);
                robot.mass_matrix(&mut ws, &vec![0.1; n], &mut m);
                let settings = xpdcs_runtime::PlantConfig::default();
                let src = xpdcs_toml::Source {
                    path: Path::new("fuzz.toml"),
                    text: "",
                };
                match settings.build(&src, &robot) {
                    Ok(plant) => match step_plant(&robot, &plant) {
                        Ok(()) => "loaded".into(),
                        Err(e) => outcome(&e.to_string()),
                    },
                    Err(e) => outcome(&e.message),
                }
            }
        },
        Target::Topology => match Topology::from_str(&text, Path::new("fuzz.toml")) {
            Err(e) => outcome(&e.message),
            Ok(topology) => {
                let joints = topology.joints.unwrap_or(2);
                let Some(experiment) = experiment_for(joints) else {
                    return "valid".into();
                };
                let names: Vec<&str> = experiment.robot.joint_names().collect();
                match topology.bind(&names) {
                    Err(e) => outcome(&e.message),
                    Ok(bound) => {
                        // check's model of a cycle, then a run's plan and a few cycles.
                        let _ =
                            bound.cycle_timing(&xpdcs_runtime::workload(&experiment.controller));
                        match xpdcs_runtime::plan(bound.clone(), experiment, 0.01, false) {
                            Err(e) => outcome(&e.to_string()),
                            Ok(_) => run_briefly(bound, experiment),
                        }
                    }
                }
            }
        },
        Target::Experiment => {
            let path = repo().join("configs/fuzz.toml");
            match Experiment::parse(
                &path,
                text.into_owned(),
                None,
                None,
                &xpdcs_control::Laws::builtin(),
            ) {
                Err(e) => outcome(&e.message),
                Ok(experiment) => {
                    let topology = match experiment.robot.dof() {
                        2 => "star",
                        3 => "star3",
                        6 => "puma-tree",
                        _ => return "valid".into(),
                    };
                    let Some(bound) = bind(
                        &repo().join(format!("topologies/{topology}.toml")),
                        &experiment,
                    ) else {
                        return "unbound".into();
                    };
                    match xpdcs_runtime::plan(bound.clone(), &experiment, 0.01, false) {
                        Err(e) => outcome(&e.to_string()),
                        Ok(_) => run_briefly(bound, &experiment),
                    }
                }
            }
        }
        Target::Sweep => {
            // Grid::load reads a path: the input is written into a scratch copy of the
            // repository's layout, so that the shipped configs' relative paths resolve.
            let Some(path) = sweep_scratch() else {
                return "no scratch directory".into();
            };
            if std::fs::write(path, input).is_err() {
                return "unwritable".into();
            }
            let overrides = xpdcs_sweep::Overrides {
                // Short cells: the grid is built and planned whole, never run.
                duration_s: Some(0.01),
                ..Default::default()
            };
            let grid = xpdcs_sweep::Grid::load(path, &overrides, &xpdcs_control::Laws::builtin());
            match grid {
                Ok(_) => "built".into(),
                Err(e) => outcome(&e.message),
            }
        }
        Target::Log => {
            // Every reader of logs on the same bytes: report, export and recover.
            let scratch =
                std::env::temp_dir().join(format!("xpdcs-fuzz-log-{}", std::process::id()));
            let exported =
                xpdcs_log::export::to_csv(input, &scratch.join("csv"), None, &mut |_| Ok(()));
            let _ = std::fs::create_dir_all(&scratch);
            let recovered = xpdcs_log::recover::recover(input, &scratch.join("fixed.mcap"));
            let _ = std::fs::remove_dir_all(&scratch);
            let read = match xpdcs_runtime::summarize_log_bytes(Path::new("fuzz.mcap"), input) {
                Ok(_) => "read".to_string(),
                Err(e) => outcome(&e.to_string()),
            };
            match (read.as_str(), exported, recovered) {
                ("read", Ok(_), Ok(_)) => read,
                (_, exported, recovered) => format!(
                    "{read}; export {}; recover {}",
                    exported.map_or_else(|e| outcome(&e.to_string()), |_| "ok".into()),
                    recovered.map_or_else(|e| outcome(&e.to_string()), |_| "ok".into())
                ),
            }
        }
    }
}

/// `configs/fuzz.toml` in a scratch directory whose `configs/robots` and `topologies` link to
/// the repository's, made once a process.
fn sweep_scratch() -> Option<&'static Path> {
    SWEEP_SCRATCH
        .get_or_init(|| {
            let dir = std::env::temp_dir().join(format!("xpdcs-fuzz-sweep-{}", std::process::id()));
            std::fs::create_dir_all(dir.join("configs")).ok()?;
            let link = |from: &str, to: &str| {
                let at = dir.join(to);
                at.exists() || std::os::unix::fs::symlink(repo().join(from), at).is_ok()
            };
            (link("configs/robots", "configs/robots") && link("topologies", "topologies"))
                .then(|| dir.join("configs/fuzz.toml"))
        })
        .as_deref()
}

static SWEEP_SCRATCH: std::sync::OnceLock<Option<PathBuf>> = std::sync::OnceLock::new();

/// Remove the sweep target's scratch directory, if this process made one.
pub fn remove_scratch() {
    if let Some(Some(file)) = SWEEP_SCRATCH.get()
        && let Some(dir) = file.parent().and_then(Path::parent)
    {
        let _ = std::fs::remove_dir_all(dir);
    }
}

/// A plant built from the robot as a run builds it, stepped once.
fn step_plant(
    robot: &Robot,
    settings: &xpdcs_plant::PlantSettings,
) -> Result<(), xpdcs_plant::PlantError> {
    let mut plant = xpdcs_plant::Plant::new(robot, settings, 800.0)?;
    plant.command(0, 1.0);
    plant.advance_period();
    Ok(())
}
