//! The `cayley_model!` proc-macro (entry points only; the work happens in `cayley-codegen`).
