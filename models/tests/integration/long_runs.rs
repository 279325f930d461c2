//! Long runs (issue 15): the MRP wheel satellite against the paper's CRP one and against its own
//! Cayley form, its conservation laws, the angle unwrapping behind the energy balance, and the
//! long runs that need the integrators' state maps.
//!
//! The two wheel formulations are independent: the CRP model integrates q' with
//! q̇' = ½(I + [q'×] + q'q'ᵀ)ω_b, the MRP model σ with σ̇ = ¼((1 − σ·σ)I + 2[σ×] + 2σσᵀ)ω_b; they
//! can only agree in the DCM if both kinematics and both conversions are right.

use std::f64::consts::{PI, TAU};

use cayley_models::kinematics::{crp_dcm, mrp_dcm};
use cayley_models::run::{simulate_with, AngleUnwrapper, CayleyImpl, Formulation, Trajectory};
use cayley_models::scenario::{Method, ModelKind, Scenario};
use cayley_models::spacecraft::Spacecraft;
use cayley_models::wheels::Attitude;
use cayley_models::wheels_mrp::WheelsMrp;
use cayley_runtime::maps::TURNS_LIMIT;
use cayley_runtime::ode::{
    solve_with, Dop853, IntegrationError, Options, OutputMode, Stats, Stepper,
};
use cayley_runtime::OdeSystem;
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
        // No shadow switch within 10 s (|σ| < 1), and the wheel angles are not wrapped.
        assert_eq!(cay.stats.state_maps, 0, "{imp:?}: nothing to map in 10 s");
    }
}

/// The wheel-2 energy balance T(t) − T(0) = u₂(θ₂(t) − θ₂(0)): its residual, in J (`dtheta` is
/// the wheel's whole travel: unwrapped where a map shifted θ₂ by whole turns).
fn energy_residual(de: f64, u2: f64, dtheta: f64) -> f64 {
    de - u2 * dtheta
}

#[test]
fn mrp_wheels_keep_their_momentum_and_energy_balance() {
    // Independent of the model's own conserved quantities: |J'ω_b + J_a θ̇| is constant and
    // T(t) − T(0) = u·(θ(t) − θ(0)), to `tol` relative at RelTol 1e-12 (measured: traditional
    // 1.7e-11 and 6.2e-12, Cayley form 5.7e-10 and 1.0e-9).
    let sc = tight_wheels(Attitude::Mrp);
    let (jp, ja, u2) = (100.0 + 10.0 + 2.0, 10.0, 5.0);
    for (f, tol) in [
        (Formulation::Traditional, 1e-10),
        (Formulation::Cayley, 1e-8),
    ] {
        let tr = run(&sc, f, CayleyImpl::Generated);
        assert_eq!(tr.stats.state_maps, 0, "{f:?}: nothing to map in 10 s");
        let h = |y: &[f64]| {
            let w = Vector3::new(y[3], y[4], y[5]);
            (w * jp + Vector3::new(y[9], y[10], y[11]) * ja).norm()
        };
        let h0 = h(&tr.traditional[0]);
        let (mut dh, mut dwork) = (0.0f64, 0.0f64);
        for (y, e) in tr.traditional.iter().zip(&tr.energy) {
            dh = dh.max((h(y) - h0).abs() / h0);
            assert!((h(y) - h0).abs() < tol * h0, "{f:?}: |h| = {}", h(y));
            let res = energy_residual(e - tr.energy[0], u2, y[7] - tr.traditional[0][7]);
            dwork = dwork.max(res.abs() / e.abs().max(1.0));
            assert!(
                res.abs() < tol * e.abs().max(1.0),
                "{f:?}: residual {res} J"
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

/// A stepper that watches the state maps of the one it drives: at each map it compares the
/// physical state (`phys` of the traditional state: the DCM's nine elements, then 3-vectors)
/// just before and just after it, at the same time, and counts the maps that switched the
/// attitude block (components 0..3) and changed the velocity components `velocity` (ω of a
/// Cayley state: recomputed at the mapped q).
struct Watch<'a, St> {
    inner: St,
    phys: &'a dyn Fn(&[f64; 12]) -> Vec<f64>,
    velocity: &'a [usize],
    angles: &'a [usize],
    /// Largest |s| of the attitude block and largest |angle| after each step's map.
    bounds: (f64, f64),
    maps: usize,
    switches: usize,
    velocity_changed: usize,
    /// Largest jump of the physical state across a map (DCM absolute, 3-vectors relative).
    worst_jump: f64,
}

impl<'a, St> Watch<'a, St> {
    fn new(inner: St, spec: Spec<'a>) -> Self {
        let (phys, velocity, angles) = spec;
        Self {
            inner,
            phys,
            velocity,
            angles,
            bounds: (0.0, 0.0),
            maps: 0,
            switches: 0,
            velocity_changed: 0,
            worst_jump: 0.0,
        }
    }
}

/// The largest difference of two physical states: DCM elements (the first nine) absolute, each
/// further 3-vector relative to its size in `a`.
fn physical_difference(a: &[f64], b: &[f64]) -> f64 {
    let dcm = (0..9).fold(0.0f64, |m, i| m.max((a[i] - b[i]).abs()));
    (9..a.len()).step_by(3).fold(dcm, |m, i| {
        let n = Vector3::new(a[i], a[i + 1], a[i + 2]).norm().max(1e-300);
        let d = Vector3::new(a[i] - b[i], a[i + 1] - b[i + 1], a[i + 2] - b[i + 2]).norm();
        m.max(d / n)
    })
}

impl<St: Stepper<12>> Stepper<12> for Watch<'_, St> {
    fn t(&self) -> f64 {
        self.inner.t()
    }
    fn y(&self) -> &[f64; 12] {
        self.inner.y()
    }
    fn t_prev(&self) -> f64 {
        self.inner.t_prev()
    }
    fn y_prev(&self) -> &[f64; 12] {
        self.inner.y_prev()
    }
    fn t_final(&self) -> f64 {
        self.inner.t_final()
    }
    fn is_finished(&self) -> bool {
        self.inner.is_finished()
    }
    fn step(&mut self) -> Result<(), IntegrationError> {
        self.inner.step()
    }
    fn interpolate(&mut self, t: f64, y: &mut [f64; 12]) -> Result<(), IntegrationError> {
        self.inner.interpolate(t, y)
    }
    fn stats(&self) -> Stats {
        self.inner.stats()
    }
    fn map_state(&mut self) -> Result<bool, IntegrationError> {
        let before = *self.inner.y();
        let mapped = self.inner.map_state()?;
        if mapped {
            let after = *self.inner.y();
            self.maps += 1;
            self.switches += usize::from(before[0..3] != after[0..3]);
            let moved = self.velocity.iter().any(|&i| before[i] != after[i]);
            self.velocity_changed += usize::from(moved);
            let d = physical_difference(&(self.phys)(&before), &(self.phys)(&after));
            self.worst_jump = self.worst_jump.max(d);
        }
        let y = self.inner.y();
        let s = Vector3::new(y[0], y[1], y[2]).norm();
        let a = self.angles.iter().fold(0.0f64, |m, &i| m.max(y[i].abs()));
        self.bounds = (self.bounds.0.max(s), self.bounds.1.max(a));
        Ok(mapped)
    }
}

/// What a watched run gives: the states at the output times, the integrator's statistics, and
/// the watch's counts `(maps, switches, velocity_changed)` and worst physical jump.
struct Watched {
    y: Vec<[f64; 12]>,
    stats: Stats,
    counts: (usize, usize, usize),
    worst_jump: f64,
    bounds: (f64, f64),
}

/// What a [`Watch`] looks at: the physical state of a state, the indices of its velocity
/// components, and the indices of its declared angles.
type Spec<'a> = (&'a dyn Fn(&[f64; 12]) -> Vec<f64>, &'a [usize], &'a [usize]);

/// Integrates `sys` from `y0` with DOP853 at RelTol = AbsTol = `tol` to the last of `times`,
/// through the runtime's driver (which applies the state maps), watched.
fn watched<S: OdeSystem<12>>(
    sys: &S,
    y0: [f64; 12],
    times: &[f64],
    tol: f64,
    spec: Spec<'_>,
) -> Watched {
    let mut opts = Options::<12>::with_tolerances(tol, tol);
    opts.max_steps = 10_000_000;
    let tf = *times.last().unwrap();
    let mut st = Watch::new(Dop853::new(sys, 0.0, tf, y0, &opts).unwrap(), spec);
    let mut y = Vec::with_capacity(times.len());
    let mut sink = |_t: f64, s: &[f64; 12]| y.push(*s);
    let summary = solve_with(&mut st, OutputMode::Times(times), &mut [], &mut sink).unwrap();
    Watched {
        y,
        stats: summary.stats,
        counts: (st.maps, st.switches, st.velocity_changed),
        bounds: st.bounds,
        worst_jump: st.worst_jump,
    }
}

/// The MRP DCM's elements followed by the other 3-vectors of a traditional state whose first
/// three components are MRPs (`vectors`: the index of each 3-vector's first component).
fn mrp_physical(y: &[f64; 12], vectors: &[usize]) -> Vec<f64> {
    let c = mrp_dcm(&Vector3::new(y[0], y[1], y[2]));
    let mut v: Vec<f64> = c.iter().copied().collect();
    for &i in vectors {
        v.extend_from_slice(&y[i..i + 3]);
    }
    v
}

#[test]
fn six_hundred_seconds_of_the_mrp_wheels_cayley_form_against_the_traditional() {
    // The shipped long scenario with 0.1 N m on wheel 2 instead of 5 N m, DOP853 at 1e-12,
    // compared every second: the body spins up to 0.6 rad/s (22 shadow switches of σ), the wheel
    // to 6.6 rad/s relative to it (θ2 travels about 2000 rad; the wheel angles are cyclic, kept
    // within ±64π by whole turns, never wrapped near zero: see models/wheels_mrp.toml), which
    // keeps the debug-build test to seconds.
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios");
    let mut sc = Scenario::load(&dir.join("wheels_long.toml")).unwrap();
    let (u2, tol) = (0.1, LONG_TOL);
    sc.wheels.wheel_torque = [0.0, u2, 0.0];
    let wh = WheelsMrp::new(&sc.wheels).unwrap();
    let times: Vec<f64> = (0..=600).map(f64::from).collect();
    let phys = |y: &[f64; 12]| mrp_physical(y, &[3, 9]);
    let cayley_phys = |z: &[f64; 12]| mrp_physical(&wh.from_cayley(z), &[3, 9]);
    let y0 = wh.initial;
    let trad = watched(
        &wh,
        y0,
        &times,
        tol,
        (&phys, &[3, 4, 5, 9, 10, 11], &[6, 7, 8]),
    );
    let cay = watched(
        &wh.generated(),
        wh.to_cayley(&y0),
        &times,
        tol,
        (&cayley_phys, &[6, 7, 8, 9, 10, 11], &[3, 4, 5]),
    );
    let cay_trad: Vec<[f64; 12]> = cay.y.iter().map(|z| wh.from_cayley(z)).collect();
    // Each against the traditional formulation at RelTol 1e-14 (measured: traditional 7.8e-10,
    // Cayley form 1.4e-9 in the DCM).
    let reference = watched(&wh, y0, &times, 1e-14, (&phys, &[], &[6, 7, 8]));
    for (name, y) in [("traditional", &trad.y), ("Cayley", &cay_trad)] {
        let e = reference.y.iter().zip(y.iter()).fold(0.0f64, |m, (a, b)| {
            m.max((WheelsMrp::dcm(a) - WheelsMrp::dcm(b)).abs().max())
        });
        println!("{name} vs traditional at RelTol 1e-14: DCM {e:.1e}");
        assert!(e < 1e-8, "{name}: DCM off by {e:e}");
    }

    // The physical attitude and the rates agree at every output time.
    let wmax = trad
        .y
        .iter()
        .flat_map(|y| y[3..6].iter().chain(&y[9..12]))
        .fold(0.0f64, |m, v| m.max(v.abs()));
    let (mut dc, mut dw) = (0.0f64, 0.0f64);
    for (a, b) in trad.y.iter().zip(&cay_trad) {
        dc = dc.max((WheelsMrp::dcm(a) - WheelsMrp::dcm(b)).abs().max());
        for i in (3..6).chain(9..12) {
            dw = dw.max((a[i] - b[i]).abs() / wmax);
        }
    }
    println!(
        "600 s: Cayley vs traditional DCM {dc:.1e}, rates {dw:.1e} (relative to {wmax:.0} rad/s); \
         steps {} / {}, maps {:?} / {:?}, worst jump at a map {:.1e} / {:.1e}",
        trad.stats.accepted_steps,
        cay.stats.accepted_steps,
        trad.counts,
        cay.counts,
        trad.worst_jump,
        cay.worst_jump
    );
    assert!(dc < 1e-8, "DCM differs by {dc:e}");
    assert!(dw < 1e-8, "rates differ by {dw:e} relative");
    assert!(wmax > 6.0, "the wheel spun up ({wmax} rad/s)");

    // Both formulations switched σ and shifted θ2 by whole turns (the traditional one σ and θ
    // alone, the Cayley one q with ω recomputed at every map); nothing physical moved at a map.
    for (name, w) in [("traditional", &trad), ("Cayley", &cay)] {
        let (maps, switches, _) = w.counts;
        assert!(switches > 10 && maps > switches, "{name}: {:?}", w.counts);
        let (s, th) = w.bounds;
        assert!(s <= 1.0, "{name}: |σ| {s} after a map");
        assert!(
            th > 90.0 && th <= TURNS_LIMIT,
            "{name}: |θ| reached {th}: the wheel angles were wrapped or not bounded"
        );
        assert_eq!(maps, w.stats.state_maps, "{name}");
        assert!(
            w.worst_jump < 1e-12,
            "{name}: jump {:e} at a map",
            w.worst_jump
        );
    }
    assert_eq!(
        trad.counts.2, 0,
        "the traditional state's ω_b does not change at a map"
    );
    assert_eq!(
        cay.counts.2, cay.counts.0,
        "the Cayley form recomputes ω at every map"
    );
    // Wheel momentum and energy balance over the whole run.
    let (jp, ja) = (112.0, 10.0);
    let h = |y: &[f64; 12]| {
        (Vector3::new(y[3], y[4], y[5]) * jp + Vector3::new(y[9], y[10], y[11]) * ja).norm()
    };
    for (name, y) in [("traditional", &trad.y), ("Cayley", &cay_trad)] {
        let (h0, e0) = (h(&y[0]), wh.energy(&y[0]));
        let (mut dh, mut de) = (0.0f64, 0.0f64);
        // θ2's whole travel, across the shifts by whole turns.
        let mut unwrapper = AngleUnwrapper::default();
        for (yk, t) in y.iter().zip(&times) {
            dh = dh.max((h(yk) - h0).abs() / h0);
            let e = wh.energy(yk);
            let mut whole = *yk;
            unwrapper.unwrap(&[(7, 10)], *t, &mut whole);
            let res = energy_residual(e - e0, u2, whole[7] - y[0][7]);
            de = de.max(res.abs() / e.abs().max(1.0));
        }
        println!("{name}: |h| drift {dh:.1e}, energy balance {de:.1e} (relative)");
        assert!(dh < 1e-9 && de < 1e-9, "{name}: |h| {dh:e}, energy {de:e}");
    }
}

/// RelTol = AbsTol of the long runs.
const LONG_TOL: f64 = 1e-12;

#[test]
fn ten_tumbling_orbits_of_the_spacecraft_switch_its_mrps_continuously() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios");
    let sc = Scenario::load(&dir.join("spacecraft_tumbling.toml")).unwrap();
    assert_eq!(sc.spacecraft.damping, 0.0, "the Jacobi integral is checked");
    let craft = Spacecraft::new(&sc.spacecraft).unwrap();
    let times: Vec<f64> = (0..=2000)
        .map(|i| sc.duration * i as f64 / 2000.0)
        .collect();
    let phys = |y: &[f64; 12]| mrp_physical(y, &[3, 6, 9]);
    let cayley_phys = |z: &[f64; 12]| mrp_physical(&craft.from_cayley(z), &[3, 6, 9]);
    let y0 = craft.initial;
    let trad = watched(
        &craft,
        y0,
        &times,
        LONG_TOL,
        (&phys, &[3, 4, 5, 9, 10, 11], &[]),
    );
    let cay = watched(
        &craft.generated(),
        craft.to_cayley(&y0),
        &times,
        LONG_TOL,
        (&cayley_phys, &[6, 7, 8, 9, 10, 11], &[]),
    );
    let cay_trad: Vec<[f64; 12]> = cay.y.iter().map(|z| craft.from_cayley(z)).collect();
    let worst = trad.y.iter().zip(&cay_trad).fold(0.0f64, |m, (a, b)| {
        m.max(physical_difference(&phys(a), &phys(b)))
    });
    println!(
        "10 orbits: Cayley vs traditional {worst:.1e} (DCM, ω', x, v); steps {} / {}, maps {:?} / {:?}, \
         worst jump at a map {:.1e} / {:.1e}",
        trad.stats.accepted_steps, cay.stats.accepted_steps, trad.counts, cay.counts,
        trad.worst_jump, cay.worst_jump
    );
    assert!(worst < 1e-8, "the formulations differ by {worst:e}");
    for (name, w) in [("traditional", &trad), ("Cayley", &cay)] {
        let (maps, switches, _) = w.counts;
        assert!(switches > 50 && maps == switches, "{name}: {:?}", w.counts);
        assert!(w.bounds.0 <= 1.0, "{name}: |s'| {} after a map", w.bounds.0);
        assert_eq!(maps, w.stats.state_maps, "{name}");
        assert!(
            w.worst_jump < 1e-12,
            "{name}: DCM jump {:e} at a switch",
            w.worst_jump
        );
    }
    assert_eq!(
        trad.counts.2, 0,
        "the traditional state's ω' does not change at a switch"
    );
    assert_eq!(
        cay.counts.2, cay.counts.0,
        "the Cayley form recomputes ω at every switch"
    );
    // The conserved quantities (orbit energy and momentum, the attitude's Jacobi integral).
    for (name, y) in [("traditional", &trad.y), ("Cayley", &cay_trad)] {
        let c0 = craft.conserved(&y[0]);
        assert_eq!(c0.len(), 3);
        for yk in y.iter() {
            for (c, a) in craft.conserved(yk).iter().zip(&c0) {
                let d = (c.value - a.value).abs() / a.scale;
                assert!(d < 1e-8, "{name}: {} drifted by {d:e}", c.name);
            }
        }
    }
}
