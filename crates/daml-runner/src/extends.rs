//! Preset files that build on another: `extends = "other.toml"` at the top of a file makes
//! it the other file (a path relative to this one) with this file's settings deep-merged on
//! top. Tables merge key by key, as scene overrides do; any other value, arrays such as
//! `[[rows]]` or `scenes` included, replaces the inherited one whole. A chain of files may
//! extend one another, but not in a cycle.

use std::path::{Path, PathBuf};

use crate::{merge, read_text, Result, RunnerError};

/// The key naming the file a preset file builds on.
pub(crate) const EXTENDS: &str = "extends";

/// `own`, the table of the preset file at `path`, with its `extends` chain resolved and the
/// `extends` key removed.
pub(crate) fn resolved_table(path: &Path, own: toml::Table) -> Result<toml::Table> {
    resolve(path, own, &mut Vec::new())
}

fn resolve(path: &Path, mut own: toml::Table, chain: &mut Vec<PathBuf>) -> Result<toml::Table> {
    let id = path.canonicalize().map_err(|source| RunnerError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    if chain.contains(&id) {
        return Err(RunnerError::Config(format!(
            "{}: `extends` forms a cycle ({})",
            path.display(),
            chain
                .iter()
                .chain(std::iter::once(&id))
                .map(|p| p.display().to_string())
                .collect::<Vec<_>>()
                .join(" -> ")
        )));
    }
    chain.push(id);
    let Some(parent) = own.remove(EXTENDS) else {
        return Ok(own);
    };
    let toml::Value::String(parent) = parent else {
        return Err(RunnerError::Config(format!(
            "{}: `extends` must be a file name (a string), not {}",
            path.display(),
            parent.type_str()
        )));
    };
    let parent_path = path.parent().unwrap_or(Path::new(".")).join(parent);
    let mut table = read_table(&parent_path)
        .and_then(|parent| resolve(&parent_path, parent, chain))
        .map_err(|e| match e {
            RunnerError::Io {
                path: missing,
                source,
            } if missing == parent_path => RunnerError::Config(format!(
                "{}: the file it extends, {}, cannot be read: {source}",
                path.display(),
                missing.display()
            )),
            other => other,
        })?;
    merge(&mut table, &own);
    Ok(table)
}

fn read_table(path: &Path) -> Result<toml::Table> {
    read_text(path)?
        .parse::<toml::Table>()
        .map_err(|source| RunnerError::Toml {
            context: format!("{}: not a TOML file", path.display()),
            source: Box::new(source),
        })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn resolve_file(path: &Path) -> Result<toml::Table> {
        resolved_table(path, read_table(path)?)
    }

    /// A fresh folder under the system's temporary one.
    fn folder(name: &str) -> PathBuf {
        let dir =
            std::env::temp_dir().join(format!("daml-runner-extends-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        dir
    }

    #[test]
    fn a_file_overrides_what_it_extends_key_by_key() {
        let dir = folder("merge");
        std::fs::write(
            dir.join("base.toml"),
            "seed = 0\nscenes = [\"placing\", \"pushing\"]\n[train]\niterations = 10\nval_every = 5\n",
        )
        .unwrap();
        std::fs::create_dir_all(dir.join("sub")).unwrap();
        std::fs::write(
            dir.join("sub/mid.toml"),
            "extends = \"../base.toml\"\nscenes = [\"placing\"]\n[train]\niterations = 20\n",
        )
        .unwrap();
        std::fs::write(
            dir.join("sub/top.toml"),
            "extends = \"mid.toml\"\nseed = 7\n",
        )
        .unwrap();
        let t = resolve_file(&dir.join("sub/top.toml")).unwrap();
        assert!(!t.contains_key(EXTENDS));
        assert_eq!(t["seed"].as_integer(), Some(7));
        assert_eq!(t["scenes"].as_array().map(Vec::len), Some(1));
        assert_eq!(t["train"]["iterations"].as_integer(), Some(20));
        assert_eq!(t["train"]["val_every"].as_integer(), Some(5));
    }

    #[test]
    fn a_cycle_a_missing_parent_and_a_bad_value_are_named() {
        let dir = folder("errors");
        std::fs::write(dir.join("a.toml"), "extends = \"b.toml\"\n").unwrap();
        std::fs::write(dir.join("b.toml"), "extends = \"a.toml\"\n").unwrap();
        let e = resolve_file(&dir.join("a.toml")).unwrap_err().to_string();
        assert!(e.contains("cycle") && e.contains("b.toml"), "{e}");

        std::fs::write(dir.join("c.toml"), "extends = \"gone.toml\"\n").unwrap();
        let e = resolve_file(&dir.join("c.toml")).unwrap_err().to_string();
        assert!(e.contains("c.toml") && e.contains("gone.toml"), "{e}");

        std::fs::write(dir.join("d.toml"), "extends = 3\n").unwrap();
        let e = resolve_file(&dir.join("d.toml")).unwrap_err().to_string();
        assert!(e.contains("d.toml") && e.contains("string"), "{e}");
    }
}
