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

/// A number as the CLI prints it: Rust's shortest round-trip form, in `e` notation for very large
/// or small magnitudes (`1e-20`, never `0.00000000000000000001`).
pub fn num(x: f64) -> String {
    format!("{x:?}")
}

/// A vector of numbers as [`num`] prints them, `[a, b, c]`.
pub fn nums(v: &[f64]) -> String {
    let items: Vec<String> = v.iter().map(|&x| num(x)).collect();
    format!("[{}]", items.join(", "))
}

/// Requires a finite value.
pub fn finite(key: &str, v: f64) -> Result<f64, ParamError> {
    if v.is_finite() {
        Ok(v)
    } else {
        Err(ParamError::new(
            key,
            format!("must be finite, got {}", num(v)),
        ))
    }
}

/// Requires a finite, strictly positive value.
pub fn positive(key: &str, v: f64) -> Result<f64, ParamError> {
    if v.is_finite() && v > 0.0 {
        Ok(v)
    } else {
        Err(ParamError::new(
            key,
            format!("must be positive, got {}", num(v)),
        ))
    }
}

/// Requires a finite, non-negative value.
pub fn non_negative(key: &str, v: f64) -> Result<f64, ParamError> {
    if v.is_finite() && v >= 0.0 {
        Ok(v)
    } else {
        Err(ParamError::new(
            key,
            format!("must be non-negative, got {}", num(v)),
        ))
    }
}

/// Requires every component of a vector to be finite.
pub fn finite3(key: &str, v: [f64; 3]) -> Result<nalgebra::Vector3<f64>, ParamError> {
    if v.iter().all(|x| x.is_finite()) {
        Ok(nalgebra::Vector3::from(v))
    } else {
        Err(ParamError::new(
            key,
            format!("must be finite, got {}", nums(&v)),
        ))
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

/// Requires the inertia matrix of a real rigid body: symmetric positive definite ([`spd3`]) with
/// principal moments obeying the triangle inequality, each at most the sum of the other two
/// (I1 = ∫(y² + z²) dm ≤ I2 + I3 = ∫(x² + z² + x² + y²) dm; equality is a flat plate). Returns the matrix and its inverse.
pub fn inertia3(
    key: &str,
    rows: [[f64; 3]; 3],
) -> Result<(Matrix3<f64>, Matrix3<f64>), ParamError> {
    let (m, inv) = spd3(key, rows)?;
    let mut moments: Vec<f64> = m.symmetric_eigenvalues().iter().copied().collect();
    moments.sort_by(f64::total_cmp);
    let (a, b, c) = (moments[0], moments[1], moments[2]);
    // Allow equality up to rounding of the eigenvalues (a few ulps of the largest moment).
    if c > (a + b) + 1e-12 * c {
        return Err(ParamError::new(
            key,
            format!(
                "principal moments {}, {}, {} kg m² violate the triangle inequality \
                 ({} > {} + {}): no real body has them",
                num(a),
                num(b),
                num(c),
                num(c),
                num(a),
                num(b)
            ),
        ));
    }
    Ok((m, inv))
}
