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

/// Longest message kept, in characters: a rejected value can be a long array, and echoing it
/// whole once made a two-million-character error line.
pub const MAX_MESSAGE_CHARS: usize = 300;

/// `s` cut to `max` characters, saying how much was cut.
pub fn cap(s: String, max: usize) -> String {
    match s.char_indices().nth(max) {
        None => s,
        Some((at, _)) => {
            let n = s.chars().count() - max;
            format!("{}... ({} more characters)", &s[..at], n)
        }
    }
}

/// `s` with its line breaks written as `\n` and `\r`.
fn one_line(s: String) -> String {
    if s.contains(['\n', '\r']) { s.replace('\n', "\\n").replace('\r', "\\r") } else { s }
}

impl ConfigError {
    /// Build an error for `file`, `key`; each part is capped at [`MAX_MESSAGE_CHARS`].
    /// Line breaks are escaped: an error is one line, whatever value it echoes.
    pub fn new(file: impl Into<String>, key: impl Into<String>, msg: impl Into<String>) -> Self {
        let part = |s: String| cap(one_line(s), MAX_MESSAGE_CHARS);
        ConfigError { file: part(file.into()), key: part(key.into()), msg: part(msg.into()) }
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn long_messages_are_capped() {
        let e = ConfigError::new("f.toml", "k", "x".repeat(100_000));
        assert!(e.to_string().len() < 400, "{}", e.to_string().len());
        assert!(e.msg.ends_with("(99700 more characters)"));
        assert_eq!(cap("\u{e9}t\u{e9}".into(), 2), "\u{e9}t... (1 more characters)");
        assert_eq!(cap("short".into(), 300), "short");
        // a multi-line string value echoed in a message stays on one line
        let e = ConfigError::new("f.toml", "format", "must be 1, got \"\"\"\n\r\n\"\"\"");
        assert_eq!(e.to_string(), "f.toml: format: must be 1, got \"\"\"\\n\\r\\n\"\"\"");
    }
}
