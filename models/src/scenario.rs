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
//! refine = 4                      # ode45 output points per step (MATLAB's Refine)
//! step = 1.0                      # rk4 only, s
//! [output]
//! times = [0.0, 1780.27]          # optional exact output times (dense output)
//! [spacecraft]                    # see SpacecraftParams
//! [wheels]                        # see WheelsParams
//! [translation]                   # see TranslationParams
//! ```
//!
//! Errors are one line: a parse error carries the file, line and column and the serde message
//! (which names the unknown or mistyped key); an impossible value names its dotted key.

use std::path::Path;

use serde::Deserialize;
use thiserror::Error;

use crate::error::ParamError;
use crate::spacecraft::{Spacecraft, SpacecraftParams};
use crate::translation::TranslationParams;
use crate::wheels::WheelsParams;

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
    /// rk4 step, s.
    pub step: f64,
}

impl Default for IntegratorSettings {
    fn default() -> Self {
        Self {
            method: Method::Ode45,
            rtol: 1e-10,
            atol: 1e-10,
            refine: 4,
            step: 1.0,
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
    #[serde(default)]
    spacecraft: SpacecraftParams,
    #[serde(default)]
    wheels: WheelsParams,
    #[serde(default)]
    translation: TranslationParams,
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
        sc.spacecraft = file.spacecraft;
        sc.wheels = file.wheels;
        sc.translation = file.translation;
        sc.duration = match (file.duration, file.orbits) {
            (Some(_), Some(_)) => {
                return Err(ParamError::new(
                    "orbits",
                    "give either `duration` or `orbits`, not both",
                )
                .into())
            }
            (Some(d), None) => d,
            (None, Some(n)) => {
                if file.model != ModelKind::Spacecraft {
                    return Err(ParamError::new(
                        "orbits",
                        "only the spacecraft model has an orbit",
                    )
                    .into());
                }
                if !(n.is_finite() && n > 0.0) {
                    return Err(
                        ParamError::new("orbits", format!("must be positive, got {n}")).into(),
                    );
                }
                n * Spacecraft::new(&sc.spacecraft)?.orbit_period()
            }
            (None, None) => match file.model {
                ModelKind::Spacecraft => Spacecraft::new(&sc.spacecraft)?.orbit_period(),
                _ => sc.duration,
            },
        };
        sc.validate()?;
        Ok(sc)
    }

    /// Reads, parses and validates a scenario file.
    pub fn load(path: &Path) -> Result<Self, ScenarioError> {
        let name = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|source| ScenarioError::Io {
            path: name.clone(),
            source,
        })?;
        Self::from_toml(&text, &name)
    }

    /// Checks the run settings and the selected model's parameters (each error names its key).
    pub fn validate(&self) -> Result<(), ParamError> {
        let d = self.duration;
        if !(d.is_finite() && d > 0.0) {
            return Err(ParamError::new(
                "duration",
                format!("must be positive, got {d}"),
            ));
        }
        let it = &self.integrator;
        for (key, v) in [("integrator.rtol", it.rtol), ("integrator.atol", it.atol)] {
            if !(v.is_finite() && v > 0.0) {
                return Err(ParamError::new(key, format!("must be positive, got {v}")));
            }
        }
        if it.rtol < 1e-15 {
            return Err(ParamError::new(
                "integrator.rtol",
                format!("must be at least 1e-15, got {}", it.rtol),
            ));
        }
        if it.refine == 0 {
            return Err(ParamError::new("integrator.refine", "must be at least 1"));
        }
        if !(it.step.is_finite() && it.step > 0.0) {
            return Err(ParamError::new(
                "integrator.step",
                format!("must be positive, got {}", it.step),
            ));
        }
        if it.method == Method::Rk4 && d / it.step > 1e8 {
            return Err(ParamError::new(
                "integrator.step",
                "too small: more than 1e8 steps",
            ));
        }
        if let Some(times) = &self.output.times {
            if times.is_empty() {
                return Err(ParamError::new("output.times", "must not be empty"));
            }
            for (i, &t) in times.iter().enumerate() {
                if !(t.is_finite() && (0.0..=d).contains(&t)) {
                    return Err(ParamError::new(
                        "output.times",
                        format!("entry {i} = {t} is outside [0, duration = {d}]"),
                    ));
                }
                if i > 0 && t <= times[i - 1] {
                    return Err(ParamError::new(
                        "output.times",
                        format!("must be strictly increasing (entry {i})"),
                    ));
                }
            }
        }
        match self.model {
            ModelKind::Spacecraft => Spacecraft::new(&self.spacecraft).map(|_| ()),
            ModelKind::Wheels => crate::wheels::Wheels::new(&self.wheels).map(|_| ()),
            ModelKind::Translation => {
                crate::translation::Translation::new(&self.translation).map(|_| ())
            }
        }
    }
}

/// The dotted key (`table.key`) whose value or name contains the byte offset, found from the
/// nearest `key =` line at or above it and the table header above that; `None` outside any key.
fn key_at(text: &str, offset: usize) -> Option<String> {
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
fn line_column(text: &str, offset: usize) -> (usize, usize) {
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
