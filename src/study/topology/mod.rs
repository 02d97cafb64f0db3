//! The topologies a study file may name (`[study] topology`) and, per topology, the
//! component sections it may contain: what the study validator accepts and the key
//! reference lists.
//!
//! Contract: a [`Topology`] is one of the trains valvetol can build. Its schema side is
//! here, one file per topology with its `sections()`; its builder side (typed parameters
//! read from a variant's values, and the builder that emits the network) is in
//! [`crate::model::topology`], one file per topology mirrored by name
//! (`study/topology/pushrod.rs` ↔ `model/topology/pushrod.rs`). A builder reads only
//! keys its topology's sections hold. The sections several trains share (contacts, valve
//! spring, camshaft bearing, valve clearance, lash adjuster) are in [`parts`], the
//! `[rotation]` and `[camshaft_drive]` sections in [`friction`]; the common `[cam]` and
//! `[gas]` sections are in [`crate::study::schema`]. A new topology is a new file on each
//! side and a line in [`Topology`].

pub mod desmodromic;
pub mod direct_acting;
pub mod finger_follower;
pub mod friction;
pub mod parts;
pub mod pushrod;
pub mod rocker_roller;

use crate::study::schema::SectionSpec;

/// A valve-train layout valvetol can build (`[study] topology`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Topology {
    /// Cam → bucket tappet → valve (seed 001, seed 003).
    DirectActing,
    /// Cam → roller → two-mass follower → rocker → valve (seed 000).
    RockerRoller,
    /// OHV: cam → lifter → pushrod → rocker → valve.
    Pushrod,
    /// Opening and closing cams and rockers, no spring (seed 002).
    Desmodromic,
    /// End-pivot roller finger follower (seed 004).
    FingerFollower,
}

impl Topology {
    /// Every topology, in the order the key reference lists them.
    pub const ALL: [Topology; 5] = [
        Topology::DirectActing,
        Topology::RockerRoller,
        Topology::Pushrod,
        Topology::Desmodromic,
        Topology::FingerFollower,
    ];

    /// The name a study file gives it.
    pub fn name(self) -> &'static str {
        match self {
            Topology::DirectActing => "direct_acting",
            Topology::RockerRoller => "rocker_roller",
            Topology::Pushrod => "pushrod",
            Topology::Desmodromic => "desmodromic",
            Topology::FingerFollower => "finger_follower",
        }
    }

    /// The topology a study file names, if it is one.
    pub fn from_name(name: &str) -> Option<Topology> {
        Topology::ALL.into_iter().find(|t| t.name() == name)
    }

    /// Every topology's name.
    pub fn names() -> Vec<&'static str> {
        Topology::ALL.iter().map(|t| t.name()).collect()
    }

    /// Its component sections (the `[cam]`, `[gas]` and `[study]` keys are common).
    pub fn sections(self) -> Vec<SectionSpec> {
        let mut sections = match self {
            Topology::DirectActing => direct_acting::sections(),
            Topology::RockerRoller => rocker_roller::sections(),
            Topology::Pushrod => pushrod::sections(),
            Topology::Desmodromic => desmodromic::sections(),
            Topology::FingerFollower => finger_follower::sections(),
        };
        // Seed 001: the camshaft drive torque, offered wherever a cam contact exists.
        sections.push(friction::drive_section());
        sections
    }
}

impl std::fmt::Display for Topology {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_key_reference_names_every_topology() {
        let (.., meaning) = crate::study::schema::OTHER_KEYS
            .iter()
            .find(|(section, key, ..)| (*section, *key) == ("study", "topology"))
            .expect("[study] topology in the key reference");
        for t in Topology::ALL {
            assert!(
                meaning.contains(&format!("`{t}`")),
                "{t} missing from `{meaning}`"
            );
        }
    }

    #[test]
    fn names_round_trip() {
        for t in Topology::ALL {
            assert_eq!(Topology::from_name(t.name()), Some(t));
            assert_eq!(t.to_string(), t.name());
        }
        assert_eq!(Topology::from_name("direct-acting"), None);
    }
}
