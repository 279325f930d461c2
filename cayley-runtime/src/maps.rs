//! Building blocks of [state maps](crate::OdeSystem::map_state): the changes of chart that keep
//! long runs bounded. Generated systems and hand-written models call them from `map_state`.
//!
//! - [`wrap_angle`]: an angle on which the model is 2π-periodic, wrapped into (−π, π];
//! - [`mrp_shadow`]: a block of modified Rodrigues parameters s with |s| > 1 switched to its
//!   shadow set s′ = −s/|s|² (the same attitude), with the velocity ṡ mapped by the switch's
//!   Jacobian so that the physical motion is unchanged;
//! - [`recentre`]: a cyclic coordinate (one the dynamics does not depend on, like a wheel angle or
//!   the position along a free direction) moved into an offset kept in the state, so the
//!   coordinate the right-hand side sees stays small while their sum keeps the physical value;
//! - [`shift_turns`]: a cyclic *angle* (a wheel angle) kept within ±[`TURNS_LIMIT`] by whole turns,
//!   without ever bringing it near zero (what the generated `map_state` does with an angle that
//!   is also cyclic: see the function for why not [`wrap_angle`]).
//!
//! Each function leaves a value inside its preferred chart untouched and reports whether it moved
//! it, so that mapping twice is the same as mapping once.

use core::f64::consts::{PI, TAU};

/// Wraps `x` into (−π, π] by a whole number of turns; returns whether `x` changed. A non-finite
/// `x` is left as it is (the integrator reports it).
pub fn wrap_angle(x: &mut f64) -> bool {
    if !x.is_finite() || (*x > -PI && *x <= PI) {
        return false;
    }
    let turns = ((*x - PI) / TAU).ceil();
    let mut y = *x - TAU * turns;
    // Rounding of the product may leave y a hair outside the interval.
    if y > PI {
        y -= TAU;
    } else if y <= -PI {
        y += TAU;
    }
    *x = y;
    true
}

/// Switches the MRPs `s` to their shadow set s′ = −s/|s|² when |s| > 1, and maps their rate `sdot`
/// to ṡ′ = −ṡ/|s|² + 2 s (s·ṡ)/|s|⁴ (the time derivative of the switch); returns whether they
/// changed. s and s′ describe the same attitude (s′ is the principal-rotation vector's other
/// half-angle tangent, tan(φ/4) with φ − 2π), so |s′| < 1 after the switch.
pub fn mrp_shadow(s: &mut [f64; 3], sdot: &mut [f64; 3]) -> bool {
    let n = s[0] * s[0] + s[1] * s[1] + s[2] * s[2];
    if !(n > 1.0 && n.is_finite()) {
        return false;
    }
    let sd = s[0] * sdot[0] + s[1] * sdot[1] + s[2] * sdot[2];
    for i in 0..3 {
        let si = s[i];
        sdot[i] = -sdot[i] / n + 2.0 * si * sd / (n * n);
        s[i] = -si / n;
    }
    true
}

/// Re-centres a cyclic coordinate: when |`x`| > `limit`, adds `x` to `offset` and sets `x` to zero;
/// returns whether it did. The sum `x + offset` — the physical coordinate — is kept (up to one
/// rounding), and so is every velocity, since the dynamics does not depend on a cyclic coordinate
/// (the generated types list theirs in `CYCLIC`). `offset` is meant to be a state component with
/// zero derivative, so that the integrator carries it along; a non-finite `x` or a `limit` that is
/// not positive leaves both untouched.
pub fn recentre(x: &mut f64, offset: &mut f64, limit: f64) -> bool {
    if !(x.is_finite() && limit > 0.0 && x.abs() > limit) {
        return false;
    }
    *offset += *x;
    *x = 0.0;
    true
}

/// The bound |θ| ≤ `TURNS_LIMIT` (64π ≈ 201 rad, 32 turns) that [`shift_turns`] keeps a cyclic
/// angle within in the generated `map_state`; a shift lands it at about half of it.
pub const TURNS_LIMIT: f64 = 64.0 * PI;

/// Keeps a cyclic angle bounded: when |`x`| > `limit`, moves it by a whole number of turns to
/// about `limit`/2, with its sign kept; returns whether it moved. The physical angle (mod 2π) and
/// every velocity are unchanged, and so is the dynamics, which does not depend on a cyclic
/// coordinate. After a shift |x| lies within π of `limit`/2, so mapping twice is mapping once.
/// A non-finite `x` or a `limit` not above 2π leaves `x` untouched.
///
/// Why not [`wrap_angle`] into (−π, π]: the Cayley form reads every coordinate as a Cayley
/// parameter, and ω = A(q)⁻¹q̇ turns with a spinning angle of order one but hardly with a large
/// one, so a wrapped wheel angle costs the Cayley form about 17× the steps of a free one on the
/// 600 s wheel run (BENCHMARKS.md, "Long runs"); shifted by whole turns it stays large, and
/// bounded.
pub fn shift_turns(x: &mut f64, limit: f64) -> bool {
    if !(x.is_finite() && limit > TAU && x.abs() > limit) {
        return false;
    }
    let turns = ((x.abs() - 0.5 * limit) / TAU).round();
    *x -= x.signum() * TAU * turns;
    true
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The DCM of MRPs s (Schaub & Junkins, Eq. 3.153), written independently of the switch.
    fn dcm(s: &[f64; 3]) -> [[f64; 3]; 3] {
        let n = s[0] * s[0] + s[1] * s[1] + s[2] * s[2];
        let sk = [[0.0, -s[2], s[1]], [s[2], 0.0, -s[0]], [-s[1], s[0], 0.0]];
        let mut c = [[0.0; 3]; 3];
        for i in 0..3 {
            for j in 0..3 {
                let sk2: f64 = (0..3).map(|k| sk[i][k] * sk[k][j]).sum();
                let eye = if i == j { 1.0 } else { 0.0 };
                c[i][j] = eye + (8.0 * sk2 - 4.0 * (1.0 - n) * sk[i][j]) / ((1.0 + n) * (1.0 + n));
            }
        }
        c
    }

    #[test]
    fn wrap_angle_lands_in_the_half_open_interval() {
        for (x, want) in [
            (PI, PI),
            (-PI, PI),
            (3.0 * PI, PI),
            (PI + 0.5, -PI + 0.5),
            (-PI - 0.5, PI - 0.5),
            (100.0, 100.0 - 16.0 * TAU),
        ] {
            let mut y = x;
            wrap_angle(&mut y);
            assert!(y > -PI && y <= PI, "{x} -> {y}");
            assert!((y - want).abs() < 1e-13, "{x} -> {y}, want {want}");
            assert!((y.sin() - x.sin()).abs() < 1e-13 && (y.cos() - x.cos()).abs() < 1e-13);
        }
        let mut inside = 1.0;
        assert!(!wrap_angle(&mut inside) && inside == 1.0);
        let mut nan = f64::NAN;
        assert!(!wrap_angle(&mut nan));
    }

    #[test]
    fn shift_turns_keeps_the_angle_mod_2pi_large_and_bounded() {
        for &x0 in &[202.0, 1e4, -1e4, 123_456.789, -250.0, 6.0e6] {
            let mut x = x0;
            assert!(shift_turns(&mut x, TURNS_LIMIT), "{x0}");
            // Same sign, within π of limit/2, and a whole number of turns away.
            assert_eq!(x.signum(), f64::signum(x0), "{x0}");
            assert!(
                (x.abs() - 0.5 * TURNS_LIMIT).abs() <= PI + 1e-9,
                "{x0} -> {x}"
            );
            let turns = (x0 - x) / TAU;
            assert!(
                (turns - turns.round()).abs() < 1e-9 * turns.abs().max(1.0),
                "{x0}"
            );
            // The physical angle: the same sine and cosine (to the rounding of x0's turns).
            let tol = 4.0 * f64::EPSILON * x0.abs();
            assert!((x.sin() - x0.sin()).abs() <= tol.max(1e-15), "{x0}");
            assert!((x.cos() - x0.cos()).abs() <= tol.max(1e-15), "{x0}");
            // Idempotent.
            let once = x;
            assert!(!shift_turns(&mut x, TURNS_LIMIT));
            assert_eq!(x, once);
        }
        for &x0 in &[0.0, 3.0, -200.0, TURNS_LIMIT, f64::NAN, f64::INFINITY] {
            let mut x = x0;
            assert!(!shift_turns(&mut x, TURNS_LIMIT), "{x0}");
            assert!(x.to_bits() == x0.to_bits(), "{x0}");
        }
        let mut x = 100.0;
        assert!(
            !shift_turns(&mut x, TAU),
            "a limit of 2π or less is refused"
        );
    }

    #[test]
    fn recentre_keeps_the_sum_and_only_moves_past_the_limit() {
        let (mut x, mut offset) = (2.5, 10.0);
        assert!(!recentre(&mut x, &mut offset, 3.0) && (x, offset) == (2.5, 10.0));
        assert!(recentre(&mut x, &mut offset, 2.0) && (x, offset) == (0.0, 12.5));
        let mut nan = f64::NAN;
        assert!(!recentre(&mut nan, &mut offset, 1.0) && offset == 12.5);
        assert!(!recentre(&mut x, &mut offset, 0.0));
    }

    #[test]
    fn shadow_set_is_the_same_attitude_and_the_same_motion() {
        let s0 = [0.9, -0.7, 0.4];
        let sdot0 = [0.3, 0.2, -0.5];
        let (mut s, mut sdot) = (s0, sdot0);
        assert!(mrp_shadow(&mut s, &mut sdot));
        let n: f64 = s.iter().map(|v| v * v).sum();
        assert!(n < 1.0);
        let (c0, c1) = (dcm(&s0), dcm(&s));
        // Same attitude, and the same attitude rate (central differences along the motion).
        let h = 1e-6;
        let step = |s: &[f64; 3], d: &[f64; 3], k: f64| -> [f64; 3] {
            [
                s[0] + k * h * d[0],
                s[1] + k * h * d[1],
                s[2] + k * h * d[2],
            ]
        };
        let (p0, m0) = (dcm(&step(&s0, &sdot0, 1.0)), dcm(&step(&s0, &sdot0, -1.0)));
        let (p1, m1) = (dcm(&step(&s, &sdot, 1.0)), dcm(&step(&s, &sdot, -1.0)));
        for i in 0..3 {
            for j in 0..3 {
                assert!((c0[i][j] - c1[i][j]).abs() < 1e-15);
                let r0 = (p0[i][j] - m0[i][j]) / (2.0 * h);
                let r1 = (p1[i][j] - m1[i][j]) / (2.0 * h);
                assert!((r0 - r1).abs() < 1e-8, "rate {i}{j}: {r0} vs {r1}");
            }
        }
        // A second switch does nothing.
        assert!(!mrp_shadow(&mut s, &mut sdot));
    }
}
