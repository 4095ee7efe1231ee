//! Cross-crate tests live in `tests/tests/integration/` (one test binary).
