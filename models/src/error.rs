//! Typed errors of the models crate ([`ParamError`]) and the validation helpers every model's
//! parameters go through, so that an impossible value is reported with the scenario key it came
//! from instead of producing NaN or a panic.

use nalgebra::Matrix3;
use thiserror::Error;

/// An impossible or malformed model parameter, named by its scenario key (e.g. `spacecraft.mass`).
#[derive(Debug, Clone, PartialEq, Error)]
#[error("{key}: {message}")]
pub struct ParamError {
    /// The dotted scenario key, e.g. `spacecraft.inertia`.
    pub key: String,
    /// What is wrong with the value.
    pub message: String,
}

impl ParamError {
    /// A new error for `key`.
    pub fn new(key: impl Into<String>, message: impl Into<String>) -> Self {
        Self {
            key: key.into(),
            message: message.into(),
        }
    }
}

/// Requires a finite value.
pub fn finite(key: &str, v: f64) -> Result<f64, ParamError> {
    if v.is_finite() {
        Ok(v)
    } else {
        Err(ParamError::new(key, format!("must be finite, got {v}")))
    }
}

/// Requires a finite, strictly positive value.
pub fn positive(key: &str, v: f64) -> Result<f64, ParamError> {
    if v.is_finite() && v > 0.0 {
        Ok(v)
    } else {
        Err(ParamError::new(key, format!("must be positive, got {v}")))
    }
}

/// Requires a finite, non-negative value.
pub fn non_negative(key: &str, v: f64) -> Result<f64, ParamError> {
    if v.is_finite() && v >= 0.0 {
        Ok(v)
    } else {
        Err(ParamError::new(
            key,
            format!("must be non-negative, got {v}"),
        ))
    }
}

/// Requires every component of a vector to be finite.
pub fn finite3(key: &str, v: [f64; 3]) -> Result<nalgebra::Vector3<f64>, ParamError> {
    if v.iter().all(|x| x.is_finite()) {
        Ok(nalgebra::Vector3::from(v))
    } else {
        Err(ParamError::new(key, format!("must be finite, got {v:?}")))
    }
}

/// Requires a symmetric positive definite 3×3 matrix (rows as given in the scenario); returns it
/// and its inverse.
pub fn spd3(key: &str, rows: [[f64; 3]; 3]) -> Result<(Matrix3<f64>, Matrix3<f64>), ParamError> {
    let m = Matrix3::from_fn(|i, j| rows[i][j]);
    if !m.iter().all(|x| x.is_finite()) {
        return Err(ParamError::new(key, "must be finite"));
    }
    let scale = m.amax().max(f64::MIN_POSITIVE);
    if (m - m.transpose()).amax() > 1e-12 * scale {
        return Err(ParamError::new(key, "must be symmetric"));
    }
    let chol = m
        .cholesky()
        .ok_or_else(|| ParamError::new(key, "must be positive definite"))?;
    // Reject matrices that are positive definite only to rounding (pivot ≤ 1e-12 of the scale).
    let l = chol.l();
    if (0..3).any(|i| l[(i, i)] * l[(i, i)] <= 1e-12 * scale) {
        return Err(ParamError::new(key, "must be positive definite"));
    }
    Ok((m, chol.inverse()))
}
