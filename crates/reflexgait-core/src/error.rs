//! Configuration errors: every rejected input names its file, its key path and what is allowed.

use std::fmt;

/// A rejected input file or value.
#[derive(Debug, Clone, PartialEq)]
pub struct ConfigError {
    /// The file the value came from (or a pseudo-file such as `<params>`).
    pub file: String,
    /// Dotted key path inside the file, empty for file-level errors.
    pub key: String,
    /// What is wrong and what is allowed.
    pub msg: String,
}

impl ConfigError {
    /// Build an error for `file`, `key`.
    pub fn new(file: impl Into<String>, key: impl Into<String>, msg: impl Into<String>) -> Self {
        ConfigError { file: file.into(), key: key.into(), msg: msg.into() }
    }
}

impl fmt::Display for ConfigError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.key.is_empty() {
            write!(f, "{}: {}", self.file, self.msg)
        } else {
            write!(f, "{}: {}: {}", self.file, self.key, self.msg)
        }
    }
}

impl std::error::Error for ConfigError {}

/// Result alias for loading.
pub type Result<T> = std::result::Result<T, ConfigError>;
