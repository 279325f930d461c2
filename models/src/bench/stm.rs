//! `cayley bench --stm`: one orbit of the paper's spacecraft with and without its state
//! transition matrix, measured interleaved in one process like the right-hand sides
//! (round-robin batches, median over rounds), so that issue 12's target — the orbit with the STM
//! at most 10× the state-only orbit — is a same-run ratio that this machine's drift moves
//! together (criterion's separate runs of the two scattered over ±15 % on this VM).
//!
//! Both runs are those of `benches/stm.rs`: the generated Cayley form, `ode45`, RelTol = AbsTol
//! = 1e-10, Refine 4, the allocation-free sink API; with the STM the generated
//! `SpacecraftWithStm` (156 components) with error control on the 12 state components
//! (`ErrorControl::First(12)`), so that both take the same steps (checked here).

use std::hint::black_box;

use cayley_runtime::ode::{solve_with, ErrorControl, IntegrationError, Ode45, Options, OutputMode};
use cayley_runtime::OdeSystem;
use serde_json::json;

use super::{machine, measure, Runs};
use crate::generated::spacecraft::SpacecraftWithStm;
use crate::run::RunError;
use crate::spacecraft::{Spacecraft, SpacecraftParams};

/// What `cayley bench --stm` measured: µs per orbit (median over rounds) and spreads.
#[derive(Debug, Clone, PartialEq)]
pub struct StmReport {
    /// The state-only orbit: µs and spread.
    pub state_only: (f64, f64),
    /// The orbit with the STM: µs and spread.
    pub with_stm: (f64, f64),
    /// Steps of each orbit (the same).
    pub steps: usize,
    /// The seconds each run was measured for.
    pub seconds: f64,
    /// The CPU.
    pub machine: String,
}

impl StmReport {
    /// The orbit with the STM ÷ the state-only orbit.
    pub fn ratio(&self) -> f64 {
        self.with_stm.0 / self.state_only.0
    }

    /// One JSON object: `{"us_per_orbit": {"state_only", "with_stm"}, "spread": {…},
    /// "ratio", "steps", "seconds", "machine"}`.
    pub fn to_json(&self) -> String {
        json!({
            "us_per_orbit": { "state_only": self.state_only.0, "with_stm": self.with_stm.0 },
            "spread": { "state_only": self.state_only.1, "with_stm": self.with_stm.1 },
            "ratio": self.ratio(),
            "steps": self.steps,
            "seconds": self.seconds,
            "machine": self.machine,
        })
        .to_string()
    }

    /// The table `cayley bench --stm` prints.
    pub fn to_table(&self) -> String {
        format!(
            "one orbit of the spacecraft, ode45, 1e-10, {} steps (µs per orbit, median of \
             interleaved rounds, {} s each; {})\n  state only     {:>9.1} µs ±{:>4.1} %\n  \
             with the STM   {:>9.1} µs ±{:>4.1} %  {:.2}× the state-only orbit (target ≤ 10×)\n",
            self.steps,
            self.seconds,
            self.machine,
            self.state_only.0,
            100.0 * self.state_only.1,
            self.with_stm.0,
            100.0 * self.with_stm.1,
            self.ratio()
        )
    }
}

/// One orbit through the sink API (`ode45`, Refine 4): the accepted steps, or the integration's
/// error. Also what `benches/stm.rs` runs.
pub fn one_orbit<S: OdeSystem<E>, const E: usize>(
    sys: &S,
    y0: [f64; E],
    period: f64,
    opts: &Options<E>,
) -> Result<usize, RunError> {
    let mut st = Ode45::new(sys, 0.0, period, y0, opts)?;
    let mut last = [0.0; E];
    let mut sink = |_t: f64, y: &[f64; E]| last = *y;
    let summary = solve_with(&mut st, OutputMode::Refine(4), &mut [], &mut sink)?;
    black_box(last);
    Ok(summary.stats.accepted_steps)
}

/// Measures both orbits for `seconds` each.
pub fn run(seconds: f64) -> Result<StmReport, RunError> {
    let m = Spacecraft::new(&SpacecraftParams::default())?;
    let period = m.orbit_period();
    let y0 = m.to_cayley(&m.initial);
    let plain = m.generated();
    let stm = SpacecraftWithStm::new(plain);
    let z0 = SpacecraftWithStm::initial(&y0);
    let opts = Options::<12>::with_tolerances(1e-10, 1e-10);
    let mut stm_opts = Options::<156>::with_tolerances(1e-10, 1e-10);
    stm_opts.error_control = ErrorControl::First(12);
    let steps = one_orbit(&plain, y0, period, &opts)?;
    let with = one_orbit(&stm, z0, period, &stm_opts)?;
    if steps != with {
        return Err(RunError::Integration(IntegrationError::InvalidInput(
            format!(
            "--stm: {steps} steps state only but {with} with the STM (error control on the state \
             should give the same steps)"
        ),
        )));
    }
    let state_only = || drop(black_box(one_orbit(&plain, black_box(y0), period, &opts)));
    let with_stm = || drop(black_box(one_orbit(&stm, black_box(z0), period, &stm_opts)));
    let r = measure(&[&Runs(&state_only), &Runs(&with_stm)], seconds);
    let us = |(ns, spread): (f64, f64)| (ns / 1e3, spread);
    Ok(StmReport {
        state_only: us(r[0]),
        with_stm: us(r[1]),
        steps,
        seconds,
        machine: machine(),
    })
}
