//! The generic, runtime-N reference implementation of the paper's equations (nalgebra).
