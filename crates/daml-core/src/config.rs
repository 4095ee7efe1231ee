//! Config parsing with errors that name their origin.
//!
//! Every component config derives `serde::Deserialize` with `deny_unknown_fields`; these
//! helpers turn serde's messages into [`CoreError::InvalidConfig`] that say which file
//! (or preset) was wrong.

use std::path::Path;

use serde::de::DeserializeOwned;

use crate::{CoreError, Result};

/// Parses TOML text; `origin` names the file or preset in the error.
pub fn parse_toml_config<T: DeserializeOwned>(text: &str, origin: &str) -> Result<T> {
    toml::from_str(text).map_err(|e| CoreError::config(origin, e.to_string().trim_end()))
}

/// Parses JSON text; `origin` names the file or preset in the error.
pub fn parse_json_config<T: DeserializeOwned>(text: &str, origin: &str) -> Result<T> {
    serde_json::from_str(text).map_err(|e| CoreError::config(origin, e))
}

/// Reads and parses a TOML config file.
pub fn read_toml_config<T: DeserializeOwned>(path: &Path) -> Result<T> {
    let text = std::fs::read_to_string(path).map_err(|source| CoreError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    parse_toml_config(&text, &path.display().to_string())
}

/// Whether `value` is its type's default: for `skip_serializing_if`, so that a new option
/// left at its default is left out of serialised configs (and the cache keys and
/// fingerprints made from them stay valid).
pub fn is_default<T: Default + PartialEq>(value: &T) -> bool {
    *value == T::default()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Debug, serde::Deserialize)]
    #[serde(deny_unknown_fields)]
    #[allow(dead_code)]
    struct Small {
        a: usize,
    }

    #[test]
    fn unknown_field_is_a_named_error() {
        let err = parse_toml_config::<Small>("a = 1\nb = 2\n", "cfg.toml").unwrap_err();
        let msg = err.to_string();
        assert!(msg.contains("cfg.toml"), "{msg}");
        assert!(msg.contains("unknown field"), "{msg}");
    }

    #[test]
    fn missing_file_names_the_path() {
        let err = read_toml_config::<Small>(Path::new("/nonexistent/x.toml")).unwrap_err();
        assert!(err.to_string().contains("/nonexistent/x.toml"));
    }
}
