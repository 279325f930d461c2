//! # cayley-codegen
//!
//! The symbolic core and code generator of cayley. The modules are the stages of the pipeline:
//!
//! 1. [`expr`]: the hash-consed expression DAG (canonical forms, differentiation, substitution,
//!    interpreter, s-expressions).
//! 2. [`linalg`]: small dense matrices of expressions (products, skew/cross, solves).
//! 3. [`program`]: a straight-line program from output expressions (CSE, DCE, schedule, op counts).
//! 4. [`emit`]: Rust and C text from a program through one printer (C files through tera templates).
//!
//! Products built on the pipeline: [`kinematics`] (the Cayley kinematics for a fixed N), [`model`]
//! (the front ends) and [`dynamics`] (models → Cayley-form right-hand side), chained by the
//! pipeline driver [`compile`] (the only module that calls every stage); the build.rs
//! [`builder`] and the proc-macro call the driver.

// The pipeline, stage by stage.
pub mod expr;

pub mod linalg;

pub mod program;

pub mod emit;

// Products built on the pipeline.
pub mod kinematics;

pub mod model;

pub mod dynamics;

pub mod compile;

pub mod builder;
