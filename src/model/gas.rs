//! Cylinder pressure against crank angle, timed against the cam.
//!
//! Contract: a [`GasLoad`] places the study's validated cylinder-pressure table (a
//! [`CylinderPressure`], read and checked with the study: `crate::study::gas`, where its
//! periodic linear interpolation is described) on the cam: it turns a cam angle θ of the
//! model's frame into a crank angle φ and returns the pressure difference across the
//! valve head, `Δp = p_cyl(φ) − p_port` (Pa), which the excitation table carries and
//! the gas-force element ([`super::network::GasLaw`]) multiplies by its area.
//!
//! Conventions (written for the study author in `studies/README.md`):
//! - crank angle φ in degrees, 0 at top dead centre of the compression stroke (firing
//!   TDC), increasing with rotation; one cycle is 720° (seed 004, fig. 8 uses this origin);
//! - the camshaft turns at half the crank speed, so `φ = φ_peak + 2·(θ − θ_peak)` where
//!   θ_peak is the cam angle of the cam's peak lift and φ_peak the crank angle the study
//!   gives for it (`[gas] peak_lift_crank_deg`, e.g. about 460° for an intake valve whose
//!   peak lift is 100° after the gas-exchange TDC at 360°);
//! - pressures are absolute, in bar in the study, Pa here.

use std::f64::consts::PI;

use super::cam::CamProfile;
pub use crate::study::gas::{CylinderPressure, TableError, CYCLE_DEG};

/// The pressure table placed on the cam.
#[derive(Debug, Clone, PartialEq)]
pub struct GasLoad {
    /// Cylinder pressure over the cycle.
    pub pressure: CylinderPressure,
    /// Absolute pressure behind the valve head (intake or exhaust port), Pa.
    pub port_pressure: f64,
    /// Crank angle at the cam's peak lift, deg after firing TDC.
    pub peak_lift_crank_deg: f64,
    /// Cam angle of the cam's peak lift in the model's frame, rad.
    pub peak_lift_cam_rad: f64,
}

impl GasLoad {
    /// Places `pressure` on `cam`: the cam's peak lift (the middle of its top dwell where
    /// it has one) is at crank angle `peak_lift_crank_deg`.
    pub fn new(
        pressure: CylinderPressure,
        port_pressure: f64,
        peak_lift_crank_deg: f64,
        cam: &CamProfile,
    ) -> GasLoad {
        GasLoad {
            pressure,
            port_pressure,
            peak_lift_crank_deg,
            peak_lift_cam_rad: peak_lift_angle(cam),
        }
    }

    /// Crank angle (deg, in [0, 720)) at cam angle `theta` (rad).
    pub fn crank_angle_deg(&self, theta: f64) -> f64 {
        (self.peak_lift_crank_deg + 2.0 * (theta - self.peak_lift_cam_rad).to_degrees())
            .rem_euclid(CYCLE_DEG)
    }

    /// Pressure difference across the valve head at cam angle `theta`, Pa: positive
    /// pushes the valve onto its seat.
    pub fn pressure_difference(&self, theta: f64) -> f64 {
        self.pressure.at(self.crank_angle_deg(theta)) - self.port_pressure
    }
}

/// Cam angle (rad, in [0, 2π)) of the cam's peak lift: the middle of the samples within
/// 1e-9 of the largest lift on a 0.01° grid (a dwell at the top gives its middle; a cam
/// with one peak gives the peak to 0.005°, 0.01° of crank).
pub fn peak_lift_angle(cam: &CamProfile) -> f64 {
    const N: usize = 36_000;
    let lifts: Vec<f64> = (0..N)
        .map(|i| cam.evaluate(i as f64 * 2.0 * PI / N as f64).lift)
        .collect();
    let max = lifts.iter().fold(f64::NEG_INFINITY, |m, x| m.max(*x));
    let near = |h: f64| h >= max - 1e-9 * max.abs().max(1e-12);
    // The top is one run of samples; it may wrap through angle 0.
    let first = lifts.iter().position(|h| near(*h)).unwrap_or(0);
    let mut start = first;
    while near(lifts[(start + N - 1) % N]) && (start + N - 1) % N != first {
        start = (start + N - 1) % N;
    }
    let mut len = 0;
    while len < N && near(lifts[(start + len) % N]) {
        len += 1;
    }
    let mid = start as f64 + 0.5 * (len.max(1) - 1) as f64;
    (mid * 2.0 * PI / N as f64).rem_euclid(2.0 * PI)
}
