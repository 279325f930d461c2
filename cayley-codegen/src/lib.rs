//! # cayley-codegen
//!
//! The symbolic core and code generator of cayley.

pub mod model;
