//! Cross-crate tests of cayley live in `tests/tests/`; this library is intentionally empty.
