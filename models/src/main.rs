//! The `cayley` command-line tool: simulate the paper's systems in the Cayley or the traditional
//! formulation, compare the two, and benchmark the right-hand sides.
//!
//! Without arguments it runs `cayley simulate spacecraft --out out`. Exit codes: 0 success,
//! 2 bad input (command line, scenario file, impossible values, an unusable `--out`, all checked
//! before integrating), 1 a failure while running (integration stopped, a diverged result, the
//! output could not be written).

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use clap::{Parser, Subcommand};

use cayley_models::bench::{self, BenchModel};
use cayley_models::campaign;
use cayley_models::covariance;
use cayley_models::error::num;
use cayley_models::linearize::Coords;
use cayley_models::outdir::OutputDir;
use cayley_models::output::{self, Recorder, RunInfo};
use cayley_models::run::{
    implementation_name, simulate_into, CayleyImpl, Control, Formulation, QwCompare, QwStore,
    RunError,
};
use cayley_models::scenario::{Method, ModelKind, Scenario};

/// Simulate the paper's systems (spacecraft orbit + attitude, satellite with momentum wheels,
/// one-DOF translation) in the Cayley form or their traditional formulation.
#[derive(Debug, Parser)]
#[command(
    name = "cayley",
    version,
    about,
    long_about = None,
    after_help = "Without a command, runs `cayley simulate spacecraft --out out`.\n\
                  Exit codes: 0 success; 1 failure while running (integration stopped, diverged \
                  result, output not written); 2 bad input (options, scenario, values, --out), \
                  reported before integrating."
)]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
}

/// Settings shared by `simulate` and `compare`; each overrides the scenario file.
#[derive(Debug, clap::Args)]
struct RunArgs {
    /// A built-in scenario (`spacecraft`, `wheels`, `translation`: the paper's cases) or a
    /// scenario file `FILE.toml`.
    scenario: String,
    /// Integration method.
    #[arg(long, value_enum)]
    method: Option<Method>,
    /// Relative tolerance (ode45, dop853).
    #[arg(long, value_name = "X", allow_hyphen_values = true)]
    rtol: Option<f64>,
    /// Absolute tolerance (ode45, dop853).
    #[arg(long, value_name = "X", allow_hyphen_values = true)]
    atol: Option<f64>,
    /// RK4 step, s.
    #[arg(long, value_name = "S", allow_hyphen_values = true)]
    step: Option<f64>,
    /// Exact output times in s, comma separated (dense output), e.g. `--times 0,600,1200`.
    #[arg(long, value_name = "t1,t2,...", allow_hyphen_values = true)]
    times: Option<String>,
    /// Which implementation of the Cayley form to integrate.
    #[arg(long, value_enum, default_value = "generated")]
    cayley_impl: CayleyImpl,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Integrate a scenario; write DIR/trajectory.csv, DIR/summary.json and SVG figures.
    Simulate {
        #[command(flatten)]
        run: RunArgs,
        /// Which equations to integrate.
        #[arg(long, value_enum, default_value = "cayley")]
        formulation: Formulation,
        /// Output directory (created if needed; replaced atomically at the end, see README);
        /// without it nothing is written.
        #[arg(long, value_name = "DIR")]
        out: Option<PathBuf>,
        /// Exit 0 even when the conserved quantities say the result diverged.
        #[arg(long)]
        allow_divergence: bool,
        /// Also propagate the state transition matrix Φ of the Cayley state and write
        /// DIR/stm.csv (t, then Φ row-major, `phi_i_j`).
        #[arg(long)]
        stm: bool,
    },
    /// Print the Jacobian ∂ẏ/∂y of the right-hand side and ẏ at the state the scenario reaches
    /// at time T, in Cayley or traditional coordinates (text table, or JSON with --json).
    Linearize {
        /// A built-in scenario (`spacecraft`, `wheels`, `translation`) or a scenario file.
        scenario: String,
        /// The time, s, within [0, duration] (default 0).
        #[arg(long, value_name = "T", allow_hyphen_values = true)]
        at: Option<f64>,
        /// The coordinates: the Cayley state [q; w], or the traditional state of the spacecraft
        /// and wheels models (MRPs or CRPs, body rate, position and velocity or wheel angles and
        /// rates).
        #[arg(long, value_enum, default_value_t = Coords::Cayley)]
        coords: Coords,
        /// Print one JSON object instead of a table.
        #[arg(long)]
        json: bool,
    },
    /// Integrate a scenario in both formulations and print the largest differences in q and ω at
    /// the output times (101 evenly spaced times unless --times or the file gives them).
    Compare {
        #[command(flatten)]
        run: RunArgs,
    },
    /// Run a Monte Carlo campaign of a scenario with `[campaign]` and `[dispersions]` sections
    /// (see README): DIR/samples.csv, envelope.csv, summary.json and SVG figures.
    Campaign {
        /// A scenario file `FILE.toml` (or a built-in scenario, undispersed).
        scenario: String,
        /// Number of samples (overrides `[campaign] samples`).
        #[arg(long, value_name = "N")]
        samples: Option<usize>,
        /// Worker threads (default: all cores).
        #[arg(long, value_name = "T")]
        threads: Option<usize>,
        /// Samples integrated together on SIMD lanes: 1, 4 or 8 (default 4; the spacecraft, with
        /// any integrator; other models run one at a time). Results do not depend on it.
        #[arg(long, value_name = "L")]
        lanes: Option<usize>,
        /// Output directory (samples are appended as they finish).
        #[arg(long, value_name = "DIR", default_value = "campaign")]
        out: PathBuf,
        /// Complete the interrupted campaign in DIR without recomputing its finished samples.
        #[arg(long)]
        resume: bool,
        /// Run only shard K of N (0 ≤ K < N: the samples i with i mod N = K); join the shards'
        /// directories with `cayley merge`.
        #[arg(long, value_name = "K/N")]
        shard: Option<String>,
        /// Stop as if interrupted after K samples (for tests).
        #[arg(long, value_name = "K", hide = true)]
        stop_after: Option<usize>,
    },
    /// Join the output directories of a campaign's shards into one complete campaign.
    Merge {
        /// The shard directories.
        #[arg(required = true, value_name = "DIR")]
        dirs: Vec<PathBuf>,
        /// Where the merged campaign goes.
        #[arg(long, value_name = "DIR")]
        out: PathBuf,
    },
    /// Measure ns per evaluation of the generated, generic and traditional right-hand sides at a
    /// fixed realistic state, interleaved in one process, with their ratios.
    Bench {
        /// The model to measure.
        #[arg(long, value_enum, default_value = "spacecraft")]
        model: BenchModel,
        /// Print one JSON object instead of a table.
        #[arg(long)]
        json: bool,
        /// Measure instead the one-orbit samples of this spacecraft campaign (FILE.toml): the
        /// scalar ode45 and DOP853 against the lane integrators at L = 4, µs per sample.
        #[arg(long, value_name = "SCENARIO", conflicts_with = "stm")]
        campaign: Option<String>,
        /// Measure instead one orbit of the spacecraft with its state transition matrix against
        /// the state-only orbit (ode45, 1e-10), µs per orbit and their ratio.
        #[arg(long)]
        stm: bool,
        /// Seconds of measurement per variant (at least 0.01).
        #[arg(
            long,
            value_name = "S",
            default_value = "1",
            allow_hyphen_values = true
        )]
        time: f64,
    },
}

/// An error with its exit code.
struct Failure {
    message: String,
    code: u8,
}

fn input_error(message: impl Into<String>) -> Failure {
    Failure {
        message: message.into(),
        code: 2,
    }
}

impl From<campaign::CampaignError> for Failure {
    fn from(e: campaign::CampaignError) -> Self {
        Failure {
            message: e.message,
            code: e.code,
        }
    }
}

impl From<RunError> for Failure {
    fn from(e: RunError) -> Self {
        let code = match e {
            RunError::Param(_) | RunError::Reference(_) => 2,
            RunError::Integration(_) | RunError::Output(_) | RunError::Singularity(_) => 1,
        };
        Failure {
            message: e.to_string(),
            code,
        }
    }
}

/// Loads the scenario and applies the command-line overrides, then validates it.
fn scenario(args: &RunArgs) -> Result<Scenario, Failure> {
    let mut sc = match ModelKind::from_name(&args.scenario) {
        Some(kind) => Scenario::builtin(kind),
        None => {
            let path = Path::new(&args.scenario);
            if path.extension().and_then(|e| e.to_str()) != Some("toml") {
                return Err(input_error(format!(
                    "scenario: `{}` is neither spacecraft, wheels, translation nor a FILE.toml",
                    args.scenario
                )));
            }
            Scenario::load(path).map_err(|e| input_error(e.to_string()))?
        }
    };
    if let Some(m) = args.method {
        sc.integrator.method = m;
    }
    if let Some(x) = args.rtol {
        sc.integrator.rtol = x;
    }
    if let Some(x) = args.atol {
        sc.integrator.atol = x;
    }
    if let Some(x) = args.step {
        sc.integrator.step = x;
    }
    if let Some(text) = &args.times {
        let times = text
            .split(',')
            .map(|s| s.trim().parse::<f64>())
            .collect::<Result<Vec<_>, _>>()
            .map_err(|e| input_error(format!("--times: {e} in `{text}`")))?;
        sc.output.times = Some(times);
    }
    sc.validate().map_err(|e| {
        // Name the command-line option when it was the source of the value.
        let key = match e.key.as_str() {
            "integrator.rtol" if args.rtol.is_some() => "--rtol",
            "integrator.atol" if args.atol.is_some() => "--atol",
            "integrator.step" if args.step.is_some() => "--step",
            "output.times" if args.times.is_some() => "--times",
            k => k,
        };
        input_error(format!("{key}: {}", e.message))
    })?;
    Ok(sc)
}

/// `cayley simulate`: validates everything (scenario, `--out`), streams the run into the staged
/// output, checks the invariants, and commits the output.
fn simulate(
    run: &RunArgs,
    formulation: Formulation,
    out: Option<&Path>,
    allow_divergence: bool,
    stm: bool,
) -> Result<(), Failure> {
    let sc = scenario(run)?;
    let generated = formulation == Formulation::Cayley && run.cayley_impl == CayleyImpl::Generated;
    covariance::check_run(&sc, generated, stm).map_err(input_error)?;
    let mut dir = match out {
        Some(d) => Some(OutputDir::prepare(d).map_err(|e| input_error(format!("--out {e}")))?),
        None => None,
    };
    let write_failed = |e: std::io::Error| Failure {
        message: format!(
            "--out {}: {e}",
            out.map_or(String::new(), |d| d.display().to_string())
        ),
        code: 1,
    };
    let mut rec = Recorder::new(&sc, dir.as_mut()).map_err(write_failed)?;
    let stats = simulate_into(
        &sc,
        formulation,
        run.cayley_impl,
        &mut rec,
        Control::for_terminal(),
    )
    .map_err(|e| match e {
        RunError::Output(e) => write_failed(e),
        e => Failure::from(e),
    })?;
    let info = RunInfo {
        formulation,
        implementation: implementation_name(formulation, run.cayley_impl),
        stats,
    };
    let summary = output::summary(&rec, &info, &sc);
    let figures = rec.finish(stats.state_maps).map_err(write_failed)?;
    if let Some(mut d) = dir {
        if stm || sc.covariance.is_some() {
            covariance::write_outputs(&sc, &mut d, stm).map_err(|e| match e {
                RunError::Output(e) => write_failed(e),
                e => Failure::from(e),
            })?;
        }
        output::write_rest(&mut d, &summary, &figures).map_err(write_failed)?;
        d.commit().map_err(write_failed)?;
    }
    print!("{}", output::human_summary(&summary, out));
    if let Some(dir) = out.filter(|_| stm || sc.covariance.is_some()) {
        let files = match (stm, sc.covariance.is_some()) {
            (true, true) => "stm.csv, covariance.csv, covariance.svg",
            (true, false) => "stm.csv",
            _ => "covariance.csv, covariance.svg",
        };
        println!("  and {}/{{{files}}}", dir.display());
    }
    if rec.invariants().diverged() && !allow_divergence {
        return Err(Failure {
            message: format!(
                "{} (exit 1; --allow-divergence accepts it)",
                summary["warning"].as_str().unwrap_or("the result diverged")
            ),
            code: 1,
        });
    }
    Ok(())
}

/// `cayley compare`: both formulations at the same output times.
fn compare(run: &RunArgs) -> Result<(), Failure> {
    let mut sc = scenario(run)?;
    if sc.output.times.is_none() {
        sc.output.times = Some((0..=100).map(|i| sc.duration * i as f64 / 100.0).collect());
    }
    // Streamed: the Cayley run keeps only q and ω; the traditional run is compared point by
    // point.
    let ctl = Control::for_terminal();
    let mut a = QwStore::default();
    let sa = simulate_into(&sc, Formulation::Cayley, run.cayley_impl, &mut a, ctl)?;
    let mut cmp = QwCompare::new(&a);
    let sb = simulate_into(
        &sc,
        Formulation::Traditional,
        run.cayley_impl,
        &mut cmp,
        ctl,
    )?;
    let (dq, rq, dw, rw) = cmp.result();
    let it = &sc.integrator;
    let settings = match it.method {
        cayley_models::scenario::Method::Rk4 => format!("step {} s", num(it.step)),
        _ => format!("rtol {} atol {}", num(it.rtol), num(it.atol)),
    };
    println!(
        "{}: Cayley form ({}) vs traditional, {} at {settings}, {} output times",
        sc.model.name(),
        implementation_name(Formulation::Cayley, run.cayley_impl),
        it.method.name(),
        a.t.len()
    );
    println!(
        "  steps: Cayley {} accepted / {} evaluations, traditional {} / {}",
        sa.accepted_steps, sa.function_evaluations, sb.accepted_steps, sb.function_evaluations
    );
    println!("  largest difference in q: {dq:.3e} (relative {rq:.3e})");
    println!("  largest difference in ω: {dw:.3e} (relative {rw:.3e})");
    Ok(())
}

/// `cayley linearize`: the Cayley-form Jacobian at a time of the run.
fn linearize(name: &str, at: Option<f64>, coords: Coords, json: bool) -> Result<(), Failure> {
    let sc = scenario(&RunArgs {
        scenario: name.to_string(),
        method: None,
        rtol: None,
        atol: None,
        step: None,
        times: None,
        cayley_impl: CayleyImpl::Generated,
    })?;
    let lin = cayley_models::linearize::linearize(&sc, at, coords)?;
    if json {
        println!("{}", lin.to_json());
    } else {
        print!("{}", lin.to_table());
    }
    Ok(())
}

fn run(cli: Cli) -> Result<(), Failure> {
    let command = cli.command.unwrap_or(Command::Simulate {
        run: RunArgs {
            scenario: "spacecraft".into(),
            method: None,
            rtol: None,
            atol: None,
            step: None,
            times: None,
            cayley_impl: CayleyImpl::Generated,
        },
        formulation: Formulation::Cayley,
        out: Some(PathBuf::from("out")),
        allow_divergence: false,
        stm: false,
    });
    match command {
        Command::Simulate {
            run,
            formulation,
            out,
            allow_divergence,
            stm,
        } => simulate(&run, formulation, out.as_deref(), allow_divergence, stm),
        Command::Linearize {
            scenario,
            at,
            coords,
            json,
        } => linearize(&scenario, at, coords, json),
        Command::Compare { run } => compare(&run),
        Command::Campaign {
            scenario,
            samples,
            threads,
            lanes,
            out,
            resume,
            shard,
            stop_after,
        } => {
            let args = campaign::CampaignArgs {
                scenario,
                samples,
                threads,
                lanes,
                out,
                resume,
                shard,
                stop_after,
                progress: campaign::progress_wanted(),
            };
            print!("{}", campaign::run(&args)?);
            Ok(())
        }
        Command::Merge { dirs, out } => {
            print!("{}", campaign::merge(&dirs, &out)?);
            Ok(())
        }
        Command::Bench {
            model,
            json,
            campaign,
            stm,
            time,
        } => {
            if !(time.is_finite() && time >= 0.01) {
                return Err(input_error(format!(
                    "--time: must be at least 0.01 s, got {}",
                    num(time)
                )));
            }
            if stm {
                if model != BenchModel::Spacecraft {
                    return Err(input_error(
                        "--stm: measures the spacecraft's orbit only (not --model wheels)",
                    ));
                }
                let report = bench::stm::run(time).map_err(Failure::from)?;
                if json {
                    println!("{}", report.to_json());
                } else {
                    print!("{}", report.to_table());
                }
                return Ok(());
            }
            if let Some(scenario) = campaign {
                if model != BenchModel::Spacecraft {
                    return Err(input_error(
                        "--campaign: the lane integrators run the spacecraft only (not --model wheels)",
                    ));
                }
                let report = bench::lanes::run(&scenario, time)?;
                if json {
                    println!("{}", report.to_json());
                } else {
                    print!("{}", report.to_table());
                }
                return Ok(());
            }
            let report = bench::run(model, time).map_err(Failure::from)?;
            if json {
                println!("{}", report.to_json());
            } else {
                print!("{}", report.to_table());
            }
            Ok(())
        }
    }
}

/// Parses the command line; usage errors become one line on stderr and exit code 2.
fn parse() -> Result<Cli, ExitCode> {
    Cli::try_parse().map_err(|e| {
        use clap::error::ErrorKind;
        if matches!(e.kind(), ErrorKind::DisplayHelp | ErrorKind::DisplayVersion)
            || e.kind() == ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand
        {
            let _ = e.print();
            return ExitCode::SUCCESS;
        }
        let text = e.render().to_string();
        let line = text
            .lines()
            .map(str::trim)
            .filter(|l| !l.is_empty() && !l.starts_with("Usage:") && !l.starts_with("For more"))
            .collect::<Vec<_>>()
            .join(" ");
        eprintln!("{line}");
        ExitCode::from(2)
    })
}

fn main() -> ExitCode {
    let cli = match parse() {
        Ok(cli) => cli,
        Err(code) => return code,
    };
    match run(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(f) => {
            eprintln!("error: {}", f.message);
            ExitCode::from(f.code)
        }
    }
}
