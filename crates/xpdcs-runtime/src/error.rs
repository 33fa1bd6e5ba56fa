//! Why a run could not be carried out, as data: the kind decides the exit code.

/// What went wrong.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ErrorKind {
    /// The experiment or topology cannot be run as given (found before any actor starts):
    /// the user's input is wrong, exit code 2.
    Input,
    /// The emulated network deadlocked: every process blocked, no timer left.
    Deadlock,
    /// A transputer actor failed, died or sent something malformed.
    Actor,
    /// iceoryx2 failed.
    Transport,
    /// The log could not be written.
    Log,
    /// SIGINT, SIGTERM or SIGHUP.
    Interrupted,
    /// An actor stopped answering.
    Stalled,
    /// The arm's state left every physical range (an unstable loop): the run cannot go on.
    Diverged,
}

/// The typed error a run error comes from, where there is one: what a caller can inspect
/// beyond the message (the file, line and key of a located defect, for one).
#[derive(Debug, Clone, PartialEq)]
pub enum Cause {
    /// A located defect of the experiment or topology file.
    Config(xpdcs_toml::ConfigError),
    /// The plant could not be built as configured.
    Plant(xpdcs_plant::PlantError),
    /// The log could not be written.
    Log(xpdcs_log::LogError),
}

/// Why a run failed: its kind (the exit code), a message for the user and, where the
/// failure has one, its typed cause.
#[derive(Debug, Clone, PartialEq)]
pub struct RunError {
    pub kind: ErrorKind,
    pub message: String,
    /// Boxed: a run's functions return `Result<_, RunError>` on every event, and the
    /// cause is rare and large.
    pub cause: Option<Box<Cause>>,
}

impl RunError {
    pub fn new(kind: ErrorKind, message: impl Into<String>) -> Self {
        RunError {
            kind,
            message: message.into(),
            cause: None,
        }
    }

    /// `message`, with the typed error it comes from.
    pub fn caused(kind: ErrorKind, message: impl Into<String>, cause: Cause) -> Self {
        RunError {
            cause: Some(Box::new(cause)),
            ..RunError::new(kind, message)
        }
    }

    pub fn input(message: impl Into<String>) -> Self {
        RunError::new(ErrorKind::Input, message)
    }

    /// A signal ended the run (its log is finished as the actors stop).
    pub fn interrupted() -> Self {
        RunError::new(
            ErrorKind::Interrupted,
            "interrupted by a signal; the run stopped and its log was finished",
        )
    }

    pub fn actor(message: impl Into<String>) -> Self {
        RunError::new(ErrorKind::Actor, message)
    }

    pub(crate) fn transport(what: &str, e: impl std::fmt::Debug) -> Self {
        RunError::new(ErrorKind::Transport, format!("iceoryx2: {what}: {e:?}"))
    }

    pub(crate) fn log(e: xpdcs_log::LogError) -> Self {
        RunError::caused(ErrorKind::Log, e.to_string(), Cause::Log(e))
    }

    /// The plant cannot be built: the experiment's settings are to blame.
    pub(crate) fn plant(e: xpdcs_plant::PlantError) -> Self {
        RunError::caused(ErrorKind::Input, e.to_string(), Cause::Plant(e))
    }

    /// Whether the user's input is to blame (exit 2) rather than the run (exit 1).
    pub fn is_input(&self) -> bool {
        self.kind == ErrorKind::Input
    }
}

impl std::fmt::Display for RunError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.message)
    }
}

impl std::error::Error for RunError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self.cause.as_deref()? {
            Cause::Config(e) => Some(e),
            Cause::Plant(e) => Some(e),
            Cause::Log(e) => Some(e),
        }
    }
}

/// A located defect of an input file is bad input (exit 2), kept whole.
impl From<xpdcs_toml::ConfigError> for RunError {
    fn from(e: xpdcs_toml::ConfigError) -> Self {
        RunError::caused(ErrorKind::Input, e.to_string(), Cause::Config(e))
    }
}

/// The text of a panic's payload (a contained thread or reader panic).
pub use xpdcs_log::check::panic_message;

#[cfg(test)]
mod tests {
    use super::panic_message;

    #[test]
    fn a_contained_panic_keeps_its_message() {
        let of = |f: fn()| panic_message(std::panic::catch_unwind(f).unwrap_err().as_ref());
        let hook = std::panic::take_hook();
        std::panic::set_hook(Box::new(|_| {}));
        let (literal, formatted) = (of(|| panic!("a literal")), of(|| panic!("{}", 42)));
        let other = of(|| std::panic::panic_any(7u8));
        std::panic::set_hook(hook);
        assert_eq!(literal, "a literal");
        assert_eq!(formatted, "42");
        assert_eq!(other, "a panic without a message");
    }
}
