//! A campaign's directory on disk, written as samples finish so that nothing done is lost:
//!
//! - `campaign.json`: what the campaign is (scenario text, samples, seed, shard, output times,
//!   columns), written first; `--resume` and `cayley merge` accept only the same campaign.
//! - `series.csv`: per sample its index and the followed metrics at every output time (metric by
//!   metric; only the index for a sample that did not run to the end).
//! - `samples.csv`: per sample its index, status, inputs and metrics ([`samples_header`]).
//!
//! Each finished sample appends one line to `series.csv`, then one to `samples.csv`, each
//! written whole and unbuffered, in the order samples finish. A sample is done when both files
//! have its complete line; on `--resume` the files are cut back to the done samples (a line that
//! a kill cut short is dropped) and only the others are computed. When every sample of the shard
//! is done both files are rewritten in index order, so their bytes depend on the campaign alone,
//! not on threads, interruptions or shards.

use std::collections::{BTreeMap, BTreeSet};
use std::fs::{File, OpenOptions};
use std::io::{self, Write};
use std::path::{Path, PathBuf};
use std::sync::Mutex;

use serde::{Deserialize, Serialize};

use super::sample::{Outcome, SampleResult};

/// The campaign's identity file.
pub const META: &str = "campaign.json";
/// Per-sample inputs and metrics.
pub const SAMPLES: &str = "samples.csv";
/// Per-sample time series.
pub const SERIES: &str = "series.csv";
/// Every file a campaign writes (removed when a new campaign starts in the directory).
pub const FILES: [&str; 7] = [
    META,
    SAMPLES,
    SERIES,
    "envelope.csv",
    "summary.json",
    "angle_envelope.svg",
    "max_angle_histogram.svg",
];

/// Which part of the samples a run computes: the indices i with i mod `n` = `k`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Shard {
    /// This shard, 0-based.
    pub k: usize,
    /// The number of shards.
    pub n: usize,
}

impl Shard {
    /// The whole campaign.
    pub const ALL: Shard = Shard { k: 0, n: 1 };

    /// Parses `K/N` (0 ≤ K < N).
    pub fn parse(s: &str) -> Result<Shard, String> {
        let (k, n) = s
            .split_once('/')
            .and_then(|(k, n)| Some((k.trim().parse().ok()?, n.trim().parse().ok()?)))
            .ok_or_else(|| format!("--shard: `{s}` is not K/N"))?;
        if n == 0 || k >= n {
            return Err(format!(
                "--shard: {k}/{n}: need 0 ≤ K < N (shards are numbered from 0)"
            ));
        }
        Ok(Shard { k, n })
    }

    /// The shard's sample indices among `samples`.
    pub fn indices(&self, samples: usize) -> Vec<usize> {
        (self.k..samples).step_by(self.n).collect()
    }
}

/// What a campaign is; two runs with equal metas compute the same samples.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Meta {
    /// Format version.
    pub format: u32,
    /// The model.
    pub model: String,
    /// The scenario file (only a label).
    pub scenario: String,
    /// The scenario's text.
    pub scenario_text: String,
    /// Samples of the whole campaign.
    pub samples: usize,
    /// Seed.
    pub seed: u64,
    /// The part this directory holds.
    pub shard: Shard,
    /// Output times, s.
    pub times: Vec<f64>,
    /// Followed metrics.
    pub metrics: Vec<String>,
    /// What `angle` is.
    pub angle_label: String,
    /// samples.csv's header.
    pub samples_header: String,
    /// Draws before a sample is rejected.
    pub max_draws: usize,
}

impl Meta {
    /// The first field in which two metas of one campaign differ, ignoring the scenario path and
    /// (with `any_shard`) the shard.
    pub fn differs(&self, other: &Meta, any_shard: bool) -> Option<&'static str> {
        let checks: [(&str, bool); 10] = [
            ("max_draws", self.max_draws == other.max_draws),
            ("format", self.format == other.format),
            ("model", self.model == other.model),
            ("scenario text", self.scenario_text == other.scenario_text),
            ("samples", self.samples == other.samples),
            ("seed", self.seed == other.seed),
            ("shard", any_shard || self.shard == other.shard),
            ("output times", self.times == other.times),
            ("metrics", self.metrics == other.metrics),
            ("columns", self.samples_header == other.samples_header),
        ];
        checks.iter().find(|c| !c.1).map(|c| c.0)
    }

    /// Reads `DIR/campaign.json`.
    pub fn load(dir: &Path) -> io::Result<Meta> {
        let text = std::fs::read_to_string(dir.join(META))?;
        serde_json::from_str(&text).map_err(io::Error::other)
    }
}

/// samples.csv's header.
pub fn samples_header(inputs: &[String], state_names: &[&str]) -> String {
    let mut cols: Vec<String> = ["index", "status", "draws"].map(String::from).to_vec();
    cols.extend(inputs.iter().cloned());
    cols.push("max_angle_deg".into());
    cols.push("max_angle_time_s".into());
    cols.extend(state_names.iter().map(|n| format!("final_{n}")));
    for c in [
        "energy_change_J",
        "accepted_steps",
        "failed_steps",
        "evaluations",
        "reason",
    ] {
        cols.push(c.into());
    }
    cols.join(",")
}

/// series.csv's header.
pub fn series_header(metrics: &[String], times: usize) -> String {
    let mut s = String::from("index");
    for m in metrics {
        for k in 0..times {
            s.push_str(&format!(",{m}[{k}]"));
        }
    }
    s
}

/// A CSV field for a reason: quoted, quotes doubled.
fn quote(s: &str) -> String {
    format!("\"{}\"", s.replace('"', "\"\""))
}

/// The samples.csv line of a result (with its newline).
pub fn sample_line(r: &SampleResult, state_len: usize) -> String {
    let mut f: Vec<String> = vec![r.index.to_string()];
    let (status, reason) = match &r.outcome {
        Outcome::Ok(_) => ("ok", String::new()),
        Outcome::Failed(why) => ("failed", quote(why)),
        Outcome::Rejected(why) => ("rejected", quote(why)),
    };
    f.push(status.into());
    f.push(r.draws.to_string());
    f.extend(r.inputs.iter().map(|x| format!("{x:?}")));
    match &r.outcome {
        Outcome::Ok(m) => {
            f.push(format!("{:?}", m.max_angle_deg));
            f.push(format!("{:?}", m.max_angle_time));
            f.extend(m.final_state.iter().map(|x| format!("{x:?}")));
            f.push(format!("{:?}", m.energy_change));
            f.push(m.accepted_steps.to_string());
            f.push(m.failed_steps.to_string());
            f.push(m.evaluations.to_string());
        }
        _ => f.extend(std::iter::repeat_n(String::new(), state_len + 6)),
    }
    f.push(reason);
    let mut line = f.join(",");
    line.push('\n');
    line
}

/// The series.csv line of a result (with its newline).
pub fn series_line(r: &SampleResult) -> String {
    let mut s = r.index.to_string();
    for x in &r.series {
        s.push_str(&format!(",{x:?}"));
    }
    s.push('\n');
    s
}

/// The complete lines of a streamed file after its header, by index (the first of duplicates);
/// an error if the header is not `header`.
pub fn read_lines(path: &Path, header: &str) -> io::Result<BTreeMap<usize, String>> {
    let text = match std::fs::read_to_string(path) {
        Ok(t) => t,
        Err(e) if e.kind() == io::ErrorKind::NotFound => return Ok(BTreeMap::new()),
        Err(e) => return Err(e),
    };
    let mut lines = text.split_inclusive('\n');
    if lines.next().map(|h| h.trim_end_matches('\n')) != Some(header) {
        return Err(io::Error::other(format!(
            "{}: not this campaign's header",
            path.display()
        )));
    }
    let mut out = BTreeMap::new();
    for line in lines.filter(|l| l.ends_with('\n')) {
        if let Some(index) = line.split(',').next().and_then(|i| i.trim().parse().ok()) {
            out.entry(index).or_insert_with(|| line.to_string());
        }
    }
    Ok(out)
}

/// Writes `header` and the lines in index order to `path` (through a temporary file renamed over
/// it).
pub fn write_sorted(path: &Path, header: &str, lines: &BTreeMap<usize, String>) -> io::Result<()> {
    let tmp = path.with_extension("csv.tmp");
    {
        let mut f = io::BufWriter::new(File::create(&tmp)?);
        writeln!(f, "{header}")?;
        for l in lines.values() {
            f.write_all(l.as_bytes())?;
        }
        f.into_inner()?.sync_all()?;
    }
    std::fs::rename(tmp, path)
}

/// The two streamed files of a running campaign.
pub struct Writers {
    samples: File,
    series: File,
}

/// A campaign directory open for appending.
pub struct Store {
    dir: PathBuf,
    /// The campaign.
    pub meta: Meta,
    writers: Mutex<Writers>,
    state_len: usize,
    /// The indices already done when it was opened.
    pub done: BTreeSet<usize>,
}

impl Store {
    /// Opens `dir` for the campaign `meta`: a new campaign (removing an earlier campaign's
    /// files) or, with `resume`, the same campaign continued. Errors are one line.
    pub fn open(dir: &Path, meta: Meta, state_len: usize, resume: bool) -> Result<Store, String> {
        let shown = dir.display();
        let io = |e: io::Error| format!("--out {shown}: {e}");
        std::fs::create_dir_all(dir).map_err(io)?;
        let series_h = series_header(&meta.metrics, meta.times.len());
        let mut done = BTreeSet::new();
        if resume {
            let old = Meta::load(dir)
                .map_err(|e| format!("--resume: {shown} holds no campaign to resume ({e})"))?;
            if let Some(what) = old.differs(&meta, false) {
                return Err(format!(
                    "--resume: {shown} holds another campaign (its {what} differ)"
                ));
            }
            let mut samples = read_lines(&dir.join(SAMPLES), &meta.samples_header).map_err(io)?;
            let mut series = read_lines(&dir.join(SERIES), &series_h).map_err(io)?;
            samples.retain(|i, _| series.contains_key(i));
            series.retain(|i, _| samples.contains_key(i));
            write_sorted(&dir.join(SERIES), &series_h, &series).map_err(io)?;
            write_sorted(&dir.join(SAMPLES), &meta.samples_header, &samples).map_err(io)?;
            done = samples.into_keys().collect();
        } else {
            for f in FILES {
                let p = dir.join(f);
                if p.exists() {
                    std::fs::remove_file(p).map_err(io)?;
                }
            }
            let text = serde_json::to_string_pretty(&meta).map_err(|e| io(io::Error::other(e)))?;
            std::fs::write(dir.join(META), text + "\n").map_err(io)?;
            std::fs::write(dir.join(SERIES), format!("{series_h}\n")).map_err(io)?;
            std::fs::write(dir.join(SAMPLES), format!("{}\n", meta.samples_header)).map_err(io)?;
        }
        let append = |name| OpenOptions::new().append(true).open(dir.join(name));
        let writers = Writers {
            samples: append(SAMPLES).map_err(io)?,
            series: append(SERIES).map_err(io)?,
        };
        Ok(Store {
            dir: dir.to_path_buf(),
            meta,
            writers: Mutex::new(writers),
            state_len,
            done,
        })
    }

    /// The directory.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// Appends finished samples (series first, then samples: see the module docs).
    pub fn append(&self, results: &[SampleResult]) -> io::Result<()> {
        let series: String = results.iter().map(series_line).collect();
        let samples: String = results
            .iter()
            .map(|r| sample_line(r, self.state_len))
            .collect();
        let mut w = self
            .writers
            .lock()
            .map_err(|_| io::Error::other("a writer thread panicked"))?;
        w.series.write_all(series.as_bytes())?;
        w.series.flush()?;
        w.samples.write_all(samples.as_bytes())?;
        w.samples.flush()
    }
}
