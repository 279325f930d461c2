//! No heap allocation in the models' right-hand sides nor in a whole one-orbit ode45 run with them:
//! a counting global allocator observes the stepping loop of the spacecraft (traditional and
//! generated Cayley form) and 10 s of the generated wheel model. Output points go to a sink that
//! keeps only the last state.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

use cayley_models::spacecraft::{Spacecraft, SpacecraftParams};
use cayley_models::wheels::{Wheels, WheelsParams};
use cayley_runtime::ode::{solve_with, Ode45, Options, OutputMode};
use cayley_runtime::OdeSystem;

struct Counting;

thread_local! {
    /// Allocations made by this thread (other test threads and the harness do not count).
    static ALLOCATIONS: Cell<usize> = const { Cell::new(0) };
}

fn allocations() -> usize {
    ALLOCATIONS.with(Cell::get)
}

fn count() {
    ALLOCATIONS.with(|c| c.set(c.get() + 1));
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        count();
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        count();
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

/// Allocations made while integrating `sys` from `y0` over [0, tf] (ode45, 1e-10, Refine 4),
/// and the number of output points.
fn allocations_of_a_run<S: OdeSystem<12>>(sys: &S, y0: [f64; 12], tf: f64) -> (usize, usize) {
    let opts = Options::with_tolerances(1e-10, 1e-10);
    let mut points = 0usize;
    let mut last = [0.0; 12];
    let mut sink = |_t: f64, y: &[f64; 12]| {
        points += 1;
        last = *y;
    };
    let before = allocations();
    let mut stepper = Ode45::new(sys, 0.0, tf, y0, &opts).unwrap();
    let summary = solve_with(&mut stepper, OutputMode::Refine(4), &mut [], &mut sink).unwrap();
    let after = allocations();
    assert!(last.iter().all(|v| v.is_finite()));
    assert_eq!(summary.stats.output_points, points);
    (after - before, points)
}

#[test]
fn one_orbit_runs_do_not_allocate() {
    let sc = Spacecraft::new(&SpacecraftParams::default()).unwrap();
    let tf = sc.orbit_period();
    assert_eq!(allocations_of_a_run(&sc, sc.initial, tf), (0, 769));
    let generated = sc.generated();
    assert_eq!(
        allocations_of_a_run(&generated, sc.to_cayley(&sc.initial), tf),
        (0, 989)
    );
    let wh = Wheels::new(&WheelsParams::default()).unwrap();
    let (allocs, _) = allocations_of_a_run(&wh.generated(), wh.to_cayley(&wh.initial), 10.0);
    assert_eq!(allocs, 0);
    let (allocs, _) = allocations_of_a_run(&wh, wh.initial, 10.0);
    assert_eq!(allocs, 0);
}

#[test]
fn the_counter_sees_allocations() {
    let before = allocations();
    let v = std::hint::black_box(vec![1.0f64; 16]);
    assert!(allocations() > before);
    drop(v);
}
