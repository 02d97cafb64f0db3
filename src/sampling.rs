//! Variants: what each one draws, from a counter-based stream.
//!
//! Contract: variant `i` of a study with seed `s` draws every toleranced parameter from
//! its own substream of ChaCha8 — stream `i`, word position fixed by the parameter's name
//! — so a variant's values depend only on (seed, index, parameter name): never on the
//! backend, the batch size, how a run was split, the number of samples, or which other
//! tolerances the study has. Each parameter takes one uniform `u ∈ (0, 1)` and maps it
//! through its (truncated) inverse CDF.

use rand_chacha::rand_core::{RngCore, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::model::topology::Values;
use crate::study::{Study, Tolerance};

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

/// Draws variant `index`.
pub fn draw(study: &Study, tolerances: &[Tolerance], index: u64) -> VariantDraw {
    let values = tolerances
        .iter()
        .map(|t| t.param.quantile(uniform(study.seed, index, &t.path)))
        .collect();
    let tau = 2.0 * std::f64::consts::PI;
    VariantDraw {
        index,
        values,
        eccentricity_phase: tau * uniform(study.seed, index, ECCENTRICITY_PHASE),
        profile_phase: tau * uniform(study.seed, index, PROFILE_PHASE),
    }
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
