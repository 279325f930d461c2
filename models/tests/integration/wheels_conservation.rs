//! Conservation laws of the wheel satellite, an independent check of both formulations: without
//! external torque the magnitude of the total angular momentum |J'ω_b + J_a θ̇| is constant; with
//! no wheel torque either, the kinetic energy T (Eq. (39)) is constant too. The wheel torque does
//! work: dT/dt = u·θ̇.

use cayley_models::run::{simulate, Formulation};
use cayley_models::scenario::{Method, ModelKind, Scenario};
use cayley_models::wheels::{Wheels, WheelsParams};
use nalgebra::Vector3;

fn scenario(params: WheelsParams) -> Scenario {
    let mut sc = Scenario::builtin(ModelKind::Wheels);
    sc.wheels = params;
    sc.integrator.method = Method::Dop853;
    sc.integrator.rtol = 1e-13;
    sc.integrator.atol = 1e-13;
    sc
}

fn momentum_norm(m: &Wheels, y: &[f64]) -> f64 {
    let w = Vector3::new(y[3], y[4], y[5]);
    let thd = Vector3::new(y[9], y[10], y[11]);
    (m.total_inertia * w + thd * m.axial).norm()
}

#[test]
fn torque_free_motion_conserves_energy_and_momentum() {
    let params = WheelsParams {
        wheel_torque: [0.0; 3],
        body_rate: [0.1, -0.05, 0.2],
        wheel_rates: [1.0, -2.0, 0.5],
        body_inertia: [[100.0, 2.0, 0.0], [2.0, 120.0, -3.0], [0.0, -3.0, 80.0]],
        ..WheelsParams::default()
    };
    let m = Wheels::new(&params).unwrap();
    let sc = scenario(params);
    for f in [Formulation::Traditional, Formulation::Cayley] {
        let tr = simulate(&sc, f).unwrap();
        let (e0, h0) = (tr.energy[0], momentum_norm(&m, &tr.traditional[0]));
        for (e, y) in tr.energy.iter().zip(&tr.traditional) {
            assert!(
                (e - e0).abs() < 1e-10 * e0,
                "{f:?}: T drifts to {e} from {e0}"
            );
            let h = momentum_norm(&m, y);
            assert!(
                (h - h0).abs() < 1e-10 * h0,
                "{f:?}: |h| drifts to {h} from {h0}"
            );
        }
    }
}

#[test]
fn the_papers_wheel_torque_keeps_momentum_and_does_work() {
    let params = WheelsParams::default();
    let m = Wheels::new(&params).unwrap();
    let sc = scenario(params);
    for f in [Formulation::Traditional, Formulation::Cayley] {
        let tr = simulate(&sc, f).unwrap();
        let h0 = momentum_norm(&m, &tr.traditional[0]);
        for y in &tr.traditional {
            let h = momentum_norm(&m, y);
            assert!(
                (h - h0).abs() < 1e-10 * h0,
                "{f:?}: |h| drifts to {h} from {h0}"
            );
        }
        // T(t) − T(0) = ∫ u·θ̇ dt = u2 (θ2(t) − θ2(0)) for the constant torque on wheel 2. The
        // paper's CRP model declares no state maps, so θ2 is not wrapped.
        assert_eq!(
            tr.stats.state_maps, 0,
            "{f:?}: the paper's model maps nothing"
        );
        let last = tr.traditional.last().unwrap();
        let de = tr.energy.last().unwrap() - tr.energy[0];
        let r = de / 5.0 - (last[7] - tr.traditional[0][7]);
        let residual = 5.0 * (r - std::f64::consts::TAU * (r / std::f64::consts::TAU).round());
        assert!(
            residual.abs() < 1e-9 * de.abs(),
            "{f:?}: ΔT = {de}, residual {residual} J"
        );
    }
}
