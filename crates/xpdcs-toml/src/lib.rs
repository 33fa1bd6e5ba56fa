//! Reading TOML so that every error teaches: the file, the line and column, the key, what is
//! wrong and how to fix it. Shared by experiment configs and topology files.

use std::fmt;
use std::ops::Range;
use std::path::{Path, PathBuf};

pub use toml::Spanned;

/// A defect of a TOML file.
#[derive(Debug, Clone, PartialEq)]
pub struct ConfigError {
    pub file: PathBuf,
    /// 1-based line and column.
    pub position: Option<(usize, usize)>,
    /// The dotted key, e.g. `controller.gains.elbow.kp`.
    pub key: String,
    pub message: String,
    pub hint: String,
}

impl fmt::Display for ConfigError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.file.display())?;
        if let Some((line, column)) = self.position {
            write!(f, ":{line}:{column}")?;
        }
        if !self.key.is_empty() {
            write!(f, ": {}", self.key)?;
        }
        write!(f, ": {}", self.message)?;
        if !self.hint.is_empty() {
            write!(f, "\n  hint: {}", self.hint)?;
        }
        Ok(())
    }
}

impl std::error::Error for ConfigError {}

/// The closed range a number of a file must lie in, stated in its error: every number is
/// finite and physically meaningful before anything is built from it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bound {
    pub min: f64,
    pub max: f64,
    /// The unit, for the message (`"s"`, `"kg"`, `""`).
    pub unit: &'static str,
    /// What the value means or how to choose it.
    pub hint: &'static str,
}

impl Bound {
    pub const fn new(min: f64, max: f64, unit: &'static str, hint: &'static str) -> Bound {
        Bound {
            min,
            max,
            unit,
            hint,
        }
    }

    /// Finite and within `min..=max`.
    pub fn admits(&self, value: f64) -> bool {
        value.is_finite() && value >= self.min && value <= self.max
    }

    /// "allowed 0.001 to 100000 s".
    pub fn describe(&self) -> String {
        let unit = if self.unit.is_empty() {
            String::new()
        } else {
            format!(" {}", self.unit)
        };
        format!(
            "allowed {} to {}{unit}",
            readable(self.min),
            readable(self.max)
        )
    }
}

/// A number as a person writes it: plain in 0.001..1e6, scientific outside.
pub fn readable(v: f64) -> String {
    if v == 0.0 || (1e-3..1e6).contains(&v.abs()) {
        format!("{v}")
    } else {
        format!("{v:e}")
    }
}

/// The text of a TOML file, to turn byte spans into lines and columns.
#[derive(Debug, Clone, Copy)]
pub struct Source<'a> {
    pub path: &'a Path,
    pub text: &'a str,
}

/// The span of a value read with [`Spanned`], `None` for a default that has no place in the
/// file (defaults are made with the empty span 0..0).
pub fn span_of<T>(s: &Spanned<T>) -> Option<Range<usize>> {
    let span = s.span();
    (span.end > 0).then_some(span)
}

/// A default value for a `Spanned` field: no span.
pub fn unspanned<T>(value: T) -> Spanned<T> {
    Spanned::new(0..0, value)
}

/// Read a whole file, as a [`ConfigError`] if it cannot be read.
pub fn read(path: &Path, what: &str) -> Result<String, ConfigError> {
    xpdcs_files::read_text(path, xpdcs_files::MAX_TOML_BYTES).map_err(|e| ConfigError {
        file: path.to_path_buf(),
        position: None,
        key: String::new(),
        message: e.to_string(),
        hint: format!("check the path; {what}"),
    })
}

impl Source<'_> {
    /// 1-based (line, column) of a byte offset.
    pub fn position(&self, offset: usize) -> (usize, usize) {
        let before = &self.text[..offset.min(self.text.len())];
        let line = before.matches('\n').count() + 1;
        let column = before.len() - before.rfind('\n').map_or(0, |i| i + 1) + 1;
        (line, column)
    }

    pub fn error(
        &self,
        span: Option<Range<usize>>,
        key: impl Into<String>,
        message: impl Into<String>,
        hint: impl Into<String>,
    ) -> ConfigError {
        ConfigError {
            file: self.path.to_path_buf(),
            position: span.map(|s| self.position(s.start)),
            key: key.into(),
            message: message.into(),
            hint: hint.into(),
        }
    }

    /// Parse the whole file as `T`, turning toml's error into a located [`ConfigError`].
    pub fn parse<T: serde::de::DeserializeOwned>(&self) -> Result<T, ConfigError> {
        toml::from_str(self.text).map_err(|e| {
            let message = e.message().trim().to_string();
            // Type errors carry no key of their own: the line they point at names it.
            let mistyped = message.contains("wanted string or table")
                || message.contains("invalid type");
            let key = match e.span() {
                Some(s) if mistyped => self.key_at(s.start),
                _ => String::new(),
            };
            let hint = if message.contains("wanted string or table") {
                "this key takes one of its names, as a string in quotes (docs/CONFIG.md lists each key's names)"
            } else if message.contains("unknown field") {
                "remove the key or correct its spelling; the expected keys are listed above"
            } else if message.contains("invalid type") {
                "give the value the type the message names (numbers are 1.0, strings are \"..\")"
            } else if message.contains("unknown variant") {
                "use one of the listed values"
            } else if message.contains("missing field") {
                "add the missing key"
            } else {
                "see the examples in configs/ and topologies/"
            };
            self.error(e.span(), key, message, hint)
        })
    }

    /// The key written on the line of byte `offset` (`a.b` of `a.b = 1`), or "" if that line
    /// assigns none: what a parser's error is about.
    fn key_at(&self, offset: usize) -> String {
        let start = self.text[..offset.min(self.text.len())]
            .rfind('\n')
            .map_or(0, |i| i + 1);
        let line = self.text[start..].lines().next().unwrap_or("");
        match line.split_once('=') {
            Some((key, _))
                if !key.trim().is_empty()
                    && key.trim().chars().all(|c| {
                        c.is_ascii_alphanumeric() || matches!(c, '_' | '-' | '.' | '"' | ' ')
                    }) =>
            {
                key.trim().replace([' ', '"'], "")
            }
            _ => String::new(),
        }
    }

    /// `value` checked against `bound`, as a located error naming the allowed range.
    pub fn bounded(
        &self,
        key: &str,
        span: Option<Range<usize>>,
        value: f64,
        bound: &Bound,
    ) -> Result<f64, ConfigError> {
        if bound.admits(value) {
            Ok(value)
        } else {
            Err(self.error(
                span,
                key,
                format!("{} is out of range: {}", readable(value), bound.describe()),
                bound.hint,
            ))
        }
    }

    /// A spanned value checked against `bound`.
    pub fn within(
        &self,
        key: &str,
        value: &Spanned<f64>,
        bound: &Bound,
    ) -> Result<f64, ConfigError> {
        self.bounded(key, span_of(value), *value.get_ref(), bound)
    }

    /// Whether the file's top level has any of `keys`: how a file of one kind, passed where
    /// another belongs, is recognized (it parses as TOML, but not as what was asked for).
    pub fn has_top_level(&self, keys: &[&str]) -> bool {
        self.text
            .parse::<toml::Table>()
            .is_ok_and(|t| keys.iter().any(|k| t.contains_key(*k)))
    }

    /// A value that must be positive and finite.
    pub fn positive(&self, key: &str, value: &Spanned<f64>) -> Result<f64, ConfigError> {
        let v = *value.get_ref();
        if v.is_finite() && v > 0.0 {
            Ok(v)
        } else {
            Err(self.error(
                span_of(value),
                key,
                format!("must be positive, found {v}"),
                "use a value > 0",
            ))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn positions_are_one_based() {
        let src = Source {
            path: Path::new("x.toml"),
            text: "a = 1\nbb = 2\n",
        };
        assert_eq!(src.position(0), (1, 1));
        assert_eq!(src.position(6), (2, 1));
        assert_eq!(src.position(9), (2, 4));
    }

    #[test]
    fn parse_errors_are_located() {
        #[derive(serde::Deserialize, Debug)]
        #[serde(deny_unknown_fields)]
        #[allow(dead_code)]
        struct T {
            a: f64,
        }
        let src = Source {
            path: Path::new("x.toml"),
            text: "a = 1.0\nb = 2\n",
        };
        let err = src.parse::<T>().unwrap_err();
        assert_eq!(err.position, Some((2, 1)));
        assert!(
            err.to_string().starts_with("x.toml:2:1: unknown field `b`"),
            "{err}"
        );
    }
}
