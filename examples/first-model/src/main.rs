use cayley_example_first_model::{DoublePendulum, DoublePendulumInputs, DoublePendulumParams};
use cayley_runtime::ode::{ode45, Options};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let params = DoublePendulumParams {
        m1: 1.0,
        m2: 0.5,
        l1: 1.0,
        l2: 0.8,
        g: 9.81,
    };
    let model = DoublePendulum::new(params, DoublePendulumInputs {});
    // M = 2 coordinates are padded to N = 3 (M = 3): q[2] is fictitious, at rest at zero.
    let q = [0.5, -0.3, 0.0];
    let qdot = [0.0, 1.0, 0.0];
    let w = model.omega_from_qdot(&q, &qdot);
    let y0 = [q[0], q[1], q[2], w[0], w[1], w[2]];
    let sol = ode45(
        &model,
        0.0,
        20.0,
        y0,
        &Options::with_tolerances(1e-10, 1e-10),
    )?;
    let (tf, yf) = sol.last().expect("output");
    let qdot_f = model.qdot_from_omega(&[yf[0], yf[1], yf[2]], &[yf[3], yf[4], yf[5]]);
    println!(
        "{} steps; at t = {tf}: th1 = {:.6}, th2 = {:.6}, th2' = {:.6}",
        sol.stats.accepted_steps, yf[0], yf[1], qdot_f[1]
    );
    println!(
        "energy: {:.12} -> {:.12} J",
        model.energy(&y0),
        model.energy(yf)
    );
    Ok(())
}
