//! Static equilibrium and modal analysis of a network (nalgebra).
//!
//! Contract: [`equilibrium`] finds the deviations `u` at which every coordinate's static
//! forces balance for a given cam state (Newton's method on the tangent stiffness, with a
//! backtracking line search, contacts one-sided); [`modes`] linearises the network about
//! that state with every contact closed (DESIGN §1, modal analysis) and returns the
//! natural frequencies from `M^-1/2 K M^-1/2` with the dominant coordinates of each mode.
//! The forces and tangent stiffnesses are the element laws of [`super::law`], the ones
//! the integrators step.

use nalgebra::{DMatrix, DVector, SymmetricEigen};
use serde::Serialize;

use super::law::{Contact, Gas, Spring};
use super::network::{ElementLaw, Network, Projection, Role};

/// The cam state an element deflection is evaluated at.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CamState {
    /// Lift, m.
    pub lift: f64,
    /// cos of the pressure angle.
    pub cos_pressure: f64,
    /// sin of the pressure angle.
    pub sin_pressure: f64,
    /// Pressure difference across the valve head, Pa (loads the gas-force elements).
    pub gas_pressure: f64,
}

impl CamState {
    /// On the base circle: no lift, no pressure angle, no gas pressure.
    pub const BASE_CIRCLE: CamState = CamState {
        lift: 0.0,
        cos_pressure: 1.0,
        sin_pressure: 0.0,
        gas_pressure: 0.0,
    };

    fn projection(&self, p: Projection) -> f64 {
        match p {
            Projection::One => 1.0,
            Projection::CosPressureAngle => self.cos_pressure,
            Projection::SinPressureAngle => self.sin_pressure,
        }
    }
}

/// An element's deflection (m) for deviations `u` (DESIGN §1: `δ = Σ c u + E h − g`).
pub fn deflection(net: &Network, element: usize, u: &[f64], cam: &CamState) -> f64 {
    let e = &net.elements[element];
    let mut d = -e.gap;
    for t in &e.terms {
        d += t.coefficient * cam.projection(t.projection) * u[t.coordinate];
    }
    let [e1, ec, es] = e.kinematic_excitation(&net.coordinates);
    d + (e1 + ec * cam.cos_pressure + es * cam.sin_pressure) * cam.lift
}

fn static_force(net: &Network, element: usize, delta: f64, cam: &CamState) -> (f64, f64) {
    match net.elements[element].law {
        // At rest: no deflection rate, so no damping force.
        ElementLaw::Spring(s) => (Spring::of(&s).elastic_force(delta), s.stiffness),
        ElementLaw::Contact(c) => {
            let c = Contact::of(&c);
            (c.elastic_force(delta), c.tangent_stiffness(delta))
        }
        // An external load: force from the cam state, no stiffness.
        ElementLaw::Gas(g) => (Gas::of(&g).force(cam.gas_pressure), 0.0),
        // At rest the chamber sits at its flow balance, the supply pressure
        // (`HydraulicLaw::static_pressure`); its force does not depend on the position
        // (the plunger takes up whatever length the train leaves it), so no stiffness.
        ElementLaw::Hydraulic(h) => (h.force(h.static_pressure()), 0.0),
        // Friction acts on slip speeds: no force and no stiffness at rest.
        ElementLaw::Friction(_) => (0.0, 0.0),
    }
}

/// A solved static state.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StaticState {
    /// Deviations from the kinematic position, per coordinate (m or rad).
    pub u: Vec<f64>,
    /// Element deflections, m.
    pub deflections: Vec<f64>,
    /// Element forces, N.
    pub forces: Vec<f64>,
    /// Newton iterations used.
    pub iterations: usize,
    /// Largest remaining force imbalance, N (or N·m).
    pub residual: f64,
}

fn residual_and_stiffness(
    net: &Network,
    u: &[f64],
    cam: &CamState,
) -> (DVector<f64>, DMatrix<f64>, f64) {
    let n = net.coordinates.len();
    let mut r = DVector::zeros(n);
    let mut k = DMatrix::zeros(n, n);
    let mut scale: f64 = 1.0;
    for (i, e) in net.elements.iter().enumerate() {
        let d = deflection(net, i, u, cam);
        let (f, kt) = static_force(net, i, d, cam);
        scale = scale.max(f.abs());
        for a in &e.terms {
            let ca = a.coefficient * cam.projection(a.projection);
            r[a.coordinate] -= ca * f;
            for b in &e.terms {
                let cb = b.coefficient * cam.projection(b.projection);
                k[(a.coordinate, b.coordinate)] += kt * ca * cb;
            }
        }
    }
    (r, k, scale)
}

/// Why a network has no static equilibrium.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum NoEquilibrium {
    /// The stiffness matrix is singular.
    #[error("singular stiffness: a coordinate is held by nothing")]
    Singular,
    /// Newton's method stopped short of a force balance.
    #[error("no static equilibrium found (force imbalance {residual_n:.3e} N after {iterations} iterations)")]
    NotConverged {
        /// Largest force imbalance left, N.
        residual_n: f64,
        /// Newton iterations made.
        iterations: usize,
    },
}

/// Static equilibrium at the given cam state.
///
/// # Errors
/// [`NoEquilibrium`] when Newton's method does not reach a force balance of 1e-9 of the
/// largest force (a network with an unconstrained coordinate, or contacts that cannot
/// close).
pub fn equilibrium(net: &Network, cam: &CamState) -> Result<StaticState, NoEquilibrium> {
    let n = net.coordinates.len();
    let mut u = vec![0.0; n];
    let norm = |r: &DVector<f64>| r.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    let (mut r, mut k, mut scale) = residual_and_stiffness(net, &u, cam);
    let mut iterations = 0;
    while iterations < 200 {
        if norm(&r) <= 1e-9 * scale {
            break;
        }
        iterations += 1;
        // Regularise: a contact at zero penetration has zero tangent; the small diagonal
        // term only steers the first steps and vanishes from the converged answer.
        let reg = 1e-9 * k.diagonal().iter().fold(1.0f64, |m, x| m.max(x.abs()));
        let mut kr = k.clone();
        for i in 0..n {
            kr[(i, i)] += reg;
        }
        let Some(step) = kr.lu().solve(&r) else {
            return Err(NoEquilibrium::Singular);
        };
        let r0 = norm(&r);
        let mut alpha = 1.0;
        loop {
            let trial: Vec<f64> = u
                .iter()
                .zip(step.iter())
                .map(|(a, b)| a + alpha * b)
                .collect();
            let (rt, kt, st) = residual_and_stiffness(net, &trial, cam);
            if norm(&rt) < r0 || alpha < 1e-12 {
                u = trial;
                r = rt;
                k = kt;
                scale = st;
                break;
            }
            alpha *= 0.5;
        }
    }
    let residual = norm(&r);
    // Written so that a NaN residual also fails.
    if residual.is_nan() || residual > 1e-6 * scale {
        return Err(NoEquilibrium::NotConverged {
            residual_n: residual,
            iterations,
        });
    }
    let deflections: Vec<f64> = (0..net.elements.len())
        .map(|i| deflection(net, i, &u, cam))
        .collect();
    let forces = deflections
        .iter()
        .enumerate()
        .map(|(i, d)| static_force(net, i, *d, cam).0)
        .collect();
    Ok(StaticState {
        u,
        deflections,
        forces,
        iterations,
        residual,
    })
}

/// One natural mode.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Mode {
    /// Natural frequency, Hz.
    pub frequency_hz: f64,
    /// Coordinates with the largest share of the mode's kinetic energy, largest first,
    /// with their share (0–1); those under 5 % are left out.
    pub participation: Vec<(String, f64)>,
}

/// Linearised modes about `state`, every contact closed. A contact that is open or at
/// zero penetration there (a clearance, a Hertzian contact without load) is linearised
/// at the deflection that carries the largest static force in the network, the load it
/// meets once the train is driven. Coil-clash contacts are the exception: they are open
/// in normal running (a spring that clashes is a failed design), so they are left out and
/// the modes are those of the free spring's surge.
pub fn modes(net: &Network, state: &StaticState, cam: &CamState) -> Vec<Mode> {
    let n = net.coordinates.len();
    let f_ref = state.forces.iter().fold(1.0f64, |m, f| m.max(f.abs()));
    let mut k: DMatrix<f64> = DMatrix::zeros(n, n);
    for (i, e) in net.elements.iter().enumerate() {
        if e.role == Role::CoilClash {
            continue;
        }
        let kt = match e.law {
            ElementLaw::Spring(s) => s.stiffness,
            ElementLaw::Gas(_) | ElementLaw::Friction(_) => 0.0,
            // The trapped oil under the plunger (check valve shut): β·A²/V0.
            ElementLaw::Hydraulic(h) => h.stiffness(),
            ElementLaw::Contact(c) => {
                let t = c.tangent_stiffness(state.deflections[i]);
                if t > 0.0 && state.forces[i] > 0.0 {
                    t
                } else {
                    c.tangent_stiffness(c.deflection_at(f_ref))
                }
            }
        };
        for a in &e.terms {
            for b in &e.terms {
                k[(a.coordinate, b.coordinate)] += kt
                    * a.coefficient
                    * cam.projection(a.projection)
                    * b.coefficient
                    * cam.projection(b.projection);
            }
        }
    }
    let inv_sqrt_m: Vec<f64> = net
        .coordinates
        .iter()
        .map(|c| 1.0 / c.mass.sqrt())
        .collect();
    // Coordinates held by friction alone (rotations about the axes) have no stiffness:
    // their 0 Hz rigid-body motion is no mode, so they are left out.
    let free = super::friction::free_coordinates(net);
    let keep: Vec<usize> = (0..n).filter(|&j| !free[j]).collect();
    let nk = keep.len();
    let a: DMatrix<f64> = DMatrix::from_fn(nk, nk, |i, j| {
        k[(keep[i], keep[j])] * inv_sqrt_m[keep[i]] * inv_sqrt_m[keep[j]]
    });
    let eig = SymmetricEigen::new(a);
    let mut out: Vec<Mode> = (0..nk)
        .map(|m| {
            let lambda: f64 = eig.eigenvalues[m].max(0.0);
            let v = eig.eigenvectors.column(m);
            // In mass-normalised coordinates the squared components are the energy shares.
            let total: f64 = v.iter().map(|x| x * x).sum::<f64>().max(f64::MIN_POSITIVE);
            let mut part: Vec<(String, f64)> = v
                .iter()
                .enumerate()
                .map(|(j, x)| (net.coordinates[keep[j]].name.clone(), x * x / total))
                .filter(|(_, s)| *s >= 0.05)
                .collect();
            part.sort_by(|a, b| b.1.total_cmp(&a.1));
            Mode {
                frequency_hz: lambda.sqrt() / (2.0 * std::f64::consts::PI),
                participation: part,
            }
        })
        .collect();
    out.sort_by(|a, b| a.frequency_hz.total_cmp(&b.frequency_hz));
    out
}
