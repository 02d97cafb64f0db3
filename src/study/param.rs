//! Parameters of a study: a fixed value or a tolerance distribution.
//!
//! Contract: a [`Param`] holds a value in the study file's units (the unit is in the
//! key's name, e.g. `mass_g`). Every distribution is sampled through its inverse CDF from
//! one uniform number `u ∈ (0, 1)`, so a variant's value depends only on the uniform the
//! sampling plan gives it, and truncation is exact (no rejection loops).
//!
//! Forms accepted in a study file:
//! - `key = 12.5` — fixed;
//! - `key = { mean = 12.5, sd = 0.2 }` — normal;
//! - `key = { min = 12.0, max = 13.0 }` — uniform;
//! - `key = { min = 12.0, mode = 12.5, max = 13.0 }` — triangular;
//! - `key = { nominal = 12.5, tol = 0.3, cp = 1.33 }` — the drawing form `12.5 ± 0.3`:
//!   normal with `sd = tol/(3·Cp)` (Cp = 1 unless given), truncated at `nominal ± tol`
//!   (parts outside the drawing tolerance are rejected at inspection) unless
//!   `truncate = false`;
//! - any of the non-uniform forms may add `lower = …` and/or `upper = …` to truncate.

use statrs::distribution::{ContinuousCDF, Normal};

/// The shape of a parameter's scatter.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
#[serde(tag = "distribution", rename_all = "snake_case")]
pub enum Distribution {
    /// Not toleranced.
    Fixed {
        /// The value.
        value: f64,
    },
    /// Normal distribution.
    Normal {
        /// Mean.
        mean: f64,
        /// Standard deviation.
        sd: f64,
    },
    /// Uniform on `[min, max]`.
    Uniform {
        /// Lower end.
        min: f64,
        /// Upper end.
        max: f64,
    },
    /// Triangular on `[min, max]` with peak at `mode`.
    Triangular {
        /// Lower end.
        min: f64,
        /// Most likely value.
        mode: f64,
        /// Upper end.
        max: f64,
    },
}

/// A parameter: distribution plus optional truncation, in study units.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Param {
    /// Shape of the scatter.
    #[serde(flatten)]
    pub distribution: Distribution,
    /// Truncation below (study units).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub lower: Option<f64>,
    /// Truncation above (study units).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub upper: Option<f64>,
}

impl Param {
    /// A fixed value.
    pub fn fixed(value: f64) -> Self {
        Param {
            distribution: Distribution::Fixed { value },
            lower: None,
            upper: None,
        }
    }

    /// True when the parameter does not scatter.
    pub fn is_fixed(&self) -> bool {
        matches!(self.distribution, Distribution::Fixed { .. })
    }

    /// Nominal value: the value itself, the mean, the mode, or the middle of a uniform.
    pub fn nominal(&self) -> f64 {
        match self.distribution {
            Distribution::Fixed { value } => value,
            Distribution::Normal { mean, .. } => mean,
            Distribution::Uniform { min, max } => 0.5 * (min + max),
            Distribution::Triangular { mode, .. } => mode,
        }
    }

    /// Smallest and largest value a draw can take.
    pub fn support(&self) -> (f64, f64) {
        let (lo, hi) = match self.distribution {
            Distribution::Fixed { value } => (value, value),
            Distribution::Normal { .. } => (f64::NEG_INFINITY, f64::INFINITY),
            Distribution::Uniform { min, max } | Distribution::Triangular { min, max, .. } => {
                (min, max)
            }
        };
        (
            self.lower.map_or(lo, |l| l.max(lo)),
            self.upper.map_or(hi, |u| u.min(hi)),
        )
    }

    /// Spread for documentation: the standard deviation of the untruncated shape.
    pub fn spread_sd(&self) -> f64 {
        match self.distribution {
            Distribution::Fixed { .. } => 0.0,
            Distribution::Normal { sd, .. } => sd,
            Distribution::Uniform { min, max } => (max - min) / 12f64.sqrt(),
            Distribution::Triangular { min, mode, max } => {
                ((min * min + mode * mode + max * max - min * mode - min * max - mode * max) / 18.0)
                    .sqrt()
            }
        }
    }

    /// Untruncated CDF.
    fn cdf(&self, x: f64) -> f64 {
        match self.distribution {
            Distribution::Fixed { value } => {
                if x < value {
                    0.0
                } else {
                    1.0
                }
            }
            Distribution::Normal { mean, sd } => standard_normal().cdf((x - mean) / sd),
            Distribution::Uniform { min, max } => ((x - min) / (max - min)).clamp(0.0, 1.0),
            Distribution::Triangular { min, mode, max } => {
                if x <= min {
                    0.0
                } else if x >= max {
                    1.0
                } else if x <= mode {
                    (x - min).powi(2) / ((max - min) * (mode - min))
                } else {
                    1.0 - (max - x).powi(2) / ((max - min) * (max - mode))
                }
            }
        }
    }

    /// Untruncated inverse CDF.
    fn inverse_cdf(&self, u: f64) -> f64 {
        match self.distribution {
            Distribution::Fixed { value } => value,
            Distribution::Normal { mean, sd } => mean + sd * standard_normal().inverse_cdf(u),
            Distribution::Uniform { min, max } => min + u * (max - min),
            Distribution::Triangular { min, mode, max } => {
                let fc = if max > min {
                    (mode - min) / (max - min)
                } else {
                    0.5
                };
                if u < fc {
                    min + (u * (max - min) * (mode - min)).sqrt()
                } else {
                    max - ((1.0 - u) * (max - min) * (max - mode)).sqrt()
                }
            }
        }
    }

    /// The value for uniform `u ∈ (0, 1)`, honouring truncation exactly:
    /// `x = F⁻¹(F(a) + u·(F(b) − F(a)))`.
    pub fn quantile(&self, u: f64) -> f64 {
        if let Distribution::Fixed { value } = self.distribution {
            return value;
        }
        let u = u.clamp(1e-300, 1.0 - 1e-16);
        let (fa, fb) = (
            self.lower.map_or(0.0, |l| self.cdf(l)),
            self.upper.map_or(1.0, |h| self.cdf(h)),
        );
        let x = self.inverse_cdf(fa + u * (fb - fa));
        let (lo, hi) = self.support();
        x.clamp(lo, hi)
    }

    /// Probability mass (after truncation) at or below `x`.
    pub fn probability_below(&self, x: f64) -> f64 {
        if let Distribution::Fixed { value } = self.distribution {
            return if value <= x { 1.0 } else { 0.0 };
        }
        let fa = self.lower.map_or(0.0, |l| self.cdf(l));
        let fb = self.upper.map_or(1.0, |h| self.cdf(h));
        if fb <= fa {
            return 0.0;
        }
        ((self.cdf(x) - fa) / (fb - fa)).clamp(0.0, 1.0)
    }

    /// Multiply every number by `factor > 0` (unit conversion).
    pub fn scaled(&self, factor: f64) -> Param {
        let d = match self.distribution {
            Distribution::Fixed { value } => Distribution::Fixed {
                value: value * factor,
            },
            Distribution::Normal { mean, sd } => Distribution::Normal {
                mean: mean * factor,
                sd: sd * factor,
            },
            Distribution::Uniform { min, max } => Distribution::Uniform {
                min: min * factor,
                max: max * factor,
            },
            Distribution::Triangular { min, mode, max } => Distribution::Triangular {
                min: min * factor,
                mode: mode * factor,
                max: max * factor,
            },
        };
        Param {
            distribution: d,
            lower: self.lower.map(|v| v * factor),
            upper: self.upper.map(|v| v * factor),
        }
    }

    /// Human-readable description in the study's unit, as a drawing gives it: a normal
    /// truncated symmetrically about its mean (the form `{ nominal, tol, cp }`) reads
    /// `45 ± 0.9 g (normal, Cp 1, truncated at ± tol)`; other forms give their own
    /// parameters, each to six significant digits at most (`sd 0.133333`, not
    /// `0.13333333333333333`).
    pub fn describe(&self, unit: &str) -> String {
        let u = if unit.is_empty() {
            String::new()
        } else {
            format!(" {unit}")
        };
        let g = short_number;
        if let Some((nominal, tol)) = self.drawn_limits() {
            if let Distribution::Normal { sd, .. } = self.distribution {
                return format!(
                    "{} ± {}{u} (normal, Cp {}, truncated at ± tol)",
                    g(nominal),
                    g(tol),
                    g(tol / (3.0 * sd))
                );
            }
        }
        let base = match self.distribution {
            Distribution::Fixed { value } => format!("{}{u}", g(value)),
            Distribution::Normal { mean, sd } => {
                format!("mean {}, sd {}{u} (normal)", g(mean), g(sd))
            }
            Distribution::Uniform { min, max } => format!("{} … {}{u} (uniform)", g(min), g(max)),
            Distribution::Triangular { min, mode, max } => {
                format!("{} … {} … {}{u} (triangular)", g(min), g(mode), g(max))
            }
        };
        match (self.lower, self.upper) {
            (None, None) => base,
            (l, h) => format!(
                "{base}, truncated to [{}, {}]",
                l.map_or("−∞".to_string(), g),
                h.map_or("∞".to_string(), g)
            ),
        }
    }

    /// `(nominal, tol)` of a normal truncated symmetrically about its mean, as the
    /// drawing form `nominal ± tol` writes it; None for any other form.
    pub fn drawn_limits(&self) -> Option<(f64, f64)> {
        let Distribution::Normal { mean, sd } = self.distribution else {
            return None;
        };
        let (l, h) = (self.lower?, self.upper?);
        let tol = (h - l) / 2.0;
        let centred = ((mean - l) - (h - mean)).abs() <= 1e-9 * tol.abs().max(f64::MIN_POSITIVE);
        (tol > 0.0 && sd > 0.0 && centred).then_some((mean, tol))
    }
}

/// A number to six significant digits at most, trailing zeros dropped: `0.3`, `45`,
/// `0.133333`, `1.5e-7`.
pub fn short_number(x: f64) -> String {
    if x == 0.0 || !x.is_finite() {
        return format!("{x}");
    }
    let mag = x.abs().log10().floor();
    if !(-4.0..15.0).contains(&mag) {
        let s = format!("{x:.5e}");
        let (m, e) = s.split_once('e').unwrap_or((&s, "0"));
        let m = if m.contains('.') {
            m.trim_end_matches('0').trim_end_matches('.')
        } else {
            m
        };
        return format!("{m}e{e}");
    }
    let decimals = (5.0 - mag).max(0.0) as usize;
    let s = format!("{x:.decimals$}");
    if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        s
    }
}

fn standard_normal() -> Normal {
    // Mean 0, sd 1 is always a valid normal: the constructor cannot fail here.
    Normal::new(0.0, 1.0).unwrap_or_else(|_| unreachable!("N(0,1) is valid"))
}

/// Raw keys of a tolerance table, before classification.
#[derive(Debug, Default, Clone)]
pub struct RawTolerance {
    /// `mean`
    pub mean: Option<f64>,
    /// `sd`
    pub sd: Option<f64>,
    /// `min`
    pub min: Option<f64>,
    /// `max`
    pub max: Option<f64>,
    /// `mode`
    pub mode: Option<f64>,
    /// `nominal`
    pub nominal: Option<f64>,
    /// `tol`
    pub tol: Option<f64>,
    /// `cp`
    pub cp: Option<f64>,
    /// `truncate`
    pub truncate: Option<bool>,
    /// `lower`
    pub lower: Option<f64>,
    /// `upper`
    pub upper: Option<f64>,
}

/// Keys a tolerance table may hold.
pub const TOLERANCE_KEYS: [&str; 11] = [
    "mean", "sd", "min", "max", "mode", "nominal", "tol", "cp", "truncate", "lower", "upper",
];

impl RawTolerance {
    /// Classifies the keys into a [`Param`].
    ///
    /// # Errors
    /// A sentence saying which combination was expected or which number is impossible.
    pub fn classify(&self) -> Result<Param, String> {
        let finite = |name: &str, v: Option<f64>| -> Result<(), String> {
            match v {
                Some(x) if !x.is_finite() => {
                    Err(format!("`{name}` must be a finite number, got {x}"))
                }
                _ => Ok(()),
            }
        };
        for (n, v) in [
            ("mean", self.mean),
            ("sd", self.sd),
            ("min", self.min),
            ("max", self.max),
            ("mode", self.mode),
            ("nominal", self.nominal),
            ("tol", self.tol),
            ("cp", self.cp),
            ("lower", self.lower),
            ("upper", self.upper),
        ] {
            finite(n, v)?;
        }
        let (mut lower, mut upper) = (self.lower, self.upper);
        let distribution =
            match (
                self.mean,
                self.sd,
                self.min,
                self.mode,
                self.max,
                self.nominal,
                self.tol,
            ) {
                (Some(mean), Some(sd), None, None, None, None, None) => {
                    if sd < 0.0 {
                        return Err(format!("`sd` must be ≥ 0, got {sd}"));
                    }
                    if sd == 0.0 {
                        Distribution::Fixed { value: mean }
                    } else {
                        Distribution::Normal { mean, sd }
                    }
                }
                (None, None, Some(min), None, Some(max), None, None) => {
                    if min > max {
                        return Err(format!(
                            "uniform needs `min` ≤ `max`, got min {min} > max {max}"
                        ));
                    }
                    if min == max {
                        Distribution::Fixed { value: min }
                    } else {
                        Distribution::Uniform { min, max }
                    }
                }
                (None, None, Some(min), Some(mode), Some(max), None, None) => {
                    if !(min <= mode && mode <= max) || min == max {
                        return Err(format!(
                        "triangular needs min ≤ mode ≤ max and min < max, got {min}, {mode}, {max}"
                    ));
                    }
                    Distribution::Triangular { min, mode, max }
                }
                (None, None, None, None, None, Some(nominal), Some(tol)) => {
                    if tol < 0.0 {
                        return Err(format!("`tol` must be ≥ 0 (the ± half-width), got {tol}"));
                    }
                    let cp = self.cp.unwrap_or(1.0);
                    if cp <= 0.0 {
                        return Err(format!("`cp` (process capability) must be > 0, got {cp}"));
                    }
                    if tol == 0.0 {
                        Distribution::Fixed { value: nominal }
                    } else {
                        if self.truncate.unwrap_or(true) {
                            lower = Some(lower.map_or(nominal - tol, |l| l.max(nominal - tol)));
                            upper = Some(upper.map_or(nominal + tol, |u| u.min(nominal + tol)));
                        }
                        Distribution::Normal {
                            mean: nominal,
                            sd: tol / (3.0 * cp),
                        }
                    }
                }
                _ => return Err(
                    "expected a number or one of { mean, sd }, { min, max }, { min, mode, max }, \
                     { nominal, tol [, cp] [, truncate] } (with optional lower / upper)"
                        .to_string(),
                ),
            };
        if (self.cp.is_some() || self.truncate.is_some()) && self.tol.is_none() {
            return Err("`cp` and `truncate` belong to the { nominal, tol } form".to_string());
        }
        if let (Some(l), Some(u)) = (lower, upper) {
            if l >= u {
                return Err(format!("truncation needs `lower` < `upper`, got {l} ≥ {u}"));
            }
        }
        let p = Param {
            distribution,
            lower,
            upper,
        };
        let (lo, hi) = p.support();
        if lo > hi || (!p.is_fixed() && lo == hi) {
            return Err(format!(
                "the truncation bounds leave no values (support [{lo}, {hi}])"
            ));
        }
        if !p.is_fixed() && (p.probability_below(hi) - p.probability_below(lo)) <= 0.0 {
            return Err("the truncation bounds cut off the whole distribution".to_string());
        }
        Ok(p)
    }
}
