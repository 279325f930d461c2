//! Long runs (issue 15): the MRP wheel satellite against the paper's CRP one and against its own
//! Cayley form, its conservation laws, the angle unwrapping behind the energy balance, and the
//! long runs that need the integrators' state maps.
//!
//! The two wheel formulations are independent: the CRP model integrates q' with
//! q̇' = ½(I + [q'×] + q'q'ᵀ)ω_b, the MRP model σ with σ̇ = ¼((1 − σ·σ)I + 2[σ×] + 2σσᵀ)ω_b; they
//! can only agree in the DCM if both kinematics and both conversions are right.

use std::f64::consts::{PI, TAU};

use cayley_models::kinematics::{crp_dcm, mrp_dcm};
use cayley_models::output::Recorder;
use cayley_models::run::{
    simulate_into, simulate_with, AngleUnwrapper, CayleyImpl, Control, Formulation, Point,
    PointSink, Trajectory,
};
use cayley_models::scenario::{Method, ModelKind, Scenario};
use cayley_models::wheels::Attitude;
use nalgebra::{Matrix3, Vector3};

/// The paper's wheel case, DOP853 at RelTol = AbsTol = 1e-12, 201 output times.
fn tight_wheels(attitude: Attitude) -> Scenario {
    let mut sc = Scenario::builtin(ModelKind::Wheels);
    sc.wheels.attitude = attitude;
    sc.integrator.method = Method::Dop853;
    sc.integrator.rtol = 1e-12;
    sc.integrator.atol = 1e-12;
    sc.output.times = Some((0..=200).map(|i| sc.duration * i as f64 / 200.0).collect());
    sc
}

fn run(sc: &Scenario, f: Formulation, imp: CayleyImpl) -> Trajectory {
    simulate_with(sc, f, imp).unwrap()
}

fn dcm_of(attitude: Attitude, y: &[f64]) -> Matrix3<f64> {
    let p = Vector3::new(y[0], y[1], y[2]);
    match attitude {
        Attitude::Crp => crp_dcm(&p),
        Attitude::Mrp => mrp_dcm(&p),
    }
}

/// Largest DCM element difference and largest body- and wheel-rate difference relative to the
/// largest rate, between two traditional wheel trajectories at the same times.
fn attitude_and_rate_differences(
    (a, att_a): (&Trajectory, Attitude),
    (b, att_b): (&Trajectory, Attitude),
) -> (f64, f64) {
    assert_eq!(a.t, b.t);
    let (mut dc, mut dw, mut wmax) = (0.0f64, 0.0f64, 0.0f64);
    for (ya, yb) in a.traditional.iter().zip(&b.traditional) {
        dc = dc.max((dcm_of(att_a, ya) - dcm_of(att_b, yb)).abs().max());
        for i in (3..6).chain(9..12) {
            dw = dw.max((ya[i] - yb[i]).abs());
            wmax = wmax.max(ya[i].abs());
        }
    }
    (dc, dw / wmax)
}

/// Tolerance of the comparisons: 1e-9 in the DCM's elements (absolute, they are at most 1) and
/// in the rates relative to the largest rate; the runs themselves are at 1e-12.
const TOL: f64 = 1e-9;

#[test]
fn mrp_and_crp_wheels_agree_over_the_papers_ten_seconds() {
    let crp = run(
        &tight_wheels(Attitude::Crp),
        Formulation::Traditional,
        CayleyImpl::Generated,
    );
    let mrp = run(
        &tight_wheels(Attitude::Mrp),
        Formulation::Traditional,
        CayleyImpl::Generated,
    );
    let (dc, dw) = attitude_and_rate_differences((&crp, Attitude::Crp), (&mrp, Attitude::Mrp));
    println!("MRP vs CRP: DCM {dc:.1e}, rates {dw:.1e} (relative)");
    assert!(dc < TOL, "DCM differs by {dc:e}");
    assert!(dw < TOL, "rates differ by {dw:e} relative");
    // The case is not trivial: the body turns by more than 90° (|q'| > 1, |σ| > tan 22.5°).
    let last = crp.traditional.last().unwrap();
    assert!(Vector3::new(last[0], last[1], last[2]).norm() > 1.0);
}

#[test]
fn generated_and_generic_mrp_cayley_forms_agree_with_the_traditional_mrp_wheels() {
    let sc = tight_wheels(Attitude::Mrp);
    let trad = run(&sc, Formulation::Traditional, CayleyImpl::Generated);
    for imp in [CayleyImpl::Generated, CayleyImpl::Generic] {
        let cay = run(&sc, Formulation::Cayley, imp);
        let (dc, dw) = attitude_and_rate_differences((&cay, Attitude::Mrp), (&trad, Attitude::Mrp));
        println!("{imp:?} vs traditional: DCM {dc:.1e}, rates {dw:.1e} (relative)");
        assert!(dc < TOL, "{imp:?}: DCM differs by {dc:e}");
        assert!(dw < TOL, "{imp:?}: rates differ by {dw:e} relative");
        assert_eq!(cay.stats.state_maps, 0, "no switch within 10 s");
    }
}

#[test]
fn mrp_wheels_keep_their_momentum_and_energy_balance() {
    // Independent of the model's own conserved quantities: |J'ω_b + J_a θ̇| is constant and
    // T(t) − T(0) = u·(θ(t) − θ(0)), to `tol` relative at RelTol 1e-12 (measured: traditional
    // 1.7e-11 and 6.2e-12, Cayley form 5.7e-10 and 1.0e-9); the wheel angle's whole travel is taken from the CRP run
    // (which never wraps it), the MRP run's own θ only modulo 2π.
    let sc = tight_wheels(Attitude::Mrp);
    let crp = run(
        &tight_wheels(Attitude::Crp),
        Formulation::Traditional,
        CayleyImpl::Generated,
    );
    let (jp, ja, u2) = (100.0 + 10.0 + 2.0, 10.0, 5.0);
    for (f, tol) in [
        (Formulation::Traditional, 1e-10),
        (Formulation::Cayley, 1e-8),
    ] {
        let tr = run(&sc, f, CayleyImpl::Generated);
        let h = |y: &[f64]| {
            let w = Vector3::new(y[3], y[4], y[5]);
            (w * jp + Vector3::new(y[9], y[10], y[11]) * ja).norm()
        };
        let h0 = h(&tr.traditional[0]);
        let (mut dh, mut dwork) = (0.0f64, 0.0f64);
        for ((y, e), yc) in tr.traditional.iter().zip(&tr.energy).zip(&crp.traditional) {
            dh = dh.max((h(y) - h0).abs() / h0);
            assert!((h(y) - h0).abs() < tol * h0, "{f:?}: |h| = {}", h(y));
            let turns = ((yc[7] - y[7]) / TAU).round();
            let work = u2 * (y[7] + TAU * turns - tr.traditional[0][7]);
            let de = e - tr.energy[0];
            dwork = dwork.max((de - work).abs() / e.abs().max(1.0));
            assert!(
                (de - work).abs() < tol * e.abs().max(1.0),
                "{f:?}: ΔT {de}, work {work}"
            );
        }
        assert!(
            tr.energy.last().unwrap() > &100.0,
            "the wheel torque did work"
        );
        println!("{f:?}: |h| drift {dh:.1e}, energy balance {dwork:.1e} (relative)");
    }
}

#[test]
fn the_unwrapper_restores_an_accelerating_wheels_whole_travel() {
    // θ(t) = 3t + 2t² (θ̇ = 3 + 4t), sampled every 0.05 s to t = 20 s (θ̇ up to 83 rad/s: more
    // than half a turn between points), wrapped into (−π, π] as the state map leaves it.
    let mut un = AngleUnwrapper::default();
    let mut worst = 0.0f64;
    for k in 0..=400 {
        let t = 0.05 * k as f64;
        let theta = 3.0 * t + 2.0 * t * t;
        let wrapped = theta - TAU * ((theta + PI) / TAU).floor();
        let mut y = [wrapped, 3.0 + 4.0 * t];
        un.unwrap(&[(0, 1)], t, &mut y);
        worst = worst.max((y[0] - theta).abs() / theta.abs().max(1.0));
    }
    assert!(worst < 1e-12, "unwrapped angle off by {worst:e} relative");
}

/// The CLI's recorder (no files), checking on the way that the attitude parameters stay in the
/// unit ball and the wheel angles (components 6..9 when `angles`) in (−π, π].
struct Checked {
    rec: Recorder,
    angles: bool,
    worst_param: f64,
    worst_angle: f64,
}

impl PointSink for Checked {
    fn point(&mut self, p: &Point<'_>) -> std::io::Result<()> {
        let y = p.traditional;
        self.worst_param = self.worst_param.max(Vector3::new(y[0], y[1], y[2]).norm());
        if self.angles {
            self.worst_angle = y[6..9].iter().fold(self.worst_angle, |m, v| m.max(v.abs()));
        }
        self.rec.point(p)
    }
}

/// Runs a scenario's traditional formulation into a [`Checked`] recorder.
fn checked(sc: &Scenario, angles: bool) -> (Checked, cayley_runtime::ode::Stats) {
    let mut c = Checked {
        rec: Recorder::new(sc, None).unwrap(),
        angles,
        worst_param: 0.0,
        worst_angle: 0.0,
    };
    let (f, imp) = (Formulation::Traditional, CayleyImpl::Generated);
    let stats = simulate_into(sc, f, imp, &mut c, Control::default()).unwrap();
    (c, stats)
}

fn assert_invariants_kept(rec: &Recorder, tol: f64) {
    assert!(!rec.invariants().tracks().is_empty());
    for track in rec.invariants().tracks() {
        let d = track.relative_drift();
        assert!(d < tol, "{}: relative drift {d:e}", track.name);
    }
}

#[test]
#[ignore = "needs the integrators' state maps (rmaps)"]
fn six_hundred_seconds_of_the_mrp_wheels_with_shadow_switches() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios");
    let mut sc = Scenario::load(&dir.join("wheels_long.toml")).unwrap();
    sc.output.times = Some((0..=6000).map(|i| 0.1 * i as f64).collect());
    let (c, stats) = checked(&sc, true);
    assert!(stats.state_maps > 10, "{} maps", stats.state_maps);
    assert!(
        c.worst_param <= 1.0 + 1e-12,
        "|σ| reached {}",
        c.worst_param
    );
    assert!(c.worst_angle <= PI, "|θ| reached {}", c.worst_angle);
    // The momentum and the energy balance (θ unwrapped by the driver) over the whole run.
    assert_invariants_kept(&c.rec, 1e-8);
}

#[test]
#[ignore = "needs the integrators' state maps (rmaps)"]
fn ten_tumbling_orbits_switch_the_spacecraft_mrps() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios");
    let mut sc = Scenario::load(&dir.join("spacecraft_tumbling.toml")).unwrap();
    assert_eq!(sc.spacecraft.damping, 0.0, "the Jacobi integral is checked");
    sc.output.times = Some(
        (0..=2000)
            .map(|i| sc.duration * i as f64 / 2000.0)
            .collect(),
    );
    let (c, stats) = checked(&sc, false);
    assert!(stats.state_maps > 10, "{} maps", stats.state_maps);
    assert!(
        c.worst_param <= 1.0 + 1e-12,
        "|s'| reached {}",
        c.worst_param
    );
    let names: Vec<&str> = c.rec.invariants().tracks().iter().map(|t| t.name).collect();
    assert!(names.contains(&"Jacobi integral"), "{names:?}");
    assert_invariants_kept(&c.rec, 1e-8);
}
