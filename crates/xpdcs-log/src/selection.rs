//! Which messages of the high-rate topics a log keeps (`run --log-topics`, `--log-every`,
//! `--log-thin-hz`). The once-only and end-of-run topics are always written: a log without
//! them could not be reported or viewed.

use crate::schema;

/// The topics a selection may leave out or thin: one message per sample or per event.
pub const SELECTABLE: [&str; 4] = [
    schema::JOINT_STATES.0,
    schema::TF.0,
    schema::MESSAGES.0,
    schema::PARAMS.0,
];

/// The topics of a log without `--log-topics`: all but `/net/messages`, one message per
/// delivery (four a cycle on the star, 40 % of a full log's messages and most of its bytes).
/// The loop's latency per joint is in `/joint_states`, every channel's distribution in
/// `/net/latency`.
pub const DEFAULT: [&str; 3] = [schema::JOINT_STATES.0, schema::TF.0, schema::PARAMS.0];

/// Names `--log-topics` accepts for a set of topics.
const ALL: &str = "all";
const DEFAULTS: &str = "default";

/// Topics of logs before `/joint_states` carried the whole sample.
const MERGED: [&str; 4] = ["/reference", "/tracking_error", "/torque", "/sched/cycle"];

/// The largest `--log-every`: one sample in a million.
pub const MAX_EVERY: u64 = 1_000_000;

/// The topics logged at most at `--log-thin-hz` ([`THIN_HZ`]): `/tf`, which a viewer draws
/// at 60 frames a second, and ANLCT's estimates ([`PARAMS_HZ`] without it). `/joint_states`
/// keeps every sample: the report's norms are sums over all of them.
pub const THINNED: [&str; 2] = [schema::TF.0, schema::PARAMS.0];

/// The rate of `/tf` by default, Hz of virtual time.
pub const THIN_HZ: f64 = 100.0;

/// The rate of ANLCT's estimates without `--log-thin-hz`, Hz of virtual time: they settle
/// over seconds, and at `/tf`'s rate they made a default ANLCT log 16 % larger than PD's
/// (112 against 96 kB per simulated second; EXPERIMENTS.md, Logs).
pub const PARAMS_HZ: f64 = 10.0;

/// What to keep of the selectable topics.
#[derive(Debug, Clone, PartialEq)]
pub struct Selection {
    /// The topics of [`SELECTABLE`] kept.
    topics: Vec<&'static str>,
    /// Keep the messages of every `every`-th cycle (by the cycle they belong to).
    every: u64,
    /// `/tf` at most at this rate, Hz (of virtual time).
    thin_hz: f64,
    /// `/anlct/params` at most at this rate, Hz.
    params_hz: f64,
}

impl Default for Selection {
    fn default() -> Self {
        Selection {
            topics: DEFAULT.to_vec(),
            every: 1,
            thin_hz: THIN_HZ,
            params_hz: PARAMS_HZ,
        }
    }
}

/// A log selection the options cannot give; its text says what is allowed.
#[derive(Debug, Clone, PartialEq)]
pub enum SelectionError {
    /// `--log-every` outside 1 to [`MAX_EVERY`].
    Every(u64),
    /// `--log-thin-hz` not above 0.
    ThinHz(f64),
    /// A topic whose fields are now in each `/joint_states` message.
    Merged(String),
    /// A name that is no selectable topic.
    Unknown(String),
}

impl std::fmt::Display for SelectionError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            SelectionError::Every(every) => write!(
                f,
                "--log-every {every}: allowed 1 to {MAX_EVERY} (1 keeps every sample)"
            ),
            SelectionError::ThinHz(hz) => write!(
                f,
                "--log-thin-hz {hz}: allowed above 0 (a rate at or above the run's keeps every sample; default {THIN_HZ})"
            ),
            SelectionError::Merged(topic) => write!(
                f,
                "--log-topics: '{topic}' is no longer a topic of its own: its fields are in each /joint_states message"
            ),
            SelectionError::Unknown(topic) => write!(
                f,
                "--log-topics: '{topic}' is not a topic a log may leave out; choose from {}, or '{DEFAULTS}' ({}) or '{ALL}' (the once-only and end-of-run topics are always written)",
                SELECTABLE.join(", "),
                DEFAULT.join(",")
            ),
        }
    }
}

impl std::error::Error for SelectionError {}

impl Selection {
    /// Every sample of every selectable topic.
    pub fn everything() -> Self {
        Selection {
            topics: SELECTABLE.to_vec(),
            every: 1,
            thin_hz: f64::INFINITY,
            params_hz: f64::INFINITY,
        }
    }

    /// The selection of `--log-topics` (None: [`DEFAULT`]; `all` and `default` name those
    /// sets), `--log-every` and `--log-thin-hz` (None: [`THIN_HZ`] for `/tf`, [`PARAMS_HZ`]
    /// for `/anlct/params`; a rate given is both's); the error says what to fix.
    pub fn new(
        topics: Option<&[String]>,
        every: u64,
        thin_hz: Option<f64>,
    ) -> Result<Self, SelectionError> {
        let (thin_hz, params_hz) = thin_hz.map_or((THIN_HZ, PARAMS_HZ), |hz| (hz, hz));
        if !(1..=MAX_EVERY).contains(&every) {
            return Err(SelectionError::Every(every));
        }
        if thin_hz.is_nan() || thin_hz <= 0.0 {
            return Err(SelectionError::ThinHz(thin_hz));
        }
        let mut kept = Vec::new();
        for name in topics.unwrap_or(&[DEFAULTS.to_string()]) {
            let names: &[&'static str] = match name.as_str() {
                ALL => &SELECTABLE,
                DEFAULTS => &DEFAULT,
                other => match SELECTABLE.iter().find(|t| **t == other) {
                    Some(t) => std::slice::from_ref(t),
                    None if MERGED.contains(&other) => {
                        return Err(SelectionError::Merged(other.to_string()));
                    }
                    None => return Err(SelectionError::Unknown(other.to_string())),
                },
            };
            for t in names {
                if !kept.contains(t) {
                    kept.push(*t);
                }
            }
        }
        Ok(Selection {
            topics: kept,
            every,
            thin_hz,
            params_hz,
        })
    }

    /// Whether the log has `topic` at all.
    pub fn has(&self, topic: &str) -> bool {
        !SELECTABLE.contains(&topic) || self.topics.contains(&topic)
    }

    /// Whether a message of `topic` belonging to `cycle` of a run at `rate_hz` is written:
    /// every rule of the selection in one place.
    pub fn keeps(&self, topic: &str, cycle: u64, rate_hz: f64) -> bool {
        self.has(topic)
            && (!SELECTABLE.contains(&topic) || cycle.is_multiple_of(self.every))
            && (!THINNED.contains(&topic) || cycle.is_multiple_of(self.thin_every(topic, rate_hz)))
    }

    /// Of the kept samples, the [`THINNED`] `topic` keeps those of every `n`-th cycle at
    /// `rate_hz`.
    pub fn thin_every(&self, topic: &str, rate_hz: f64) -> u64 {
        let hz = if topic == schema::PARAMS.0 {
            self.params_hz
        } else {
            self.thin_hz
        };
        (rate_hz / hz).round().clamp(1.0, MAX_EVERY as f64) as u64
    }

    /// The selection as the log's metadata records it: (topics, every, `/tf`'s Hz,
    /// `/anlct/params`'s Hz).
    pub fn describe(&self) -> (String, String, String, String) {
        (
            self.topics.join(","),
            self.every.to_string(),
            self.thin_hz.to_string(),
            self.params_hz.to_string(),
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn topics(names: &[&str]) -> Result<Selection, SelectionError> {
        let names: Vec<String> = names.iter().map(|s| s.to_string()).collect();
        Selection::new(Some(&names), 1, None)
    }

    #[test]
    fn the_default_leaves_out_the_per_message_topic_only() {
        let s = Selection::default();
        assert_eq!(Selection::new(None, 1, None), Ok(s.clone()));
        assert!(s.has("/joint_states") && s.has("/tf") && s.has("/anlct/params"));
        assert!(!s.has("/net/messages"));
        assert!(s.has("/run/end") && s.has("/robot_description"));
        assert_eq!(s.thin_every("/tf", 800.0), 8);
        assert_eq!(s.thin_every("/tf", 50.0), 1);
        assert_eq!(s.thin_every("/anlct/params", 800.0), 80);
        let given = Selection::new(None, 1, Some(800.0)).unwrap();
        assert_eq!(given.thin_every("/anlct/params", 800.0), 1);
        assert_eq!(
            Selection::everything().thin_every("/anlct/params", 800.0),
            1
        );
    }

    #[test]
    fn names_of_sets_expand_and_repeats_collapse() {
        let s = topics(&["default", "/net/messages", "/tf"]).unwrap();
        assert_eq!(
            s.describe().0,
            "/joint_states,/tf,/anlct/params,/net/messages"
        );
        assert_eq!(topics(&["all"]).unwrap().topics, SELECTABLE.to_vec());
        let only = topics(&["/tf"]).unwrap();
        assert!(only.has("/tf") && !only.has("/joint_states"));
    }

    #[test]
    fn a_wrong_selection_says_what_is_allowed() {
        let e = topics(&["/joint_state"]).unwrap_err().to_string();
        assert!(
            e.contains("'/joint_state'") && e.contains("/joint_states, /tf"),
            "{e}"
        );
        let e = topics(&["/torque"]).unwrap_err().to_string();
        assert!(e.contains("fields are in each /joint_states"), "{e}");
        for every in [0, MAX_EVERY + 1] {
            let e = Selection::new(None, every, None).unwrap_err().to_string();
            assert!(e.contains("allowed 1 to 1000000"), "{e}");
        }
        for hz in [0.0, -1.0, f64::NAN] {
            let e = Selection::new(None, 1, Some(hz)).unwrap_err().to_string();
            assert!(e.contains("--log-thin-hz") && e.contains("above 0"), "{e}");
        }
    }

    #[test]
    fn thinning_keeps_every_nth_cycle_of_the_selectable_topics() {
        let s = Selection::new(None, 10, None).unwrap();
        assert!(s.keeps("/joint_states", 20, 800.0) && !s.keeps("/joint_states", 21, 800.0));
        assert!(
            s.keeps("/run/end", 21, 800.0),
            "end-of-run records are never thinned"
        );
    }
}
