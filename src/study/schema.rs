//! The keys a study file may hold, with units, defaults and meaning.
//!
//! Contract: one table per section lists every numeric key the section accepts: its unit
//! (in the key's name, as engineers write it), the factor to SI, the rule its values must
//! obey, its default, and whether it may carry a tolerance. The parser, the validator and
//! the key reference in `studies/README.md` (`valvetol keys`) all read these tables, so
//! they cannot disagree. The sections of each topology's components are in
//! [`crate::study::topology`], one file per topology (mirrored by name by its builder in
//! `crate::model::topology`); the common `[cam]` and `[gas]` sections are here.

use crate::study::topology::Topology;

/// What a numeric value must satisfy.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Rule {
    /// Strictly positive (masses, stiffnesses, radii).
    Positive,
    /// Zero or positive (damping, clearance, preload).
    NonNegative,
    /// Within `[lo, hi]`.
    Range(f64, f64),
}

impl Rule {
    /// True when `x` obeys the rule.
    pub fn admits(&self, x: f64) -> bool {
        x.is_finite()
            && match *self {
                Rule::Positive => x > 0.0,
                Rule::NonNegative => x >= 0.0,
                Rule::Range(lo, hi) => (lo..=hi).contains(&x),
            }
    }

    /// What the rule expects, in words.
    pub fn expectation(&self) -> String {
        match *self {
            Rule::Positive => "a value > 0".into(),
            Rule::NonNegative => "a value ≥ 0".into(),
            Rule::Range(lo, hi) => format!("a value in [{lo}, {hi}]"),
        }
    }
}

/// One numeric key.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ParamSpec {
    /// Key as written in the file.
    pub key: &'static str,
    /// Unit as written (for messages and docs).
    pub unit: &'static str,
    /// Factor from the file's unit to SI.
    pub to_si: f64,
    /// Constraint on every value the parameter can take.
    pub rule: Rule,
    /// Default when absent; `None` = required.
    pub default: Option<f64>,
    /// Whether a distribution is allowed (false: geometry fixed by the drawing).
    pub tolerable: bool,
    /// Meaning, for the key reference.
    pub doc: &'static str,
}

/// One section of numeric keys.
#[derive(Debug, Clone, PartialEq)]
pub struct SectionSpec {
    /// Section name, `[name]`.
    pub name: &'static str,
    /// What the section describes.
    pub doc: &'static str,
    /// Whether the section may be left out entirely (its element is then absent).
    pub optional: bool,
    /// Its keys.
    pub params: Vec<ParamSpec>,
}

/// A key that may carry a tolerance.
pub const fn p(
    key: &'static str,
    unit: &'static str,
    to_si: f64,
    rule: Rule,
    default: Option<f64>,
    doc: &'static str,
) -> ParamSpec {
    ParamSpec {
        key,
        unit,
        to_si,
        rule,
        default,
        tolerable: true,
        doc,
    }
}

/// A key fixed by the drawing (no tolerance).
pub const fn fixed(
    key: &'static str,
    unit: &'static str,
    to_si: f64,
    rule: Rule,
    default: Option<f64>,
    doc: &'static str,
) -> ParamSpec {
    ParamSpec {
        key,
        unit,
        to_si,
        rule,
        default,
        tolerable: false,
        doc,
    }
}

/// The `[cam]` section's numeric keys (law, table_file and profile_error_order are read apart).
pub fn cam_section() -> SectionSpec {
    SectionSpec {
        name: "cam",
        doc: "cam lobe geometry, material and its manufacturing errors",
        optional: false,
        params: vec![
            fixed("base_radius_mm", "mm", 1e-3, Rule::Positive, None, "base-circle radius"),
            fixed("lift_mm", "mm", 1e-3, Rule::Positive, None, "total lift at the follower, ramps included"),
            fixed("open_deg", "deg", 1.0, Rule::Range(0.0, 360.0), Some(90.0), "cam angle where the event starts"),
            fixed("rise_deg", "deg", 1.0, Rule::Range(0.0, 360.0), None, "duration of the main rise"),
            fixed("dwell_top_deg", "deg", 1.0, Rule::Range(0.0, 360.0), Some(0.0), "dwell at full lift"),
            fixed("return_deg", "deg", 1.0, Rule::Range(0.0, 360.0), None, "duration of the main return"),
            fixed("opening_ramp_mm", "mm", 1e-3, Rule::NonNegative, Some(0.0), "height of the opening ramp"),
            fixed("opening_ramp_deg", "deg", 1.0, Rule::NonNegative, Some(0.0), "duration of the opening ramp"),
            fixed("closing_ramp_mm", "mm", 1e-3, Rule::NonNegative, Some(0.0), "height of the closing ramp"),
            fixed("closing_ramp_deg", "deg", 1.0, Rule::NonNegative, Some(0.0), "duration of the closing ramp"),
            fixed("width_mm", "mm", 1e-3, Rule::Positive, None, "lobe width W of the line contact (Hertz stress)"),
            fixed("youngs_modulus_gpa", "GPa", 1e9, Rule::Positive, Some(205.0), "cam material Young's modulus"),
            fixed("poisson_ratio", "-", 1.0, Rule::Range(0.0, 0.5), Some(0.3), "cam material Poisson ratio"),
            fixed(
                "follower_youngs_modulus_gpa",
                "GPa",
                1e9,
                Rule::Positive,
                Some(205.0),
                "follower material Young's modulus",
            ),
            fixed("follower_poisson_ratio", "-", 1.0, Rule::Range(0.0, 0.5), Some(0.3), "follower Poisson ratio"),
            p(
                "eccentricity_um",
                "µm",
                1e-6,
                Rule::NonNegative,
                Some(0.0),
                "camshaft eccentricity (runout) magnitude e; its phase is drawn uniformly per variant (seed 000, eqs 9–10)",
            ),
            p(
                "profile_tolerance_um",
                "µm",
                1e-6,
                Rule::NonNegative,
                Some(0.0),
                "profile tolerance t_p: error (t_p/3)·sin(nθ + φ), φ drawn uniformly per variant (seed 000, eq 11)",
            ),
        ],
    }
}

/// The optional `[gas]` section's numeric keys (any topology): gas force on the valve
/// head from a cylinder-pressure table (`pressure_table`, or `crank_deg` and
/// `pressure_bar`, are read apart). Conventions in [`crate::model::gas`].
pub fn gas_section() -> SectionSpec {
    SectionSpec {
        name: "gas",
        doc: "gas force (p_cyl − p_port)·π d²/4 on the valve head, closing it; cylinder pressure from a table over crank angle",
        optional: true,
        params: vec![
            p(
                "valve_head_diameter_mm",
                "mm",
                1e-3,
                Rule::Positive,
                None,
                "diameter d the pressure difference acts on (the valve head)",
            ),
            fixed(
                "port_pressure_bar",
                "bar",
                1e5,
                Rule::NonNegative,
                Some(1.0),
                "absolute pressure behind the head (intake or exhaust port)",
            ),
            fixed(
                "peak_lift_crank_deg",
                "deg",
                1.0,
                Rule::Range(0.0, 720.0),
                None,
                "crank angle (after firing TDC, 0–720) at which the cam is at its peak lift (middle of a top dwell); the camshaft turns at half crank speed",
            ),
        ],
    }
}

/// The component sections of the topology named `topology`, or `None` for a name that
/// is no topology (each topology's sections are in [`crate::study::topology`]).
pub fn topology_sections(topology: &str) -> Option<Vec<SectionSpec>> {
    Topology::from_name(topology).map(Topology::sections)
}

/// Non-numeric and `[study]` keys, for the reference: (section, key, type, default, meaning).
pub const OTHER_KEYS: [(&str, &str, &str, &str, &str); 38] = [
    ("study", "name", "string", "required", "study title shown in every output"),
    ("study", "description", "string", "none", "free text"),
    ("study", "topology", "string", "required", "`direct_acting`, `rocker_roller`, `pushrod`, `desmodromic` or `finger_follower`"),
    ("study", "samples", "integer or \"auto\"", "\"auto\" with criteria (1000 without; with sampling = \"lhs\" the most the criteria need, at least 1000)", "number of variants; `\"auto\"`: rounds doubling from initial_samples until every criterion is decided or max_samples is reached; left out with criteria it is `\"auto\"` with max_samples raised to the most any criterion needs before it can PASS (`valvetol check` names it)"),
    ("study", "max_samples", "integer", "100000", "with samples = \"auto\": the most variants the run may take"),
    ("study", "initial_samples", "integer", "256", "with samples = \"auto\": variants of the first round"),
    ("study", "seed", "integer", "1", "seed of every variant's random stream"),
    ("study", "camshaft_rpm", "number, array or { from, to, step }", "—", "camshaft speeds (give this or engine_rpm)"),
    ("study", "engine_rpm", "number, array or { from, to, step }", "—", "engine speeds; camshaft = engine / 2"),
    ("study", "revolutions", "integer", "3", "camshaft revolutions simulated per variant and speed"),
    ("study", "settling_revolutions", "integer", "2", "leading revolutions discarded (start-up transient)"),
    ("study", "backend", "string", "auto", "`cpu`, `gpu` or `auto`"),
    ("study", "step_us", "number", "from the highest natural frequency", "integration step override, µs, in [0.01, 1000]; at most 2e6 steps per revolution"),
    ("study", "orders", "integer", "12", "camshaft orders of valve acceleration reported"),
    ("study", "confidence", "number", "0.95", "confidence of reported intervals and default of criteria"),
    ("study", "overspeed_engine_rpm", "number", "none", "engine speed within the study's speeds: the summary gives P(jump speed ≤ it) from each variant's jump speed across the speeds"),
    ("study", "sampling", "string", "random", "`random` (independent draws), `lhs` (Latin hypercube) or `sobol` (Owen-scrambled Sobol): how the variants' uniforms are placed"),
    ("study", "history_camshaft_rpm", "number or array", "every speed when the study has at most 3, else the speeds with the smallest and the highest peak cam-contact force and the highest speed", "speeds (of the study's) whose time histories the run records for the report; or `history_engine_rpm`"),
    ("study", "history_engine_rpm", "number or array", "—", "as history_camshaft_rpm, in engine rpm (= 2 × camshaft)"),
    ("study", "history_band_variants", "integer", "64", "variants, evenly spread over the sample, whose P1–P99 band the time histories draw (0: no band)"),
    ("sensitivity", "method", "string", "none", "`sobol`: first-order and total Sobol indices from a pick-freeze design run beside the Monte-Carlo variants"),
    ("sensitivity", "base_samples", "integer", "256", "rows N of the design: (tolerances + 2) × N extra variants per speed"),
    ("cam", "law", "string", "required", "`cycloidal`, `polynomial_345` or `table`"),
    ("cam", "table_file", "string", "—", "with law = \"table\": CSV `angle_deg, lift_mm`; a relative path is resolved against the study's folder; a regular file of at most 16 MiB"),
    ("cam", "profile_error_order", "integer", "30", "harmonic number n of the profile error (seed 000, eq 11)"),
    ("gas", "pressure_table", "string", "—", "CSV `crank_deg, pressure_bar` beside the study (resolved against its folder; at most 16 MiB): absolute cylinder pressure over one 720° cycle, 0° = firing TDC (give this or the two arrays)"),
    ("gas", "crank_deg, pressure_bar", "arrays of numbers", "—", "the same table inline: crank angles (strictly increasing, covering 720°) and absolute pressures, bar"),
    ("criteria", "name", "string", "required", "title of the criterion"),
    ("criteria", "event / metric", "string", "one required", "an event (`…_loss`, `valve_bounce`) whose probability is judged, or a metric whose quantile is judged"),
    ("criteria", "quantile", "number", "0.99865", "probability level of the judged quantile (metric criteria)"),
    ("criteria", "below / above, confidence, camshaft_rpm / engine_rpm", "number", "one of below/above required; confidence from [study]; all speeds", "the limit, the confidence of the verdict, the speeds it applies to (either convention: engine = 2 × camshaft)"),
    ("correlation", "params", "array of \"section.key\"", "required", "two or more toleranced parameters correlated through their normal scores"),
    ("correlation", "matrix / coefficient", "array of arrays / number", "one required", "the normal-score correlation matrix (symmetric, unit diagonal, positive definite), or for two parameters the coefficient ρ"),
    ("rare_event", "method", "string", "required", "`importance`: variants drawn from a proposal, each weighted f/g"),
    ("rare_event", "event", "string", "cam_contact_loss", "the event whose probability is estimated"),
    ("rare_event", "scale", "number in [1, 10]", "1", "factor on the normal-score sd of each proposal parameter"),
    ("rare_event", "shift", "{ \"section.key\" = sd, … }", "none", "shift of a parameter's normal score in the proposal, in sd"),
    ("rare_event", "params", "array of \"section.key\"", "all toleranced", "parameters drawn from the proposal"),
];

/// The key reference in Markdown: every key of every section, its unit, default, whether
/// it may carry a tolerance, and its meaning. `studies/README.md` embeds this text.
pub fn key_reference() -> String {
    let mut s = String::new();
    s += "### [study], [cam] text keys, [[criteria]], [[correlation]], [rare_event]\n\n| section | key | type | default | meaning |\n|---|---|---|---|---|\n";
    for (sec, key, ty, def, doc) in OTHER_KEYS {
        s += &format!("| {sec} | `{key}` | {ty} | {def} | {doc} |\n");
    }
    let table = |spec: &SectionSpec| {
        let mut t = format!(
            "\n### [{}]{} — {}\n\n| key | unit | default | tolerance | meaning |\n|---|---|---|---|---|\n",
            spec.name,
            if spec.optional { " (optional)" } else { "" },
            spec.doc
        );
        for p in &spec.params {
            let def = match p.default {
                None => "required".to_string(),
                Some(d) if d.is_nan() => "= damping_n_s_per_m".to_string(),
                Some(d) => format!("{d}"),
            };
            t += &format!(
                "| `{}` | {} | {} | {} | {} |\n",
                p.key,
                p.unit,
                def,
                if p.tolerable { "yes" } else { "fixed" },
                p.doc
            );
        }
        t
    };
    s += &table(&cam_section());
    s += &table(&gas_section());
    for topo in Topology::ALL {
        s += &format!("\n## Topology `{topo}`\n");
        for spec in topo.sections() {
            s += &table(&spec);
        }
    }
    s
}
