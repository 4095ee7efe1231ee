//! Atomic file replacement ([`daml_core::write_atomic`]) with this crate's error.

use std::path::Path;

use crate::ReportError;

/// Writes `bytes` to `path` atomically: readers see either the old file or the complete
/// new one. On failure the temporary file is removed and `path` is left as it was.
pub(crate) fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), ReportError> {
    daml_core::write_atomic(path, bytes).map_err(|e| ReportError::io(path, e))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn missing_directory_is_an_io_error_naming_the_file() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("missing").join("a.bin");
        let err = write_atomic(&path, b"x").unwrap_err();
        assert!(matches!(err, ReportError::Io { .. }), "{err}");
        assert!(err.to_string().contains("a.bin"), "{err}");
    }
}
