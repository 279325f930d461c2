//! Chart changes of the Cayley state y = [q; ω] for the generic path: the same state maps the
//! generated code's `angles` and `mrp` declarations give (angles wrapped into (−π, π], or, for a
//! cyclic angle, kept within ±[`TURNS_LIMIT`] by whole turns; MRP blocks with |s| > 1 switched to
//! their shadow set), computed with this module's own q̇ ↔ ω maps
//! ([`qdot_from_omega`], [`omega_from_qdot`]) so that the reference stays independent of the
//! generated code. [`CayleyRhs::with_charts`](super::CayleyRhs::with_charts) declares them.
//!
//! The map keeps the physical velocity: q̇ = A(q)ω at the old chart, q̇ mapped by the chart
//! change (unchanged for an angle, ṡ′ = −ṡ/|s|² + 2s(s·ṡ)/|s|⁴ for a shadow switch), and
//! ω′ = A(q′)⁻¹ q̇′ at the new one.

use core::f64::consts::PI;

use super::chi::check_len;
use super::error::ReferenceError;
use super::kinematics::{omega_from_qdot, qdot_from_omega};
use crate::maps::{mrp_shadow, shift_turns, wrap_angle, TURNS_LIMIT};

/// The declared charts of a model's coordinates: 0-based indices of its 2π-periodic angles and
/// of its blocks of modified Rodrigues parameters.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Charts {
    angles: Vec<usize>,
    mrp_blocks: Vec<[usize; 3]>,
    /// The angles shifted by whole turns ([`shift_turns`]) instead of wrapped.
    turns: Vec<usize>,
}

impl Charts {
    /// Charts for `m` coordinates; fails when an index is not below `m` or a coordinate is
    /// declared twice.
    pub fn new(
        m: usize,
        angles: &[usize],
        mrp_blocks: &[[usize; 3]],
    ) -> Result<Self, ReferenceError> {
        let mut seen = vec![false; m];
        for &i in angles.iter().chain(mrp_blocks.iter().flatten()) {
            if i >= m {
                return Err(ReferenceError::DimensionMismatch {
                    what: "declared coordinate index (must be below M)",
                    expected: m,
                    got: i,
                });
            }
            if seen[i] {
                return Err(ReferenceError::DimensionMismatch {
                    what: "declared coordinate (each at most once)",
                    expected: 1,
                    got: 2,
                });
            }
            seen[i] = true;
        }
        Ok(Self {
            angles: angles.to_vec(),
            mrp_blocks: mrp_blocks.to_vec(),
            turns: Vec::new(),
        })
    }

    /// The same charts with the angles among `cyclic` (the model's cyclic coordinates, a
    /// generated type's `CYCLIC`) kept within ±[`TURNS_LIMIT`] by whole turns instead of wrapped
    /// into (−π, π], as the generated `map_state` does; indices that are not declared angles are
    /// ignored.
    pub fn with_cyclic(mut self, cyclic: &[usize]) -> Self {
        self.turns = self
            .angles
            .iter()
            .copied()
            .filter(|i| cyclic.contains(i))
            .collect();
        self
    }

    /// Whether no coordinate is declared (the map then does nothing).
    pub fn is_empty(&self) -> bool {
        self.angles.is_empty() && self.mrp_blocks.is_empty()
    }

    /// Whether some declared coordinate of `q` is outside its preferred chart (an angle outside
    /// (−π, π], a cyclic one past ±[`TURNS_LIMIT`], an MRP block with |s| > 1; non-finite values are left to the integrator).
    pub fn outside(&self, q: &[f64]) -> bool {
        let angle_out = |i: usize| {
            let x = q[i];
            if self.turns.contains(&i) {
                x.is_finite() && x.abs() > TURNS_LIMIT
            } else {
                x.is_finite() && !(x > -PI && x <= PI)
            }
        };
        let block_out = |b: &[usize; 3]| {
            let n: f64 = b.iter().map(|&i| q[i] * q[i]).sum();
            n > 1.0 && n.is_finite()
        };
        self.angles.iter().any(|&i| angle_out(i)) || self.mrp_blocks.iter().any(block_out)
    }

    /// Maps the Cayley state y = [q; ω] (length 2M) into the preferred charts, keeping the
    /// physical velocity; returns whether it changed. Allocates only when a coordinate is
    /// outside its chart. Fails when the kinematics do (a non-finite or singular state).
    pub fn map_cayley(&self, y: &mut [f64]) -> Result<bool, ReferenceError> {
        let m = y.len() / 2;
        check_len("Cayley state [q; ω]", 2 * m, y.len())?;
        if self.is_empty() || !self.outside(&y[..m]) {
            return Ok(false);
        }
        let (q, w) = y.split_at(m);
        let mut qd = qdot_from_omega(q, w)?;
        let mut q = q.to_vec();
        for &i in &self.angles {
            if self.turns.contains(&i) {
                shift_turns(&mut q[i], TURNS_LIMIT);
            } else {
                wrap_angle(&mut q[i]);
            }
        }
        for b in &self.mrp_blocks {
            let mut s = [q[b[0]], q[b[1]], q[b[2]]];
            let mut sd = [qd[b[0]], qd[b[1]], qd[b[2]]];
            mrp_shadow(&mut s, &mut sd);
            for k in 0..3 {
                q[b[k]] = s[k];
                qd[b[k]] = sd[k];
            }
        }
        let w = omega_from_qdot(&q, qd.as_slice())?;
        if !w.iter().all(|v| v.is_finite()) {
            return Err(ReferenceError::NonFinite("ω after a chart change"));
        }
        y[..m].copy_from_slice(&q);
        y[m..].copy_from_slice(w.as_slice());
        Ok(true)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_cyclic_angle_is_shifted_by_whole_turns_not_wrapped() {
        let charts = Charts::new(6, &[3, 4, 5], &[])
            .unwrap()
            .with_cyclic(&[4, 0]);
        let mut y = [
            0.2, -0.1, 0.3, 7.0, 500.0, 0.5, 0.1, 0.03, -0.05, 0.2, 0.7, -0.1,
        ];
        let (q0, w0) = (y[..6].to_vec(), y[6..].to_vec());
        let qd0 = qdot_from_omega(&q0, &w0).unwrap();
        assert!(charts.map_cayley(&mut y).unwrap());
        assert!(y[3] > -PI && y[3] <= PI, "wrapped");
        assert!(
            (y[4].abs() - 0.5 * TURNS_LIMIT).abs() <= PI && y[4] > 0.0,
            "shifted"
        );
        assert_eq!(y[5], 0.5, "inside its chart");
        let qd1 = qdot_from_omega(&y[..6], &y[6..]).unwrap();
        for i in 0..6 {
            assert!((qd1[i] - qd0[i]).abs() < 1e-12 * qd0.amax(), "q̇ kept: {i}");
        }
        for i in [3, 4] {
            let turns = (q0[i] - y[i]) / core::f64::consts::TAU;
            assert!((turns - turns.round()).abs() < 1e-12, "{i}: whole turns");
        }
        // 200 is inside the shifted chart (|θ| ≤ 64π), 4 is not inside the wrapped one.
        assert!(!charts.outside(&[0.0, 0.0, 0.0, 1.0, -200.0, 0.0]));
        assert!(charts.outside(&[0.0, 0.0, 0.0, 4.0, 0.0, 0.0]));
    }

    #[test]
    fn a_shadow_switch_and_a_wrap_keep_the_motion() {
        // N = 4 (M = 6): an MRP block and three angles, well outside their charts.
        let charts = Charts::new(6, &[3, 4, 5], &[[0, 1, 2]]).unwrap();
        let mut y = [
            0.9, -0.7, 0.4, 7.0, -4.0, 0.5, 0.1, 0.03, -0.05, 0.2, 0.7, -0.1,
        ];
        let (q0, w0) = (y[..6].to_vec(), y[6..].to_vec());
        let qd0 = qdot_from_omega(&q0, &w0).unwrap();
        assert!(charts.map_cayley(&mut y).unwrap());
        let n: f64 = y[..3].iter().map(|v| v * v).sum();
        assert!(n < 1.0);
        assert!(y[3..6].iter().all(|&x| x > -PI && x <= PI));
        // The image's q̇ = A(q′)ω′ is the mapped q̇ (angles: unchanged; the block: by the
        // switch's derivative, checked here by central differences of the map itself).
        let qd1 = qdot_from_omega(&y[..6], &y[6..]).unwrap();
        for i in 3..6 {
            assert!((qd1[i] - qd0[i]).abs() < 1e-13, "{i}");
            assert!((y[i].sin() - q0[i].sin()).abs() < 1e-13, "{i}");
            assert!((y[i].cos() - q0[i].cos()).abs() < 1e-13, "{i}");
        }
        let h = 1e-6;
        let shadow = |k: f64| -> [f64; 3] {
            let s: Vec<f64> = (0..3).map(|i| q0[i] + k * h * qd0[i]).collect();
            let n: f64 = s.iter().map(|v| v * v).sum();
            [-s[0] / n, -s[1] / n, -s[2] / n]
        };
        let (p, m) = (shadow(1.0), shadow(-1.0));
        for i in 0..3 {
            assert!((qd1[i] - (p[i] - m[i]) / (2.0 * h)).abs() < 1e-8, "{i}");
        }
        // Mapping again does nothing.
        assert!(!charts.map_cayley(&mut y).unwrap());
        // An empty declaration never moves anything.
        let mut z = [5.0; 12];
        assert!(!Charts::default().map_cayley(&mut z).unwrap());
        assert_eq!(z, [5.0; 12]);
    }

    #[test]
    fn bad_declarations_are_errors() {
        assert!(Charts::new(6, &[6], &[]).is_err());
        assert!(Charts::new(6, &[0], &[[0, 1, 2]]).is_err());
        assert!(Charts::new(6, &[], &[[3, 4, 5]]).is_ok());
    }
}
