//! Zero heap allocations across whole adaptive integrations after set-up, proven with a
//! counting global allocator (its own test binary: the allocator is per binary).

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

use cayley_runtime::ode::{
    solve_with, Dop853, Event, EventHit, Ode45, Options, OutputMode, Rk4, Sink, Tolerance,
};
use cayley_runtime::{OdeSystem, RhsError};

/// Counts allocations (alloc, alloc_zeroed and realloc) made through the global allocator, per
/// thread: the test harness runs tests (and allocates) on other threads at the same time.
struct Counting;

thread_local! {
    static ALLOCATIONS: Cell<usize> = const { Cell::new(0) };
}

fn count_one() {
    // `try_with`: the slot may already be gone while a thread shuts down.
    let _ = ALLOCATIONS.try_with(|n| n.set(n.get() + 1));
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        count_one();
        unsafe { System.alloc(layout) }
    }

    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        count_one();
        unsafe { System.alloc_zeroed(layout) }
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        count_one();
        unsafe { System.realloc(ptr, layout, new_size) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

/// Allocations made by the current thread while running `f`.
fn allocations_during(f: impl FnOnce()) -> usize {
    let before = ALLOCATIONS.with(Cell::get);
    f();
    ALLOCATIONS.with(Cell::get) - before
}

/// Kepler problem, eccentricity 0.7: strongly varying steps, many rejections.
struct Kepler;

impl OdeSystem<4> for Kepler {
    fn rhs(&self, _t: f64, y: &[f64; 4], dydt: &mut [f64; 4]) -> Result<(), RhsError> {
        let r3 = (y[0] * y[0] + y[1] * y[1]).powf(1.5);
        *dydt = [y[2], y[3], -y[0] / r3, -y[1] / r3];
        Ok(())
    }
}

const E: f64 = 0.7;

fn start() -> [f64; 4] {
    [1.0 - E, 0.0, 0.0, ((1.0 + E) / (1.0 - E)).sqrt()]
}

/// A sink that keeps a running summary in fixed storage.
#[derive(Default)]
struct Summary {
    points: usize,
    events: usize,
    last: [f64; 4],
    min_radius: f64,
}

impl Sink<4> for Summary {
    fn output(&mut self, _t: f64, y: &[f64; 4]) {
        self.points += 1;
        self.last = *y;
        let r = y[0].hypot(y[1]);
        if self.points == 1 || r < self.min_radius {
            self.min_radius = r;
        }
    }

    fn event(&mut self, _hit: &EventHit<4>) {
        self.events += 1;
    }
}

#[test]
fn the_counter_sees_allocations() {
    let n = allocations_during(|| {
        let v: Vec<f64> = std::hint::black_box(vec![1.0; 16]);
        drop(v);
    });
    assert!(n >= 1, "the counting allocator must register a Vec");
}

#[test]
fn ode45_with_refine_and_events_does_not_allocate() {
    // Set-up (allowed to allocate): options, boxed event functions, the stepper.
    let opts = Options {
        atol: Tolerance::Vector([1e-10, 1e-10, 1e-9, 1e-9]),
        ..Options::with_tolerances(1e-8, 1e-10)
    };
    // Pericentre and apocentre passages: y crosses zero.
    let mut events = [Event::new(|_t, y: &[f64; 4]| y[1])];
    // Three orbits and a bit, so that all six passages (at kπ) lie inside the interval.
    let tf = 6.0 * std::f64::consts::PI + 0.5;
    let mut stepper = Ode45::new(&Kepler, 0.0, tf, start(), &opts).unwrap();
    let mut sink = Summary::default();
    let mut result = None;
    let n = allocations_during(|| {
        result = Some(solve_with(
            &mut stepper,
            opts.output_mode(),
            &mut events,
            &mut sink,
        ));
    });
    let summary = result.unwrap().unwrap();
    assert_eq!(n, 0, "ode45 allocated {n} times");
    assert!(summary.stats.accepted_steps > 100 && summary.stats.failed_steps > 0);
    assert_eq!(sink.points, 1 + 4 * summary.stats.accepted_steps);
    assert_eq!(sink.events, 6, "two passages per orbit, three orbits");
    assert!((sink.min_radius - (1.0 - E)).abs() < 1e-6);
}

#[test]
fn dop853_with_dense_output_times_and_events_does_not_allocate() {
    let times: Vec<f64> = (0..=600)
        .map(|i| i as f64 * 0.01 * std::f64::consts::PI)
        .collect();
    let tf = 6.0 * std::f64::consts::PI + 0.5;
    let opts = Options {
        output_times: Some(times),
        ..Options::with_tolerances(1e-12, 1e-12)
    };
    let mut events = [Event::new(|_t, y: &[f64; 4]| y[1]).terminal(false)];
    let mut stepper = Dop853::new(&Kepler, 0.0, tf, start(), &opts).unwrap();
    let mut sink = Summary::default();
    let mut result = None;
    let n = allocations_during(|| {
        result = Some(solve_with(
            &mut stepper,
            opts.output_mode(),
            &mut events,
            &mut sink,
        ));
    });
    let summary = result.unwrap().unwrap();
    assert_eq!(n, 0, "DOP853 allocated {n} times");
    assert_eq!(sink.points, 601);
    assert_eq!(sink.events, 6);
    // The last output time is 6π, three full orbits: back at the start.
    let y0 = start();
    assert!(
        (0..4).all(|i| (sink.last[i] - y0[i]).abs() < 1e-8),
        "{:?}",
        sink.last
    );
    assert!(summary.stats.accepted_steps > 100);
}

#[test]
fn rk4_and_closure_sinks_do_not_allocate() {
    let mut stepper = Rk4::new(&Kepler, 0.0, 1.0, start(), 1e-3).unwrap();
    let mut count = 0usize;
    let mut result = None;
    let n = allocations_during(|| {
        result = Some(solve_with(
            &mut stepper,
            OutputMode::Refine(2),
            &mut [],
            &mut |_t: f64, _y: &[f64; 4]| count += 1,
        ));
    });
    result.unwrap().unwrap();
    assert_eq!(n, 0, "RK4 allocated {n} times");
    assert_eq!(count, 1 + 2 * 1000);
}

/// A pendulum over the top with its angle wrapped by the state map.
struct WrappedPendulum;

impl OdeSystem<2> for WrappedPendulum {
    fn rhs(&self, _t: f64, y: &[f64; 2], dydt: &mut [f64; 2]) -> Result<(), RhsError> {
        *dydt = [y[1], -y[0].sin()];
        Ok(())
    }

    fn map_state(&self, _t: f64, y: &mut [f64; 2]) -> bool {
        cayley_runtime::maps::wrap_angle(&mut y[0])
    }
}

#[test]
fn state_maps_do_not_allocate() {
    let times: Vec<f64> = (0..=300).map(|i| i as f64 * 0.1).collect();
    let opts = Options {
        output_times: Some(times),
        ..Options::with_tolerances(1e-10, 1e-12)
    };
    let y0 = [0.0, 2.5];
    let mut events = [
        Event::new(|_t, y: &[f64; 2]| y[0].cos()),
        Event::new(|_t, y: &[f64; 2]| y[0] - 3.0),
    ];
    let mut ode45 = Ode45::new(&WrappedPendulum, 0.0, 30.0, y0, &opts).unwrap();
    let mut dop853 = Dop853::new(&WrappedPendulum, 0.0, 30.0, y0, &opts).unwrap();
    let mut rk4 = Rk4::new(&WrappedPendulum, 0.0, 30.0, y0, 1e-2).unwrap();
    let mut results = Vec::with_capacity(3);
    let mut hits = 0usize;
    let mut sink = |_t: f64, _y: &[f64; 2]| hits += 1;
    let n = allocations_during(|| {
        let mode = opts.output_mode();
        results.push(solve_with(&mut ode45, mode, &mut events, &mut sink));
        results.push(solve_with(&mut dop853, mode, &mut events, &mut sink));
        results.push(solve_with(&mut rk4, mode, &mut events, &mut sink));
    });
    assert_eq!(n, 0, "mapped runs allocated {n} times");
    for r in results {
        assert!(r.unwrap().stats.state_maps >= 8);
    }
    assert_eq!(hits, 3 * 301);
}

#[test]
fn rereferencing_the_nd_rigid_body_does_not_allocate() {
    use cayley_runtime::reference::{RereferencedRigidBody, RigidBody};
    let body = RigidBody::new(&[1.0, 1.6, 2.1, 2.9]).unwrap();
    let sys = RereferencedRigidBody::<4, 28>::new(body).unwrap();
    let eye = [
        [1.0, 0.0, 0.0, 0.0],
        [0.0, 1.0, 0.0, 0.0],
        [0.0, 0.0, 1.0, 0.0],
        [0.0, 0.0, 0.0, 1.0],
    ];
    let y0 = sys
        .state(&[0.0; 6], &[0.9, -0.7, 0.5, 0.8, -0.6, 1.0], &eye)
        .unwrap();
    let opts = Options::with_tolerances(1e-10, 1e-12);
    let mut stepper = Dop853::new(&sys, 0.0, 20.0, y0, &opts).unwrap();
    let mut result = None;
    let n = allocations_during(|| {
        result = Some(solve_with(
            &mut stepper,
            OutputMode::Refine(1),
            &mut [],
            &mut |_t: f64, _y: &[f64; 28]| {},
        ));
    });
    assert_eq!(n, 0, "re-referenced rigid body allocated {n} times");
    assert!(result.unwrap().unwrap().stats.state_maps >= 5);
}

/// Four Kepler lanes evaluated lane by lane (the scalar right-hand side per lane).
struct KeplerLanes;

impl cayley_runtime::ensemble::LaneSystem<4, 4> for KeplerLanes {
    fn rhs(
        &self,
        _t: cayley_runtime::ensemble::Lanes<4>,
        y: &[cayley_runtime::ensemble::Lanes<4>; 4],
        dydt: &mut [cayley_runtime::ensemble::Lanes<4>; 4],
    ) -> [Option<RhsError>; 4] {
        let r3 = (y[0] * y[0] + y[1] * y[1]).map(|r2| r2.powf(1.5));
        *dydt = [y[2], y[3], -(y[0] / r3), -(y[1] / r3)];
        [const { None }; 4]
    }
}

/// Keeps the last lane state of the output points.
struct LastLanes(usize, [cayley_runtime::ensemble::Lanes<4>; 4]);

impl cayley_runtime::ensemble::LaneSink<4, 4> for LastLanes {
    fn output(
        &mut self,
        _index: usize,
        _t: f64,
        y: &[cayley_runtime::ensemble::Lanes<4>; 4],
        _active: &[bool; 4],
    ) {
        self.0 += 1;
        self.1 = *y;
    }
}

#[test]
fn lockstep_ode45_and_dop853_do_not_allocate() {
    use cayley_runtime::ensemble;
    let times: Vec<f64> = (0..=200)
        .map(|i| i as f64 * 0.01 * std::f64::consts::PI)
        .collect();
    let opts = Options {
        output_times: Some(times),
        ..Options::with_tolerances(1e-10, 1e-10)
    };
    let y0 = [start(); 4];
    let tf = 2.0 * std::f64::consts::PI;
    for dop in [false, true] {
        let mut sink = LastLanes(0, Default::default());
        let mut out = None;
        let n = allocations_during(|| {
            out = Some(if dop {
                ensemble::dop853(&KeplerLanes, 0.0, tf, &y0, [true; 4], &opts, &mut sink)
            } else {
                ensemble::ode45(&KeplerLanes, 0.0, tf, &y0, [true; 4], &opts, &mut sink)
            });
        });
        assert_eq!(n, 0, "lockstep (DOP853: {dop}) allocated {n} times");
        assert!(out.unwrap().iter().all(Result::is_ok));
        assert_eq!(sink.0, 201);
        // Two full orbits: back at the start.
        assert!((0..4).all(|i| (sink.1[i].0[0] - y0[0][i]).abs() < 1e-7));
    }
}

/// Counts `ode45_each`'s and `dop853_each`'s output points, keeping each lane's last state.
struct EachLast(usize, [[f64; 4]; 4]);

impl cayley_runtime::ensemble::EachSink<4> for EachLast {
    fn output(&mut self, lane: usize, _index: usize, _t: f64, y: &[f64; 4]) {
        self.0 += 1;
        self.1[lane] = *y;
    }
}

#[test]
fn each_lane_integrators_do_not_allocate() {
    use cayley_runtime::ensemble;
    let times: Vec<f64> = (0..=200)
        .map(|i| i as f64 * 0.01 * std::f64::consts::PI)
        .collect();
    let opts = Options {
        output_times: Some(times),
        ..Options::with_tolerances(1e-10, 1e-10)
    };
    let y0 = [start(); 4];
    let tf = 2.0 * std::f64::consts::PI;
    for dop in [false, true] {
        let mut sink = EachLast(0, [[0.0; 4]; 4]);
        let mut out = None;
        let n = allocations_during(|| {
            out = Some(if dop {
                ensemble::dop853_each(&KeplerLanes, 0.0, tf, &y0, [true; 4], &opts, &mut sink)
            } else {
                ensemble::ode45_each(&KeplerLanes, 0.0, tf, &y0, [true; 4], &opts, &mut sink)
            });
        });
        assert_eq!(n, 0, "each-lane (DOP853: {dop}) allocated {n} times");
        assert!(out.unwrap().iter().all(Result::is_ok));
        assert_eq!(sink.0, 4 * 201);
        assert!((0..4).all(|k| (0..4).all(|i| (sink.1[k][i] - y0[0][i]).abs() < 1e-7)));
    }
}
