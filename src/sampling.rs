//! Variants: what each one draws, from a counter-based stream, placed by the study's
//! sampling plan, correlated by its copulas and, for a rare event, drawn from a proposal.
//!
//! Contract: variant `i` of a study with seed `s` takes, for each dimension — the
//! toleranced parameters in [`Study::tolerances`] order, then the eccentricity phase and
//! the profile-error phase — one uniform `u ∈ (0, 1)`, a function of (seed, index, plan)
//! alone, never of the backend, the batch size or how a run was split:
//! - `random` (default): `u` is the variant's own draw from its substream of ChaCha8 —
//!   stream `i`, word position fixed by the parameter's name — so it also does not depend
//!   on the number of samples or on which other tolerances the study has;
//! - `lhs`: `u = (π(i) + r)/N`, `π` a permutation of `0..N` keyed by the seed and the
//!   parameter's name ([`plan::lhs_stratum`]), `r` the variant's own draw: each of the
//!   N strata of each dimension holds exactly one variant. It depends on N = `samples`:
//!   the same index in a study of another size draws other values. Indices ≥ N (never
//!   drawn by a run) start a fresh hypercube per block of N;
//! - `sobol`: `u` = dimension `d` (the position above) of point `i` of an Owen-scrambled
//!   Sobol sequence ([`plan::sobol_point`]), its 2⁻²³ cell filled by the variant's own
//!   draw. At most [`crate::study::design::SOBOL_MAX_DIMENSIONS`] dimensions.
//!
//! Then, on the tolerances' uniforms and their independent normal scores `ζ = Φ⁻¹(u)`:
//! a `[rare_event]` proposal replaces each chosen score by `ζ' = η + s·ζ` and gives the
//! variant its likelihood-ratio weight `f/g = Π s·φ(ζ')/φ(ζ)` ([`VariantDraw::weight`];
//! exactly 1 without a proposal); a `[[correlation]]` group maps its scores to `L·ζ'`
//! (see [`copula`]); the uniforms `Φ(·)` go through each parameter's (truncated) inverse
//! CDF. Truncation is thus kept: every draw of the proposal lies in the parameter's
//! support. Ungrouped, `η` is the study's shift of that parameter; a group is taken
//! whole (every member scaled by `s`, the named shifts `δ_S` carried to the others as
//! conditional means `μ = R_{·S}R_SS⁻¹δ_S`, `η = L⁻¹μ`), so each parameter's score is
//! moved by its own shift and the weight depends on the shifted scores only.

pub mod copula;
pub mod plan;
pub mod variant;

use rand_chacha::rand_core::{RngCore, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::model::values::Values;
use crate::study::{SamplingPlan, Study, Tolerance};

/// One variant's draws.
#[derive(Debug, Clone, PartialEq)]
pub struct VariantDraw {
    /// Variant index.
    pub index: u64,
    /// Value of each tolerance in the study's unit, in [`Study::tolerances`] order.
    pub values: Vec<f64>,
    /// Phase of the camshaft eccentricity, rad.
    pub eccentricity_phase: f64,
    /// Phase of the profile error, rad.
    pub profile_phase: f64,
    /// Likelihood ratio f/g of the tolerances' density to the `[rare_event]` proposal's
    /// at this variant's draw; exactly 1 without a proposal.
    pub weight: f64,
}

/// Name of the eccentricity phase draw.
pub const ECCENTRICITY_PHASE: &str = "cam.eccentricity_phase";
/// Name of the profile-error phase draw.
pub const PROFILE_PHASE: &str = "cam.profile_phase";

/// FNV-1a: a stable hash of a parameter's name (its substream).
fn name_hash(name: &str) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in name.bytes() {
        h ^= b as u64;
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

/// The uniform number in (0, 1) that variant `index` draws for `name`.
pub fn uniform(seed: u64, index: u64, name: &str) -> f64 {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(index);
    // 2^32 words per parameter slot: each slot is far longer than one draw needs.
    rng.set_word_pos(((name_hash(name) & 0xFFFF_FFFF) as u128) << 32);
    let bits = rng.next_u64() >> 11;
    (bits as f64 + 0.5) * (1.0 / (1u64 << 53) as f64)
}

/// The plan's uniform for dimension `dimension` (named `name`) of variant `index`.
pub fn plan_uniform(
    plan: SamplingPlan,
    seed: u64,
    samples: u64,
    index: u64,
    dimension: usize,
    name: &str,
) -> f64 {
    let own = uniform(seed, index, name);
    match plan {
        SamplingPlan::Random => own,
        SamplingPlan::Lhs => {
            let n = samples.max(1);
            let key = plan::mix(seed ^ plan::mix(name_hash(name) ^ plan::mix(index / n)));
            (plan::lhs_stratum(index % n, n, key) as f64 + own) / n as f64
        }
        SamplingPlan::Sobol => {
            plan::sobol_point(index, dimension as u32, seed) + own * plan::SOBOL_CELL
        }
    }
}

/// How each toleranced parameter's normal score is changed by the proposal.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Proposal {
    scale: f64,
    shift: f64,
}

/// A study's sampling design made ready to draw variants one index at a time.
#[derive(Debug, Clone)]
pub struct Sampler {
    plan: SamplingPlan,
    seed: u64,
    samples: u64,
    tolerances: Vec<Tolerance>,
    /// Per tolerance: its proposal, if it is drawn from one.
    proposal: Vec<Option<Proposal>>,
    /// Per group: positions in `tolerances` and the Cholesky factor.
    groups: Vec<(Vec<usize>, Vec<Vec<f64>>)>,
}

impl Sampler {
    /// The sampler of `study` for its `tolerances` (normally [`Study::tolerances`]).
    /// The design was validated with the study, so every name resolves and every
    /// matrix has its factor; a name that does not (a hand-edited `Study`) is ignored.
    pub fn new(study: &Study, tolerances: &[Tolerance]) -> Sampler {
        let pos = |p: &str| tolerances.iter().position(|t| t.path == p);
        let re = study.design.rare_event.as_ref();
        let chosen = |path: &str| {
            re.is_some_and(|r| r.params.is_empty() || r.params.iter().any(|p| p == path))
        };
        let target_shift = |path: &str| re.and_then(|r| r.shift.get(path).copied()).unwrap_or(0.0);
        let mut proposal: Vec<Option<Proposal>> = tolerances
            .iter()
            .map(|t| {
                chosen(&t.path).then(|| Proposal {
                    scale: re.map_or(1.0, |r| r.scale),
                    shift: target_shift(&t.path),
                })
            })
            .collect();
        let mut groups = Vec::new();
        for g in &study.design.correlations {
            let Some(idx) = g
                .params
                .iter()
                .map(|p| pos(p))
                .collect::<Option<Vec<usize>>>()
            else {
                continue;
            };
            let Some(l) = g.cholesky() else {
                continue;
            };
            // The proposal takes a group whole: every member widened by `scale`, and
            // the chosen members' score shifts δ_S carried to the others as their
            // conditional means μ = R_{·S} R_SS⁻¹ δ_S; on the independent scores that is
            // the shift η = L⁻¹μ. The weight then depends on the chosen scores alone.
            let in_s: Vec<usize> = (0..idx.len()).filter(|&k| chosen(&g.params[k])).collect();
            if let (Some(r), false) = (re, in_s.is_empty()) {
                let delta: Vec<f64> = in_s.iter().map(|&k| target_shift(&g.params[k])).collect();
                let mu = copula::conditional_shift(&g.matrix, &in_s, &delta);
                let eta = copula::solve_lower(&l, &mu);
                for (k, &i) in idx.iter().enumerate() {
                    proposal[i] = Some(Proposal {
                        scale: r.scale,
                        shift: eta[k],
                    });
                }
            }
            groups.push((idx, l));
        }
        Sampler {
            plan: study.design.plan,
            seed: study.seed,
            samples: study.samples,
            tolerances: tolerances.to_vec(),
            proposal,
            groups,
        }
    }

    /// Draws variant `index`.
    pub fn draw(&self, index: u64) -> VariantDraw {
        let t = self.tolerances.len();
        let u =
            |d: usize, name: &str| plan_uniform(self.plan, self.seed, self.samples, index, d, name);
        let mut uniforms: Vec<f64> = self
            .tolerances
            .iter()
            .enumerate()
            .map(|(d, tol)| u(d, &tol.path))
            .collect();
        let mut weight = 1.0;
        let transformed = self.proposal.iter().any(Option::is_some) || !self.groups.is_empty();
        if transformed {
            // Independent normal scores of the plan's uniforms, through the proposal.
            let mut z: Vec<f64> = uniforms.iter().map(|u| copula::normal_score(*u)).collect();
            let mut ln_w = 0.0;
            for (zi, p) in z.iter_mut().zip(&self.proposal) {
                if let Some(p) = p {
                    let zeta = *zi;
                    *zi = p.shift + p.scale * zeta;
                    // f/g with f = φ(z), g = φ((z − η)/s)/s = φ(ζ)/s.
                    ln_w += p.scale.ln() + copula::ln_pdf(*zi) - copula::ln_pdf(zeta);
                }
            }
            weight = ln_w.exp();
            for (idx, l) in &self.groups {
                let zg: Vec<f64> = idx.iter().map(|&i| z[i]).collect();
                for (&i, zc) in idx.iter().zip(copula::correlate(l, &zg)) {
                    z[i] = zc;
                }
            }
            uniforms = z.iter().map(|z| copula::uniform_of_score(*z)).collect();
        }
        let values = self
            .tolerances
            .iter()
            .zip(&uniforms)
            .map(|(tol, u)| tol.param.quantile(*u))
            .collect();
        let tau = 2.0 * std::f64::consts::PI;
        VariantDraw {
            index,
            values,
            eccentricity_phase: tau * u(t, ECCENTRICITY_PHASE),
            profile_phase: tau * u(t + 1, PROFILE_PHASE),
            weight,
        }
    }

    /// The plan as recorded in `summary.json` (so runs and shards can be checked to be
    /// parts of the same plan).
    pub fn describe(&self, study: &Study) -> serde_json::Value {
        let mut dims: Vec<&str> = self.tolerances.iter().map(|t| t.path.as_str()).collect();
        dims.push(ECCENTRICITY_PHASE);
        dims.push(PROFILE_PHASE);
        serde_json::json!({
            "plan": self.plan.as_str(),
            "seed": self.seed,
            "plan_samples": self.samples,
            "dimensions": dims,
            "correlations": study.design.correlations,
            "rare_event": study.design.rare_event,
            "weighted": study.design.rare_event.is_some(),
        })
    }
}

/// Draws variant `index` (builds a [`Sampler`]; draw many through one instead).
pub fn draw(study: &Study, tolerances: &[Tolerance], index: u64) -> VariantDraw {
    Sampler::new(study, tolerances).draw(index)
}

/// The nominal values with the variant's draws put in, in SI.
pub fn variant_values(nominal: &Values, tolerances: &[Tolerance], draw: &VariantDraw) -> Values {
    let mut v = nominal.clone();
    for (t, x) in tolerances.iter().zip(&draw.values) {
        v.map.insert(t.path.clone(), x * t.spec.to_si);
    }
    v
}

/// The pick-freeze design of a Sobol analysis with `base` rows (Saltelli 2010): the rows
/// of A, then of B, then of each `A_B^(i)` (A with tolerance i taken from B), `base`
/// draws each, `(d + 2)·base` in all. A and B draw from their own names
/// (`sobol.A.<path>`, `sobol.B.<path>`), so the design's variants are independent of
/// the Monte-Carlo variants of the same index and never among them; the phases of the
/// cam errors are drawn per row like the tolerances (A's in `A_B^(i)`). `index` is the
/// row.
pub fn sobol_design(study: &Study, tolerances: &[Tolerance], base: u64) -> Vec<VariantDraw> {
    let tau = 2.0 * std::f64::consts::PI;
    let matrix = |m: &str, row: u64| -> (Vec<f64>, f64, f64) {
        let u = |name: &str| uniform(study.seed, row, &format!("sobol.{m}.{name}"));
        (
            tolerances
                .iter()
                .map(|t| t.param.quantile(u(&t.path)))
                .collect(),
            tau * u(ECCENTRICITY_PHASE),
            tau * u(PROFILE_PHASE),
        )
    };
    let make = |index: u64, (values, e, p): (Vec<f64>, f64, f64)| VariantDraw {
        index,
        values,
        eccentricity_phase: e,
        profile_phase: p,
        // The design samples the tolerances themselves: no proposal, no weight.
        weight: 1.0,
    };
    let mut out = Vec::with_capacity((tolerances.len() + 2) * base as usize);
    out.extend((0..base).map(|j| make(j, matrix("A", j))));
    out.extend((0..base).map(|j| make(j, matrix("B", j))));
    for i in 0..tolerances.len() {
        out.extend((0..base).map(|j| {
            let (mut a, e, p) = matrix("A", j);
            a[i] = matrix("B", j).0[i];
            make(j, (a, e, p))
        }));
    }
    out
}
