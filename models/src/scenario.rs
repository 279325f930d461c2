//! Scenarios: every input of a run, read from TOML (serde, unknown keys rejected) or taken from the
//! built-in defaults, which are the paper's cases.
//!
//! ```toml
//! model = "spacecraft"            # "spacecraft" | "wheels" | "translation"
//! duration = 7121.081580257805    # s; or `orbits = 1.0` (spacecraft only)
//! [integrator]
//! method = "ode45"                # "ode45" | "dop853" | "rk4"
//! rtol = 1e-10
//! atol = 1e-10
//! refine = 4                      # ode45 output points per step (MATLAB's Refine), 1..=1000
//! max_steps = 1000000             # ode45/dop853 limit on attempted steps, 1..=1e8
//! step = 1.0                      # rk4 only, s: at most the duration, at most 1e8 steps
//! state_maps = true               # apply the model's state maps (shadow sets, wrapped angles)
//! [output]
//! times = [0.0, 1780.27]          # optional exact output times (dense output)
//! [spacecraft]                    # see SpacecraftParams (only in a spacecraft scenario)
//! [wheels]                        # see WheelsParams (only in a wheels scenario); its
//!                                 # `attitude = "crp" | "mrp"` picks the model (CRP default)
//! [translation]                   # see TranslationParams (only in a translation scenario)
//! [covariance]                    # optional: `sigma = [...]` or `matrix = [[...]]`, the initial
//!                                 # covariance in traditional coordinates (crate::covariance)
//! ```
//!
//! Errors are one line: a parse error carries the file, line and column and the serde message
//! (which names the unknown or mistyped key); an impossible value names its dotted key. A section
//! for another model than the scenario's is an error (it would be silently ignored otherwise).
//!
//! # Limits
//!
//! Every setting with a cost is bounded before anything is integrated, so that no scenario can
//! exhaust memory, disk or patience without being told first (see [`limits`]): the scenario file
//! is at most 64 MiB, `refine` at most 1000, `max_steps` at most 1e8, at most 1e6 output times,
//! at most 1e8 RK4 steps, and at most 1e7 output points (the CSV rows; for ode45 the worst case
//! `1 + refine·max_steps`, for dop853 `1 + max_steps`, for rk4 `1 + steps`, unless
//! `output.times` gives them).

use std::path::Path;

use serde::Deserialize;
use thiserror::Error;

use crate::error::{num, ParamError};
use crate::spacecraft::{Spacecraft, SpacecraftParams};
use crate::translation::TranslationParams;
use crate::wheels::{Attitude, WheelsParams};

/// Which of the paper's systems a scenario simulates.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ModelKind {
    /// Orbit + attitude with gravity-gradient torque and damper (N = 4).
    Spacecraft,
    /// Satellite with three momentum wheels (N = 4).
    Wheels,
    /// One-DOF translation under a constant force (N = 2).
    Translation,
}

impl ModelKind {
    /// The model's name as used in scenarios and on the command line.
    pub fn name(self) -> &'static str {
        match self {
            ModelKind::Spacecraft => "spacecraft",
            ModelKind::Wheels => "wheels",
            ModelKind::Translation => "translation",
        }
    }

    /// Parses a built-in model name.
    pub fn from_name(name: &str) -> Option<Self> {
        match name {
            "spacecraft" => Some(ModelKind::Spacecraft),
            "wheels" => Some(ModelKind::Wheels),
            "translation" => Some(ModelKind::Translation),
            _ => None,
        }
    }
}

/// The documented bounds on every costly setting, checked by [`Scenario::validate`] (and, for the
/// file size, by [`Scenario::load`]) before any integration.
pub mod limits {
    /// Largest scenario file, bytes (64 MiB).
    pub const MAX_FILE_BYTES: u64 = 64 << 20;
    /// Largest `integrator.refine`.
    pub const MAX_REFINE: usize = 1000;
    /// Largest `integrator.max_steps`.
    pub const MAX_STEPS: usize = 100_000_000;
    /// Most entries of `output.times`.
    pub const MAX_OUTPUT_TIMES: usize = 1_000_000;
    /// Most RK4 steps, ⌈duration/step⌉.
    pub const MAX_RK4_STEPS: f64 = 1e8;
    /// Most output points (CSV rows) a run may produce.
    pub const MAX_OUTPUT_POINTS: f64 = 1e7;
}

/// Integration method.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum Method {
    /// MATLAB-compatible Dormand–Prince 5(4) with Refine output.
    Ode45,
    /// Hairer's DOP853, 8th order.
    Dop853,
    /// Classical fixed-step Runge–Kutta 4.
    Rk4,
}

impl Method {
    /// The method's name.
    pub fn name(self) -> &'static str {
        match self {
            Method::Ode45 => "ode45",
            Method::Dop853 => "dop853",
            Method::Rk4 => "rk4",
        }
    }
}

/// The `[integrator]` table.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct IntegratorSettings {
    /// Method.
    pub method: Method,
    /// Relative tolerance (adaptive methods).
    pub rtol: f64,
    /// Absolute tolerance (adaptive methods).
    pub atol: f64,
    /// ode45 output points per step.
    pub refine: usize,
    /// Limit on attempted steps of the adaptive methods.
    pub max_steps: usize,
    /// rk4 step, s.
    pub step: f64,
    /// Whether the integrators apply the model's state maps after accepted steps (MRP shadow
    /// switches, wrapped angles; `false` integrates the raw coordinates, e.g. to measure what the
    /// maps buy). Models without maps are unaffected.
    pub state_maps: bool,
}

impl Default for IntegratorSettings {
    fn default() -> Self {
        Self {
            method: Method::Ode45,
            rtol: 1e-10,
            atol: 1e-10,
            refine: 4,
            max_steps: 1_000_000,
            step: 1.0,
            state_maps: true,
        }
    }
}

/// The `[output]` table.
#[derive(Debug, Clone, Default, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct OutputSettings {
    /// Exact output times, s (strictly increasing, inside [0, duration]); `None`: every output
    /// point of the integrator.
    pub times: Option<Vec<f64>>,
}

/// The file format, exactly as written by the user.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct ScenarioFile {
    model: ModelKind,
    duration: Option<f64>,
    orbits: Option<f64>,
    #[serde(default)]
    integrator: IntegratorSettings,
    #[serde(default)]
    output: OutputSettings,
    spacecraft: Option<toml::Spanned<SpacecraftParams>>,
    wheels: Option<toml::Spanned<WheelsParams>>,
    translation: Option<toml::Spanned<TranslationParams>>,
    /// `[campaign]` and `[dispersions]` configure `cayley campaign`, which reads them itself
    /// ([`crate::campaign::spec`]); every other command runs the nominal scenario.
    #[allow(dead_code)]
    campaign: Option<toml::Value>,
    /// See `campaign`.
    #[allow(dead_code)]
    dispersions: Option<toml::Value>,
    covariance: Option<crate::covariance::CovarianceSettings>,
}

/// A complete, validated scenario.
#[derive(Debug, Clone, PartialEq)]
pub struct Scenario {
    /// The system.
    pub model: ModelKind,
    /// Integration time span [0, duration], s.
    pub duration: f64,
    /// Integrator settings.
    pub integrator: IntegratorSettings,
    /// Output settings.
    pub output: OutputSettings,
    /// Spacecraft parameters (used when `model` is spacecraft).
    pub spacecraft: SpacecraftParams,
    /// Wheel-satellite parameters.
    pub wheels: WheelsParams,
    /// Translation parameters.
    pub translation: TranslationParams,
    /// The initial covariance of the traditional state (`[covariance]`, optional; see
    /// [`crate::covariance`]).
    pub covariance: Option<crate::covariance::CovarianceSettings>,
}

/// Why a scenario could not be loaded.
#[derive(Debug, Error)]
pub enum ScenarioError {
    /// The file could not be read.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// The I/O error.
        source: std::io::Error,
    },
    /// The TOML is malformed or does not match the schema.
    #[error("{path}:{line}:{column}: {message}")]
    Parse {
        /// The file.
        path: String,
        /// 1-based line.
        line: usize,
        /// 1-based column.
        column: usize,
        /// The parser's message (names the offending key).
        message: String,
    },
    /// A value is impossible.
    #[error("{0}")]
    Invalid(#[from] ParamError),
}

impl Scenario {
    /// The built-in scenario of a model: the paper's case (one orbit for the spacecraft, 10 s for
    /// the wheels and the translation).
    pub fn builtin(model: ModelKind) -> Self {
        let spacecraft = SpacecraftParams::default();
        let duration = match model {
            ModelKind::Spacecraft => Spacecraft::new(&spacecraft)
                .map(|s| s.orbit_period())
                .unwrap_or(7121.081580257805),
            ModelKind::Wheels | ModelKind::Translation => 10.0,
        };
        Self {
            model,
            duration,
            integrator: IntegratorSettings::default(),
            output: OutputSettings::default(),
            spacecraft,
            wheels: WheelsParams::default(),
            translation: TranslationParams::default(),
            covariance: None,
        }
    }

    /// Parses and validates scenario text; `path` only labels errors.
    pub fn from_toml(text: &str, path: &str) -> Result<Self, ScenarioError> {
        let file: ScenarioFile = toml::from_str(text).map_err(|e| {
            let start = e.span().map_or(0, |s| s.start);
            let (line, column) = line_column(text, start);
            let message = e.message().trim().replace('\n', " ");
            ScenarioError::Parse {
                path: path.to_string(),
                line,
                column,
                message: match key_at(text, start) {
                    Some(key) => format!("{key}: {message}"),
                    None => message,
                },
            }
        })?;
        let mut sc = Scenario::builtin(file.model);
        sc.integrator = file.integrator;
        sc.output = file.output;
        sc.covariance = file.covariance;
        // A section for another model would be ignored: reject it, located at its header.
        let foreign = |kind: ModelKind, span: Option<std::ops::Range<usize>>| match span {
            Some(span) if kind != file.model => {
                let (line, column) = line_column(text, header_start(text, span.start));
                Err(ScenarioError::Parse {
                    path: path.to_string(),
                    line,
                    column,
                    message: format!(
                        "{0}: a [{0}] section in a {1} scenario (it configures only the {0} model)",
                        kind.name(),
                        file.model.name()
                    ),
                })
            }
            _ => Ok(()),
        };
        foreign(
            ModelKind::Spacecraft,
            file.spacecraft.as_ref().map(|s| s.span()),
        )?;
        foreign(ModelKind::Wheels, file.wheels.as_ref().map(|s| s.span()))?;
        foreign(
            ModelKind::Translation,
            file.translation.as_ref().map(|s| s.span()),
        )?;
        if let Some(p) = file.spacecraft {
            sc.spacecraft = p.into_inner();
        }
        if let Some(p) = file.wheels {
            sc.wheels = p.into_inner();
        }
        if let Some(p) = file.translation {
            sc.translation = p.into_inner();
        }
        sc.duration = file_duration(&sc, file.duration, file.orbits)?;
        sc.validate()?;
        Ok(sc)
    }

    /// Reads, parses and validates a scenario file (at most [`limits::MAX_FILE_BYTES`]).
    pub fn load(path: &Path) -> Result<Self, ScenarioError> {
        let name = path.display().to_string();
        let io = |source| ScenarioError::Io {
            path: name.clone(),
            source,
        };
        let size = std::fs::metadata(path).map_err(io)?.len();
        if size > limits::MAX_FILE_BYTES {
            return Err(ScenarioError::Io {
                path: name.clone(),
                source: std::io::Error::other(format!(
                    "the file has {size} bytes, more than the limit of 64 MiB"
                )),
            });
        }
        let text = std::fs::read_to_string(path).map_err(io)?;
        Self::from_toml(&text, &name)
    }

    /// Checks the run settings, their cost bounds ([`limits`]) and the selected model's
    /// parameters (each error names its key).
    pub fn validate(&self) -> Result<(), ParamError> {
        let d = self.duration;
        if !(d.is_finite() && d > 0.0) {
            return Err(ParamError::new(
                "duration",
                format!("must be positive, got {}", num(d)),
            ));
        }
        self.validate_integrator()?;
        self.validate_output()?;
        crate::covariance::initial_covariance(self)?;
        match self.model {
            ModelKind::Spacecraft => Spacecraft::new(&self.spacecraft).map(|_| ()),
            ModelKind::Wheels => match self.wheels.attitude {
                Attitude::Crp => crate::wheels::Wheels::new(&self.wheels).map(|_| ()),
                Attitude::Mrp => crate::wheels_mrp::WheelsMrp::new(&self.wheels).map(|_| ()),
            },
            ModelKind::Translation => {
                crate::translation::Translation::new(&self.translation).map(|_| ())
            }
        }
    }

    /// The integrator settings and their cost bounds.
    fn validate_integrator(&self) -> Result<(), ParamError> {
        let (d, it) = (self.duration, &self.integrator);
        for (key, v) in [("integrator.rtol", it.rtol), ("integrator.atol", it.atol)] {
            if !(v.is_finite() && v > 0.0) {
                return Err(ParamError::new(
                    key,
                    format!("must be positive, got {}", num(v)),
                ));
            }
        }
        if it.rtol < 1e-15 {
            return Err(ParamError::new(
                "integrator.rtol",
                format!("must be at least 1e-15, got {}", num(it.rtol)),
            ));
        }
        if !(1..=limits::MAX_REFINE).contains(&it.refine) {
            return Err(ParamError::new(
                "integrator.refine",
                format!("must be between 1 and 1000, got {}", it.refine),
            ));
        }
        if !(1..=limits::MAX_STEPS).contains(&it.max_steps) {
            return Err(ParamError::new(
                "integrator.max_steps",
                format!("must be between 1 and 1e8, got {}", it.max_steps),
            ));
        }
        if !(it.step.is_finite() && it.step > 0.0) {
            return Err(ParamError::new(
                "integrator.step",
                format!("must be positive, got {}", num(it.step)),
            ));
        }
        if it.method == Method::Rk4 {
            if it.step > d {
                return Err(ParamError::new(
                    "integrator.step",
                    format!(
                        "{} s is longer than the run (duration {} s)",
                        num(it.step),
                        num(d)
                    ),
                ));
            }
            if d / it.step > limits::MAX_RK4_STEPS {
                return Err(ParamError::new(
                    "integrator.step",
                    format!(
                        "too small: {} steps, more than the limit of 1e8",
                        num((d / it.step).ceil())
                    ),
                ));
            }
        }
        Ok(())
    }

    /// The output times and the bound on the number of output points.
    fn validate_output(&self) -> Result<(), ParamError> {
        let (d, it) = (self.duration, &self.integrator);
        let Some(times) = &self.output.times else {
            let (points, key, why) = match it.method {
                Method::Ode45 => (
                    1.0 + it.refine as f64 * it.max_steps as f64,
                    "integrator.refine",
                    format!("refine {} × max_steps {}", it.refine, it.max_steps),
                ),
                Method::Dop853 => (
                    1.0 + it.max_steps as f64,
                    "integrator.max_steps",
                    format!("max_steps {}", it.max_steps),
                ),
                Method::Rk4 => (
                    1.0 + (d / it.step).ceil(),
                    "integrator.step",
                    format!("{} steps", num((d / it.step).ceil())),
                ),
            };
            if points > limits::MAX_OUTPUT_POINTS {
                return Err(ParamError::new(
                    key,
                    format!(
                        "up to {} output points ({why}), more than the limit of 1e7; \
                         give output.times or fewer steps",
                        num(points)
                    ),
                ));
            }
            return Ok(());
        };
        if times.is_empty() {
            return Err(ParamError::new("output.times", "must not be empty"));
        }
        if times.len() > limits::MAX_OUTPUT_TIMES {
            return Err(ParamError::new(
                "output.times",
                format!("{} entries, more than the limit of 1e6", times.len()),
            ));
        }
        for (i, &t) in times.iter().enumerate() {
            if !(t.is_finite() && (0.0..=d).contains(&t)) {
                return Err(ParamError::new(
                    "output.times",
                    format!(
                        "entry {i} = {} is outside [0, duration = {}]",
                        num(t),
                        num(d)
                    ),
                ));
            }
            if i > 0 && t <= times[i - 1] {
                return Err(ParamError::new(
                    "output.times",
                    format!(
                        "must be strictly increasing (entry {i} = {} after {})",
                        num(t),
                        num(times[i - 1])
                    ),
                ));
            }
        }
        Ok(())
    }
}

/// The run's duration from the file's `duration` or `orbits` (or the model's default).
fn file_duration(
    sc: &Scenario,
    duration: Option<f64>,
    orbits: Option<f64>,
) -> Result<f64, ParamError> {
    match (duration, orbits) {
        (Some(_), Some(_)) => Err(ParamError::new(
            "orbits",
            "give either `duration` or `orbits`, not both",
        )),
        (Some(d), None) => Ok(d),
        (None, Some(n)) => {
            if sc.model != ModelKind::Spacecraft {
                return Err(ParamError::new(
                    "orbits",
                    "only the spacecraft model has an orbit",
                ));
            }
            if !(n.is_finite() && n > 0.0) {
                return Err(ParamError::new(
                    "orbits",
                    format!("must be positive, got {}", num(n)),
                ));
            }
            Ok(n * Spacecraft::new(&sc.spacecraft)?.orbit_period())
        }
        (None, None) => match sc.model {
            ModelKind::Spacecraft => Ok(Spacecraft::new(&sc.spacecraft)?.orbit_period()),
            _ => Ok(sc.duration),
        },
    }
}

/// The start of the `[table]` header line at or before byte `offset` (a table's span starts at
/// its header or at its first key, depending on the parser).
fn header_start(text: &str, offset: usize) -> usize {
    let mut end = offset.min(text.len());
    while !text.is_char_boundary(end) {
        end -= 1;
    }
    let mut line_end = text[end..].find('\n').map_or(text.len(), |i| end + i);
    loop {
        let line_start = text[..line_end].rfind('\n').map_or(0, |i| i + 1);
        let line = &text[line_start..line_end];
        let trimmed = line.trim_start();
        if trimmed.starts_with('[') {
            return line_start + (line.len() - trimmed.len());
        }
        if line_start == 0 {
            return end;
        }
        line_end = line_start - 1;
    }
}

/// The dotted key (`table.key`) whose value or name contains the byte offset, found from the
/// nearest `key =` line at or above it and the table header above that; `None` outside any key.
pub(crate) fn key_at(text: &str, offset: usize) -> Option<String> {
    let mut end = offset.min(text.len());
    while !text.is_char_boundary(end) {
        end -= 1;
    }
    let line_end = text[end..].find('\n').map_or(text.len(), |i| end + i);
    let mut lines = text[..line_end].lines().rev().map(str::trim);
    let key = lines.find_map(|l| {
        if l.starts_with('[') {
            Some(None)
        } else {
            l.split_once('=').map(|(k, _)| Some(k.trim().to_string()))
        }
    })??;
    let table = lines
        .find(|l| l.starts_with('['))
        .map(|l| l.trim_matches(|c| c == '[' || c == ']').trim().to_string());
    Some(match table {
        Some(t) => format!("{t}.{key}"),
        None => key,
    })
}

/// 1-based line and column of a byte offset.
pub(crate) fn line_column(text: &str, offset: usize) -> (usize, usize) {
    let mut end = offset.min(text.len());
    while !text.is_char_boundary(end) {
        end -= 1;
    }
    let before = &text[..end];
    let line = before.matches('\n').count() + 1;
    let column = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
    (line, column)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn builtin_spacecraft_is_one_orbit() {
        let s = Scenario::builtin(ModelKind::Spacecraft);
        assert!((s.duration - 7121.081580257805).abs() < 1e-9);
        assert!(s.validate().is_ok());
    }

    #[test]
    fn too_many_output_times_are_refused_by_their_key() {
        let mut s = Scenario::builtin(ModelKind::Wheels);
        let n = limits::MAX_OUTPUT_TIMES;
        s.output.times = Some((0..n).map(|i| 10.0 * i as f64 / n as f64).collect());
        assert!(s.validate().is_ok());
        s.output.times = Some((0..=n).map(|i| 10.0 * i as f64 / (n + 1) as f64).collect());
        let e = s.validate().unwrap_err();
        assert_eq!(e.key, "output.times");
        assert_eq!(e.message, "1000001 entries, more than the limit of 1e6");
    }

    #[test]
    fn orbits_and_errors() {
        let s = Scenario::from_toml("model = \"spacecraft\"\norbits = 2.0\n", "x").unwrap();
        assert!((s.duration - 2.0 * 7121.081580257805).abs() < 1e-8);
        let e = Scenario::from_toml(
            "model = \"spacecraft\"\n[spacecraft]\nmas = 1.0\n",
            "f.toml",
        )
        .unwrap_err()
        .to_string();
        assert!(
            e.starts_with("f.toml:3:1: spacecraft.mas: unknown field"),
            "{e}"
        );
        let e = Scenario::from_toml(
            "model = \"spacecraft\"\n[spacecraft]\ninertia = [[1.0, 0.0],\n  [0.0, 1.0]]\n",
            "f.toml",
        )
        .unwrap_err()
        .to_string();
        assert!(
            e.starts_with("f.toml:3:") && e.contains(": spacecraft.inertia: "),
            "{e}"
        );
        let e = Scenario::from_toml("model = \"wheels\"\n[wheels]\naxial_inertia = -1.0\n", "f")
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("wheels.axial_inertia:"), "{e}");
        let e = Scenario::from_toml(
            "model = \"spacecraft\"\n[spacecraft]\ninertia = [[1.0, 0.0, 0.0], [0.0, -2.0, 0.0], [0.0, 0.0, 3.0]]\n",
            "f",
        )
        .unwrap_err()
        .to_string();
        assert!(e.starts_with("spacecraft.inertia:"), "{e}");
    }
}
