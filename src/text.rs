//! Text for a person: every message the tool prints is one line.

/// `text` with its control characters escaped (a line break as `\n`), so that a message
/// quoting what a file holds (a column name, a key, a serde error) stays one line.
pub fn one_line(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    for c in text.chars() {
        if c.is_control() {
            out.extend(c.escape_default());
        } else {
            out.push(c);
        }
    }
    out
}

/// A value of a configuration or data file that cannot be used: the field, in the file's own
/// notation (`rig.imus[0].rate_hz`), and what is wrong with it, in one line.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{field}: {problem}")]
pub struct FieldError {
    /// The field, as the file spells it.
    pub field: String,
    /// What is wrong with its value.
    pub problem: String,
}

impl FieldError {
    /// The problem `problem` of `field`.
    pub fn new(field: impl Into<String>, problem: impl Into<String>) -> Self {
        Self {
            field: field.into(),
            problem: problem.into(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn control_characters_are_escaped_and_the_rest_kept() {
        assert_eq!(one_line("a\nb\r\tc – ü"), "a\\nb\\r\\tc – ü");
        assert_eq!(one_line("plain"), "plain");
    }
}
