//! The `[campaign]` and `[dispersions]` sections of a scenario: parsed, validated against the
//! model's section, and sampled.
//!
//! ```toml
//! [campaign]
//! samples = 200                 # default 100
//! seed = 1                      # default 0
//! metrics = ["angle", "energy_change"]   # quantities followed in time (the default)
//! output_points = 201           # evenly spaced output times (default 201; or give output.times)
//! max_draws = 100               # draws of an invalid sample's inputs before it is rejected
//!
//! [dispersions]                 # keys of the model's section ([spacecraft] or [wheels])
//! rate_lvlh = { sigma = 1e-4 }                    # normal, every component, absolute
//! inertia = { sigma = 0.02, relative = true }     # normal, σ = 2 % of each nominal component
//! "rate_lvlh[2]" = { half_width = 1e-3 }          # uniform on [x − h, x + h], one component
//! orbit_radius = { sigma = [1.0] }                # per-component σ as an array
//! body_rate = { covariance = [[1e-4, 0, 0], [0, 1e-4, 0], [0, 0, 4e-4]] }   # full covariance
//! attitude_mrp = { rotation_sigma = 2.0 }         # deg, see below
//! ```
//!
//! - A key perturbs every component of its value, `"key[i]"` / `"key[i][j]"` one component; no
//!   component may be perturbed twice. A square matrix (an inertia) stays symmetric: component
//!   (i, j) is drawn once, for i ≤ j, and mirrored to (j, i).
//! - `relative = true` scales σ or h by the magnitude of the nominal component.
//! - `rotation_sigma` (deg), for an attitude key (`attitude_mrp`, `attitude_crp`): the attitude is
//!   the nominal one followed by a rotation with rotation vector φ ~ N(0, σ²I₃) in body axes,
//!   C = C(δ) C₀ with δ the MRPs (CRPs) of φ, composed exactly (MRPs then switched to their
//!   shadow set when |s| > 1). The rotation angle |φ| has RMS σ√3.
//!
//! Each sample's draws come from its own generator ([`sample_rng`]): ChaCha8 seeded with the
//! campaign's seed, on the stream numbered by the sample's index, so a sample's inputs depend on
//! (seed, index) alone. The dispersions are drawn in key order. A draw whose inputs fail the
//! model's validation (an inertia that is not positive definite or violates the triangle
//! inequality, |s| > 1, …) is drawn again from the same stream, up to `max_draws` times (default
//! [`MAX_DRAWS`]); a sample still invalid then is recorded as rejected.

use std::collections::BTreeMap;

use rand::Rng;
use rand_chacha::rand_core::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use serde::Deserialize;
use serde_json::Value;
use toml::Spanned;

use crate::error::num;
use crate::kinematics::{crp_dcm, mrp_dcm};
use crate::scenario::{key_at, line_column, ModelKind, Scenario};
use nalgebra::{Matrix3, Vector3};

/// Samples of a campaign without `samples`.
pub const DEFAULT_SAMPLES: usize = 100;
/// Most samples of a campaign.
pub const MAX_SAMPLES: usize = 10_000_000;
/// Output times of a campaign without `output_points` or `output.times`.
pub const DEFAULT_OUTPUT_POINTS: usize = 201;
/// Most output times of a campaign (each sample keeps its metrics at every one).
pub const MAX_OUTPUT_POINTS: usize = 100_000;
/// Draws of a sample's inputs before it is recorded as rejected, by default.
pub const MAX_DRAWS: usize = 100;
/// The metrics followed in time without `metrics`.
pub const DEFAULT_METRICS: [&str; 2] = ["angle", "energy_change"];

/// A one-line error in the campaign sections (`path:line:column: key: message` where known).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{0}")]
pub struct SpecError(pub String);

/// The `[campaign]` section as written.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct CampaignSection {
    samples: Option<usize>,
    seed: Option<u64>,
    metrics: Option<Vec<String>>,
    output_points: Option<usize>,
    max_draws: Option<usize>,
}

/// A number or an array of numbers.
#[derive(Debug, Deserialize)]
#[serde(untagged)]
enum OneOrMany {
    One(f64),
    Many(Vec<f64>),
}

/// One `[dispersions]` entry as written.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct SpecFile {
    sigma: Option<OneOrMany>,
    half_width: Option<OneOrMany>,
    relative: Option<bool>,
    covariance: Option<Vec<Vec<f64>>>,
    rotation_sigma: Option<f64>,
}

/// The campaign sections of a scenario file (other keys are the scenario's).
#[derive(Debug, Deserialize)]
struct CampaignFile {
    campaign: Option<CampaignSection>,
    dispersions: Option<BTreeMap<String, Spanned<SpecFile>>>,
}

/// Attitude parameters a rotation dispersion composes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Chart {
    /// Modified Rodrigues parameters.
    Mrp,
    /// Classical Rodrigues parameters.
    Crp,
}

/// How a dispersion draws its components.
#[derive(Debug, Clone, PartialEq)]
pub enum Distribution {
    /// x = x₀ + σ z, z ~ N(0, 1), one σ per component (times |x₀| when relative).
    Normal {
        /// σ per component.
        sigma: Vec<f64>,
        /// σ is relative to |x₀|.
        relative: bool,
    },
    /// x = x₀ + h u, u ~ U(−1, 1), one h per component (times |x₀| when relative).
    Uniform {
        /// h per component.
        half_width: Vec<f64>,
        /// h is relative to |x₀|.
        relative: bool,
    },
    /// x = x₀ + L z, z ~ N(0, I), L Lᵀ = Σ (lower triangular, rows).
    Covariance {
        /// The Cholesky factor of Σ.
        chol: Vec<Vec<f64>>,
    },
    /// An attitude rotated by φ ~ N(0, σ²I₃) (see the module docs).
    Rotation {
        /// σ, rad.
        sigma: f64,
        /// The attitude parameters of the key.
        chart: Chart,
    },
}

/// One dispersed key (or component) of the model's section.
#[derive(Debug, Clone, PartialEq)]
pub struct Dispersion {
    /// The key as written in `[dispersions]`.
    pub key: String,
    /// The field of the model's section.
    pub field: String,
    /// The components drawn: index paths into the field's value (empty: a scalar).
    pub targets: Vec<Vec<usize>>,
    /// The distribution.
    pub dist: Distribution,
}

/// A validated campaign: how many samples, the seed, what is followed, what is dispersed.
#[derive(Debug, Clone, PartialEq)]
pub struct CampaignSpec {
    /// Number of samples.
    pub samples: usize,
    /// The seed of every sample's generator.
    pub seed: u64,
    /// The quantities followed at every output time (see [`crate::campaign::sample::Quantity`]).
    pub metrics: Vec<String>,
    /// `output_points` if given.
    pub output_points: Option<usize>,
    /// Draws of a sample's inputs before it is rejected.
    pub max_draws: usize,
    /// The dispersions, in key order.
    pub dispersions: Vec<Dispersion>,
}

impl CampaignSpec {
    /// The samples.csv column of every drawn component, in draw order (`spacecraft.mass`,
    /// `spacecraft.rate_lvlh[0]`, …).
    pub fn input_columns(&self, section: &str) -> Vec<String> {
        let mut cols = Vec::new();
        for d in &self.dispersions {
            for t in &d.targets {
                let idx: String = t.iter().map(|i| format!("[{i}]")).collect();
                cols.push(format!("{section}.{}{idx}", d.field));
            }
        }
        cols
    }
}

/// The generator of sample `index`: ChaCha8 seeded with `seed`, on stream `index`.
pub fn sample_rng(seed: u64, index: usize) -> ChaCha8Rng {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(index as u64);
    rng
}

/// The name of the model section that dispersions perturb, and its current value as JSON.
pub fn section_of(sc: &Scenario) -> Result<(&'static str, Value), SpecError> {
    let v = match sc.model {
        ModelKind::Spacecraft => serde_json::to_value(&sc.spacecraft),
        ModelKind::Wheels => serde_json::to_value(&sc.wheels),
        ModelKind::Translation => {
            return Err(SpecError(
                "campaign: campaigns run the spacecraft and wheels models, not the translation"
                    .into(),
            ))
        }
    };
    v.map(|v| (sc.model.name(), v))
        .map_err(|e| SpecError(format!("campaign: {e}")))
}

/// Sets the model section of `sc` from JSON.
pub fn set_section(sc: &mut Scenario, v: Value) -> Result<(), String> {
    match sc.model {
        ModelKind::Spacecraft => {
            sc.spacecraft = serde_json::from_value(v).map_err(|e| e.to_string())?
        }
        ModelKind::Wheels => sc.wheels = serde_json::from_value(v).map_err(|e| e.to_string())?,
        ModelKind::Translation => return Err("no dispersions for the translation".into()),
    }
    Ok(())
}

/// A serde error of the file as `path:line:column: key: message`.
fn parse_error(text: &str, path: &str, e: &toml::de::Error) -> SpecError {
    let start = e.span().map_or(0, |s| s.start);
    let (line, column) = line_column(text, start);
    let message = e.message().trim().replace('\n', " ");
    match key_at(text, start) {
        Some(key) => SpecError(format!("{path}:{line}:{column}: {key}: {message}")),
        None => SpecError(format!("{path}:{line}:{column}: {message}")),
    }
}

/// Parses and validates the campaign sections of scenario `text` (already loaded as `sc`);
/// `path` labels errors.
pub fn parse(text: &str, path: &str, sc: &Scenario) -> Result<CampaignSpec, SpecError> {
    let file: CampaignFile = toml::from_str(text).map_err(|e| parse_error(text, path, &e))?;
    let (section, nominal) = section_of(sc)?;
    let c = file.campaign.unwrap_or(CampaignSection {
        samples: None,
        seed: None,
        metrics: None,
        output_points: None,
        max_draws: None,
    });
    let samples = c.samples.unwrap_or(DEFAULT_SAMPLES);
    check_samples("campaign.samples", samples)?;
    if let Some(n) = c.output_points {
        if !(2..=MAX_OUTPUT_POINTS).contains(&n) {
            return Err(SpecError(format!(
                "campaign.output_points: must be between 2 and {MAX_OUTPUT_POINTS}, got {n}"
            )));
        }
        if sc.output.times.is_some() {
            return Err(SpecError(
                "campaign.output_points: give either it or output.times, not both".into(),
            ));
        }
    }
    let max_draws = c.max_draws.unwrap_or(MAX_DRAWS);
    if !(1..=10_000).contains(&max_draws) {
        return Err(SpecError(format!(
            "campaign.max_draws: must be between 1 and 10000, got {max_draws}"
        )));
    }
    let metrics = c
        .metrics
        .unwrap_or_else(|| DEFAULT_METRICS.iter().map(|s| s.to_string()).collect());
    let mut dispersions = Vec::new();
    for (key, spec) in file.dispersions.unwrap_or_default() {
        let (line, column) = line_column(text, spec.span().start);
        let at = |m: String| SpecError(format!("{path}:{line}:{column}: dispersions.{key}: {m}"));
        let d = dispersion(&key, spec.get_ref(), &nominal, section).map_err(at)?;
        for t in &d.targets {
            if let Some(other) = dispersions
                .iter()
                .find(|o: &&Dispersion| o.field == d.field && o.targets.contains(t))
            {
                return Err(at(format!(
                    "perturbs a component that dispersions.{} perturbs already",
                    other.key
                )));
            }
        }
        check_nominal(sc, &nominal, &d).map_err(at)?;
        dispersions.push(d);
    }
    Ok(CampaignSpec {
        samples,
        seed: c.seed.unwrap_or(0),
        metrics,
        output_points: c.output_points,
        max_draws,
        dispersions,
    })
}

/// Checks a sample count (`key` names its source).
pub fn check_samples(key: &str, samples: usize) -> Result<(), SpecError> {
    if (1..=MAX_SAMPLES).contains(&samples) {
        Ok(())
    } else {
        Err(SpecError(format!(
            "{key}: must be between 1 and 1e7, got {samples}"
        )))
    }
}

/// The scenario with the dispersion's components set to their nominal values must validate
/// (an absent optional key becomes zeros, which the model may refuse in this scenario).
fn check_nominal(sc: &Scenario, nominal: &Value, d: &Dispersion) -> Result<(), String> {
    let mut v = nominal.clone();
    let base = field_value(nominal, &d.field);
    for t in &d.targets {
        set_component(&mut v, &d.field, t, component(&base, t));
    }
    let mut s = sc.clone();
    set_section(&mut s, v)?;
    s.validate()
        .map_err(|e| format!("cannot be dispersed in this scenario: {e}"))
}

/// The field's value (an absent optional vector reads as zeros).
fn field_value(section: &Value, field: &str) -> Value {
    match &section[field] {
        Value::Null => Value::from(vec![0.0; 3]),
        v => v.clone(),
    }
}

/// The numeric component at `path` of a value.
fn component(v: &Value, path: &[usize]) -> f64 {
    let mut x = v;
    for &i in path {
        x = &x[i];
    }
    x.as_f64().unwrap_or(0.0)
}

/// Sets the component at `path` of field `field` of `section`, and its mirror in a square matrix.
fn set_component(section: &mut Value, field: &str, path: &[usize], x: f64) {
    if section[field].is_null() {
        section[field] = Value::from(vec![0.0; 3]);
    }
    let f = &mut section[field];
    match path {
        [] => *f = Value::from(x),
        [i] => f[*i] = Value::from(x),
        [i, j] => {
            f[*i][*j] = Value::from(x);
            f[*j][*i] = Value::from(x);
        }
        _ => {}
    }
}

/// The shape of a field: `None` if it is not numeric; `Some(dims)` with `[]` a number, `[n]` a
/// vector, `[r, c]` a matrix.
fn shape(v: &Value) -> Option<Vec<usize>> {
    match v {
        Value::Number(_) => Some(vec![]),
        Value::Array(a) if a.iter().all(Value::is_number) => Some(vec![a.len()]),
        Value::Array(a) => {
            let c = a.first()?.as_array()?.len();
            a.iter()
                .all(|r| {
                    r.as_array()
                        .is_some_and(|r| r.len() == c && r.iter().all(Value::is_number))
                })
                .then(|| vec![a.len(), c])
        }
        _ => None,
    }
}

/// Splits `field[i][j]` into the field and its indices.
fn split_key(key: &str) -> Result<(String, Vec<usize>), String> {
    let (field, rest) = key.split_once('[').map_or((key, ""), |(f, r)| (f, r));
    let mut idx = Vec::new();
    if !rest.is_empty() {
        for part in format!("[{rest}").split_terminator(']') {
            let n = part
                .strip_prefix('[')
                .and_then(|p| p.parse::<usize>().ok())
                .ok_or_else(|| "a component is written `key[i]` or `key[i][j]`".to_string())?;
            idx.push(n);
        }
        if !key.ends_with(']') {
            return Err("a component is written `key[i]` or `key[i][j]`".into());
        }
    }
    Ok((field.to_string(), idx))
}

/// The components a key addresses (a square matrix: upper triangle only).
fn targets(field: &str, dims: &[usize], idx: &[usize]) -> Result<Vec<Vec<usize>>, String> {
    if !idx.is_empty() {
        if idx.len() != dims.len() {
            return Err(format!(
                "{field} has {} indices, not {}",
                dims.len(),
                idx.len()
            ));
        }
        for (k, (&i, &n)) in idx.iter().zip(dims).enumerate() {
            if i >= n {
                return Err(format!("index {k} is {i}, but {field} has {n} there"));
            }
        }
        let mut t = idx.to_vec();
        if dims.len() == 2 && dims[0] == dims[1] {
            t.sort_unstable();
        }
        return Ok(vec![t]);
    }
    Ok(match dims {
        [] => vec![vec![]],
        [n] => (0..*n).map(|i| vec![i]).collect(),
        [r, c] if r == c => (0..*r)
            .flat_map(|i| (i..*c).map(move |j| vec![i, j]))
            .collect(),
        _ => return Err(format!("{field} is not a square matrix")),
    })
}

/// A per-component parameter: one value for all components or one each; finite, ≥ 0.
fn per_component(name: &str, v: &OneOrMany, n: usize) -> Result<Vec<f64>, String> {
    let values = match v {
        OneOrMany::One(x) => vec![*x; n],
        OneOrMany::Many(xs) if xs.len() == n => xs.clone(),
        OneOrMany::Many(xs) => {
            return Err(format!(
                "{name} has {} entries for {n} components",
                xs.len()
            ))
        }
    };
    match values.iter().find(|x| !(x.is_finite() && **x >= 0.0)) {
        Some(x) => Err(format!(
            "{name} must be finite and non-negative, got {}",
            num(*x)
        )),
        None => Ok(values),
    }
}

/// Validates one `[dispersions]` entry against the nominal section.
fn dispersion(
    key: &str,
    spec: &SpecFile,
    nominal: &Value,
    section: &str,
) -> Result<Dispersion, String> {
    let (field, idx) = split_key(key)?;
    let obj = nominal
        .as_object()
        .ok_or("the model section is not a table")?;
    if !obj.contains_key(&field) {
        let keys: Vec<&str> = obj
            .iter()
            .filter(|(_, v)| v.is_null() || shape(v).is_some())
            .map(|(k, _)| k.as_str())
            .collect();
        return Err(format!(
            "unknown key of [{section}] (numeric keys: {})",
            keys.join(", ")
        ));
    }
    let value = field_value(nominal, &field);
    let dims = shape(&value).ok_or_else(|| format!("{section}.{field} is not numeric"))?;
    let targets = targets(&field, &dims, &idx)?;
    let given = [
        spec.sigma.is_some(),
        spec.half_width.is_some(),
        spec.covariance.is_some(),
        spec.rotation_sigma.is_some(),
    ];
    if given.iter().filter(|g| **g).count() != 1 {
        return Err("give exactly one of sigma, half_width, covariance, rotation_sigma".into());
    }
    let relative = spec.relative.unwrap_or(false);
    if spec.relative.is_some() && spec.sigma.is_none() && spec.half_width.is_none() {
        return Err("relative applies to sigma and half_width only".into());
    }
    let n = targets.len();
    let dist = if let Some(s) = &spec.sigma {
        Distribution::Normal {
            sigma: per_component("sigma", s, n)?,
            relative,
        }
    } else if let Some(h) = &spec.half_width {
        Distribution::Uniform {
            half_width: per_component("half_width", h, n)?,
            relative,
        }
    } else if let Some(cov) = &spec.covariance {
        if dims.len() != 1 || !idx.is_empty() {
            return Err("covariance applies to a whole vector key".into());
        }
        Distribution::Covariance {
            chol: cholesky_psd(cov, n)?,
        }
    } else {
        let sigma = spec.rotation_sigma.unwrap_or(0.0);
        let chart = match field.as_str() {
            "attitude_mrp" => Chart::Mrp,
            "attitude_crp" => Chart::Crp,
            _ => return Err("rotation_sigma applies to attitude_mrp or attitude_crp".into()),
        };
        if !idx.is_empty() {
            return Err("rotation_sigma applies to the whole attitude".into());
        }
        if !(sigma.is_finite() && sigma >= 0.0) {
            return Err(format!(
                "rotation_sigma must be finite and non-negative, got {}",
                num(sigma)
            ));
        }
        Distribution::Rotation {
            sigma: sigma.to_radians(),
            chart,
        }
    };
    Ok(Dispersion {
        key: key.to_string(),
        field,
        targets,
        dist,
    })
}

/// The lower Cholesky factor of a symmetric positive semidefinite n×n matrix (a zero pivot
/// gives a zero column); an error names what is wrong.
pub fn cholesky_psd(a: &[Vec<f64>], n: usize) -> Result<Vec<Vec<f64>>, String> {
    if a.len() != n || a.iter().any(|r| r.len() != n) {
        return Err(format!("covariance must be {n}×{n}"));
    }
    if a.iter().flatten().any(|x| !x.is_finite()) {
        return Err("covariance must be finite".into());
    }
    let scale = a.iter().flatten().fold(0.0f64, |m, x| m.max(x.abs()));
    let tol = 1e-12 * scale.max(f64::MIN_POSITIVE);
    let asymmetric = (0..n).any(|i| (0..i).any(|j| (a[i][j] - a[j][i]).abs() > tol));
    if asymmetric {
        return Err("covariance must be symmetric".into());
    }
    let mut l = vec![vec![0.0; n]; n];
    for j in 0..n {
        let d = a[j][j] - (0..j).map(|k| l[j][k] * l[j][k]).sum::<f64>();
        if d < -tol {
            return Err("covariance must be positive semidefinite".into());
        }
        let ljj = if d > tol { d.sqrt() } else { 0.0 };
        l[j][j] = ljj;
        for i in j + 1..n {
            let r = a[i][j] - (0..j).map(|k| l[i][k] * l[j][k]).sum::<f64>();
            if ljj > 0.0 {
                l[i][j] = r / ljj;
            } else if r.abs() > tol.sqrt() * scale.sqrt() {
                return Err("covariance must be positive semidefinite".into());
            }
        }
    }
    Ok(l)
}

/// `C(a) C(b)` in MRPs: the rotation b followed by a (Schaub & Junkins), through b's shadow set
/// when the direct formula's denominator vanishes (a 360° result).
pub fn mrp_compose(a: &Vector3<f64>, b: &Vector3<f64>) -> Vector3<f64> {
    let f = |b: &Vector3<f64>| {
        let (aa, bb) = (a.dot(a), b.dot(b));
        let den = 1.0 + aa * bb - 2.0 * a.dot(b);
        ((1.0 - bb) * a + (1.0 - aa) * b - 2.0 * a.cross(b), den)
    };
    let (num, den) = f(b);
    if den.abs() > 1e-6 {
        return num / den;
    }
    let bb = b.dot(b);
    let (num, den) = f(&(-b / bb));
    num / den
}

/// `C(a) C(b)` in CRPs: (a + b − a × b)/(1 − a·b).
pub fn crp_compose(a: &Vector3<f64>, b: &Vector3<f64>) -> Vector3<f64> {
    (a + b - a.cross(b)) / (1.0 - a.dot(b))
}

/// The nominal attitude `p0` rotated by `phi` (rotation vector, rad) in body axes.
pub fn rotate_attitude(p0: &Vector3<f64>, phi: &Vector3<f64>, chart: Chart) -> Vector3<f64> {
    let angle = phi.norm();
    let axis = if angle > 0.0 { phi / angle } else { *phi };
    match chart {
        Chart::Mrp => {
            let s = mrp_compose(&(axis * (angle / 4.0).tan()), p0);
            let ss = s.dot(&s);
            if ss > 1.0 {
                -s / ss
            } else {
                s
            }
        }
        Chart::Crp => crp_compose(&(axis * (angle / 2.0).tan()), p0),
    }
}

/// The direction-cosine matrix of attitude parameters.
pub fn dcm(p: &Vector3<f64>, chart: Chart) -> Matrix3<f64> {
    match chart {
        Chart::Mrp => mrp_dcm(p),
        Chart::Crp => crp_dcm(p),
    }
}

/// Draws one dispersion into `section` (a copy of the nominal section, `nominal`), returning the
/// drawn components' values in target order.
fn draw_one(
    d: &Dispersion,
    nominal: &Value,
    section: &mut Value,
    rng: &mut ChaCha8Rng,
) -> Vec<f64> {
    let base = field_value(nominal, &d.field);
    let x0: Vec<f64> = d.targets.iter().map(|t| component(&base, t)).collect();
    let n = x0.len();
    let mut normal = || rng.sample::<f64, _>(StandardNormal);
    let x: Vec<f64> = match &d.dist {
        Distribution::Normal { sigma, relative } => (0..n)
            .map(|k| x0[k] + sigma[k] * if *relative { x0[k].abs() } else { 1.0 } * normal())
            .collect(),
        Distribution::Uniform {
            half_width,
            relative,
        } => (0..n)
            .map(|k| {
                let u = 2.0 * rng.gen::<f64>() - 1.0;
                x0[k] + half_width[k] * if *relative { x0[k].abs() } else { 1.0 } * u
            })
            .collect(),
        Distribution::Covariance { chol } => {
            let z: Vec<f64> = (0..n).map(|_| normal()).collect();
            (0..n)
                .map(|i| x0[i] + (0..=i).map(|k| chol[i][k] * z[k]).sum::<f64>())
                .collect()
        }
        Distribution::Rotation { sigma, chart } => {
            let phi = Vector3::new(normal(), normal(), normal()) * *sigma;
            let p = rotate_attitude(&Vector3::new(x0[0], x0[1], x0[2]), &phi, *chart);
            p.iter().copied().collect()
        }
    };
    for (t, &v) in d.targets.iter().zip(&x) {
        set_component(section, &d.field, t, v);
    }
    x
}

/// One sample's inputs: the scenario it runs, the drawn components (samples.csv's input
/// columns), how many draws it took, and why it was rejected (if every draw was invalid).
#[derive(Debug, Clone, PartialEq)]
pub struct Drawn {
    /// The perturbed scenario.
    pub scenario: Scenario,
    /// The drawn components, in [`CampaignSpec::input_columns`] order (the last draw's if
    /// rejected).
    pub inputs: Vec<f64>,
    /// Draws made (1 unless some were invalid).
    pub draws: usize,
    /// `Some(reason)` when all [`MAX_DRAWS`] draws were invalid.
    pub rejected: Option<String>,
}

/// Draws the inputs of sample `index` from `base` (validated like nominal inputs; invalid
/// draws are redrawn, see the module docs).
pub fn draw_sample(base: &Scenario, spec: &CampaignSpec, index: usize) -> Drawn {
    let mut rng = sample_rng(spec.seed, index);
    let nominal = match section_of(base) {
        Ok((_, v)) => v,
        Err(e) => return rejected(base, Vec::new(), 0, e.0),
    };
    let mut last = String::new();
    let mut inputs = Vec::new();
    for draw in 1..=spec.max_draws {
        let mut section = nominal.clone();
        inputs.clear();
        for d in &spec.dispersions {
            inputs.extend(draw_one(d, &nominal, &mut section, &mut rng));
        }
        let mut sc = base.clone();
        match set_section(&mut sc, section).and_then(|()| sc.validate().map_err(|e| e.to_string()))
        {
            Ok(()) => {
                return Drawn {
                    scenario: sc,
                    inputs,
                    draws: draw,
                    rejected: None,
                }
            }
            Err(e) => last = e,
        }
    }
    let n = spec.max_draws;
    let reason = format!("inputs invalid in all {n} draws; the last: {last}");
    rejected(base, inputs, n, reason)
}

fn rejected(base: &Scenario, inputs: Vec<f64>, draws: usize, reason: String) -> Drawn {
    Drawn {
        scenario: base.clone(),
        inputs,
        draws,
        rejected: Some(reason),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kinematics::cross_matrix;

    fn spacecraft_with(dispersions: &str) -> Result<(Scenario, CampaignSpec), SpecError> {
        let text = format!(
            "model = \"spacecraft\"\nduration = 10.0\n[campaign]\nsamples = 3\n\
             [dispersions]\n{dispersions}"
        );
        let sc = Scenario::from_toml(&text, "d.toml").map_err(|e| SpecError(e.to_string()))?;
        let spec = parse(&text, "d.toml", &sc)?;
        Ok((sc, spec))
    }

    /// The passive rotation matrix of rotation vector φ (Rodrigues' formula, independent of the
    /// Rodrigues-parameter code): cos θ I + (1 − cos θ) e eᵀ − sin θ [e×].
    fn rotation(phi: &Vector3<f64>) -> Matrix3<f64> {
        let t = phi.norm();
        let e = phi / t;
        Matrix3::identity() * t.cos() + e * e.transpose() * (1.0 - t.cos())
            - cross_matrix(&e) * t.sin()
    }

    #[test]
    fn compositions_are_products_of_rotations() {
        let s0: Vector3<f64> = Vector3::new(0.1, -0.2, 0.3);
        for phi in [
            Vector3::new(0.3, -0.1, 0.2),
            Vector3::new(2.0, 1.0, -0.5),
            // Nearly a full turn combined with s0: through the shadow set.
            s0.normalize() * ((std::f64::consts::TAU - 4.0 * s0.norm().atan()) * 0.999_999),
        ] {
            for chart in [Chart::Mrp, Chart::Crp] {
                let p = rotate_attitude(&s0, &phi, chart);
                let want = rotation(&phi) * dcm(&s0, chart);
                let d = (dcm(&p, chart) - want).amax();
                assert!(d < 1e-12, "{chart:?} {phi:?}: {d:e}");
                if chart == Chart::Mrp {
                    assert!(p.norm() <= 1.0);
                }
            }
        }
    }

    #[test]
    fn bad_dispersions_are_one_line_errors_naming_the_key() {
        let cases = [
            (
                "masss = { sigma = 1.0 }",
                "d.toml:6:9: dispersions.masss: unknown key of [spacecraft]",
            ),
            (
                "\"rate_lvlh[3]\" = { sigma = 1.0 }",
                "dispersions.rate_lvlh[3]: index 0 is 3",
            ),
            (
                "rate_lvlh = { sigma = 1.0, half_width = 2.0 }",
                "exactly one of",
            ),
            (
                "rate_lvlh = { sigma = -1.0 }",
                "sigma must be finite and non-negative",
            ),
            (
                "rate_lvlh = { sigma = [1.0, 2.0] }",
                "sigma has 2 entries for 3 components",
            ),
            (
                "mass = { sigam = 1.0 }",
                "d.toml:6:10: dispersions.mass: unknown field `sigam`",
            ),
            (
                "mass = { rotation_sigma = 1.0 }",
                "rotation_sigma applies to attitude_mrp",
            ),
            (
                "mass = { covariance = [[1.0]] }",
                "covariance applies to a whole vector key",
            ),
            (
                "rate_lvlh = { covariance = [[1.0, 2.0, 0.0], [2.0, 1.0, 0.0], [0.0, 0.0, 1.0]] }",
                "positive semidefinite",
            ),
            (
                "rate_lvlh = { sigma = 1.0 }\n\"rate_lvlh[1]\" = { sigma = 1.0 }",
                "perturbs a component",
            ),
            (
                "\"inertia[1][0]\" = { sigma = 1.0 }\n\"inertia[0][1]\" = { sigma = 1.0 }",
                "perturbs a component",
            ),
            (
                "rate_lvlh = { sigma = 1.0, relative = true, covariance = [[1.0]] }",
                "exactly one",
            ),
        ];
        for (d, needle) in cases {
            let e = spacecraft_with(d).unwrap_err().0;
            assert!(e.contains(needle), "{d}: `{needle}` not in `{e}`");
            assert_eq!(e.lines().count(), 1, "{e}");
        }
        // The wheels' CRP attitude cannot be dispersed in an MRP scenario.
        let text = "model = \"wheels\"\n[wheels]\nattitude = \"mrp\"\n[dispersions]\n\
                    attitude_crp = { sigma = 0.1 }\n";
        let sc = Scenario::from_toml(text, "w.toml").unwrap();
        let e = parse(text, "w.toml", &sc).unwrap_err().0;
        assert!(
            e.contains("dispersions.attitude_crp: cannot be dispersed"),
            "{e}"
        );
    }

    /// Mean and standard deviation.
    fn moments(x: &[f64]) -> (f64, f64) {
        let n = x.len() as f64;
        let m = x.iter().sum::<f64>() / n;
        (
            m,
            (x.iter().map(|v| (v - m).powi(2)).sum::<f64>() / (n - 1.0)).sqrt(),
        )
    }

    #[test]
    fn draws_follow_their_distributions() {
        let (sc, mut spec) = spacecraft_with(
            "rate_lvlh = { covariance = [[4e-8, 1e-8, 0.0], [1e-8, 1e-8, 0.0], [0.0, 0.0, 0.0]] }\n\
             inertia = { sigma = 0.02, relative = true }\nmass = { half_width = 3.0 }\n",
        )
        .unwrap();
        spec.samples = 3000;
        let cols = spec.input_columns("spacecraft");
        let col = |name: &str| cols.iter().position(|c| c == name).unwrap();
        let draws: Vec<Vec<f64>> = (0..spec.samples)
            .map(|i| draw_sample(&sc, &spec, i).inputs)
            .collect();
        let n = draws.len() as f64;
        let get = |c: usize| draws.iter().map(|d| d[c]).collect::<Vec<_>>();
        // Normal, relative 2 %: mean 200, σ 4 (5σ bounds of the estimators).
        let (m, s) = moments(&get(col("spacecraft.inertia[1][1]")));
        assert!((m - 200.0).abs() < 5.0 * 4.0 / n.sqrt(), "{m}");
        assert!((s - 4.0).abs() < 5.0 * 4.0 / (2.0 * n).sqrt(), "{s}");
        // Zero off-diagonal terms stay zero.
        assert!(get(col("spacecraft.inertia[0][1]"))
            .iter()
            .all(|x| *x == 0.0));
        // Uniform on [97, 103]: inside, variance h²/3.
        let mass = get(col("spacecraft.mass"));
        assert!(mass.iter().all(|x| (97.0..=103.0).contains(x)));
        let (m, s) = moments(&mass);
        assert!((m - 100.0).abs() < 5.0 * 3.0 / (3.0 * n).sqrt(), "{m}");
        assert!(
            (s * s - 3.0).abs() < 5.0 * 9.0 * (4.0f64 / 45.0).sqrt() / n.sqrt(),
            "{s}"
        );
        // Covariance: Σ entries (estimator sd √((ΣiiΣjj + Σij²)/n)); the zero-variance component
        // stays nominal.
        let (a, b) = (
            get(col("spacecraft.rate_lvlh[0]")),
            get(col("spacecraft.rate_lvlh[1]")),
        );
        let cov = a.iter().zip(&b).map(|(x, y)| x * y).sum::<f64>() / n;
        assert!(
            (cov - 1e-8).abs() < 5.0 * (4e-16f64 + 1e-16).sqrt() / n.sqrt(),
            "{cov}"
        );
        let var0 = a.iter().map(|x| x * x).sum::<f64>() / n;
        assert!(
            (var0 - 4e-8).abs() < 5.0 * (2.0 * 16e-16f64).sqrt() / n.sqrt(),
            "{var0}"
        );
        assert!(get(col("spacecraft.rate_lvlh[2]"))
            .iter()
            .all(|x| *x == 0.0));
        // Each sample depends on (seed, index) alone.
        assert_eq!(draw_sample(&sc, &spec, 17).inputs, draws[17]);
        assert_ne!(draws[17], draws[18]);
        spec.seed += 1;
        assert_ne!(draw_sample(&sc, &spec, 17).inputs, draws[17]);
    }

    #[test]
    fn invalid_draws_are_redrawn_or_rejected() {
        // Damping nominal 0 with σ = 1: half the draws are negative, hence invalid.
        let (sc, mut spec) = spacecraft_with("damping = { sigma = 1.0 }\n").unwrap();
        let draws: Vec<Drawn> = (0..40).map(|i| draw_sample(&sc, &spec, i)).collect();
        assert!(draws
            .iter()
            .all(|d| d.rejected.is_none() && d.inputs[0] >= 0.0));
        assert!(draws.iter().any(|d| d.draws > 1));
        assert!(draws
            .iter()
            .all(|d| d.scenario.spacecraft.damping == d.inputs[0]));
        spec.max_draws = 1;
        let once: Vec<Drawn> = (0..40).map(|i| draw_sample(&sc, &spec, i)).collect();
        for (a, b) in once.iter().zip(&draws) {
            // The first draw is the same; it is rejected exactly when it was invalid.
            assert_eq!(a.rejected.is_some(), b.draws > 1);
            if let Some(r) = &a.rejected {
                assert!(r.contains("spacecraft.damping") && a.inputs[0] < 0.0, "{r}");
            }
        }
    }
}
