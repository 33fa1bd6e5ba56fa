//! Which messages of the high-rate topics a log keeps (`run --log-topics`, `--log-every`).
//! The once-only and end-of-run topics are always written: a log without them could not
//! be reported or viewed.

use crate::schema;

/// The topics a selection may leave out or thin: one message per sample or per event.
pub const SELECTABLE: [&str; 8] = [
    schema::JOINT_STATES.0,
    schema::REFERENCE.0,
    schema::TRACKING_ERROR.0,
    schema::TORQUE.0,
    schema::CYCLE.0,
    schema::TF.0,
    schema::MESSAGES.0,
    schema::PARAMS.0,
];

/// The largest `--log-every`: one sample in a million.
pub const MAX_EVERY: u64 = 1_000_000;

/// What to keep of the selectable topics.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Selection {
    /// Only these of [`SELECTABLE`] (None: all of them).
    pub topics: Option<Vec<String>>,
    /// Keep the messages of every `every`-th cycle (by the cycle they belong to).
    pub every: u64,
}

impl Default for Selection {
    fn default() -> Self {
        Selection {
            topics: None,
            every: 1,
        }
    }
}

impl Selection {
    /// The first thing wrong with the selection, said so that the user can fix it.
    pub fn check(&self) -> Result<(), String> {
        if !(1..=MAX_EVERY).contains(&self.every) {
            return Err(format!(
                "--log-every {}: allowed 1 to {MAX_EVERY} (1 keeps every sample)",
                self.every
            ));
        }
        if let Some(bad) = self
            .topics
            .iter()
            .flatten()
            .find(|t| !SELECTABLE.contains(&t.as_str()))
        {
            return Err(format!(
                "--log-topics: '{bad}' is not a topic a log may leave out; choose from {} (the once-only and end-of-run topics are always written)",
                SELECTABLE.join(", ")
            ));
        }
        Ok(())
    }

    /// Whether the log has `topic` at all.
    pub fn has(&self, topic: &str) -> bool {
        !SELECTABLE.contains(&topic)
            || self
                .topics
                .as_ref()
                .is_none_or(|t| t.iter().any(|w| w == topic))
    }

    /// Whether a message of `topic` belonging to `cycle` is written.
    pub fn keeps(&self, topic: &str, cycle: u64) -> bool {
        self.has(topic) && (!SELECTABLE.contains(&topic) || cycle.is_multiple_of(self.every))
    }

    /// Every sample of every topic: what `xpdcs report` needs to rebuild a summary.
    pub fn is_complete(&self) -> bool {
        self.every == 1 && self.topics.is_none()
    }

    /// The selection as the log's metadata records it: ("all" or the topics, every).
    pub fn describe(&self) -> (String, String) {
        let topics = match &self.topics {
            None => "all".to_string(),
            Some(t) => t.join(","),
        };
        (topics, self.every.to_string())
    }
}
