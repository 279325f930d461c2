//! Zero heap allocations (issue 6), shown with a counting global allocator:
//!
//! - the generated spacecraft and wheel right-hand sides (1000 calls each) allocate nothing, nor
//!   do their generated Jacobians `rhs_jacobian` and `lagrange_jacobian` (issue 12);
//! - a whole one-orbit `ode45` run (RelTol = AbsTol = 1e-10, Refine 4, the allocation-free
//!   `solve_with` + sink API) of the generated Cayley-form spacecraft, and of the hand-written
//!   traditional equations, allocates nothing after set-up;
//! - so do one orbit of DOP853 (with dense output) and of RK4, and an `ode45` orbit that locates
//!   events (the equator crossings; the event function is boxed at set-up, outside the count);
//! - and one orbit of the generated variational system `SpacecraftWithStm` (state and the 12×12
//!   state transition matrix, 156 components; error control on the state), issue 12.
//!
//! The allocator counts per thread (the test harness runs tests on several threads), and a
//! positive control checks that it does see an allocation made in the counted region, so a zero
//! cannot come from a counter that is not wired in.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::hint::black_box;

use cayley_models::spacecraft::{Spacecraft, SpacecraftParams};
use cayley_models::wheels::{Wheels, WheelsParams};
use cayley_runtime::ode::{
    solve_with, Dop853, Event, EventHit, Ode45, Options, OutputMode, Rk4, Sink,
};
use cayley_runtime::OdeSystem;

/// Counts allocations, reallocations and zeroed allocations of the current thread.
struct Counting;

thread_local! {
    static ALLOCS: Cell<usize> = const { Cell::new(0) };
}

fn bump() {
    // `try_with`: the thread-local may already be gone while a thread shuts down.
    let _ = ALLOCS.try_with(|c| c.set(c.get() + 1));
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        bump();
        System.alloc(layout)
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        bump();
        System.alloc_zeroed(layout)
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        bump();
        System.realloc(ptr, layout, new_size)
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        System.dealloc(ptr, layout)
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

/// Runs `f` and returns its result with the number of heap allocations it made on this thread.
fn count<R>(f: impl FnOnce() -> R) -> (R, usize) {
    let before = ALLOCS.with(Cell::get);
    let r = f();
    let after = ALLOCS.with(Cell::get);
    (r, after - before)
}

#[test]
fn the_counter_sees_allocations() {
    let (v, n) = count(|| black_box(vec![1.0f64; 12]));
    assert_eq!(v.len(), 12);
    assert!(
        n >= 1,
        "the counting allocator did not see a Vec allocation"
    );
}

/// 1000 calls of `sys.rhs` at `y`; returns the allocation count and a checksum of the outputs.
fn rhs_calls<S: OdeSystem<12>>(sys: &S, y: &[f64; 12]) -> (usize, f64) {
    let mut dy = [0.0; 12];
    let (sum, n) = count(|| {
        let mut sum = 0.0;
        for _ in 0..1000 {
            sys.rhs(0.0, black_box(y), &mut dy).expect("rhs");
            sum += black_box(dy)[11];
        }
        sum
    });
    (n, sum)
}

#[test]
fn generated_spacecraft_rhs_allocates_nothing() {
    let m = Spacecraft::new(&SpacecraftParams::default()).unwrap();
    let mut y = m.initial;
    y[0] = 0.05;
    y[4] = 1e-3;
    let z = m.to_cayley(&y);
    let gen = m.generated();
    let (n, sum) = rhs_calls(&gen, &z);
    assert!(sum.is_finite() && sum != 0.0);
    assert_eq!(
        n, 0,
        "generated spacecraft rhs: {n} allocations in 1000 calls"
    );
}

#[test]
fn generated_wheels_rhs_allocates_nothing() {
    let m = Wheels::new(&WheelsParams::default()).unwrap();
    let z = m.to_cayley(&m.initial);
    let gen = m.generated();
    let (n, sum) = rhs_calls(&gen, &z);
    assert!(sum.is_finite());
    assert_eq!(n, 0, "generated wheels rhs: {n} allocations in 1000 calls");
}

/// 1000 calls of each Jacobian of a generated model (`$gen`, D = 12) at `$y`: the allocation count
/// and a checksum.
macro_rules! jacobian_calls {
    ($gen:expr, $y:expr) => {{
        let (gen, y) = (&$gen, &$y);
        let mut jac = [[0.0; 12]; 12];
        let (_, n) = count(|| {
            let mut s = 0.0;
            for _ in 0..1000 {
                gen.rhs_jacobian(0.0, black_box(y), &mut jac)
                    .expect("rhs_jacobian");
                s += jac[7][1];
                gen.lagrange_jacobian(0.0, black_box(y), &mut jac)
                    .expect("lagrange_jacobian");
                s += jac[8][2];
            }
            black_box(s)
        });
        (n, jac)
    }};
}

#[test]
fn generated_jacobians_allocate_nothing() {
    let m = Spacecraft::new(&SpacecraftParams::default()).unwrap();
    let mut y = m.initial;
    y[0] = 0.05;
    y[4] = 1e-3;
    let z = m.to_cayley(&y);
    let (n, jac) = jacobian_calls!(m.generated(), z);
    assert!(jac.iter().flatten().all(|x| x.is_finite()));
    assert_eq!(n, 0, "generated spacecraft Jacobians: {n} allocations");
    let m = Wheels::new(&WheelsParams::default()).unwrap();
    let z = m.to_cayley(&m.initial);
    let (n, jac) = jacobian_calls!(m.generated(), z);
    assert!(jac.iter().flatten().all(|x| x.is_finite()));
    assert_eq!(n, 0, "generated wheels Jacobians: {n} allocations");
}

/// One orbit of ode45 (RelTol = AbsTol = 1e-10, Refine 4) through the sink API: returns the
/// allocation count of the run (after set-up), the number of output points and the final state.
fn one_orbit<S: OdeSystem<12>>(sys: &S, y0: [f64; 12], period: f64) -> (usize, usize, [f64; 12]) {
    let mut opts = Options::with_tolerances(1e-10, 1e-10);
    opts.refine = 4;
    let mut stepper = Ode45::new(sys, 0.0, period, y0, &opts).expect("ode45 set-up");
    let mut points = 0usize;
    let mut last = [0.0; 12];
    let mut sink = |_t: f64, y: &[f64; 12]| {
        points += 1;
        last = *y;
    };
    let (summary, n) =
        count(|| solve_with(&mut stepper, OutputMode::Refine(4), &mut [], &mut sink));
    let summary = summary.expect("one orbit");
    assert_eq!(summary.stats.output_points, points);
    (n, points, last)
}

#[test]
fn one_orbit_of_the_generated_cayley_form_allocates_nothing() {
    let m = Spacecraft::new(&SpacecraftParams::default()).unwrap();
    let gen = m.generated();
    let (n, points, last) = one_orbit(&gen, m.to_cayley(&m.initial), m.orbit_period());
    assert_eq!(n, 0, "one orbit, generated Cayley form: {n} allocations");
    // MATLAB's output length 4·steps + 1 with the paper's 247 accepted steps (CONVENTIONS.md).
    assert_eq!(points, 4 * 247 + 1);
    // Back at the start of the (circular) orbit after one period.
    let y = m.from_cayley(&last);
    let r0 = &m.initial[6..9];
    let dr = (0..3)
        .map(|i| (y[6 + i] - r0[i]).powi(2))
        .sum::<f64>()
        .sqrt();
    assert!(dr < 1e-6 * m.orbit_radius, "orbit not closed: {dr}");
}

#[test]
fn one_orbit_of_the_traditional_equations_allocates_nothing() {
    let m = Spacecraft::new(&SpacecraftParams::default()).unwrap();
    let (n, points, last) = one_orbit(&m, m.initial, m.orbit_period());
    assert_eq!(n, 0, "one orbit, traditional: {n} allocations");
    assert_eq!(points, 4 * 192 + 1);
    let r0 = &m.initial[6..9];
    let dr = (0..3)
        .map(|i| (last[6 + i] - r0[i]).powi(2))
        .sum::<f64>()
        .sqrt();
    assert!(dr < 1e-6 * m.orbit_radius, "orbit not closed: {dr}");
}

#[test]
fn one_orbit_of_dop853_and_rk4_allocates_nothing() {
    let m = Spacecraft::new(&SpacecraftParams::default()).unwrap();
    let gen = m.generated();
    let z0 = m.to_cayley(&m.initial);
    let period = m.orbit_period();
    let mut points = 0usize;
    let mut sink = |_t: f64, _y: &[f64; 12]| points += 1;

    let opts = Options::with_tolerances(1e-10, 1e-10);
    let mut dop = Dop853::new(&gen, 0.0, period, z0, &opts).expect("dop853 set-up");
    let (r, n) = count(|| solve_with(&mut dop, OutputMode::Refine(4), &mut [], &mut sink));
    let steps = r.expect("dop853 orbit").stats.accepted_steps;
    assert_eq!(n, 0, "one orbit, DOP853 with dense output: {n} allocations");
    assert!(steps > 10);

    let mut rk = Rk4::new(&gen, 0.0, period, z0, 10.0).expect("rk4 set-up");
    let (r, n) = count(|| solve_with(&mut rk, OutputMode::Refine(1), &mut [], &mut sink));
    let steps = r.expect("rk4 orbit").stats.accepted_steps;
    assert_eq!(n, 0, "one orbit, RK4: {n} allocations");
    assert_eq!(steps, (period / 10.0).ceil() as usize);
    assert!(points > 0);
}

/// Counts output points and events.
#[derive(Default)]
struct Counter {
    points: usize,
    events: usize,
    first_event: Option<f64>,
}

impl Sink<12> for Counter {
    fn output(&mut self, _t: f64, _y: &[f64; 12]) {
        self.points += 1;
    }
    fn event(&mut self, hit: &EventHit<12>) {
        self.events += 1;
        self.first_event.get_or_insert(hit.t);
    }
}

#[test]
fn event_location_over_one_orbit_allocates_nothing() {
    let m = Spacecraft::new(&SpacecraftParams::default()).unwrap();
    let gen = m.generated();
    let period = m.orbit_period();
    let mut opts = Options::with_tolerances(1e-10, 1e-10);
    opts.refine = 4;
    // The third inertial coordinate x3 = q6 = y[5]: zero at the ascending node (t = 0), at the
    // descending node (half a period) and again at the end of the orbit.
    let mut events = [Event::new(|_t: f64, y: &[f64; 12]| y[5])];
    let mut stepper = Ode45::new(&gen, 0.0, period, m.to_cayley(&m.initial), &opts).unwrap();
    let mut sink = Counter::default();
    let (r, n) = count(|| solve_with(&mut stepper, OutputMode::Refine(4), &mut events, &mut sink));
    r.expect("orbit with events");
    assert_eq!(n, 0, "one orbit with event location: {n} allocations");
    assert!(sink.events >= 1 && sink.points == 4 * 247 + 1);
    // The first crossing after t = 0 is the descending node, at half the period of the circular
    // orbit: x3 = R sin(i) sin(nt).
    let t1 = sink.first_event.expect("an event");
    assert!(
        (t1 - 0.5 * period).abs() < 1e-3,
        "descending node at {t1}, expected {}",
        0.5 * period
    );
}

#[test]
fn one_orbit_with_the_state_transition_matrix_allocates_nothing() {
    use cayley_models::generated::spacecraft::SpacecraftWithStm;
    use cayley_runtime::ode::ErrorControl;
    let m = Spacecraft::new(&SpacecraftParams::default()).unwrap();
    let sys = SpacecraftWithStm::new(m.generated());
    let z0 = SpacecraftWithStm::initial(&m.to_cayley(&m.initial));
    let mut opts = Options::with_tolerances(1e-10, 1e-10);
    opts.error_control = ErrorControl::First(12);
    let mut stepper = Ode45::new(&sys, 0.0, m.orbit_period(), z0, &opts).expect("set-up");
    let mut points = 0usize;
    let mut last = [0.0; 156];
    let mut sink = |_t: f64, z: &[f64; 156]| {
        points += 1;
        last = *z;
    };
    let (summary, n) =
        count(|| solve_with(&mut stepper, OutputMode::Refine(4), &mut [], &mut sink));
    summary.expect("one orbit with the STM");
    assert_eq!(n, 0, "one orbit with the STM: {n} allocations");
    // The state takes the state-only run's 247 steps (error control on the state alone).
    assert_eq!(points, 4 * 247 + 1);
    assert!(last[12..].iter().all(|v| v.is_finite()));
}
