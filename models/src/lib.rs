//! The paper's systems, scenarios and figures.
