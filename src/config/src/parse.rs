//! Text to a validated `RigConfig`. Parsing and schema mapping are separate passes so a syntax
//! error is reported as such, and schema errors carry the dotted key that serde was inside.

use std::path::Path;

use crate::error::{ConfigError, location_of};
use crate::schema::RigConfig;

impl RigConfig {
    /// Reads, parses and validates a rig file. The error messages name the file as `path`
    /// displays.
    pub fn load(path: &Path) -> Result<RigConfig, ConfigError> {
        let file = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Io {
            file: file.clone(),
            source,
        })?;
        Self::from_toml_str(&text, &file)
    }

    /// Parses and validates TOML text; `file_label` is only used in error messages.
    pub fn from_toml_str(text: &str, file_label: &str) -> Result<RigConfig, ConfigError> {
        let de = toml::Deserializer::parse(text).map_err(|e| ConfigError::Syntax {
            file: file_label.to_owned(),
            location: e.span().map(|s| location_of(text, s.start)),
            message: e.message().trim().to_owned(),
        })?;
        let mut cfg: RigConfig =
            serde_path_to_error::deserialize(de).map_err(|e| schema_error(text, file_label, e))?;
        cfg.file = file_label.to_owned();
        cfg.validate()?;
        Ok(cfg)
    }

    /// The label given at load time (the path for `load`).
    pub fn file_label(&self) -> &str {
        &self.file
    }
}

fn schema_error(
    text: &str,
    file: &str,
    e: serde_path_to_error::Error<toml::de::Error>,
) -> ConfigError {
    let path = e.path().to_string();
    let inner = e.inner();
    let message = inner.message().trim().to_owned();
    // serde reports a missing field at its parent's path; naming the field itself is what
    // the operator needs to add.
    let top_level = path == ".";
    let key = match missing_field(&message) {
        Some(field) if path == "." => field.to_owned(),
        Some(field) => format!("{path}.{field}"),
        None if path == "." => "(top level)".to_owned(),
        None => path,
    };
    ConfigError::Schema {
        file: file.to_owned(),
        key,
        // A missing section has no place in the text; pointing at 1:1 would mislead.
        location: if top_level && missing_field(&message).is_some() {
            None
        } else {
            inner.span().map(|s| location_of(text, s.start))
        },
        message,
    }
}

fn missing_field(message: &str) -> Option<&str> {
    let rest = message.strip_prefix("missing field `")?;
    rest.split('`').next()
}
