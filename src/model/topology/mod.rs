//! Topology builders: a study's components (in SI, one variant's values) → a [`Network`].
//!
//! Contract: a [`Topology`] is one of the trains valvetol can build. Its schema side —
//! the sections a study file may contain for it, which the study validator checks — is
//! [`crate::study::topology`]; this side builds the network. Each topology is one file on
//! each side, mirrored by name (`study/topology/pushrod.rs` ↔ `model/topology/pushrod.rs`):
//! here its typed parameters (read once per variant from [`Values`], SI units in the field
//! names; a key its schema lacks is a [`MissingValue`] error, never NaN) and its builder,
//! which emits coordinates (positive in the valve-opening direction) and elements. The
//! parts several trains share (contacts, valve spring, camshaft bearing, lash adjuster,
//! gas force) are in [`parts`]. A new topology is a new file on each side and a line in
//! [`Topology`], never a change to an integrator or the shader. Sign convention: a
//! deflection is positive in compression and its force acts on each term's coordinate as
//! `−c·F` (see [`super::network`]).

pub mod desmodromic;
pub mod direct_acting;
pub mod finger_follower;
pub mod parts;
pub mod pushrod;
pub mod rocker_roller;

use super::network::Network;
use super::values::{MissingValue, Values};
pub use crate::study::topology::Topology;

impl Topology {
    /// Builds its network from one variant's values, with the `[gas]` force when the
    /// study has one.
    ///
    /// # Errors
    /// [`MissingValue`] for a key a builder reads that its schema lacks.
    pub fn build(self, v: &Values) -> Result<Network, MissingValue> {
        let mut net = match self {
            Topology::DirectActing => {
                let mut net = direct_acting::build(&direct_acting::Params::read(v)?);
                // Seed 001: tappet and valve rotation, appended after every other element.
                if v.has("rotation") {
                    super::friction::add_rotation(&mut net, v)?;
                }
                net
            }
            Topology::RockerRoller => rocker_roller::build(&rocker_roller::Params::read(v)?),
            Topology::Pushrod => pushrod::build(&pushrod::Params::read(v)?),
            Topology::Desmodromic => desmodromic::build(&desmodromic::Params::read(v)?),
            Topology::FingerFollower => finger_follower::build(&finger_follower::Params::read(v)?),
        };
        if v.has("gas") {
            parts::add_gas_force(&mut net, v)?;
        }
        if v.has("camshaft_drive") {
            net.cam_drive = Some(super::friction::cam_drive(v, &net)?);
        }
        Ok(net)
    }

    /// How many coordinates it has besides the valve spring's coil masses (for the
    /// coordinate-limit check of `coil_masses`).
    ///
    /// # Errors
    /// As [`Topology::build`].
    pub fn coordinates_without_coils(self, v: &Values) -> Result<usize, MissingValue> {
        let mut v = v.clone();
        if v.map.contains_key("valve_spring.coil_masses") {
            v.map.insert("valve_spring.coil_masses".into(), 0.0);
        }
        Ok(self.build(&v)?.coordinates.len())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The values of a study that gives every section of `t` (optional ones included,
    /// except `leave_out`) with every key at its default, or 1 (in the file's unit) where
    /// the key has none — and 0 for the valve spring's rate, so its wire geometry is read.
    fn schema_values(t: Topology, leave_out: &[&str]) -> Values {
        let mut v = Values::default();
        let mut sections = t.sections();
        sections.push(crate::study::schema::cam_section());
        sections.push(crate::study::schema::gas_section());
        for s in sections.iter().filter(|s| !leave_out.contains(&s.name)) {
            v.sections.push(s.name.into());
            for p in &s.params {
                let x = match (s.name, p.key) {
                    ("valve_spring", "rate_n_per_mm") => 0.0,
                    ("valve_spring", "wire_diameter_mm" | "mean_diameter_mm" | "active_coils") => {
                        2.0
                    }
                    _ => p.default.unwrap_or(1.0),
                };
                v.map.insert(format!("{}.{}", s.name, p.key), x * p.to_si);
            }
        }
        v
    }

    #[test]
    fn every_key_a_builder_reads_is_in_its_schema() {
        for t in Topology::ALL {
            let net = t
                .build(&schema_values(t, &[]))
                .unwrap_or_else(|e| panic!("{t}: {e}"));
            assert_eq!(net.topology, t.name());
            assert!(net.elements.iter().any(|e| e.name == "gas_force"), "{t}");
        }
        // The finger's mechanical pivot is read only without a lash adjuster.
        let t = Topology::FingerFollower;
        let net = t
            .build(&schema_values(t, &["lash_adjuster"]))
            .unwrap_or_else(|e| panic!("{t}: {e}"));
        assert!(net.elements.iter().any(|e| e.name == "pivot"));
    }

    #[test]
    fn a_key_missing_from_the_values_is_an_error_naming_it() {
        let t = Topology::DirectActing;
        let mut v = schema_values(t, &[]);
        v.map.remove("stem_contact.damping_depth_um");
        let e = t.build(&v).unwrap_err();
        assert_eq!(
            (e.section.as_str(), e.key.as_str()),
            ("stem_contact", "damping_depth_um")
        );
    }
}
