//! Monte Carlo campaigns (`cayley campaign`, `cayley merge`): a scenario with `[campaign]` and
//! `[dispersions]` sections ([`dispersions`]) is run for many samples of dispersed inputs, on all
//! cores, deterministically, streamed to disk, resumable and shardable, and reduced to
//! per-sample metrics, percentile envelopes, a summary and figures.
//!
//! Pipeline: parse and validate ([`load`]) → open the output directory ([`store::Store`]: new, or
//! `--resume`d) → the shard's missing samples in batches over a rayon pool ([`sample::run_batch`],
//! each sample's inputs from its own generator, L samples at a time on lanes for the spacecraft
//! ([`lockstep`], each lane with its own steps), so the results do not depend on threads, order,
//! shards or lanes) → each finished batch appended to `samples.csv`/`series.csv` → when all are done
//! ([`finalize`]): both files sorted by index, `envelope.csv` ([`envelope`]), `summary.json` and
//! the figures ([`figures`]). `cayley merge` joins the directories of a campaign's shards and
//! finalizes the union, which is then identical to a single run's output.
//!
//! Outputs of a directory:
//!
//! | file | contents |
//! |---|---|
//! | `samples.csv` | per sample: index, status (`ok`, `failed`, `rejected`), draws, the drawn inputs, the largest angle and its time, the final traditional state, the energy change, steps, evaluations, the reason of a failure |
//! | `series.csv` | per sample the followed metrics at every output time |
//! | `envelope.csv` | per output time: min, 0.15 %, 5 %, 50 %, 95 %, 99.85 %, max of each metric over the `ok` samples |
//! | `summary.json` | counts, failures, rejections, wall time, samples/s, threads, lanes |
//! | `angle_envelope.svg`, `max_angle_histogram.svg` | the figures |
//! | `campaign.json` | what the campaign is (for `--resume` and `merge`) |

pub mod dispersions;
pub mod envelope;
pub mod figures;
pub mod lockstep;
pub mod sample;
pub mod store;

use std::collections::BTreeMap;
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::Mutex;
use std::time::Instant;

use rayon::prelude::*;
use serde_json::{json, Value};

use crate::scenario::{limits, ModelKind, Scenario};
use dispersions::{check_samples, CampaignSpec, DEFAULT_OUTPUT_POINTS};
use envelope::{envelope, envelope_csv, stats, LEVEL_NAMES};
use sample::{Job, ModelInfo};
use store::{read_lines, samples_header, series_header, write_sorted, Meta, Shard, Store};

/// Samples integrated together on lanes by default (`--lanes`), for models with a lane kernel
/// ([`lockstep::supported`]); the others run one sample at a time.
pub const DEFAULT_LANES: usize = 4;

/// What `cayley campaign` was asked to do.
#[derive(Debug, Clone, PartialEq)]
pub struct CampaignArgs {
    /// A built-in scenario name or a scenario file.
    pub scenario: String,
    /// `--samples`, overriding `[campaign] samples`.
    pub samples: Option<usize>,
    /// `--threads` (default: all cores).
    pub threads: Option<usize>,
    /// `--lanes` (1, 4 or 8; default [`DEFAULT_LANES`]).
    pub lanes: Option<usize>,
    /// `--out`.
    pub out: PathBuf,
    /// `--resume`.
    pub resume: bool,
    /// `--shard K/N`.
    pub shard: Option<String>,
    /// The hidden `--stop-after K`: stop (as if interrupted) after K samples of this run.
    pub stop_after: Option<usize>,
    /// Show a progress bar (the CLI: when stderr is a terminal).
    pub progress: bool,
}

/// A one-line error with its exit code (2 bad input, 1 a failure while running).
#[derive(Debug, Clone, PartialEq)]
pub struct CampaignError {
    /// The message.
    pub message: String,
    /// The exit code.
    pub code: u8,
}

fn bad_input(message: impl Into<String>) -> CampaignError {
    CampaignError {
        message: message.into(),
        code: 2,
    }
}

fn failure(message: impl Into<String>) -> CampaignError {
    CampaignError {
        message: message.into(),
        code: 1,
    }
}

/// Reads the scenario (a built-in name or a FILE.toml) and its text.
fn read_scenario(name: &str) -> Result<(Scenario, String), CampaignError> {
    if let Some(kind) = ModelKind::from_name(name) {
        return Ok((Scenario::builtin(kind), format!("model = \"{name}\"\n")));
    }
    let path = Path::new(name);
    if path.extension().and_then(|e| e.to_str()) != Some("toml") {
        return Err(bad_input(format!(
            "scenario: `{name}` is neither spacecraft, wheels, translation nor a FILE.toml"
        )));
    }
    let size = std::fs::metadata(path)
        .map_err(|e| bad_input(format!("{name}: {e}")))?
        .len();
    if size > limits::MAX_FILE_BYTES {
        return Err(bad_input(format!(
            "{name}: the file has {size} bytes, more than the limit of 64 MiB"
        )));
    }
    let text = std::fs::read_to_string(path).map_err(|e| bad_input(format!("{name}: {e}")))?;
    let sc = Scenario::from_toml(&text, name).map_err(|e| bad_input(e.to_string()))?;
    Ok((sc, text))
}

/// Parses and validates everything a campaign needs (errors are bad input): the job its samples
/// share and its identity.
pub fn load(args: &CampaignArgs) -> Result<(Job, Meta), CampaignError> {
    let (mut sc, text) = read_scenario(&args.scenario)?;
    let mut spec: CampaignSpec =
        dispersions::parse(&text, &args.scenario, &sc).map_err(|e| bad_input(e.0))?;
    if let Some(n) = args.samples {
        check_samples("--samples", n).map_err(|e| bad_input(e.0))?;
        spec.samples = n;
    }
    let info =
        ModelInfo::of(&sc).ok_or_else(|| bad_input("campaign: no campaign for this model"))?;
    let quantities = spec
        .metrics
        .iter()
        .map(|m| info.quantity(m))
        .collect::<Result<Vec<_>, _>>()
        .map_err(|e| bad_input(format!("campaign.metrics: {e}")))?;
    if sc.output.times.is_none() {
        let n = spec.output_points.unwrap_or(DEFAULT_OUTPUT_POINTS);
        let d = sc.duration;
        let times = (0..n)
            .map(|i| {
                if i + 1 == n {
                    d
                } else {
                    d * i as f64 / (n - 1) as f64
                }
            })
            .collect();
        sc.output.times = Some(times);
    }
    let times = sc.output.times.clone().unwrap_or_default();
    if times.len() > dispersions::MAX_OUTPUT_POINTS {
        return Err(bad_input(format!(
            "output.times: {} entries, more than a campaign's limit of {}",
            times.len(),
            dispersions::MAX_OUTPUT_POINTS
        )));
    }
    sc.validate().map_err(|e| bad_input(e.to_string()))?;
    let section = sc.model.name();
    let header = samples_header(&spec.input_columns(section), info.state_names);
    let meta = Meta {
        format: 1,
        model: section.to_string(),
        scenario: args.scenario.clone(),
        scenario_text: text,
        samples: spec.samples,
        seed: spec.seed,
        shard: Shard::ALL,
        times,
        metrics: spec.metrics.clone(),
        angle_label: info.angle_label.to_string(),
        samples_header: header,
        max_draws: spec.max_draws,
    };
    let lanes = match args.lanes.unwrap_or(DEFAULT_LANES) {
        l @ (1 | 4 | 8) => l,
        l => return Err(bad_input(format!("--lanes: {l} is not 1, 4 or 8"))),
    };
    let mut job = Job {
        base: sc,
        spec,
        info,
        quantities,
        lanes,
    };
    if !lockstep::supported(&job) {
        job.lanes = 1;
    }
    Ok((job, meta))
}

/// How the samples of a directory were computed (for the summary).
#[derive(Debug, Clone, PartialEq)]
pub struct RunInfo {
    /// Wall time of the computation, s (`None`: unknown).
    pub wall_time: Option<f64>,
    /// Samples computed by it.
    pub computed: usize,
    /// Threads (`None`: several runs).
    pub threads: Option<usize>,
    /// Samples that were already done (resumed).
    pub resumed: usize,
    /// The directories merged (for `cayley merge`).
    pub merged_from: Vec<String>,
    /// Lanes (`None`: several runs).
    pub lanes: Option<usize>,
}

/// The progress bar: on stderr when `show`, hidden otherwise.
fn progress_bar(len: usize, show: bool) -> indicatif::ProgressBar {
    use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
    if !show {
        return ProgressBar::hidden();
    }
    let pb = ProgressBar::with_draw_target(Some(len as u64), ProgressDrawTarget::stderr());
    if let Ok(style) = ProgressStyle::with_template(
        "{bar:40} {pos}/{len} samples  {per_sec}  elapsed {elapsed}  ETA {eta}",
    ) {
        pb.set_style(style);
    }
    pb
}

/// Computes `todo` into the store on a pool of `threads` threads (0: all cores); returns the
/// number computed and the threads used. Stops early after `stop_after` samples or at the first
/// write error.
fn compute(
    job: &Job,
    store: &Store,
    todo: &[usize],
    threads: usize,
    stop_after: Option<usize>,
    progress: bool,
) -> Result<(usize, usize), CampaignError> {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map_err(|e| failure(format!("cannot start the threads: {e}")))?;
    let pb = progress_bar(todo.len(), progress);
    let stop = AtomicBool::new(false);
    let done = AtomicUsize::new(0);
    let kept = AtomicUsize::new(0);
    let write_error = Mutex::new(None);
    pool.install(|| {
        todo.par_chunks(job.lanes).for_each(|chunk| {
            if stop.load(Ordering::SeqCst) {
                return;
            }
            let mut results = sample::run_batch(job, chunk);
            if let Some(k) = stop_after {
                // Exactly `stop_after` samples are kept (a batch of lanes may hold more).
                let before = kept.fetch_add(results.len(), Ordering::SeqCst);
                results.truncate(k.saturating_sub(before));
            }
            if let Err(e) = store.append(&results) {
                if let Ok(mut w) = write_error.lock() {
                    w.get_or_insert(e);
                }
                stop.store(true, Ordering::SeqCst);
                return;
            }
            let n = done.fetch_add(results.len(), Ordering::SeqCst) + results.len();
            pb.inc(results.len() as u64);
            if stop_after.is_some_and(|k| n >= k) {
                stop.store(true, Ordering::SeqCst);
            }
        })
    });
    pb.finish_and_clear();
    if let Some(e) = write_error.into_inner().ok().flatten() {
        return Err(failure(format!("--out {}: {e}", store.dir().display())));
    }
    Ok((done.load(Ordering::SeqCst), pool.current_num_threads()))
}

/// `cayley campaign`: runs (or resumes) a campaign or one shard of it and finalizes it; returns
/// the human summary.
pub fn run(args: &CampaignArgs) -> Result<String, CampaignError> {
    let (job, mut meta) = load(args)?;
    if let Some(s) = &args.shard {
        meta.shard = Shard::parse(s).map_err(bad_input)?;
    }
    if args.threads == Some(0) {
        return Err(bad_input("--threads: must be at least 1"));
    }
    let shard = meta.shard;
    let store =
        Store::open(&args.out, meta, job.info.state_names.len(), args.resume).map_err(bad_input)?;
    let todo: Vec<usize> = shard
        .indices(store.meta.samples)
        .into_iter()
        .filter(|i| !store.done.contains(i))
        .collect();
    let start = Instant::now();
    let (computed, threads) = compute(
        &job,
        &store,
        &todo,
        args.threads.unwrap_or(0),
        args.stop_after,
        args.progress,
    )?;
    let wall = start.elapsed().as_secs_f64();
    if computed < todo.len() {
        return Err(failure(format!(
            "stopped after {computed} of {} samples (--stop-after); `--resume` completes the \
             campaign",
            todo.len()
        )));
    }
    let info = RunInfo {
        wall_time: Some(wall),
        computed,
        threads: Some(threads),
        resumed: store.done.len(),
        merged_from: Vec::new(),
        lanes: Some(job.lanes),
    };
    let summary = finalize(store.dir(), &store.meta, &info).map_err(failure)?;
    Ok(human_summary(&summary, store.dir()))
}

/// Writes `bytes` to `dir/name` through a temporary file.
fn write_file(dir: &Path, name: &str, bytes: &[u8]) -> Result<(), String> {
    let tmp = dir.join(format!(".{name}.tmp"));
    std::fs::write(&tmp, bytes)
        .and_then(|()| std::fs::rename(&tmp, dir.join(name)))
        .map_err(|e| format!("--out {}: {name}: {e}", dir.display()))
}

/// One parsed samples.csv line: index, status, draws, largest angle, reason.
struct Row {
    index: usize,
    status: String,
    draws: usize,
    max_angle: f64,
    reason: String,
}

/// Parses the samples.csv lines by the header's columns (the reason, last, may hold commas).
fn rows(header: &str, lines: &BTreeMap<usize, String>) -> Vec<Row> {
    let cols: Vec<&str> = header.split(',').collect();
    let at = |name: &str| cols.iter().position(|c| *c == name).unwrap_or(0);
    let (status, draws, angle) = (at("status"), at("draws"), at("max_angle_deg"));
    lines
        .iter()
        .map(|(&index, line)| {
            let f: Vec<&str> = line
                .trim_end_matches('\n')
                .splitn(cols.len(), ',')
                .collect();
            let get = |i: usize| f.get(i).copied().unwrap_or("");
            let reason = get(cols.len() - 1);
            let reason = reason
                .strip_prefix('"')
                .and_then(|r| r.strip_suffix('"'))
                .unwrap_or(reason)
                .replace("\"\"", "\"");
            Row {
                index,
                status: get(status).to_string(),
                draws: get(draws).parse().unwrap_or(0),
                max_angle: get(angle).parse().unwrap_or(f64::NAN),
                reason,
            }
        })
        .collect()
}

/// The per-sample series of the `ok` samples.
fn ok_series(rows: &[Row], series: &BTreeMap<usize, String>, len: usize) -> Vec<Vec<f64>> {
    rows.iter()
        .filter(|r| r.status == "ok")
        .filter_map(|r| {
            let v: Vec<f64> = series
                .get(&r.index)?
                .trim_end()
                .split(',')
                .skip(1)
                .map(|x| x.parse().unwrap_or(f64::NAN))
                .collect();
            (v.len() == len).then_some(v)
        })
        .collect()
}

/// Finalizes a directory whose shard is complete: sorts the streamed files and writes
/// envelope.csv, summary.json and the figures; returns the summary.
pub fn finalize(dir: &Path, meta: &Meta, run: &RunInfo) -> Result<Value, String> {
    let io = |e: std::io::Error| format!("--out {}: {e}", dir.display());
    let series_h = series_header(&meta.metrics, meta.times.len());
    let samples = read_lines(&dir.join(store::SAMPLES), &meta.samples_header).map_err(io)?;
    let series = read_lines(&dir.join(store::SERIES), &series_h).map_err(io)?;
    let expected = meta.shard.indices(meta.samples);
    if let Some(i) = expected
        .iter()
        .find(|i| !samples.contains_key(i) || !series.contains_key(i))
    {
        return Err(format!("{}: sample {i} is missing", dir.display()));
    }
    write_sorted(&dir.join(store::SERIES), &series_h, &series).map_err(io)?;
    write_sorted(&dir.join(store::SAMPLES), &meta.samples_header, &samples).map_err(io)?;
    let rows = rows(&meta.samples_header, &samples);
    let (m, g) = (meta.metrics.len(), meta.times.len());
    let ok = ok_series(&rows, &series, m * g);
    let env = envelope(&ok, m, g);
    write_file(
        dir,
        "envelope.csv",
        envelope_csv(&meta.times, &meta.metrics, &env).as_bytes(),
    )?;
    let mut files = vec!["samples.csv", "series.csv", "envelope.csv", "summary.json"];
    let angles: Vec<f64> = rows
        .iter()
        .filter(|r| r.status == "ok")
        .map(|r| r.max_angle)
        .collect();
    if let Some(a) = meta.metrics.iter().position(|x| x == "angle") {
        let st: Vec<[f64; 7]> = env.iter().map(|row| row[a]).collect();
        let svg = figures::envelope_svg(&meta.times, &st, &meta.angle_label, ok.len())
            .map_err(|e| e.to_string())?;
        write_file(dir, "angle_envelope.svg", svg.as_bytes())?;
        files.push("angle_envelope.svg");
    }
    let svg = figures::histogram_svg(&angles, &meta.angle_label).map_err(|e| e.to_string())?;
    write_file(dir, "max_angle_histogram.svg", svg.as_bytes())?;
    files.push("max_angle_histogram.svg");
    let summary = summary(meta, run, &rows, angles, &files);
    let text = serde_json::to_string_pretty(&summary).map_err(|e| e.to_string())? + "\n";
    write_file(dir, "summary.json", text.as_bytes())?;
    Ok(summary)
}

/// summary.json.
fn summary(
    meta: &Meta,
    run: &RunInfo,
    rows: &[Row],
    mut angles: Vec<f64>,
    files: &[&str],
) -> Value {
    let count = |s: &str| rows.iter().filter(|r| r.status == s).count();
    let listed = |s: &str| {
        rows.iter()
            .filter(|r| r.status == s)
            .take(20)
            .map(|r| json!({ "index": r.index, "reason": r.reason }))
            .collect::<Vec<_>>()
    };
    let st = stats(&mut angles);
    let angle: serde_json::Map<String, Value> = LEVEL_NAMES
        .iter()
        .zip(st)
        .map(|(n, v)| (n.to_string(), crate::invariants::finite_or_null(v)))
        .collect();
    let rate = run
        .wall_time
        .filter(|w| *w > 0.0)
        .map(|w| run.computed as f64 / w);
    json!({
        "model": meta.model,
        "scenario": meta.scenario,
        "samples": meta.samples,
        "seed": meta.seed,
        "shard": format!("{}/{}", meta.shard.k, meta.shard.n),
        "samples_in_shard": rows.len(),
        "ok": count("ok"),
        "failed": count("failed"),
        "rejected": count("rejected"),
        "redrawn": rows.iter().filter(|r| r.draws > 1 && r.status != "rejected").count(),
        "invalid_inputs": format!(
            "a draw whose inputs fail validation is drawn again from the sample's own stream, \
             up to {} draws (campaign.max_draws); a sample still invalid is recorded as rejected",
            meta.max_draws
        ),
        "failures": listed("failed"),
        "rejections": listed("rejected"),
        "max_angle_deg": angle,
        "angle": meta.angle_label,
        "output_times": meta.times.len(),
        "metrics": meta.metrics,
        "wall_time_s": run.wall_time,
        "computed_this_run": run.computed,
        "resumed_samples": run.resumed,
        "samples_per_second": rate,
        "threads": run.threads,
        "lanes": run.lanes,
        "merged_from": run.merged_from,
        "files": files,
    })
}

/// The text printed after a campaign.
fn human_summary(s: &Value, dir: &Path) -> String {
    let f = |k: &str| s[k].as_f64().map_or("-".to_string(), |x| format!("{x:.3}"));
    let a = &s["max_angle_deg"];
    let g = |k: &str| a[k].as_f64().map_or("-".to_string(), |x| format!("{x:.3}"));
    format!(
        "campaign: {} samples of {} (shard {}): {} ok, {} failed, {} rejected, {} redrawn\n  \
         {} computed in {} s ({} samples/s, {} threads, {} lanes)\n  largest {}: median {}, \
         99.85 % {}, max {}\n  wrote {}\n",
        s["samples_in_shard"],
        s["model"].as_str().unwrap_or(""),
        s["shard"].as_str().unwrap_or(""),
        s["ok"],
        s["failed"],
        s["rejected"],
        s["redrawn"],
        s["computed_this_run"],
        f("wall_time_s"),
        f("samples_per_second"),
        s["threads"]
            .as_u64()
            .map_or("-".to_string(), |t| t.to_string()),
        s["lanes"]
            .as_u64()
            .map_or("-".to_string(), |t| t.to_string()),
        s["angle"].as_str().unwrap_or("angle"),
        g("p50"),
        g("p99.85"),
        g("max"),
        dir.display()
    )
}

/// `cayley merge DIR… --out OUT`: joins the directories of one campaign's shards into a complete
/// campaign in OUT (identical to a single run's samples, series and envelope); returns the human
/// summary.
pub fn merge(dirs: &[PathBuf], out: &Path) -> Result<String, CampaignError> {
    let first = dirs
        .first()
        .ok_or_else(|| bad_input("merge: give the shard directories"))?;
    let load = |d: &PathBuf| {
        Meta::load(d)
            .map_err(|e| bad_input(format!("{}: not a campaign directory ({e})", d.display())))
    };
    let mut meta = load(first)?;
    let (mut samples, mut series) = (BTreeMap::new(), BTreeMap::new());
    let mut wall = Some(0.0);
    for d in dirs {
        if out
            .canonicalize()
            .ok()
            .is_some_and(|o| d.canonicalize().ok() == Some(o))
        {
            return Err(bad_input(format!(
                "--out {}: is one of the merged directories",
                out.display()
            )));
        }
        let m = load(d)?;
        if let Some(what) = m.differs(&meta, true) {
            return Err(bad_input(format!(
                "{}: another campaign than {} (its {what} differ)",
                d.display(),
                first.display()
            )));
        }
        let sh = series_header(&m.metrics, m.times.len());
        let io = |e: std::io::Error| bad_input(format!("{}: {e}", d.display()));
        let a = read_lines(&d.join(store::SAMPLES), &m.samples_header).map_err(io)?;
        let b = read_lines(&d.join(store::SERIES), &sh).map_err(io)?;
        for (i, line) in a.into_iter().filter(|(i, _)| b.contains_key(i)) {
            if samples.get(&i).is_some_and(|l| *l != line) {
                return Err(bad_input(format!(
                    "{}: sample {i} differs from another directory's",
                    d.display()
                )));
            }
            samples.insert(i, line);
            series.insert(i, b[&i].clone());
        }
        let shard_wall = std::fs::read_to_string(d.join("summary.json"))
            .ok()
            .and_then(|t| serde_json::from_str::<Value>(&t).ok())
            .and_then(|v| v["wall_time_s"].as_f64());
        wall = wall.zip(shard_wall).map(|(a, b)| a + b);
    }
    let missing: Vec<usize> = (0..meta.samples)
        .filter(|i| !samples.contains_key(i))
        .collect();
    if !missing.is_empty() {
        let some: Vec<String> = missing.iter().take(5).map(|i| i.to_string()).collect();
        return Err(failure(format!(
            "merge: {} of {} samples are missing (e.g. {}); give every shard's directory, each \
             complete",
            missing.len(),
            meta.samples,
            some.join(", ")
        )));
    }
    meta.shard = Shard::ALL;
    let io = |e: std::io::Error| bad_input(format!("--out {}: {e}", out.display()));
    std::fs::create_dir_all(out).map_err(io)?;
    for f in store::FILES {
        let _ = std::fs::remove_file(out.join(f));
    }
    let text = serde_json::to_string_pretty(&meta).map_err(|e| failure(e.to_string()))? + "\n";
    write_file(out, store::META, text.as_bytes()).map_err(failure)?;
    let sh = series_header(&meta.metrics, meta.times.len());
    write_sorted(&out.join(store::SERIES), &sh, &series).map_err(|e| failure(e.to_string()))?;
    write_sorted(&out.join(store::SAMPLES), &meta.samples_header, &samples)
        .map_err(|e| failure(e.to_string()))?;
    let info = RunInfo {
        wall_time: wall,
        computed: samples.len(),
        threads: None,
        resumed: 0,
        merged_from: dirs.iter().map(|d| d.display().to_string()).collect(),
        lanes: None,
    };
    let summary = finalize(out, &meta, &info).map_err(failure)?;
    Ok(human_summary(&summary, out))
}

/// Whether the CLI shows a progress bar: when stderr is a terminal.
pub fn progress_wanted() -> bool {
    std::io::stderr().is_terminal()
}
