//! The issue collector every section check writes into.

use std::fmt::Display;

use super::quoted;
use crate::error::{ConfigError, Issue};

#[derive(Default)]
pub(crate) struct Checker {
    pub(crate) issues: Vec<Issue>,
}

impl Checker {
    pub(crate) fn push(
        &mut self,
        key: impl Into<String>,
        value: impl Display,
        expected: impl Into<String>,
    ) {
        self.issues.push(Issue {
            key: key.into(),
            value: value.to_string(),
            expected: expected.into(),
        });
    }

    /// Closed interval; NaN and infinities always fail. Returns whether the value passed so
    /// dependent checks can be skipped instead of piling derived complaints on one mistake.
    pub(crate) fn range(&mut self, key: &str, v: f64, lo: f64, hi: f64, what: &str) -> bool {
        let ok = v.is_finite() && v >= lo && v <= hi;
        if !ok {
            self.push(key, v, format!("{what} in [{lo}, {hi}]"));
        }
        ok
    }

    /// (0, hi]: for quantities where zero would be degenerate.
    pub(crate) fn positive(&mut self, key: &str, v: f64, hi: f64, what: &str) -> bool {
        let ok = v.is_finite() && v > 0.0 && v <= hi;
        if !ok {
            self.push(key, v, format!("{what} in (0, {hi}]"));
        }
        ok
    }

    pub(super) fn finite(&mut self, key: &str, v: f64) -> bool {
        let ok = v.is_finite();
        if !ok {
            self.push(key, v, "a finite number");
        }
        ok
    }

    pub(super) fn count(&mut self, key: &str, v: u64, lo: u64, hi: u64, what: &str) -> bool {
        let ok = v >= lo && v <= hi;
        if !ok {
            self.push(key, v, format!("{what} in {lo}..={hi}"));
        }
        ok
    }

    pub(super) fn name(&mut self, key: &str, v: &str) -> bool {
        let ok = !v.trim().is_empty() && !v.chars().any(char::is_control);
        if !ok {
            self.push(
                key,
                quoted(v),
                "a non-empty name without control characters",
            );
        }
        ok
    }

    pub(super) fn finish(self, file: &str) -> Result<(), ConfigError> {
        if self.issues.is_empty() {
            Ok(())
        } else {
            Err(ConfigError::Invalid {
                file: file.to_owned(),
                issues: self.issues,
            })
        }
    }
}
