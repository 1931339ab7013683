//! Typed errors of the shared contract.

use crate::mission::{MissionSource, line_col, locate};

/// One problem found by static validation, named by its field path.
#[derive(Debug, Clone, PartialEq)]
pub struct FieldError {
    pub field: String,
    pub message: String,
    pub line: Option<usize>,
    pub column: Option<usize>,
}

impl std::fmt::Display for FieldError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match (self.line, self.column) {
            (Some(l), Some(c)) => {
                write!(f, "line {l}, column {c}: `{}` {}", self.field, self.message)
            }
            _ => write!(f, "`{}` {}", self.field, self.message),
        }
    }
}

#[derive(Debug, thiserror::Error)]
pub enum MissionError {
    #[error("cannot read mission file {path}: {source}")]
    Io {
        path: String,
        #[source]
        source: std::io::Error,
    },
    /// Syntax, type or unknown-field errors (tier 1a).
    #[error("{origin}:{line}:{column}: {}{message}", field.as_ref().map(|f| format!("`{f}`: ")).unwrap_or_default())]
    Parse {
        origin: String,
        field: Option<String>,
        line: usize,
        column: usize,
        message: String,
    },
    /// Static cross-field checks (tier 1b); every problem is listed.
    #[error("{origin}: invalid mission:\n{}", errors.iter().map(|e| format!("  {e}")).collect::<Vec<_>>().join("\n"))]
    Invalid {
        origin: String,
        errors: Vec<FieldError>,
    },
    /// Checks that need the generated scenario (tier 2).
    #[error("{origin}: the generated scenario is unusable:\n{}", errors.iter().map(|e| format!("  {e}")).collect::<Vec<_>>().join("\n"))]
    Scenario {
        origin: String,
        errors: Vec<FieldError>,
    },
    #[error("cannot serialise mission: {0}")]
    Serialize(String),
}

impl MissionError {
    pub(crate) fn from_toml(
        e: &toml::de::Error,
        text: &str,
        source: &MissionSource,
        path: Option<String>,
    ) -> MissionError {
        let (line, column) = e.span().map(|s| line_col(text, s.start)).unwrap_or((1, 1));
        let path = path.filter(|p| !p.is_empty() && p != ".");
        MissionError::Parse {
            origin: source.to_string(),
            field: path,
            line,
            column,
            message: e.message().trim().to_string(),
        }
    }

    pub(crate) fn invalid(
        mut errors: Vec<FieldError>,
        text: &str,
        source: &MissionSource,
    ) -> MissionError {
        for e in &mut errors {
            if let Some((l, c)) = locate(text, &e.field) {
                e.line = Some(l);
                e.column = Some(c);
            }
        }
        MissionError::Invalid {
            origin: source.to_string(),
            errors,
        }
    }

    /// The field paths this error names (for tests and tools).
    pub fn fields(&self) -> Vec<String> {
        match self {
            MissionError::Parse { field, .. } => field.iter().cloned().collect(),
            MissionError::Invalid { errors, .. } | MissionError::Scenario { errors, .. } => {
                errors.iter().map(|e| e.field.clone()).collect()
            }
            _ => Vec::new(),
        }
    }

    /// The first line this error points at, if any.
    pub fn line(&self) -> Option<usize> {
        match self {
            MissionError::Parse { line, .. } => Some(*line),
            MissionError::Invalid { errors, .. } | MissionError::Scenario { errors, .. } => {
                errors.iter().find_map(|e| e.line)
            }
            _ => None,
        }
    }
}

/// A message that fails its `validate()`: named by message type and field.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MessageError {
    #[error("{message}.{field}: not a finite number")]
    NotFinite {
        message: &'static str,
        field: &'static str,
    },
    #[error("{message}.{field}: value {value} out of range {range}")]
    OutOfRange {
        message: &'static str,
        field: &'static str,
        value: f64,
        range: &'static str,
    },
    #[error("{message}.{field}: length {len} exceeds capacity {capacity}")]
    OverCapacity {
        message: &'static str,
        field: &'static str,
        len: usize,
        capacity: usize,
    },
    #[error("{message}.{field}: unknown code {code}")]
    UnknownCode {
        message: &'static str,
        field: &'static str,
        code: u32,
    },
    #[error("{message}.{field}: {reason}")]
    Inconsistent {
        message: &'static str,
        field: &'static str,
        reason: &'static str,
    },
}

impl MessageError {
    /// The message type this error concerns.
    pub fn message_type(&self) -> &'static str {
        match self {
            MessageError::NotFinite { message, .. }
            | MessageError::OutOfRange { message, .. }
            | MessageError::OverCapacity { message, .. }
            | MessageError::UnknownCode { message, .. }
            | MessageError::Inconsistent { message, .. } => message,
        }
    }
    /// A short stable name for the kind of error, for counting rejections.
    pub fn kind(&self) -> &'static str {
        match self {
            MessageError::NotFinite { .. } => "not_finite",
            MessageError::OutOfRange { .. } => "out_of_range",
            MessageError::OverCapacity { .. } => "over_capacity",
            MessageError::UnknownCode { .. } => "unknown_code",
            MessageError::Inconsistent { .. } => "inconsistent",
        }
    }
}
