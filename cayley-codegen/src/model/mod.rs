//! Declarative models: the front ends (proc-macro tokens and TOML files), validation with spans, and lowering onto the expression DAG.
