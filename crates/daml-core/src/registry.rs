//! Plugins chosen by name.
//!
//! A [`Registry`] maps names to constructors (any `F`, typically a function pointer).
//! Plugin crates expose a `register_builtin(&mut Registry<..>)` function with one line
//! per plugin, so adding a plugin is one new file plus one registration line.

use crate::{CoreError, Result};

/// Named entries of one plugin kind.
#[derive(Debug, Clone)]
pub struct Registry<F> {
    kind: &'static str,
    entries: Vec<Entry<F>>,
}

#[derive(Debug, Clone)]
struct Entry<F> {
    name: String,
    description: String,
    value: F,
}

impl<F> Registry<F> {
    /// An empty registry for plugins of `kind` (used in error messages).
    pub fn new(kind: &'static str) -> Self {
        Registry {
            kind,
            entries: Vec::new(),
        }
    }

    /// Adds an entry; a name registered twice is an error.
    pub fn register(&mut self, name: &str, description: &str, value: F) -> Result<&mut Self> {
        if self.entries.iter().any(|e| e.name == name) {
            return Err(CoreError::Unsupported(format!(
                "{} '{name}' is registered twice",
                self.kind
            )));
        }
        self.entries.push(Entry {
            name: name.into(),
            description: description.into(),
            value,
        });
        Ok(self)
    }

    /// The entry called `name`.
    pub fn get(&self, name: &str) -> Result<&F> {
        self.entries
            .iter()
            .find(|e| e.name == name)
            .map(|e| &e.value)
            .ok_or_else(|| CoreError::UnknownPlugin {
                kind: self.kind.into(),
                name: name.into(),
                available: self.names().join(", "),
            })
    }

    /// Registered names, in registration order.
    pub fn names(&self) -> Vec<&str> {
        self.entries.iter().map(|e| e.name.as_str()).collect()
    }

    /// `(name, description)` pairs, for `--help`-style listings.
    pub fn describe(&self) -> Vec<(&str, &str)> {
        self.entries
            .iter()
            .map(|e| (e.name.as_str(), e.description.as_str()))
            .collect()
    }

    /// The plugin kind.
    pub fn kind(&self) -> &'static str {
        self.kind
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn unknown_name_lists_the_registered_ones() {
        let mut r: Registry<fn() -> u32> = Registry::new("loss");
        r.register("a", "first", || 1).unwrap();
        r.register("b", "second", || 2).unwrap();
        assert_eq!((r.get("b").unwrap())(), 2);
        let msg = r.get("c").unwrap_err().to_string();
        assert!(
            msg.contains("unknown loss 'c'") && msg.contains("a, b"),
            "{msg}"
        );
        assert!(r.register("a", "again", || 3).is_err());
    }
}
