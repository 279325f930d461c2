//! One orbit of the paper's spacecraft: the orbit closes after one period 2π/n (to 1e-9 ER at
//! tight tolerance), the attitude lags LVLH for about the first hour and then recovers, and the
//! largest angle from LVLH, 4·atan(|s'|), stays below 33°.

use cayley_models::output::max_angle_from_lvlh;
use cayley_models::run::{simulate, Formulation};
use cayley_models::scenario::{Method, ModelKind, Scenario};
use cayley_models::spacecraft::{Spacecraft, SpacecraftParams};

fn tight() -> Scenario {
    let mut sc = Scenario::builtin(ModelKind::Spacecraft);
    sc.integrator.method = Method::Dop853;
    sc.integrator.rtol = 1e-13;
    sc.integrator.atol = 1e-15;
    sc
}

#[test]
fn orbit_closes_after_one_period() {
    let sc = tight();
    let period = Spacecraft::new(&SpacecraftParams::default())
        .unwrap()
        .orbit_period();
    assert_eq!(sc.duration, period);
    for f in [Formulation::Traditional, Formulation::Cayley] {
        let tr = simulate(&sc, f).unwrap();
        let (a, b) = (&tr.q[0], tr.q.last().unwrap());
        let d = ((a[3] - b[3]).powi(2) + (a[4] - b[4]).powi(2) + (a[5] - b[5]).powi(2)).sqrt();
        assert!(
            d < 1e-9,
            "{f:?}: position after one orbit is {d:e} ER from the start"
        );
        // The velocity returns too (circular orbit): v(T) = v(0) to 1e-9 relative.
        let (va, vb) = (&tr.qd[0], tr.qd.last().unwrap());
        let vn = (va[3].powi(2) + va[4].powi(2) + va[5].powi(2)).sqrt();
        let dv =
            ((va[3] - vb[3]).powi(2) + (va[4] - vb[4]).powi(2) + (va[5] - vb[5]).powi(2)).sqrt();
        assert!(dv < 1e-9 * vn, "{f:?}: velocity mismatch {dv:e}");
    }
}

#[test]
fn attitude_lags_for_an_hour_then_recovers_within_33_degrees() {
    let sc = tight();
    for f in [Formulation::Traditional, Formulation::Cayley] {
        let tr = simulate(&sc, f).unwrap();
        let (max_deg, at) = max_angle_from_lvlh(&tr);
        assert!(max_deg < 33.0, "{f:?}: largest angle {max_deg}°");
        // The body starts 10° off and lags further (s'3 grows more negative) for ~60 min.
        assert!(max_deg > 20.0, "{f:?}: largest angle {max_deg}° — no lag?");
        assert!(
            (45.0 * 60.0..75.0 * 60.0).contains(&at),
            "{f:?}: peak at {at} s"
        );
        let s3_end = tr.q.last().unwrap()[2];
        let s3_peak = tr.q.iter().map(|q| q[2]).fold(f64::INFINITY, f64::min);
        assert!(
            s3_peak < (-10f64.to_radians() / 4.0).tan(),
            "lag must grow beyond the start"
        );
        assert!(s3_end > s3_peak + 0.02, "{f:?}: no recovery after the peak");
    }
}
