//! Errors meant for an operator at a terminal: each names the file, the dotted key, the value
//! found and what was expected, so the fix is obvious without reading the source.

use std::fmt;

use serde::Serialize;

/// One violated rule: `key = value: expected ...`.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct Issue {
    /// Dotted path, e.g. `root.support[2].kr_n_per_m`.
    pub key: String,
    /// The offending value as written in TOML (strings quoted).
    pub value: String,
    /// Completes the sentence "expected ...".
    pub expected: String,
}

impl fmt::Display for Issue {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{} = {}: expected {}",
            self.key, self.value, self.expected
        )
    }
}

/// A position in the source text, 1-based.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct Location {
    pub line: usize,
    pub column: usize,
}

#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    #[error("{file}: cannot read the rig configuration: {source}")]
    Io {
        file: String,
        #[source]
        source: std::io::Error,
    },
    /// The text is not TOML.
    #[error("{file}{}: TOML syntax error: {message}", loc(.location))]
    Syntax {
        file: String,
        location: Option<Location>,
        message: String,
    },
    /// Valid TOML that does not fit the schema: unknown or missing key, wrong type.
    #[error("{file}{}: {key}: {message}", loc(.location))]
    Schema {
        file: String,
        key: String,
        location: Option<Location>,
        message: String,
    },
    /// Well-formed but physically or logically wrong values; all of them, one per line.
    #[error("{}", issues_text(.file, .issues))]
    Invalid { file: String, issues: Vec<Issue> },
    /// The model's own parameter check refused the resolved parameters.
    #[error("{file}: the resolved model parameters are invalid: {source}")]
    Model {
        file: String,
        #[source]
        source: gustrig_model::ModelError,
    },
}

impl ConfigError {
    pub fn file(&self) -> &str {
        match self {
            ConfigError::Io { file, .. }
            | ConfigError::Syntax { file, .. }
            | ConfigError::Schema { file, .. }
            | ConfigError::Invalid { file, .. }
            | ConfigError::Model { file, .. } => file,
        }
    }

    /// The value-level issues (empty for I/O, syntax, schema and model errors).
    pub fn issues(&self) -> &[Issue] {
        match self {
            ConfigError::Invalid { issues, .. } => issues,
            _ => &[],
        }
    }

    pub(crate) fn invalid(file: &str, issue: Issue) -> Self {
        ConfigError::Invalid {
            file: file.to_owned(),
            issues: vec![issue],
        }
    }
}

fn loc(location: &Option<Location>) -> String {
    match location {
        Some(l) => format!(":{}:{}", l.line, l.column),
        None => String::new(),
    }
}

fn issues_text(file: &str, issues: &[Issue]) -> String {
    let lines: Vec<String> = issues.iter().map(|i| format!("{file}: {i}")).collect();
    lines.join("\n")
}

/// 1-based line and column (in characters) of a byte offset; offsets past the end or inside a
/// character clamp to the nearest valid position rather than failing.
pub(crate) fn location_of(text: &str, offset: usize) -> Location {
    let mut end = offset.min(text.len());
    while !text.is_char_boundary(end) {
        end -= 1;
    }
    let before = &text[..end];
    let line = before.matches('\n').count() + 1;
    let line_start = before.rfind('\n').map_or(0, |i| i + 1);
    let column = before[line_start..].chars().count() + 1;
    Location { line, column }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn locations_are_one_based_and_clamped() {
        let text = "a = 1\nbé = 2\n";
        assert_eq!(location_of(text, 0), Location { line: 1, column: 1 });
        assert_eq!(location_of(text, 6), Location { line: 2, column: 1 });
        // Byte 8 is inside 'é': clamps back to its start.
        assert_eq!(location_of(text, 8), Location { line: 2, column: 2 });
        assert_eq!(location_of(text, 999).line, 3);
    }

    #[test]
    fn invalid_lists_every_issue_with_the_file() {
        let e = ConfigError::Invalid {
            file: "x.toml".into(),
            issues: vec![
                Issue {
                    key: "wing.span_m".into(),
                    value: "-0.4572".into(),
                    expected: "a positive length in metres".into(),
                },
                Issue {
                    key: "aero.strips".into(),
                    value: "0".into(),
                    expected: "at least 1".into(),
                },
            ],
        };
        assert_eq!(
            e.to_string(),
            "x.toml: wing.span_m = -0.4572: expected a positive length in metres\n\
             x.toml: aero.strips = 0: expected at least 1"
        );
    }
}
