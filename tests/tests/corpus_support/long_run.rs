//! Long runs with wrapped angles (issue 15, item 5): a corpus model whose declared angles run
//! through many turns, integrated with `ode45` four ways — the Cayley form without its state map
//! ([`Unmapped`]) and with it (`map_state`: angles wrapped into (−π, π], ω recomputed from the
//! same q̇), the generated Lagrange form without and with `lagrange_map_state` — against a
//! reference trajectory: the closed-form equations of motion of the model (written in the test,
//! independent of the generator) integrated with DOP853 at a tight tolerance, its accelerations
//! checked against the runtime's automatic-differentiation reference ([`LagrangeRhs`] of the
//! corpus reference model) at every output state, its own error measured by a second, looser
//! run. (The AD reference itself, nalgebra and num-dual unoptimized, would take minutes to
//! integrate 60 s at 1e-13 in a debug build.) Errors are measured at fixed output times (dense output): the
//! angles modulo 2π, the velocities q̇ as they are (the Cayley form's q̇ = A(q)ω).

use cayley_runtime::ode::{dop853, ode45, Options, Stats};
use cayley_runtime::reference::{omega_from_qdot, LagrangeRhs, LagrangianModel};
use cayley_runtime::{OdeSystem, RhsError, Unmapped};

use super::{angle_difference, assert_close_tol, join, Energy, Generated};

/// The generated Lagrange form as an [`OdeSystem`] (state [q; q̇]) with an optional state map
/// (the generated `lagrange_map_state`).
struct LagrangeForm<'a, G, F> {
    gen: &'a G,
    map: Option<F>,
}

impl<const D: usize, G: Generated<D>, F: Fn(&mut [f64; D]) -> bool> OdeSystem<D>
    for LagrangeForm<'_, G, F>
{
    fn rhs(&self, t: f64, y: &[f64; D], dydt: &mut [f64; D]) -> Result<(), RhsError> {
        self.gen.lagrange(t, y, dydt)
    }
    fn map_state(&self, _t: f64, y: &mut [f64; D]) -> bool {
        self.map.as_ref().is_some_and(|f| f(y))
    }
}

/// The setting of a long run: real coordinates' initial state, duration, output times,
/// tolerances of the runs and of the two reference runs.
pub struct Setting<'a> {
    /// Printed name.
    pub name: &'a str,
    /// Initial q of the real coordinates (fictitious ones start at rest at zero).
    pub q0: &'a [f64],
    /// Initial q̇ of the real coordinates.
    pub qd0: &'a [f64],
    /// Duration.
    pub tf: f64,
    /// Number of output intervals (output times k·tf/outputs).
    pub outputs: usize,
    /// rtol = atol of the four `ode45` runs.
    pub rtol: f64,
    /// rtol = atol of the reference (DOP853).
    pub reference_rtol: f64,
    /// rtol = atol of the second reference run (the reference's own error).
    pub check_rtol: f64,
}

/// What one run measured.
#[derive(Debug, Clone, Copy)]
pub struct Measured {
    /// Largest angle error modulo 2π over the output times and real coordinates (rad).
    pub angle: f64,
    /// Largest velocity error |q̇ − q̇_ref| (rad/s).
    pub velocity: f64,
    /// Largest relative change of the energy along the run.
    pub energy: f64,
    /// The integrator's statistics.
    pub stats: Stats,
}

impl Measured {
    /// The larger of the angle and velocity errors.
    pub fn error(&self) -> f64 {
        self.angle.max(self.velocity)
    }
}

/// The four runs and the reference's own error.
pub struct Report {
    /// Cayley form, unmapped.
    pub cayley: Measured,
    /// Cayley form, wrapped.
    pub cayley_wrapped: Measured,
    /// Lagrange form, unmapped.
    pub lagrange: Measured,
    /// Lagrange form, wrapped.
    pub lagrange_wrapped: Measured,
    /// The second reference run against the first (the same measure as the runs).
    pub reference: Measured,
    /// The largest |q| of the unmapped Cayley run at the output times (how far the angles ran).
    pub max_angle: f64,
}

/// (q, q̇) of the real coordinates at each output time.
type Track = Vec<(Vec<f64>, Vec<f64>)>;

/// Errors of `track` against `reference` (angles modulo 2π) and its energy drift.
fn measure(
    track: &Track,
    reference: &Track,
    energy: Energy<'_>,
    angles: &[usize],
    stats: Stats,
) -> Measured {
    let (mut angle, mut velocity, mut drift) = (0.0f64, 0.0f64, 0.0f64);
    let e0 = energy(&reference[0].0, &reference[0].1);
    for ((q, qd), (qr, qdr)) in track.iter().zip(reference) {
        for i in 0..qr.len() {
            let dq = if angles.contains(&i) {
                angle_difference(q[i], qr[i])
            } else {
                q[i] - qr[i]
            };
            angle = angle.max(dq.abs());
            velocity = velocity.max((qd[i] - qdr[i]).abs());
        }
        drift = drift.max((energy(q, qd) - e0).abs() / e0.abs().max(1.0));
    }
    Measured {
        angle,
        velocity,
        energy: drift,
        stats,
    }
}

/// The reference trajectory: `sys` (state [q; q̇] of the real coordinates, length `DR`)
/// integrated with DOP853 at `rtol` = atol, at `times`.
fn reference_track<const DR: usize>(
    sys: &dyn OdeSystem<DR>,
    s: &Setting<'_>,
    times: &[f64],
    rtol: f64,
) -> (Track, Stats) {
    let mut opts = Options::<DR>::with_tolerances(rtol, rtol);
    opts.output_times = Some(times.to_vec());
    let sol = dop853(sys, 0.0, s.tf, join::<DR>(s.q0, s.qd0), &opts)
        .unwrap_or_else(|e| panic!("{}: reference run: {e}", s.name));
    let m = DR / 2;
    let track = sol
        .y
        .iter()
        .map(|y| (y[..m].to_vec(), y[m..].to_vec()))
        .collect();
    (track, sol.stats)
}

/// `reference` (the closed-form equations of motion) against the runtime's
/// automatic-differentiation reference ([`LagrangeRhs`] of `ad`) at every state of `track`:
/// the accelerations agree to 1e-12·max(1, |q̈|).
fn check_reference<const DR: usize, R: LagrangianModel>(
    name: &str,
    reference: &dyn OdeSystem<DR>,
    ad: &R,
    track: &Track,
) {
    let ad = LagrangeRhs::<&R, DR>::new(ad).expect("reference system");
    let (mut a, mut b) = ([0.0; DR], [0.0; DR]);
    for (q, qd) in track {
        let y = join::<DR>(q, qd);
        reference.rhs(0.0, &y, &mut a).expect("closed form");
        ad.rhs(0.0, &y, &mut b).expect("AD reference");
        let what = format!("{name}: closed-form q̈ vs the AD reference at q = {q:?}");
        assert_close_tol(&a, &b, 1e-12, 1.0, &what);
    }
}

/// Runs the four ways and the two reference runs (see the module docs) and measures them.
/// `lagrange_map` is the generated `lagrange_map_state`; `reference` is the closed-form
/// Lagrange system of the real coordinates (fast in a debug build), checked against the runtime's
/// AD reference of `ad` at every output state.
pub fn four_ways<const D: usize, const DR: usize, G: Generated<D>, R: LagrangianModel>(
    s: &Setting<'_>,
    gen: &G,
    lagrange_map: impl Fn(&mut [f64; D]) -> bool,
    reference: &dyn OdeSystem<DR>,
    ad: &R,
    energy: Energy<'_>,
) -> Report {
    let (m, dof) = (D / 2, gen.dof());
    assert_eq!(2 * dof, DR, "{}: reference state length", s.name);
    let times: Vec<f64> = (0..=s.outputs)
        .map(|k| s.tf * k as f64 / s.outputs as f64)
        .collect();
    let (ref_track, _) = reference_track::<DR>(reference, s, &times, s.reference_rtol);
    check_reference(s.name, reference, ad, &ref_track);
    let (check_track, check_stats) = reference_track::<DR>(reference, s, &times, s.check_rtol);
    let angles = gen.angles();
    let mut q = s.q0.to_vec();
    let mut qd = s.qd0.to_vec();
    q.resize(m, 0.0);
    qd.resize(m, 0.0);
    let w0 = omega_from_qdot(&q, &qd).expect("ω0");
    let mut opts = Options::<D>::with_tolerances(s.rtol, s.rtol);
    opts.output_times = Some(times.clone());
    let run = |sys: &dyn OdeSystem<D>, y0: [f64; D], cayley: bool| {
        let sol = ode45(sys, 0.0, s.tf, y0, &opts).unwrap_or_else(|e| panic!("{}: {e}", s.name));
        assert_eq!(sol.t, times, "{}: output times", s.name);
        let track: Track = sol
            .y
            .iter()
            .map(|y| {
                let qd = if cayley {
                    gen.qdot(&y[..m], &y[m..])
                } else {
                    y[m..].to_vec()
                };
                (y[..dof].to_vec(), qd[..dof].to_vec())
            })
            .collect();
        let peak = sol.y.iter().fold(0.0f64, |p, y| {
            y[..dof].iter().fold(p, |p, x| p.max(x.abs()))
        });
        (measure(&track, &ref_track, energy, angles, sol.stats), peak)
    };
    let yc = join::<D>(&q, w0.as_slice());
    let yl = join::<D>(&q, &qd);
    let no_map: Option<fn(&mut [f64; D]) -> bool> = None;
    let (cayley, max_angle) = run(&Unmapped(gen), yc, true);
    let (cayley_wrapped, _) = run(gen, yc, true);
    let lagrange_plain = LagrangeForm { gen, map: no_map };
    let (lagrange, _) = run(&lagrange_plain, yl, false);
    let lagrange_mapped = LagrangeForm {
        gen,
        map: Some(lagrange_map),
    };
    let (lagrange_wrapped, _) = run(&lagrange_mapped, yl, false);
    let reference = measure(&check_track, &ref_track, energy, angles, check_stats);
    Report {
        cayley,
        cayley_wrapped,
        lagrange,
        lagrange_wrapped,
        reference,
        max_angle,
    }
}

impl Report {
    /// Prints the table (visible with `--nocapture`).
    pub fn print(&self, s: &Setting<'_>) {
        println!(
            "{}: {} s, ode45 rtol = atol = {:e}, angles up to {:.0} rad unwrapped",
            s.name, s.tf, s.rtol, self.max_angle
        );
        println!("  run                 angle err  q̇ err      energy     steps  failed  maps");
        for (what, r) in [
            ("Cayley unwrapped", &self.cayley),
            ("Cayley wrapped", &self.cayley_wrapped),
            ("Lagrange unwrapped", &self.lagrange),
            ("Lagrange wrapped", &self.lagrange_wrapped),
            ("reference check", &self.reference),
        ] {
            println!(
                "  {what:<20}{:<11.2e}{:<11.2e}{:<11.2e}{:<7}{:<8}{}",
                r.angle,
                r.velocity,
                r.energy,
                r.stats.accepted_steps,
                r.stats.failed_steps,
                r.stats.state_maps
            );
        }
        println!(
            "  error ratio Cayley / Lagrange (same tolerance): unwrapped {:.2}, wrapped {:.2} \
             (reference check at rtol {:e} vs {:e})",
            self.cayley.error() / self.lagrange.error(),
            self.cayley_wrapped.error() / self.lagrange.error(),
            s.check_rtol,
            s.reference_rtol
        );
    }
}

impl Report {
    /// The assertions of a long run: the reference is accurate (its second run within 1% of the
    /// smallest error of the four runs, so the errors measured are the runs'); the angles ran
    /// through at least `turns` turns; the wrapped runs mapped and the unmapped ones did not;
    /// the wrapped Cayley form's error is at most `c` × the Lagrange form's (unmapped, the same
    /// tolerance); the energy of every run stays within `energy` (relative) of its initial value.
    pub fn check(&self, s: &Setting<'_>, turns: f64, c: f64, energy: f64) {
        let name = s.name;
        let runs = [
            ("Cayley unwrapped", &self.cayley),
            ("Cayley wrapped", &self.cayley_wrapped),
            ("Lagrange unwrapped", &self.lagrange),
            ("Lagrange wrapped", &self.lagrange_wrapped),
        ];
        for (what, r) in runs {
            assert!(
                self.reference.error() <= 1e-2 * r.error(),
                "{name}: reference error {:e} not negligible against {what}'s {:e}",
                self.reference.error(),
                r.error()
            );
            assert!(
                r.energy <= energy,
                "{name}: {what}: energy drift {:e} > {energy:e}",
                r.energy
            );
        }
        assert!(
            self.max_angle >= turns * 2.0 * std::f64::consts::PI,
            "{name}: the angles reached only {} rad",
            self.max_angle
        );
        assert_eq!(self.cayley.stats.state_maps, 0, "{name}: Unmapped mapped");
        assert_eq!(
            self.lagrange.stats.state_maps, 0,
            "{name}: Lagrange unwrapped mapped"
        );
        // At least one map per turn of the fastest angle.
        for (what, r) in [runs[1], runs[3]] {
            assert!(
                r.stats.state_maps as f64 >= turns,
                "{name}: {what}: only {} state maps",
                r.stats.state_maps
            );
        }
        let ratio = self.cayley_wrapped.error() / self.lagrange.error();
        assert!(
            ratio <= c,
            "{name}: wrapped Cayley form {:e} vs Lagrange form {:e}: ratio {ratio:.2} > {c}",
            self.cayley_wrapped.error(),
            self.lagrange.error()
        );
    }
}
