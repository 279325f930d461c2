//! Event location on the dense output: times to 1e-12, direction filters, terminal events, and
//! the interplay with the output modes.

use std::f64::consts::PI;

use cayley_runtime::ode::{
    dop853_with_events, ode45_with_events, solve, Direction, Event, Options, OutputMode, Rk4,
};
use cayley_runtime::{OdeSystem, RhsError};

/// Harmonic oscillator y0' = y1, y1' = −y0 from (1, 0): y0 = cos t, y1 = −sin t.
struct Oscillator;

impl OdeSystem<2> for Oscillator {
    fn rhs(&self, _t: f64, y: &[f64; 2], dydt: &mut [f64; 2]) -> Result<(), RhsError> {
        *dydt = [y[1], -y[0]];
        Ok(())
    }
}

/// y' = 1 from 0: y = t, reproduced exactly by every interpolant.
struct Clock;

impl OdeSystem<1> for Clock {
    fn rhs(&self, _t: f64, _y: &[f64; 1], dydt: &mut [f64; 1]) -> Result<(), RhsError> {
        dydt[0] = 1.0;
        Ok(())
    }
}

fn tight() -> Options<2> {
    Options::with_tolerances(1e-13, 1e-15)
}

#[test]
fn zero_crossings_of_cosine_are_located_to_1e_12() {
    // cos t = 0 at π/2, 3π/2, 5π/2 in [0, 10].
    let mut events = [Event::new(|_t, y: &[f64; 2]| y[0])];
    let sol =
        dop853_with_events(&Oscillator, 0.0, 10.0, [1.0, 0.0], &tight(), &mut events).unwrap();
    let expected = [0.5 * PI, 1.5 * PI, 2.5 * PI];
    assert_eq!(sol.events.len(), 3, "{:?}", sol.events);
    for (hit, te) in sol.events.iter().zip(expected) {
        assert_eq!(hit.index, 0);
        assert!(
            (hit.t - te).abs() < 1e-12,
            "{} vs {te}: {:e}",
            hit.t,
            hit.t - te
        );
        // The state at the event comes from the dense output: y1 = −sin(te) = ∓1.
        assert!((hit.y[1] + te.sin()).abs() < 1e-12);
    }
    assert!(!sol.terminated_by_event);
    assert_eq!(*sol.t.last().unwrap(), 10.0);
}

#[test]
fn ode45_locates_the_zeros_of_its_own_interpolant_to_ulps() {
    // With y = t the interpolant is exact, so only the root finder's accuracy is measured.
    for target in [0.3, 1.0 / 3.0, std::f64::consts::FRAC_1_SQRT_2, 2.9] {
        let mut events = [Event::new(move |_t, y: &[f64; 1]| y[0] - target)];
        let sol =
            ode45_with_events(&Clock, 0.0, 3.0, [0.0], &Options::default(), &mut events).unwrap();
        assert_eq!(sol.events.len(), 1);
        let hit = sol.events[0];
        assert!(
            (hit.t - target).abs() <= 4.0 * f64::EPSILON * 3.0,
            "{target}: {}",
            hit.t
        );
        assert!(
            hit.y[0] - target >= -1e-15,
            "must not stop short of the crossing"
        );
    }
}

#[test]
fn direction_filters_select_rising_or_falling_crossings() {
    // cos t falls through 0 at π/2 and 5π/2, rises at 3π/2.
    let mut events = [
        Event::new(|_t, y: &[f64; 2]| y[0]).direction(Direction::Rising),
        Event::new(|_t, y: &[f64; 2]| y[0]).direction(Direction::Falling),
    ];
    let sol =
        dop853_with_events(&Oscillator, 0.0, 10.0, [1.0, 0.0], &tight(), &mut events).unwrap();
    let got: Vec<(usize, f64)> = sol.events.iter().map(|h| (h.index, h.t)).collect();
    let expected = [(1, 0.5 * PI), (0, 1.5 * PI), (1, 2.5 * PI)];
    assert_eq!(got.len(), expected.len(), "{got:?}");
    for ((i, t), (ei, et)) in got.iter().zip(expected) {
        assert_eq!(*i, ei);
        assert!((t - et).abs() < 1e-12);
    }
}

#[test]
fn terminal_event_stops_the_run_at_the_event() {
    // Stop when y1 = −sin t rises through −0.5 going up: sin t falls through 0.5 at t = 5π/6.
    let mut events = [Event::new(|_t, y: &[f64; 2]| y[1] + 0.5)
        .direction(Direction::Rising)
        .terminal(true)];
    let te = 5.0 * PI / 6.0;
    for sol in [
        dop853_with_events(&Oscillator, 0.0, 10.0, [1.0, 0.0], &tight(), &mut events).unwrap(),
        ode45_with_events(&Oscillator, 0.0, 10.0, [1.0, 0.0], &tight(), &mut events).unwrap(),
    ] {
        assert!(sol.terminated_by_event);
        assert_eq!(sol.events.len(), 1);
        assert!(
            (sol.events[0].t - te).abs() < 1e-11,
            "{:e}",
            sol.events[0].t - te
        );
        let (t_last, y_last) = sol.last().unwrap();
        assert_eq!(t_last, sol.events[0].t, "output ends at the event");
        assert_eq!(*y_last, sol.events[0].y);
        assert!(sol.t.iter().all(|&t| t <= t_last));
    }
}

#[test]
fn terminal_event_keeps_matlab_refine_count() {
    // ode45 with Refine = 4: the truncated last step still yields 4 points, spread over
    // [t, te], the last being the event.
    let mut events = [Event::new(|_t, y: &[f64; 2]| y[0]).terminal(true)];
    let sol = ode45_with_events(
        &Oscillator,
        0.0,
        10.0,
        [1.0, 0.0],
        &Options::default(),
        &mut events,
    )
    .unwrap();
    assert_eq!(sol.t.len(), 1 + 4 * sol.stats.accepted_steps);
    assert!(sol.t.windows(2).all(|w| w[1] > w[0]));
    assert!((sol.t.last().unwrap() - 0.5 * PI).abs() < 1e-3);
}

#[test]
fn terminal_event_with_output_times() {
    let times: Vec<f64> = (0..=10).map(|i| i as f64).collect();
    let opts = Options {
        output_times: Some(times),
        ..tight()
    };
    let mut events = [Event::new(|_t, y: &[f64; 2]| y[0])
        .direction(Direction::Rising)
        .terminal(true)];
    let sol = ode45_with_events(&Oscillator, 0.0, 10.0, [1.0, 0.0], &opts, &mut events).unwrap();
    // Requested times before 3π/2 ≈ 4.71, then the event point.
    assert_eq!(&sol.t[..5], &[0.0, 1.0, 2.0, 3.0, 4.0]);
    assert_eq!(sol.t.len(), 6);
    assert!((sol.t[5] - 1.5 * PI).abs() < 1e-11);
}

#[test]
fn several_events_in_one_step_are_reported_in_time_order() {
    // Huge steps (max_step 5 on [0, 10]) with many crossings per step would be missed; here two
    // different functions cross inside the same step and must come out sorted by time.
    let mut events = [
        Event::new(|t: f64, _y: &[f64; 1]| t - 0.8),
        Event::new(|t: f64, _y: &[f64; 1]| t - 0.2),
        Event::new(|t: f64, _y: &[f64; 1]| t - 0.5),
    ];
    let opts = Options {
        max_step: Some(10.0),
        initial_step: Some(10.0),
        ..Options::default()
    };
    let sol = ode45_with_events(&Clock, 0.0, 1.0, [0.0], &opts, &mut events).unwrap();
    assert_eq!(sol.stats.accepted_steps, 1);
    let got: Vec<usize> = sol.events.iter().map(|h| h.index).collect();
    assert_eq!(got, [1, 2, 0]);
    for h in &sol.events {
        assert!((h.y[0] - h.t).abs() < 1e-15);
    }
}

#[test]
fn zero_at_the_initial_point_is_not_an_event() {
    // sin t = −y1 starts at 0: the first reported zero is π, not 0.
    let mut events = [Event::new(|_t, y: &[f64; 2]| y[1])];
    let sol = dop853_with_events(&Oscillator, 0.0, 4.0, [1.0, 0.0], &tight(), &mut events).unwrap();
    assert_eq!(sol.events.len(), 1);
    assert!((sol.events[0].t - PI).abs() < 1e-12);
}

#[test]
fn events_work_with_rk4_and_backward_in_time() {
    // Backwards from 0 to −4 with RK4: cos t is positive at 0 and negative at −2, so along the
    // integration g = cos t falls through zero at −π/2 ("falling" refers to the integration
    // direction).
    let mut st = Rk4::new(&Oscillator, 0.0, -4.0, [1.0, 0.0], 1e-3).unwrap();
    let mut events = [Event::new(|_t, y: &[f64; 2]| y[0]).direction(Direction::Falling)];
    let sol = solve(&mut st, OutputMode::Refine(1), &mut events).unwrap();
    assert_eq!(sol.events.len(), 1);
    // RK4's global error at h = 1e-3 is ~1e-13, the Hermite interpolant's error ~1e-13 too.
    assert!(
        (sol.events[0].t + 0.5 * PI).abs() < 1e-10,
        "{}",
        sol.events[0].t
    );
}

#[test]
fn non_finite_event_function_is_an_error() {
    let mut events = [Event::new(
        |t: f64, _y: &[f64; 2]| if t > 1.0 { f64::NAN } else { 1.0 },
    )];
    let err = ode45_with_events(
        &Oscillator,
        0.0,
        3.0,
        [1.0, 0.0],
        &Options::default(),
        &mut events,
    )
    .unwrap_err();
    assert!(matches!(err, cayley_runtime::ode::IntegrationError::NonFinite { t } if t > 1.0));
}
