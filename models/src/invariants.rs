//! The invariant check after a run: each model names the quantities it conserves
//! ([`Conserved`], e.g. the spacecraft's orbital energy and, without the damper, its Jacobi
//! integral), a [`Tracker`] follows them over the output points, and a relative drift above
//! [`DIVERGENCE_DRIFT`] marks the run as diverged — a warning in the summary and exit code 1
//! unless `--allow-divergence` (a fixed-step RK4 run with too long a step otherwise ends with
//! exit 0 and an energy that grew by 90 orders of magnitude).

use serde_json::{json, Value};

/// One conserved quantity at one output point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Conserved {
    /// What it is, e.g. "orbital energy".
    pub name: &'static str,
    /// Its value.
    pub value: f64,
    /// The size of its terms (sum of their magnitudes), against which a drift is measured, so
    /// that a quantity near zero made of large cancelling terms is not over-judged.
    pub scale: f64,
}

impl Conserved {
    /// A conserved quantity `name` with `value` made of terms of total size `scale`.
    pub fn new(name: &'static str, value: f64, scale: f64) -> Self {
        Self { name, value, scale }
    }
}

/// The relative drift (max |c(t) − c(0)| / max size of the terms) above which a run counts as
/// diverged. The paper's runs drift by about 1e-11; ode45 at RelTol = AbsTol = 1e-3 by 1e-3 to 5e-3;
/// a diverged run by order 1.
pub const DIVERGENCE_DRIFT: f64 = 1e-2;

/// The course of one conserved quantity over a run.
#[derive(Debug, Clone, PartialEq)]
pub struct Track {
    /// What it is.
    pub name: &'static str,
    /// Value at the first output point.
    pub start: f64,
    /// Value at the last output point.
    pub end: f64,
    /// Largest |c(t) − c(0)|.
    pub max_deviation: f64,
    /// Largest size of its terms.
    pub max_scale: f64,
}

impl Track {
    /// max |c(t) − c(0)| relative to the largest size of its terms (∞ if it became non-finite).
    pub fn relative_drift(&self) -> f64 {
        if !self.max_deviation.is_finite() || !self.max_scale.is_finite() {
            return f64::INFINITY;
        }
        if self.max_scale > 0.0 {
            self.max_deviation / self.max_scale
        } else {
            self.max_deviation
        }
    }

    /// Whether the drift says the run diverged.
    pub fn diverged(&self) -> bool {
        // NaN-safe: a NaN drift is divergence.
        let d = self.relative_drift();
        d.is_nan() || d > DIVERGENCE_DRIFT
    }
}

/// Follows the conserved quantities of a run point by point (memory independent of the number of
/// points).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Tracker {
    tracks: Vec<Track>,
}

impl Tracker {
    /// Takes the conserved quantities of the next output point (same names in the same order at
    /// every point).
    pub fn observe(&mut self, values: &[Conserved]) {
        if self.tracks.is_empty() {
            self.tracks = values
                .iter()
                .map(|c| Track {
                    name: c.name,
                    start: c.value,
                    end: c.value,
                    max_deviation: 0.0,
                    max_scale: c.scale.abs(),
                })
                .collect();
            return;
        }
        for (tr, c) in self.tracks.iter_mut().zip(values) {
            tr.end = c.value;
            let dev = (c.value - tr.start).abs();
            tr.max_deviation = sticky_max(tr.max_deviation, dev);
            tr.max_scale = sticky_max(tr.max_scale, c.scale.abs());
        }
    }

    /// The quantities followed.
    pub fn tracks(&self) -> &[Track] {
        &self.tracks
    }

    /// Whether any quantity drifted beyond [`DIVERGENCE_DRIFT`].
    pub fn diverged(&self) -> bool {
        self.tracks.iter().any(Track::diverged)
    }

    /// The summary's `invariants` array: name, start, end, relative drift, diverged.
    pub fn to_json(&self) -> Value {
        Value::Array(
            self.tracks
                .iter()
                .map(|t| {
                    json!({
                        "name": t.name,
                        "start": finite_or_null(t.start),
                        "end": finite_or_null(t.end),
                        "relative_drift": finite_or_null(t.relative_drift()),
                        "diverged": t.diverged(),
                    })
                })
                .collect(),
        )
    }
}

/// max(a, b), where a NaN on either side stays NaN (f64::max would drop it).
fn sticky_max(a: f64, b: f64) -> f64 {
    if a.is_nan() || b.is_nan() {
        f64::NAN
    } else {
        a.max(b)
    }
}

/// A number for JSON (which has no NaN or ∞): the value, or null.
pub fn finite_or_null(x: f64) -> Value {
    if x.is_finite() {
        json!(x)
    } else {
        Value::Null
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn drift_is_relative_to_the_terms_and_nan_is_divergence() {
        let mut t = Tracker::default();
        t.observe(&[Conserved::new("e", 1.0, 100.0)]);
        t.observe(&[Conserved::new("e", 1.5, 100.0)]);
        t.observe(&[Conserved::new("e", 1.2, 50.0)]);
        let tr = &t.tracks()[0];
        assert_eq!((tr.start, tr.end), (1.0, 1.2));
        assert_eq!(tr.relative_drift(), 0.5 / 100.0);
        assert!(!t.diverged());
        t.observe(&[Conserved::new("e", 3.5, 100.0)]);
        assert!(t.diverged());
        let mut n = Tracker::default();
        n.observe(&[Conserved::new("e", 1.0, 1.0)]);
        n.observe(&[Conserved::new("e", f64::NAN, 1.0)]);
        n.observe(&[Conserved::new("e", 1.0, 1.0)]);
        assert!(n.diverged());
        assert_eq!(n.to_json()[0]["relative_drift"], Value::Null);
    }
}
