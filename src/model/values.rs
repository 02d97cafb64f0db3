//! One variant's parameter values in SI, keyed by the study's section and key names.
//!
//! Contract: [`Values`] is what the sampler hands to the topology builders: every key of
//! every section the study has (defaults filled in), converted to SI by the schema's
//! factor — so a key keeps its file name (`mass_g`, `clearance_mm`) while its value is in
//! kg, m, N/m, Pa. The builders never read it by string themselves: each reads it once
//! into its typed parameters (fields named with SI units, `mass_kg`, `clearance_m`) with
//! [`Values::section`], and a key the study does not hold is a [`MissingValue`] error,
//! never a silent NaN.

use std::collections::BTreeMap;

/// One variant's parameter values in SI, keyed `section.key` (the study's key names).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Values {
    /// `section.key` → SI value.
    pub map: BTreeMap<String, f64>,
    /// Sections present in the study.
    pub sections: Vec<String>,
}

/// A builder asked for a key the values do not hold: the schema of its topology lacks
/// it, or the section was left out (a programming error the study validator cannot
/// catch, reported instead of propagating NaN).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("no value for `[{section}] {key}`: the topology's schema does not define it")]
pub struct MissingValue {
    /// The section asked for.
    pub section: String,
    /// The key asked for.
    pub key: String,
}

impl Values {
    /// Whether an optional section was given.
    pub fn has(&self, section: &str) -> bool {
        self.sections.iter().any(|s| s == section)
    }

    /// The SI value of `[section] key`.
    ///
    /// # Errors
    /// [`MissingValue`] when the values do not hold the key.
    pub fn si(&self, section: &str, key: &str) -> Result<f64, MissingValue> {
        self.map
            .get(&format!("{section}.{key}"))
            .copied()
            .ok_or_else(|| MissingValue {
                section: section.into(),
                key: key.into(),
            })
    }

    /// A reader of one section's keys.
    pub fn section<'a>(&'a self, name: &'a str) -> SectionValues<'a> {
        SectionValues { values: self, name }
    }

    /// A reader of an optional section: `None` when the study leaves it out.
    pub fn optional_section<'a>(&'a self, name: &'a str) -> Option<SectionValues<'a>> {
        self.has(name).then(|| self.section(name))
    }
}

/// The keys of one section of [`Values`].
#[derive(Debug, Clone, Copy)]
pub struct SectionValues<'a> {
    values: &'a Values,
    name: &'a str,
}

impl SectionValues<'_> {
    /// The section's name.
    pub fn name(&self) -> &str {
        self.name
    }

    /// The SI value of `key` in this section.
    ///
    /// # Errors
    /// [`MissingValue`] when the values do not hold the key.
    pub fn si(&self, key: &str) -> Result<f64, MissingValue> {
        self.values.si(self.name, key)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_key_the_values_lack_is_an_error_naming_it() {
        let mut v = Values::default();
        v.map.insert("valve.mass_g".into(), 0.05);
        v.sections.push("valve".into());
        assert_eq!(v.section("valve").si("mass_g"), Ok(0.05));
        let e = v.section("valve").si("mass_kg").unwrap_err();
        assert_eq!(
            e.to_string(),
            "no value for `[valve] mass_kg`: the topology's schema does not define it"
        );
        assert!(v.optional_section("lash").is_none());
    }
}
