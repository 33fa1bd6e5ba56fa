//! The fault schedule of an experiment (`[[fault]]`), applied in virtual time.
//!
//! ```toml
//! [[fault]]
//! kind = "link-loss"      # link-down | link-loss | link-delay | link-corrupt | node-crash
//!                         # | node-stall | sensor-stuck | sensor-noise
//! link = "ctrl->act0"     # link-*: a link direction; node-*: node = "act0"; sensor-*: joint = "elbow"
//! from_s = 2.0            # default 0
//! until_s = 2.5           # default: to the end of the run (node-crash: always)
//! probability = 0.05      # link-loss, link-corrupt
//! delay_s = 0.0005        # link-delay
//! noise_rad = 0.001       # sensor-noise: the standard deviation added to the encoder
//! seed = 7                # default 0
//! ```
//!
//! What the emulated processes see:
//!
//! - **link-down**: no transfer starts on the direction while it is down; messages wait in
//!   its queue (and their senders in their outputs, on `sync` and `buffered`) and go when it
//!   is up again. A transfer already under way finishes.
//! - **link-loss**: the message occupies the link, and the receiving link interface
//!   discards it. A T800 link never retransmits: the message is gone, and its receiving
//!   process sees nothing; its input stays pending until the next message of the channel.
//!   The credit the message used comes back one acknowledge after its transfer (the
//!   receiver is still waiting, or its buffer slot or forwarding slot is still free), so a
//!   loss never wedges a channel. (A byte lost inside a real T800 link would hang both link
//!   engines; `link-down` without an end models a link that never recovers.)
//! - **link-delay**: each transfer takes `delay_s` longer (a slower or retrying link):
//!   its direction stays busy, and everything behind waits too.
//! - **link-corrupt**: one bit of one value of the message flips (of its 32-bit float on
//!   the wire); the receiver uses what it gets (a flipped exponent bit makes a huge number:
//!   the monitor's effort limit and finite check are what stand in its way), unless the
//!   topology's `[protocol] checksum = true`: then the receiving process discards it, as a
//!   lost message, and its credit is given again.
//! - **node-crash**: from `from_s` the transputer does nothing, for good: no process runs,
//!   nothing is forwarded, nothing it was sent is taken.
//! - **node-stall**: the transputer freezes from `from_s` to `until_s`, then goes on with
//!   everything that came meanwhile.
//! - **sensor-stuck**: the joint's encoder reports the value it had at `from_s`.
//! - **sensor-noise**: Gaussian noise of `noise_rad` is added to the encoder's position.
//!
//! Random decisions are a pure function of (seed, fault, message or tick): equal seeds give
//! equal runs whatever the isolation mode and whichever logical process runs first.

use serde::{Deserialize, Serialize};
use xpdcs_dynamics::Robot;
use xpdcs_toml::{Bound, ConfigError, Source, Spanned, span_of};
use xpdcs_topology::{NEVER, NodeId, Ns};

use crate::error::RunError;

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum FaultKind {
    LinkDown,
    LinkLoss,
    LinkDelay,
    LinkCorrupt,
    NodeCrash,
    NodeStall,
    SensorStuck,
    SensorNoise,
}

impl FaultKind {
    pub fn as_str(self) -> &'static str {
        match self {
            FaultKind::LinkDown => "link-down",
            FaultKind::LinkLoss => "link-loss",
            FaultKind::LinkDelay => "link-delay",
            FaultKind::LinkCorrupt => "link-corrupt",
            FaultKind::NodeCrash => "node-crash",
            FaultKind::NodeStall => "node-stall",
            FaultKind::SensorStuck => "sensor-stuck",
            FaultKind::SensorNoise => "sensor-noise",
        }
    }

    /// The key that names what it strikes.
    fn target_key(self) -> &'static str {
        match self {
            FaultKind::LinkDown
            | FaultKind::LinkLoss
            | FaultKind::LinkDelay
            | FaultKind::LinkCorrupt => "link",
            FaultKind::NodeCrash | FaultKind::NodeStall => "node",
            FaultKind::SensorStuck | FaultKind::SensorNoise => "joint",
        }
    }
}

/// At most this many faults in one experiment.
pub const MAX_FAULTS: usize = 256;

pub const FROM_S: Bound = Bound::new(0.0, 1e6, "s", "when the fault begins, from the run's start");
pub const PROBABILITY: Bound = Bound::new(0.0, 1.0, "", "the chance each message is struck");
pub const DELAY_S: Bound = Bound::new(1e-9, 10.0, "s", "extra time of every transfer");
pub const NOISE_RAD: Bound = Bound::new(0.0, 1e3, "rad", "the noise's standard deviation");

/// One `[[fault]]` table as written.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FaultTable {
    pub kind: Spanned<FaultKind>,
    pub link: Option<Spanned<String>>,
    pub node: Option<Spanned<String>>,
    pub joint: Option<Spanned<String>>,
    pub from_s: Option<Spanned<f64>>,
    pub until_s: Option<Spanned<f64>>,
    pub probability: Option<Spanned<f64>>,
    pub delay_s: Option<Spanned<f64>>,
    pub noise_rad: Option<Spanned<f64>>,
    #[serde(default)]
    pub seed: u64,
}

/// A fault checked against its bounds, its target still a name (a topology resolves it).
#[derive(Debug, Clone, PartialEq)]
pub struct FaultSpec {
    pub kind: FaultKind,
    pub target: String,
    /// Where the target is written, for errors of the plan.
    pub target_span: Option<std::ops::Range<usize>>,
    pub index: usize,
    pub from_ns: Ns,
    pub until_ns: Ns,
    pub probability: f64,
    pub delay_ns: Ns,
    pub noise_rad: f64,
    pub seed: u64,
}

/// What a fault strikes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Target {
    /// A plan link direction.
    Dir(usize),
    Node(NodeId),
    Joint(usize),
}

/// A fault of the plan: its spec and its target.
#[derive(Debug, Clone, PartialEq)]
pub struct Fault {
    pub spec: FaultSpec,
    pub target: Target,
}

impl Fault {
    pub fn active(&self, at: Ns) -> bool {
        at >= self.spec.from_ns && at < self.spec.until_ns
    }

    /// A uniform number in [0, 1) for the event named by (a, b, c).
    pub fn uniform(&self, a: u64, b: u64, c: u64) -> f64 {
        let s = &self.spec;
        let h = mix(mix(mix(mix(s.seed) ^ s.index as u64) ^ a) ^ b.rotate_left(21) ^ c);
        (h >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// A standard normal number for the event named by (a, b) (Box-Muller).
    pub fn normal(&self, a: u64, b: u64) -> f64 {
        let u1 = self.uniform(a, b, 1).max(f64::MIN_POSITIVE);
        let u2 = self.uniform(a, b, 2);
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    }
}

/// SplitMix64's finaliser: every input bit moves every output bit.
fn mix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// The `[[fault]]` tables of a file, checked against their bounds.
pub fn specs(tables: &[FaultTable], src: &Source) -> Result<Vec<FaultSpec>, ConfigError> {
    if tables.len() > MAX_FAULTS {
        return Err(src.error(
            None,
            "fault",
            format!("{} faults: at most {MAX_FAULTS}", tables.len()),
            "split the experiment",
        ));
    }
    tables
        .iter()
        .enumerate()
        .map(|(index, t)| spec(index, t, src))
        .collect()
}

fn spec(index: usize, t: &FaultTable, src: &Source) -> Result<FaultSpec, ConfigError> {
    let kind = *t.kind.get_ref();
    let key = |k: &str| format!("fault[{index}].{k}");
    let span = span_of(&t.kind);
    let wanted = kind.target_key();
    let targets = [("link", &t.link), ("node", &t.node), ("joint", &t.joint)];
    let mut target = None;
    for (name, v) in targets {
        match v {
            Some(v) if name == wanted => target = Some(v),
            Some(v) => {
                return Err(src.error(
                    span_of(v),
                    key(name),
                    format!("a {} fault strikes a {wanted}, not a {name}", kind.as_str()),
                    format!("write {wanted} = \"...\" instead"),
                ));
            }
            None => {}
        }
    }
    let target = target.ok_or_else(|| {
        src.error(
            span.clone(),
            key(wanted),
            format!("a {} fault needs its {wanted}", kind.as_str()),
            match wanted {
                "link" => "add link = \"from->to\", a link direction by node names",
                "node" => "add node = \"<a node name of the topology>\"",
                _ => "add joint = \"<a joint name of the robot>\"",
            },
        )
    })?;
    // A key that only some kinds take.
    let only = |name: &str, v: &Option<Spanned<f64>>, kinds: &[FaultKind], bound: &Bound| match v {
        Some(v) if !kinds.contains(&kind) => Err(src.error(
            span_of(v),
            key(name),
            format!("{name} does not apply to a {} fault", kind.as_str()),
            format!(
                "{name} belongs to {}",
                kinds
                    .iter()
                    .map(|k| k.as_str())
                    .collect::<Vec<_>>()
                    .join(", ")
            ),
        )),
        Some(v) => src.within(&key(name), v, bound).map(Some),
        None if kinds.contains(&kind) => Err(src.error(
            span.clone(),
            key(name),
            format!("a {} fault needs {name}", kind.as_str()),
            bound.describe(),
        )),
        None => Ok(None),
    };
    let probability = only(
        "probability",
        &t.probability,
        &[FaultKind::LinkLoss, FaultKind::LinkCorrupt],
        &PROBABILITY,
    )?;
    let delay = only("delay_s", &t.delay_s, &[FaultKind::LinkDelay], &DELAY_S)?;
    let noise = only(
        "noise_rad",
        &t.noise_rad,
        &[FaultKind::SensorNoise],
        &NOISE_RAD,
    )?;
    let from_s = match &t.from_s {
        Some(v) => src.within(&key("from_s"), v, &FROM_S)?,
        None => 0.0,
    };
    let until_ns = match &t.until_s {
        Some(v) if kind == FaultKind::NodeCrash => {
            return Err(src.error(
                span_of(v),
                key("until_s"),
                "a crashed transputer does not come back",
                "use kind = \"node-stall\" for one that freezes and resumes",
            ));
        }
        Some(v) => {
            let until = src.within(&key("until_s"), v, &FROM_S)?;
            if until <= from_s {
                return Err(src.error(
                    span_of(v),
                    key("until_s"),
                    format!(
                        "until_s = {} is not after from_s = {}",
                        xpdcs_toml::readable(until),
                        xpdcs_toml::readable(from_s)
                    ),
                    "a fault lasts from from_s to until_s; leave until_s out for the rest of the run",
                ));
            }
            ns(until)
        }
        None => NEVER,
    };
    Ok(FaultSpec {
        kind,
        target: target.get_ref().clone(),
        target_span: span_of(target),
        index,
        from_ns: ns(from_s),
        until_ns,
        probability: probability.unwrap_or(0.0),
        delay_ns: delay.map_or(0, ns),
        noise_rad: noise.unwrap_or(0.0),
        seed: t.seed,
    })
}

fn ns(s: f64) -> Ns {
    (s * 1e9).round() as Ns
}

/// What a fault may name in the network: the plan's link directions and transputers.
#[derive(Debug, Clone)]
pub struct Targets<'a> {
    /// The topology file, for errors.
    pub topology_file: &'a std::path::Path,
    /// Every link direction that carries traffic, "from->to", by index.
    pub links: Vec<String>,
    /// Every transputer's name, by index.
    pub nodes: Vec<&'a str>,
}

/// Resolve every fault's target against the network's `targets` and the robot.
pub fn resolve(
    specs: &[FaultSpec],
    targets: &Targets,
    robot: &Robot,
    src: &Source,
) -> Result<Vec<Fault>, RunError> {
    specs
        .iter()
        .map(|s| {
            let names = |all: &[&str]| all.join(", ");
            let in_topology = || targets.topology_file.display().to_string();
            let found = match s.kind.target_key() {
                "link" => targets
                    .links
                    .iter()
                    .position(|l| *l == s.target)
                    .map(Target::Dir)
                    .ok_or_else(|| {
                        let all: Vec<&str> = targets.links.iter().map(String::as_str).collect();
                        ("no link direction", in_topology(), names(&all))
                    }),
                "node" => targets
                    .nodes
                    .iter()
                    .position(|n| *n == s.target)
                    .map(Target::Node)
                    .ok_or_else(|| ("no node", in_topology(), names(&targets.nodes))),
                _ => robot
                    .joint_index(&s.target)
                    .map(Target::Joint)
                    .ok_or_else(|| {
                        (
                            "no joint",
                            format!("robot '{}'", robot.name),
                            names(&robot.joint_names().collect::<Vec<_>>()),
                        )
                    }),
            };
            found
                .map(|target| Fault {
                    spec: s.clone(),
                    target,
                })
                .map_err(|(what, place, choices)| {
                    RunError::from(src.error(
                        s.target_span.clone(),
                        format!("fault[{}].{}", s.index, s.kind.target_key()),
                        format!("{what} '{}' in {place}", s.target),
                        format!("name one of: {choices}"),
                    ))
                })
        })
        .collect()
}

/// One fault as the summary and the `/faults` topic give it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FaultRecord {
    pub kind: String,
    pub target: String,
    pub from_s: f64,
    /// Null: to the end of the run.
    pub until_s: Option<f64>,
    /// Messages lost, corrupted, delayed or held; samples stuck or noisy; events a crashed
    /// or stalled node dropped or deferred.
    pub affected: u64,
}

impl FaultRecord {
    pub fn new(f: &FaultSpec, affected: u64) -> FaultRecord {
        FaultRecord {
            kind: f.kind.as_str().into(),
            target: f.target.clone(),
            from_s: f.from_ns as f64 * 1e-9,
            until_s: (f.until_ns != NEVER).then_some(f.until_ns as f64 * 1e-9),
            affected,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn fault(seed: u64, index: usize) -> Fault {
        Fault {
            spec: FaultSpec {
                kind: FaultKind::LinkLoss,
                target: "a->b".into(),
                target_span: None,
                index,
                from_ns: 0,
                until_ns: NEVER,
                probability: 0.5,
                delay_ns: 0,
                noise_rad: 0.0,
                seed,
            },
            target: Target::Dir(0),
        }
    }

    #[test]
    fn a_target_that_names_nothing_is_a_located_config_error() {
        let robot = xpdcs_dynamics::Robot::from_urdf_file(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../configs/robots/gmf_a500.urdf"
        ))
        .unwrap();
        let text = "[[fault]]\nkind = \"link-loss\"\nlink = \"a->b\"\n";
        let src = Source {
            path: std::path::Path::new("faults.toml"),
            text,
        };
        let mut spec = fault(1, 0).spec;
        spec.target_span = Some(text.find("\"a->b\"").unwrap()..text.len() - 1);
        let targets = Targets {
            topology_file: std::path::Path::new("star.toml"),
            links: vec!["ctrl->act0".into()],
            nodes: vec!["ctrl"],
        };
        let e = resolve(&[spec], &targets, &robot, &src).unwrap_err();
        assert!(e.is_input(), "{e}");
        let Some(crate::error::Cause::Config(located)) = e.cause.as_deref() else {
            panic!("not a located error: {e:?}");
        };
        assert_eq!(located.key, "fault[0].link");
        assert_eq!(
            located.position.map(|p| p.0),
            Some(3),
            "line 3: {located:?}"
        );
        assert!(located.hint.contains("ctrl->act0"), "{located:?}");
    }

    #[test]
    fn draws_are_uniform_and_depend_on_seed_and_fault() {
        let f = fault(7, 0);
        let n = 100_000;
        let mean = (0..n).map(|i| f.uniform(1, i, 0)).sum::<f64>() / n as f64;
        assert!((mean - 0.5).abs() < 0.01, "{mean}");
        let hits = |f: &Fault| (0..1000).filter(|&i| f.uniform(1, i, 0) < 0.5).count();
        assert_eq!(hits(&f), hits(&fault(7, 0)));
        assert_ne!(
            (0..64)
                .map(|i| f.uniform(1, i, 0) < 0.5)
                .collect::<Vec<_>>(),
            (0..64)
                .map(|i| fault(8, 0).uniform(1, i, 0) < 0.5)
                .collect::<Vec<_>>()
        );
        assert_ne!(f.uniform(1, 2, 0), fault(7, 1).uniform(1, 2, 0));
        let sd = ((0..n).map(|i| f.normal(3, i).powi(2)).sum::<f64>() / n as f64).sqrt();
        assert!((sd - 1.0).abs() < 0.02, "{sd}");
    }
}
