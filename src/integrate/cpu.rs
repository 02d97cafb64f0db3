//! The CPU reference backend: f64, fixed-step RK4, blocks of variants integrated together.
//!
//! Contract: [`integrate_block`] integrates up to [`WIDE_LANES`] variants that share one network
//! structure over one speed's [`Excitation`], from their static equilibrium, and returns
//! each variant's [`Status`] and metric vector in [`MetricLayout`] order (the kinematic
//! spring safety factor is left NaN for the caller). Results depend only on the variants
//! and the table — not on which block or thread ran them — so runs are bit-identical.
//!
//! Why blocks: the state is kept as structure of arrays with the variant index innermost
//! (`[f64; N]` per coordinate), so every element law is evaluated for all lanes with
//! the same instructions and the compiler vectorises across variants (WGPU.md measured a
//! one-variant-at-a-time loop 10–15× slower). The hot loop is compiled for AVX-512 and
//! AVX2 (each with FMA) as well as the baseline and one is chosen at run time
//! ([`SimdPath::selected`]: AVX2 where the CPU has it, the fastest copy measured). The
//! multiply-adds are fused exactly where the code writes `mul_add` (IEEE 754's
//! fusedMultiplyAdd: one instruction in the AVX copies, a correctly rounded library call
//! in the baseline) and nowhere else, so every choice gives the same bits.
//!
//! Block width: the kernel (block, rows, stepper, measurer, accumulators) is one code,
//! generic over the width `N`, instantiated at [`LANES`] and [`WIDE_LANES`] for blocks of
//! several variants and at 1 for a variant integrated alone (the discretisation check's
//! nominal train at a quarter of the step, a trace), which would otherwise pay for seven
//! padding lanes. Callers cut their variants into blocks of [`block_width`]: the wide
//! block wherever its working set fits the cache (the per-call work of the table walk is
//! then shared by twice the lanes), else the narrow one.
//! Each lane performs the same IEEE operations in the same order at every width, so a
//! variant's results do not depend on the width either (`tests/block_width.rs`).

// Lane loops index several same-length arrays by the lane number on purpose: that is the
// form the vectoriser turns into one instruction per operation across the lanes.
#![allow(clippy::needless_range_loop)]

use crate::integrate::plan::{
    CamErrors, Excitation, ExcitationPoint, LaneCam, StepDetail, SUBSTEPS,
};
use crate::metrics::{MetricLayout, Status};
use crate::model::law::{self, Lanes};
use crate::model::network::{ElementLaw, Network, Projection, MAX_COORDINATES};

mod measure;

/// Variants integrated together in a narrow block.
pub const LANES: usize = 8;
/// Variants integrated together in a wide block, the most [`integrate_block`] takes.
/// Wider is slower: at 32 lanes a lane value (256 bytes) is no longer kept in vector
/// registers across the table walk, and a variant-step cost twice as much as at 16
/// (AMD EPYC, AVX2 and AVX-512 copies alike; README, "Performance").
pub const WIDE_LANES: usize = 16;

/// Bytes one lane of a block of `net` keeps live through a step: the stepper's and the
/// stages' rows (13 per coordinate), the per-element rates, forces and deflections (12
/// per element), and the block's coefficients (a term's coefficient; an element's
/// excitation, gap and law; a coordinate's inverse mass, kinematic ratio and bound).
/// The measurer's accumulators come on top (a few per metric); they are read once a
/// step, not four times.
pub fn lane_bytes(net: &Network) -> usize {
    let (nc, ne) = (net.coordinates.len(), net.elements.len());
    let terms: usize = net.elements.iter().map(|e| e.terms.len()).sum();
    let law = std::mem::size_of::<BlockLaw<1>>() / std::mem::size_of::<f64>();
    8 * (13 * nc + 3 * nc + 12 * ne + terms + ne * (4 + law))
}

/// The level-2 cache of this machine's first CPU, bytes (Linux sysfs; 512 KiB, the
/// smallest of current x86-64 server cores, where it cannot be read).
pub fn l2_cache_bytes() -> usize {
    static L2: std::sync::OnceLock<usize> = std::sync::OnceLock::new();
    *L2.get_or_init(|| read_cache_size(2).unwrap_or(512 * 1024))
}

/// The size of the level-`level` data or unified cache of CPU 0, from sysfs.
fn read_cache_size(level: u32) -> Option<usize> {
    let dir = std::path::Path::new("/sys/devices/system/cpu/cpu0/cache");
    for entry in std::fs::read_dir(dir).ok()?.flatten() {
        let read = |name: &str| std::fs::read_to_string(entry.path().join(name)).ok();
        // Entries other than cache indices (`uevent`, …) have no level: skipped.
        let (Some(l), Some(kind), Some(size)) = (read("level"), read("type"), read("size")) else {
            continue;
        };
        if l.trim() != level.to_string() || kind.trim() == "Instruction" {
            continue;
        }
        let size = size.trim();
        let (digits, scale) = match size.strip_suffix('K') {
            Some(d) => (d, 1024),
            None => match size.strip_suffix('M') {
                Some(d) => (d, 1024 * 1024),
                None => (size, 1),
            },
        };
        return digits.parse::<usize>().ok().map(|n| n * scale);
    }
    None
}

/// Variants per block for networks of `net`'s structure: [`WIDE_LANES`] where a wide
/// block's working set ([`lane_bytes`] per lane) fits in half the level-2 cache (the
/// other half for the measurer, the excitation table and the other hyperthread), else
/// [`LANES`]. Why level 2, not level 1: on the AMD EPYC of the README's table the wide
/// block was faster on every bench train, also where its working set (58 KB for the 8-DOF
/// train) was beyond the 48 KiB level-1 data cache. Speed only: a variant's results do
/// not depend on its block's width.
///
/// `VALVETOL_BLOCK_WIDTH=8` or `=16` sets the width instead (for measuring; the bits do
/// not change).
pub fn block_width(net: &Network) -> usize {
    static NAMED: std::sync::OnceLock<Option<usize>> = std::sync::OnceLock::new();
    let named = NAMED.get_or_init(|| {
        std::env::var("VALVETOL_BLOCK_WIDTH")
            .ok()
            .and_then(|w| w.trim().parse::<usize>().ok())
            .filter(|w| [LANES, WIDE_LANES].contains(w))
    });
    if let Some(w) = *named {
        return w;
    }
    if 2 * WIDE_LANES * lane_bytes(net) <= l2_cache_bytes() {
        WIDE_LANES
    } else {
        LANES
    }
}
/// One value per lane of a block `N` lanes wide.
type Lane<const N: usize> = [f64; N];

/// A state this far from the kinematic motion (m, or m/s for velocity) is a diverged
/// integration, not a valve train: no valve deviates a metre from its cam.
const DIVERGED_DEVIATION: f64 = 1.0;
const DIVERGED_RATE: f64 = 1.0e4;
/// A rotation about a part's own axis beyond this (rad, ~16 000 turns) is a diverged
/// integration: valves turn a few degrees per revolution.
const DIVERGED_ROTATION: f64 = 1.0e5;
/// A chamber pressure beyond this (Pa, either sign) is a diverged integration: 10 kbar is
/// ten times what any lash adjuster's housing holds, and oil cannot sit below −1 bar.
const DIVERGED_PRESSURE: f64 = 1.0e9;

/// A valve re-opening after first seating counts as a bounce when it lifts more than this
/// off the seat (m): below it is seat-contact chatter of nanometres, not a bounce.
pub const BOUNCE_LIFT: f64 = 10e-6;

pub use crate::metrics::SEATING_WINDOW_DEG;

#[derive(Clone)]
struct BlockTerm<const N: usize> {
    coordinate: usize,
    projection: usize,
    coefficient: Lane<N>,
    /// The coefficient folded where it is exactly ±1 in every lane.
    unit: Unit,
}

/// A term coefficient that is exactly +1 or −1 in every lane, or any other. A product by
/// ±1 is exact (`1·x = x`, `−1·x = −x`) and `a + (−x)` is `a − x` by definition in IEEE
/// 754, so folding the multiply away changes no bit — only the work: most terms of a
/// valve train join two masses with a coefficient of ±1.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Unit {
    Plus,
    Minus,
    General,
}

impl Unit {
    fn of(coefficient: &[f64]) -> Unit {
        if coefficient.iter().all(|c| c.to_bits() == 1.0f64.to_bits()) {
            Unit::Plus
        } else if coefficient
            .iter()
            .all(|c| c.to_bits() == (-1.0f64).to_bits())
        {
            Unit::Minus
        } else {
            Unit::General
        }
    }
}

/// An element law's coefficients, one lane per variant: the laws of [`crate::model::law`]
/// evaluated on [`Lanes`].
#[derive(Clone)]
#[allow(clippy::large_enum_variant)] // a block holds a handful of these, by value on purpose
enum BlockLaw<const N: usize> {
    Spring(law::Spring<Lanes<N>>),
    Contact(law::Contact<Lanes<N>>),
    /// External gas force `area·Δp(θ)`.
    Gas(law::Gas<Lanes<N>>),
    /// Hydraulic lash adjuster; its chamber pressure is a state of its own.
    Hydraulic(law::Hydraulic<Lanes<N>>),
    /// Regularised Coulomb friction pressed by another element's force (seed 001).
    Friction(crate::integrate::rotation::FrictionLanes<N>),
}

#[derive(Clone)]
struct BlockElement<const N: usize> {
    terms: Vec<BlockTerm<N>>,
    excitation: [Lane<N>; 3],
    /// Whether the excitation has a pressure-angle part in any lane (else `ex` is its
    /// first component, and the two products with the cam's projections are skipped).
    projected_excitation: bool,
    /// Whether the excitation is +0 in every lane and component (an element the cam does
    /// not move): then `ex·ḣ` is `0·ḣ`, the same for every such element, computed once
    /// per right-hand side.
    unexcited: bool,
    gap: Lane<N>,
    law: BlockLaw<N>,
}

/// One block's parameters in structure-of-arrays form.
struct Block<const N: usize> {
    coordinates: usize,
    /// Largest |deviation| per coordinate before the lane counts as diverged: a metre
    /// for a translation; a rotation about its axis may turn freely.
    deviation_bound: Vec<f64>,
    /// The same bounds lane by lane, row `j` all `deviation_bound[j]`: the update's flat
    /// loop over the rows' lanes checks them with unit stride.
    bound_lanes: Rows<N>,
    inv_mass: Vec<Lane<N>>,
    kappa: Vec<Lane<N>>,
    elements: Vec<BlockElement<N>>,
    /// Every lane's cam errors, one row per component (read whole, never lane by lane).
    errors: CamErrorLanes<N>,
}

/// The cam errors of a block's lanes in structure-of-arrays form: the cam of all lanes
/// is then whole-lane arithmetic (an array of [`CamErrors`] made it gathers).
#[derive(Clone, Copy)]
struct CamErrorLanes<const N: usize> {
    ecc_sin: Lane<N>,
    ecc_cos: Lane<N>,
    prof_sin: Lane<N>,
    prof_cos: Lane<N>,
}

impl<const N: usize> CamErrorLanes<N> {
    fn new(errors: &[CamErrors; N]) -> CamErrorLanes<N> {
        CamErrorLanes {
            ecc_sin: lanes(|l| errors[l].ecc_sin),
            ecc_cos: lanes(|l| errors[l].ecc_cos),
            prof_sin: lanes(|l| errors[l].prof_sin),
            prof_cos: lanes(|l| errors[l].prof_cos),
        }
    }

    #[inline(always)]
    fn lane(&self, l: usize) -> CamErrors {
        CamErrors {
            ecc_sin: self.ecc_sin[l],
            ecc_cos: self.ecc_cos[l],
            prof_sin: self.prof_sin[l],
            prof_cos: self.prof_cos[l],
        }
    }
}

/// One row of lanes per coordinate, at the largest network's size: fixed-size, so that a
/// coordinate index masked to `MAX_COORDINATES − 1` needs no bounds check.
type Rows<const N: usize> = [Lane<N>; MAX_COORDINATES];
const _: () = assert!(MAX_COORDINATES.is_power_of_two());

/// `coordinate` as an index into [`Rows`]: the mask is an identity for every valid
/// coordinate (checked when the network is built) and lets the compiler drop the check.
#[inline(always)]
fn row(coordinate: usize) -> usize {
    coordinate & (MAX_COORDINATES - 1)
}

fn lanes<const N: usize, F: Fn(usize) -> f64>(f: F) -> Lane<N> {
    std::array::from_fn(f)
}

// Lane arithmetic by value. Written as whole-lane values (not updates through references
// into the block's arrays), the compiler keeps each lane group in vector registers: it
// cannot prove that a `&mut` row and the block's coefficients never overlap once
// everything is inlined, and otherwise falls back to one lane at a time. Each is exactly
// the IEEE operation per lane, in the order written, so results do not change.
#[inline(always)]
fn mul<const N: usize>(a: &Lane<N>, b: &Lane<N>) -> Lane<N> {
    std::array::from_fn(|l| a[l] * b[l])
}
#[inline(always)]
fn add<const N: usize>(a: &Lane<N>, b: &Lane<N>) -> Lane<N> {
    std::array::from_fn(|l| a[l] + b[l])
}
#[inline(always)]
fn sub<const N: usize>(a: &Lane<N>, b: &Lane<N>) -> Lane<N> {
    std::array::from_fn(|l| a[l] - b[l])
}
/// `a + b·c` with one rounding (fused multiply-add, `f64::mul_add`: the same bits on every
/// instruction path, module doc).
#[inline(always)]
fn add_mul<const N: usize>(a: &Lane<N>, b: &Lane<N>, c: &Lane<N>) -> Lane<N> {
    std::array::from_fn(|l| b[l].mul_add(c[l], a[l]))
}
/// `a − b·c` with one rounding: `(−b)·c + a` fused (the negation is exact).
#[inline(always)]
fn sub_mul<const N: usize>(a: &Lane<N>, b: &Lane<N>, c: &Lane<N>) -> Lane<N> {
    std::array::from_fn(|l| (-b[l]).mul_add(c[l], a[l]))
}
/// `a·b − c` with one rounding.
#[inline(always)]
fn mul_sub<const N: usize>(a: &Lane<N>, b: &Lane<N>, c: &Lane<N>) -> Lane<N> {
    std::array::from_fn(|l| a[l].mul_add(b[l], -c[l]))
}

impl<const N: usize> Block<N> {
    fn new(nets: &[&Network; N], errors: [CamErrors; N]) -> Block<N> {
        let n0 = nets[0];
        let nc = n0.coordinates.len();
        let elements = n0
            .elements
            .iter()
            .enumerate()
            .map(|(ei, e)| {
                let terms = e
                    .terms
                    .iter()
                    .enumerate()
                    .map(|(ti, t)| {
                        let coefficient = lanes(|l| nets[l].elements[ei].terms[ti].coefficient);
                        BlockTerm {
                            coordinate: t.coordinate,
                            projection: match t.projection {
                                Projection::One => 0,
                                Projection::CosPressureAngle => 1,
                                Projection::SinPressureAngle => 2,
                            },
                            coefficient,
                            unit: Unit::of(&coefficient),
                        }
                    })
                    .collect();
                let exc: Vec<[f64; 3]> = (0..N)
                    .map(|l| nets[l].elements[ei].kinematic_excitation(&nets[l].coordinates))
                    .collect();
                let law = match e.law {
                    ElementLaw::Friction(_) => {
                        BlockLaw::Friction(crate::integrate::rotation::FrictionLanes::new(nets, ei))
                    }
                    ElementLaw::Hydraulic(_) => {
                        BlockLaw::Hydraulic(law::Hydraulic::lanes(&std::array::from_fn(|l| {
                            match &nets[l].elements[ei].law {
                                ElementLaw::Hydraulic(h) => law::Hydraulic::of(h),
                                _ => unreachable!("structure checked by signature"),
                            }
                        })))
                    }
                    ElementLaw::Gas(_) => {
                        BlockLaw::Gas(law::Gas::lanes(&std::array::from_fn(|l| {
                            match &nets[l].elements[ei].law {
                                ElementLaw::Gas(g) => law::Gas::of(g),
                                _ => unreachable!("structure checked by signature"),
                            }
                        })))
                    }
                    ElementLaw::Spring(_) => BlockLaw::Spring(law::Spring::lanes(
                        &std::array::from_fn(|l| match &nets[l].elements[ei].law {
                            ElementLaw::Spring(s) => law::Spring::of(s),
                            _ => unreachable!("structure checked by signature"),
                        }),
                    )),
                    ElementLaw::Contact(_) => BlockLaw::Contact(law::Contact::lanes(
                        &std::array::from_fn(|l| match &nets[l].elements[ei].law {
                            ElementLaw::Contact(c) => law::Contact::of(c),
                            _ => unreachable!("structure checked by signature"),
                        }),
                    )),
                };
                BlockElement {
                    terms,
                    excitation: [
                        lanes(|l| exc[l][0]),
                        lanes(|l| exc[l][1]),
                        lanes(|l| exc[l][2]),
                    ],
                    projected_excitation: exc.iter().any(|x| x[1] != 0.0 || x[2] != 0.0),
                    unexcited: exc.iter().flatten().all(|x| x.to_bits() == 0),
                    gap: lanes(|l| nets[l].elements[ei].gap),
                    law,
                }
            })
            .collect();
        Block {
            coordinates: nc,
            deviation_bound: n0
                .coordinates
                .iter()
                .map(|c| match c.kind {
                    crate::model::network::CoordinateKind::Translation => DIVERGED_DEVIATION,
                    crate::model::network::CoordinateKind::Rotation => DIVERGED_ROTATION,
                })
                .collect(),
            bound_lanes: std::array::from_fn(|j| {
                [n0.coordinates
                    .get(j)
                    .map_or(f64::INFINITY, |c| deviation_bound(c.kind)); N]
            }),
            inv_mass: (0..nc)
                .map(|j| lanes(|l| 1.0 / nets[l].coordinates[j].mass))
                .collect(),
            kappa: (0..nc)
                .map(|j| lanes(|l| nets[l].coordinates[j].kinematic_ratio))
                .collect(),
            elements,
            errors: CamErrorLanes::new(&errors),
        }
    }
}

/// Largest |deviation| of a coordinate before its lane counts as diverged: a metre for a
/// translation; a rotation about its axis may turn freely (the GPU uses the same bound).
pub fn deviation_bound(kind: crate::model::network::CoordinateKind) -> f64 {
    match kind {
        crate::model::network::CoordinateKind::Translation => DIVERGED_DEVIATION,
        crate::model::network::CoordinateKind::Rotation => DIVERGED_ROTATION,
    }
}

/// Cam state of every lane at one table point.
#[derive(Clone, Copy)]
struct CamLanes<const N: usize> {
    lift: Lane<N>,
    rate: Lane<N>,
    accel: Lane<N>,
    proj: [Lane<N>; 3],
    radius: Lane<N>,
    /// Pressure difference across the valve head, Pa (the same for every lane).
    gas: f64,
    /// Camshaft speed, rad/s (the cam surface's sliding speed under a friction element).
    omega: f64,
}

impl<const N: usize> CamLanes<N> {
    /// Lane `l` alone.
    fn lane(&self, l: usize) -> CamLanes<1> {
        CamLanes {
            lift: [self.lift[l]],
            rate: [self.rate[l]],
            accel: [self.accel[l]],
            proj: [[self.proj[0][l]], [self.proj[1][l]], [self.proj[2][l]]],
            radius: [self.radius[l]],
            gas: self.gas,
            omega: self.omega,
        }
    }
}

#[inline(always)]
fn cam_lanes<const N: usize>(
    p: &ExcitationPoint,
    errors: &CamErrorLanes<N>,
    omega: f64,
    n: f64,
) -> CamLanes<N> {
    let mut c = CamLanes {
        lift: [0.0; N],
        rate: [0.0; N],
        accel: [0.0; N],
        proj: [[1.0; N], [0.0; N], [0.0; N]],
        radius: [0.0; N],
        gas: p.gas_pressure,
        omega,
    };
    for l in 0..N {
        // The one cam law, per lane from the error rows: the loop vectorises.
        let s = LaneCam::at(p, &errors.lane(l), omega, n);
        c.lift[l] = s.lift;
        c.rate[l] = s.lift_rate;
        c.accel[l] = s.lift_accel;
        c.proj[1][l] = s.cos_pressure;
        c.proj[2][l] = s.sin_pressure;
        c.radius[l] = s.cam_radius;
    }
    c
}

/// A term's coefficient times the cam's projection, `c·p`, with `c` folded where it is
/// ±1 in every lane (`1·p = p`, `−1·p = −p` exactly).
#[inline(always)]
fn projected<const N: usize>(coefficient: &Lane<N>, unit: Unit, p: &Lane<N>) -> Lane<N> {
    match unit {
        Unit::Plus => *p,
        Unit::Minus => std::array::from_fn(|l| -p[l]),
        Unit::General => mul(coefficient, p),
    }
}

/// Accelerations of the deviations, element forces and deflections, for all lanes; for
/// a hydraulic element also the rate of its chamber pressure (`pres`, `pres_rate`: one
/// entry per element, read and written only at hydraulic elements).
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn rhs<const N: usize>(
    b: &Block<N>,
    cam: &CamLanes<N>,
    u: &Rows<N>,
    v: &Rows<N>,
    pres: &[Lane<N>],
    acc: &mut Rows<N>,
    force: &mut [Lane<N>],
    defl: &mut [Lane<N>],
    pres_rate: &mut [Lane<N>],
) {
    for a in acc.iter_mut().take(b.coordinates) {
        *a = [0.0; N];
    }
    // The cam's part of the deflection of an element the cam does not move, `ex·h` and
    // `ex·ḣ` with `ex` +0 in every lane: the same for every such element.
    let zero = [0.0; N];
    let (zero_lift, zero_rate) = (mul(&zero, &cam.lift), mul(&zero, &cam.rate));
    for (ei, e) in b.elements.iter().enumerate() {
        let (mut d, mut dd);
        if e.unexcited {
            d = sub(&zero_lift, &e.gap);
            dd = zero_rate;
        } else {
            let ex = if e.projected_excitation {
                add_mul(
                    &add_mul(&e.excitation[0], &e.excitation[1], &cam.proj[1]),
                    &e.excitation[2],
                    &cam.proj[2],
                )
            } else {
                e.excitation[0]
            };
            d = mul_sub(&ex, &cam.lift, &e.gap);
            dd = mul(&ex, &cam.rate);
        }
        for t in &e.terms {
            let (uj, vj) = (&u[row(t.coordinate)], &v[row(t.coordinate)]);
            // A projection of 1 is the coefficient itself; a coefficient of ±1 is folded
            // ([`Unit`]): the same bits with fewer products.
            match (t.projection, t.unit) {
                (0, Unit::Plus) => {
                    d = add(&d, uj);
                    dd = add(&dd, vj);
                }
                (0, Unit::Minus) => {
                    d = sub(&d, uj);
                    dd = sub(&dd, vj);
                }
                (0, Unit::General) => {
                    d = add_mul(&d, &t.coefficient, uj);
                    dd = add_mul(&dd, &t.coefficient, vj);
                }
                (p, unit) => {
                    let c = projected(&t.coefficient, unit, &cam.proj[p]);
                    d = add_mul(&d, &c, uj);
                    dd = add_mul(&dd, &c, vj);
                }
            }
        }
        let f: Lane<N>;
        match &e.law {
            BlockLaw::Friction(fr) => {
                // Seed 001: the normal force is an earlier element's, already in `force`.
                let spin = e.terms[0].coordinate;
                f = fr.evaluate(
                    force, &dd, v, &b.kappa, cam.omega, &cam.lift, &cam.rate, spin, acc,
                );
                // A friction element's "deflection" is its slip from the coordinates.
                d = dd;
            }
            // The laws of `model::law`, all lanes at once: compare-and-select rather than
            // `f64::max`/`min` (which also order NaN, several instructions a lane), the
            // Hertz power chosen once per element outside the lane operations, and
            // whole-lane values, so each operation is one vector instruction.
            BlockLaw::Spring(s) => f = s.force(Lanes(d), Lanes(dd)).0,
            BlockLaw::Gas(g) => f = g.force(cam.gas).0,
            BlockLaw::Hydraulic(h) => {
                let p = Lanes(pres[ei]);
                f = h.force(p).0;
                pres_rate[ei] = h.pressure_rate(p, Lanes(d), Lanes(dd)).0;
            }
            BlockLaw::Contact(c) => f = c.force(Lanes(d), Lanes(dd)).0,
        }
        for t in &e.terms {
            let a = &acc[row(t.coordinate)];
            // `a − c·f`; with c = −1 that is `a − (−f)`, i.e. `a + f`.
            acc[row(t.coordinate)] = match (t.projection, t.unit) {
                (0, Unit::Plus) => sub(a, &f),
                (0, Unit::Minus) => add(a, &f),
                (0, Unit::General) => sub_mul(a, &t.coefficient, &f),
                (p, unit) => sub_mul(a, &projected(&t.coefficient, unit, &cam.proj[p]), &f),
            };
        }
        force[ei] = f;
        defl[ei] = d;
    }
    for j in 0..b.coordinates {
        acc[j] = mul_sub(&acc[j], &b.inv_mass[j], &mul(&b.kappa[j], &cam.accel));
        // Each row is one lane-wide operation already. Without this opaque use of the
        // row, the AVX-512 build vectorised this loop a second time, across the
        // coordinates, with 24 gathers and 8 scatters (objdump of `rhs_avx512`); the use
        // compiles to no instruction and changes no value.
        std::hint::black_box(&acc[j]);
    }
}

/// The right-hand side compiled once per instruction path and called, not inlined: the
/// step loop evaluates it at up to eight sites (four stages, and four more in a step that
/// takes substeps), and a copy at each made the loop larger than the instruction cache
/// (callgrind's cache model: a hundred times the instruction-cache misses, and the loop
/// about a third slower in CPU time for as many instructions).
trait Kernel {
    #[allow(clippy::too_many_arguments)]
    fn rhs<const N: usize>(
        b: &Block<N>,
        cam: &CamLanes<N>,
        u: &Rows<N>,
        v: &Rows<N>,
        pres: &[Lane<N>],
        acc: &mut Rows<N>,
        force: &mut [Lane<N>],
        defl: &mut [Lane<N>],
        pres_rate: &mut [Lane<N>],
    );
}

/// The target's baseline instructions.
struct BaselineKernel;

impl Kernel for BaselineKernel {
    #[inline(never)]
    fn rhs<const N: usize>(
        b: &Block<N>,
        cam: &CamLanes<N>,
        u: &Rows<N>,
        v: &Rows<N>,
        pres: &[Lane<N>],
        acc: &mut Rows<N>,
        force: &mut [Lane<N>],
        defl: &mut [Lane<N>],
        pres_rate: &mut [Lane<N>],
    ) {
        rhs(b, cam, u, v, pres, acc, force, defl, pres_rate)
    }
}

/// Defines a [`Kernel`] for an x86-64 target feature; used only by the run function
/// compiled for the same feature, which is called only where the CPU reports it.
macro_rules! x86_kernel {
    ($kernel:ident, $function:ident, $feature:literal) => {
        #[cfg(target_arch = "x86_64")]
        struct $kernel;

        #[cfg(target_arch = "x86_64")]
        impl Kernel for $kernel {
            #[inline(always)]
            fn rhs<const N: usize>(
                b: &Block<N>,
                cam: &CamLanes<N>,
                u: &Rows<N>,
                v: &Rows<N>,
                pres: &[Lane<N>],
                acc: &mut Rows<N>,
                force: &mut [Lane<N>],
                defl: &mut [Lane<N>],
                pres_rate: &mut [Lane<N>],
            ) {
                // SAFETY: this kernel is used only inside the run function compiled for
                // the same feature, which `run_dispatch` calls only where the CPU reports
                // it ([`SimdPath::available`]).
                unsafe { $function(b, cam, u, v, pres, acc, force, defl, pres_rate) }
            }
        }

        #[cfg(target_arch = "x86_64")]
        #[target_feature(enable = $feature)]
        #[inline(never)]
        #[allow(clippy::too_many_arguments)]
        unsafe fn $function<const N: usize>(
            b: &Block<N>,
            cam: &CamLanes<N>,
            u: &Rows<N>,
            v: &Rows<N>,
            pres: &[Lane<N>],
            acc: &mut Rows<N>,
            force: &mut [Lane<N>],
            defl: &mut [Lane<N>],
            pres_rate: &mut [Lane<N>],
        ) {
            rhs(b, cam, u, v, pres, acc, force, defl, pres_rate)
        }
    };
}

x86_kernel!(Avx512Kernel, rhs_avx512, "avx512f,fma");
x86_kernel!(Avx2Kernel, rhs_avx2, "avx2,fma");

/// Floating-point operations the kernel performs per variant for one plain step (four
/// right-hand sides, the stage states, the update and the cam at three table points; no
/// substeps and no metrics), counted from the network's element table as the code above
/// evaluates it: a multiply, add, subtract, divide or square root is one, a compare or
/// select none. The throughput bench divides the machine's FMA peak by this to say what
/// share of the peak the kernel reaches.
pub fn flops_per_step(net: &Network) -> u64 {
    let nc = net.coordinates.len() as u64;
    let mut rhs = 3 * nc; // acc·(1/m) − κ·ḧ per coordinate
    let mut any_unexcited = false;
    for e in &net.elements {
        let exc = e.kinematic_excitation(&net.coordinates);
        if exc.iter().all(|x| x.to_bits() == 0) {
            any_unexcited = true;
            rhs += 1; // d = 0·h − gap, with 0·h and 0·ḣ once per call (below)
        } else {
            rhs += if exc[1] != 0.0 || exc[2] != 0.0 { 4 } else { 0 } + 3; // ex, d, ḋ
        }
        for t in &e.terms {
            let projected = !matches!(t.projection, Projection::One) as u64;
            // A coefficient of exactly ±1 is folded: no product by it ([`Unit`]).
            let general = (Unit::of(&[t.coefficient]) == Unit::General) as u64;
            match (projected, general) {
                (0, 0) => rhs += 2 + 1, // d ± u, ḋ ± v; acc ∓ f
                (0, _) => rhs += 4 + 2, // d += c·u, ḋ += c·v; acc −= c·f
                (_, 0) => rhs += 4 + 2, // d += (±p)·u, ḋ += (±p)·v; acc −= (±p)·f
                _ => rhs += 5 + 3,      // and c·p at each use
            }
        }
        rhs += match &e.law {
            ElementLaw::Spring(_) => 4,
            ElementLaw::Gas(_) => 1,
            ElementLaw::Contact(c) => {
                let shape = if c.quadratic == 0.0 && c.hertz == 0.0 {
                    1
                } else if c.hertz_exponent == 1.5 {
                    8
                } else {
                    7
                };
                shape + 1 + 4 + 3 // elastic, fade-in depth, smoothstep, damping
            }
            ElementLaw::Hydraulic(_) => 17,
            ElementLaw::Friction(_) => 20,
        };
    }
    if any_unexcited {
        rhs += 2; // 0·h and 0·ḣ, shared by the elements the cam does not move
    }
    let stage_states = 3 * 4 * nc; // u + ½h·v, v + ½h·a for stages 2–4
    let update = 14 * nc; // u += h/6·(…), v += h/6·(…)
    let cam = 3 * 24; // the lane's cam at three table points (`LaneCam::at`)
    4 * rhs + stage_states + update + cam
}

/// Integrates one block. `nets`, `errors` and `initial_u` hold one entry per variant (at
/// most [`WIDE_LANES`]); all networks must share [`Network::structure_signature`]. One
/// variant is integrated in a one-lane block, up to [`LANES`] in a narrow one, more in a
/// wide one (module doc: the width does not change the results).
pub fn integrate_block(
    nets: &[&Network],
    errors: &[CamErrors],
    initial_u: &[&[f64]],
    exc: &Excitation,
    layout: &MetricLayout,
) -> Vec<(Status, Vec<f64>)> {
    run_dispatch(nets, errors, initial_u, None, exc, layout, &mut [])
}

/// Integrates one block as [`integrate_block`] does and records the history of variant
/// `l` into `recordings[l]` (fewer recordings than variants: the rest are not recorded).
/// A variant's results do not depend on the block it shares, so each history is the one
/// [`integrate_recorded`] would give that variant alone, at one block's cost for all.
pub fn integrate_block_recorded(
    nets: &[&Network],
    errors: &[CamErrors],
    initial_u: &[&[f64]],
    exc: &Excitation,
    layout: &MetricLayout,
    recordings: &mut [Recording],
) -> Vec<(Status, Vec<f64>)> {
    run_dispatch(nets, errors, initial_u, None, exc, layout, recordings)
}

/// A recorded time history of one variant (lane 0 of a block), every `every` steps of the
/// measured revolutions: absolute positions `q = u + κh`, velocities, accelerations and
/// element forces.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Recording {
    /// Record every this many steps (≥ 1).
    pub every: usize,
    /// Time since the start of the measured revolutions, s.
    pub time: Vec<f64>,
    /// Cam angle, deg (continuing past 360).
    pub cam_angle_deg: Vec<f64>,
    /// Variant's cam lift h, m.
    pub cam_lift: Vec<f64>,
    /// Positions per sample, per coordinate (m or rad).
    pub position: Vec<Vec<f64>>,
    /// Velocities.
    pub velocity: Vec<Vec<f64>>,
    /// Accelerations.
    pub acceleration: Vec<Vec<f64>>,
    /// Element forces per sample, N.
    pub force: Vec<Vec<f64>>,
    /// Chamber pressure (gauge, Pa) per sample, one entry per hydraulic element in element
    /// order (empty rows for a network without one).
    pub pressure: Vec<Vec<f64>>,
}

/// Integrates one variant exactly as [`integrate_block`] does and records its history:
/// in a one-lane block, with the bits it would have as a lane of a full one.
pub fn integrate_recorded(
    net: &Network,
    errors: &CamErrors,
    initial_u: &[f64],
    exc: &Excitation,
    layout: &MetricLayout,
    recording: &mut Recording,
) -> (Status, Vec<f64>) {
    let mut r = run_dispatch(
        &[net],
        &[*errors],
        &[initial_u],
        None,
        exc,
        layout,
        std::slice::from_mut(recording),
    );
    r.remove(0)
}

/// As [`integrate_recorded`], but each hydraulic element's chamber starts at the given
/// gauge pressure (Pa, one per hydraulic element in element order) instead of its static
/// value, the supply pressure: a chamber that has leaked down, say.
pub fn integrate_recorded_from_pressure(
    net: &Network,
    errors: &CamErrors,
    initial_u: &[f64],
    initial_pressure: &[f64],
    exc: &Excitation,
    layout: &MetricLayout,
    recording: &mut Recording,
) -> (Status, Vec<f64>) {
    let mut r = run_dispatch(
        &[net],
        &[*errors],
        &[initial_u],
        Some(&[initial_pressure]),
        exc,
        layout,
        std::slice::from_mut(recording),
    );
    r.remove(0)
}

#[allow(clippy::too_many_arguments)]
/// Scratch of the RK4 stages 2–4 of one step.
struct Stages<const N: usize> {
    a2: [Lane<N>; MAX_COORDINATES],
    a3: [Lane<N>; MAX_COORDINATES],
    a4: [Lane<N>; MAX_COORDINATES],
    ut: [Lane<N>; MAX_COORDINATES],
    v2: [Lane<N>; MAX_COORDINATES],
    v3: [Lane<N>; MAX_COORDINATES],
    v4: [Lane<N>; MAX_COORDINATES],
    pt: Vec<Lane<N>>,
    r2: Vec<Lane<N>>,
    r3: Vec<Lane<N>>,
    r4: Vec<Lane<N>>,
    force: Vec<Lane<N>>,
    defl: Vec<Lane<N>>,
}

impl<const N: usize> Stages<N> {
    fn new(elements: usize) -> Stages<N> {
        Stages {
            a2: [[0.0; N]; MAX_COORDINATES],
            a3: [[0.0; N]; MAX_COORDINATES],
            a4: [[0.0; N]; MAX_COORDINATES],
            ut: [[0.0; N]; MAX_COORDINATES],
            v2: [[0.0; N]; MAX_COORDINATES],
            v3: [[0.0; N]; MAX_COORDINATES],
            v4: [[0.0; N]; MAX_COORDINATES],
            pt: vec![[0.0; N]; elements],
            r2: vec![[0.0; N]; elements],
            r3: vec![[0.0; N]; elements],
            r4: vec![[0.0; N]; elements],
            force: vec![[0.0; N]; elements],
            defl: vec![[0.0; N]; elements],
        }
    }
}

/// Which contact elements carry force, one bit per element (element index mod 32, the
/// same bits as the shader's `contact_pattern`), per lane.
#[inline(always)]
fn contact_pattern<const N: usize>(contacts: &[usize], force: &[Lane<N>]) -> [u32; N] {
    let mut p = [0u32; N];
    for &e in contacts {
        let bit = 1u32 << (e % 32);
        for l in 0..N {
            p[l] |= if force[e][l] > 0.0 { bit } else { 0 };
        }
    }
    p
}

/// RK4 stages 2–4 of a step of length `h` from (u, v, pr), whose stage-1 rates `a1`, `r1`
/// are given, into `rk`. With `pattern0` (the step start's contact pattern), returns the
/// lanes where a stage's contact pattern differs from it: a contact switched in the step.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn stages<K: Kernel, const N: usize>(
    b: &Block<N>,
    cams: [&CamLanes<N>; 3],
    h: f64,
    u: &Rows<N>,
    v: &Rows<N>,
    pr: &[Lane<N>],
    a1: &Rows<N>,
    r1: &[Lane<N>],
    hydraulic: &[usize],
    contacts: &[usize],
    pattern0: Option<&[u32; N]>,
    rk: &mut Stages<N>,
) -> [bool; N] {
    let nc = b.coordinates;
    let mut switched = [false; N];
    // A plain function, not a closure: a closure does not inherit the caller's target
    // features and would be called, not inlined, three times a step.
    #[inline(always)]
    fn compare<const N: usize>(
        pattern0: Option<&[u32; N]>,
        contacts: &[usize],
        rk: &Stages<N>,
        switched: &mut [bool; N],
    ) {
        if let Some(p0) = pattern0 {
            let p = contact_pattern(contacts, &rk.force);
            for l in 0..N {
                switched[l] |= p[l] != p0[l];
            }
        }
    }
    stage_state(&mut rk.ut, u, 0.5 * h, v, nc);
    stage_state(&mut rk.v2, v, 0.5 * h, a1, nc);
    for &e in hydraulic {
        for l in 0..N {
            rk.pt[e][l] = (0.5 * h).mul_add(r1[e][l], pr[e][l]);
        }
    }
    K::rhs(
        b,
        cams[1],
        &rk.ut,
        &rk.v2,
        &rk.pt,
        &mut rk.a2,
        &mut rk.force,
        &mut rk.defl,
        &mut rk.r2,
    );
    compare(pattern0, contacts, rk, &mut switched);
    stage_state(&mut rk.ut, u, 0.5 * h, &rk.v2, nc);
    stage_state(&mut rk.v3, v, 0.5 * h, &rk.a2, nc);
    for &e in hydraulic {
        for l in 0..N {
            rk.pt[e][l] = (0.5 * h).mul_add(rk.r2[e][l], pr[e][l]);
        }
    }
    K::rhs(
        b,
        cams[1],
        &rk.ut,
        &rk.v3,
        &rk.pt,
        &mut rk.a3,
        &mut rk.force,
        &mut rk.defl,
        &mut rk.r3,
    );
    compare(pattern0, contacts, rk, &mut switched);
    stage_state(&mut rk.ut, u, h, &rk.v3, nc);
    stage_state(&mut rk.v4, v, h, &rk.a3, nc);
    for &e in hydraulic {
        for l in 0..N {
            rk.pt[e][l] = h.mul_add(rk.r3[e][l], pr[e][l]);
        }
    }
    K::rhs(
        b,
        cams[2],
        &rk.ut,
        &rk.v4,
        &rk.pt,
        &mut rk.a4,
        &mut rk.force,
        &mut rk.defl,
        &mut rk.r4,
    );
    compare(pattern0, contacts, rk, &mut switched);
    switched
}

/// The lanes whose deviation or rate is outside its bound in some row (`bound` per
/// row); called only once some is, so it is kept out of the step loop.
#[cold]
#[inline(never)]
fn lanes_outside<const N: usize>(u: &Rows<N>, v: &Rows<N>, bound: &[f64]) -> [bool; N] {
    let mut bad = [false; N];
    for (j, &bound) in bound.iter().enumerate() {
        for l in 0..N {
            bad[l] |= !((u[j][l].abs() < bound) & (v[j][l].abs() < DIVERGED_RATE));
        }
    }
    bad
}

/// `out = x + c·r` over the first `rows` rows, as one loop over their contiguous lanes.
///
/// Why flat: written per row with a lane loop inside, the AVX-512 copy was vectorised
/// across the rows (one coordinate per vector lane, loaded with gathers) instead of
/// across the variants; over the flattened rows the only stride is 1. Each element is
/// the same IEEE operations, so the bits do not change.
#[inline(always)]
fn stage_state<const N: usize>(out: &mut Rows<N>, x: &Rows<N>, c: f64, r: &Rows<N>, rows: usize) {
    let n = rows * N;
    let out = &mut out.as_flattened_mut()[..n];
    let (x, r) = (&x.as_flattened()[..n], &r.as_flattened()[..n]);
    for i in 0..n {
        out[i] = c.mul_add(r[i], x[i]);
    }
}

/// RK4's weighted sum of the four stage rates, `k1 + 2·k2 + 2·k3 + k4`.
#[inline(always)]
fn rk4_sum(k1: f64, k2: f64, k3: f64, k4: f64) -> f64 {
    2.0f64.mul_add(k3, 2.0f64.mul_add(k2, k1)) + k4
}

/// The RK4 update of (u, v, pr) from the stages in `rk`; returns the lanes whose state
/// left its bounds.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn update<const N: usize>(
    u: &mut Rows<N>,
    v: &mut Rows<N>,
    pr: &mut [Lane<N>],
    a1: &Rows<N>,
    r1: &[Lane<N>],
    hydraulic: &[usize],
    bound: &[f64],
    bound_lanes: &Rows<N>,
    h: f64,
    rk: &Stages<N>,
) -> [bool; N] {
    let sixth = h / 6.0;
    let n = bound.len() * N;
    let mut any_outside = false;
    // One flat loop over the rows' contiguous lanes (see [`stage_state`] for why), not a
    // lane loop per row; `array::from_fn` closures here were also left as calls to a copy
    // compiled without the caller's target features (callgrind).
    {
        let (uf, vf) = (
            &mut u.as_flattened_mut()[..n],
            &mut v.as_flattened_mut()[..n],
        );
        let (v2, v3, v4) = (
            rk.v2.as_flattened(),
            rk.v3.as_flattened(),
            rk.v4.as_flattened(),
        );
        let (a1, a2, a3, a4) = (
            a1.as_flattened(),
            rk.a2.as_flattened(),
            rk.a3.as_flattened(),
            rk.a4.as_flattened(),
        );
        let bounds = &bound_lanes.as_flattened()[..n];
        for i in 0..n {
            let (ui, vi) = (uf[i], vf[i]);
            // `x + 2·y` fused is `x + 2·y` unfused (the doubling is exact): one rounding
            // fewer only in the final `u + h/6·Σ`.
            let (un, vn) = (
                sixth.mul_add(rk4_sum(vi, v2[i], v3[i], v4[i]), ui),
                sixth.mul_add(rk4_sum(a1[i], a2[i], a3[i], a4[i]), vi),
            );
            uf[i] = un;
            vf[i] = vn;
            // `&`, not `&&`: no branch; NaN compares false, so counts as outside.
            any_outside |= !((un.abs() < bounds[i]) & (vn.abs() < DIVERGED_RATE));
        }
    }
    // Which lanes, only where some state left its bounds (rare: a diverged lane).
    let mut bad = if any_outside {
        lanes_outside(u, v, bound)
    } else {
        [false; N]
    };
    for &e in hydraulic {
        for l in 0..N {
            pr[e][l] = sixth.mul_add(
                rk4_sum(r1[e][l], rk.r2[e][l], rk.r3[e][l], rk.r4[e][l]),
                pr[e][l],
            );
            bad[l] |= pr[e][l].is_nan() | (pr[e][l].abs() >= DIVERGED_PRESSURE);
        }
    }
    bad
}

/// The compiled copy of the hot loop a run uses. Every copy performs the same IEEE
/// operations in the same order, the same multiply-adds fused (module doc), so they give
/// the same bits; the choice is speed only.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SimdPath {
    /// AVX-512F with FMA (x86-64).
    Avx512,
    /// AVX2 with FMA (x86-64).
    Avx2,
    /// The target's baseline instructions (SSE2 on x86-64).
    Baseline,
}

impl SimdPath {
    /// Name as printed in the device line and accepted by `VALVETOL_CPU_PATH`.
    pub fn name(self) -> &'static str {
        match self {
            SimdPath::Avx512 => "AVX-512",
            SimdPath::Avx2 => "AVX2",
            SimdPath::Baseline => "baseline",
        }
    }

    /// Whether this machine can run the path.
    pub fn available(self) -> bool {
        match self {
            SimdPath::Baseline => true,
            #[cfg(target_arch = "x86_64")]
            SimdPath::Avx512 => {
                std::is_x86_feature_detected!("avx512f") && std::is_x86_feature_detected!("fma")
            }
            #[cfg(target_arch = "x86_64")]
            SimdPath::Avx2 => {
                std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma")
            }
            #[cfg(not(target_arch = "x86_64"))]
            _ => false,
        }
    }

    /// The path runs use: AVX2 where the CPU has it, else the best available one, or the
    /// one named by the environment
    /// variable `VALVETOL_CPU_PATH` (`avx512`, `avx2` or `baseline`; for measuring and for
    /// the test that the paths agree bit for bit). A named path this machine cannot run,
    /// or an unknown name, falls back to the default.
    ///
    /// Why AVX2 before AVX-512: on the one AVX-512 machine measured (an AMD EPYC with
    /// AVX-512F, 2 threads, `cargo bench --bench throughput`) the AVX2 copy integrated
    /// 7–15 % more variant-steps per second than the AVX-512 copy on every bench train
    /// before the multiply-adds were fused (neither has a gather; the README's table);
    /// with them the two were within that machine's noise (the AVX-512 copy ahead in 13
    /// of 18 pairs, by −6 to +32 %), not a clear enough lead to change the default. An
    /// AVX-512 machine thus runs at least as fast as its AVX2 copy allows. The AVX-512
    /// copy stays, chosen by name, for measuring on other CPUs.
    pub fn selected() -> SimdPath {
        static SELECTED: std::sync::OnceLock<SimdPath> = std::sync::OnceLock::new();
        *SELECTED.get_or_init(|| {
            let named = std::env::var("VALVETOL_CPU_PATH").ok().and_then(|v| {
                match v
                    .trim()
                    .to_ascii_lowercase()
                    .replace(['-', '_'], "")
                    .as_str()
                {
                    "avx512" => Some(SimdPath::Avx512),
                    "avx2" => Some(SimdPath::Avx2),
                    "baseline" | "scalar" | "sse2" => Some(SimdPath::Baseline),
                    _ => None,
                }
            });
            match named {
                Some(p) if p.available() => p,
                _ => [SimdPath::Avx2, SimdPath::Avx512, SimdPath::Baseline]
                    .into_iter()
                    .find(|p| p.available())
                    .unwrap_or(SimdPath::Baseline),
            }
        })
    }
}

fn run_dispatch(
    nets: &[&Network],
    errors: &[CamErrors],
    initial_u: &[&[f64]],
    initial_pressure: Option<&[&[f64]]>,
    exc: &Excitation,
    layout: &MetricLayout,
    rec: &mut [Recording],
) -> Vec<(Status, Vec<f64>)> {
    if nets.len() == 1 {
        // One variant: a one-lane block, with no padding lanes to integrate, on the
        // selected path too: a lane has nothing to vectorise across, but its fused
        // multiply-adds are one instruction there and a library call in the baseline.
        return run_width::<1>(nets, errors, initial_u, initial_pressure, exc, layout, rec);
    }
    assert!(
        nets.len() <= WIDE_LANES,
        "integrate_block takes at most WIDE_LANES variants"
    );
    if nets.len() <= LANES {
        run_width::<LANES>(nets, errors, initial_u, initial_pressure, exc, layout, rec)
    } else {
        run_width::<WIDE_LANES>(nets, errors, initial_u, initial_pressure, exc, layout, rec)
    }
}

/// A block of width `N` on the selected instruction path.
fn run_width<const N: usize>(
    nets: &[&Network],
    errors: &[CamErrors],
    initial_u: &[&[f64]],
    initial_pressure: Option<&[&[f64]]>,
    exc: &Excitation,
    layout: &MetricLayout,
    rec: &mut [Recording],
) -> Vec<(Status, Vec<f64>)> {
    #[cfg(target_arch = "x86_64")]
    {
        match SimdPath::selected() {
            SimdPath::Avx512 => {
                // SAFETY: selected only where the CPU reports AVX-512F, the only feature
                // the function enables.
                return unsafe {
                    run_avx512::<N>(nets, errors, initial_u, initial_pressure, exc, layout, rec)
                };
            }
            SimdPath::Avx2 => {
                // SAFETY: selected only where the CPU reports AVX2, the only feature the
                // function enables.
                return unsafe {
                    run_avx2::<N>(nets, errors, initial_u, initial_pressure, exc, layout, rec)
                };
            }
            SimdPath::Baseline => {}
        }
    }
    run_body::<BaselineKernel, N>(nets, errors, initial_u, initial_pressure, exc, layout, rec)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,fma")]
#[allow(clippy::too_many_arguments)]
unsafe fn run_avx512<const N: usize>(
    nets: &[&Network],
    errors: &[CamErrors],
    initial_u: &[&[f64]],
    initial_pressure: Option<&[&[f64]]>,
    exc: &Excitation,
    layout: &MetricLayout,
    rec: &mut [Recording],
) -> Vec<(Status, Vec<f64>)> {
    run_body::<Avx512Kernel, N>(nets, errors, initial_u, initial_pressure, exc, layout, rec)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
#[allow(clippy::too_many_arguments)]
unsafe fn run_avx2<const N: usize>(
    nets: &[&Network],
    errors: &[CamErrors],
    initial_u: &[&[f64]],
    initial_pressure: Option<&[&[f64]]>,
    exc: &Excitation,
    layout: &MetricLayout,
    rec: &mut [Recording],
) -> Vec<(Status, Vec<f64>)> {
    run_body::<Avx2Kernel, N>(nets, errors, initial_u, initial_pressure, exc, layout, rec)
}

/// The stepping half of a block's integration: fixed-step RK4 from every lane's static
/// equilibrium, a lane's step taken again as [`SUBSTEPS`] substeps where a contact
/// switched inside it, and divergence parked per lane. It knows nothing of metrics: the
/// [`measure::Measurer`] reads its state between [`Stepper::begin`] and
/// [`Stepper::advance`].
struct Stepper<'a, const N: usize> {
    block: &'a Block<N>,
    exc: &'a Excitation,
    /// Variants in the block (the rest of the lanes are padding).
    count: usize,
    omega: f64,
    profile_order: f64,
    /// Deviations, their rates and the chamber pressures at the step start.
    u: Rows<N>,
    v: Rows<N>,
    pr: Vec<Lane<N>>,
    /// The step start's accelerations, pressure rates, forces and deflections (stage 1 of
    /// RK4), once [`Stepper::begin`] has run.
    a1: Rows<N>,
    r1: Vec<Lane<N>>,
    force: Vec<Lane<N>>,
    defl: Vec<Lane<N>>,
    /// The cam of every lane at the step's start, midpoint and end.
    cam: [CamLanes<N>; 3],
    rk: Stages<N>,
    /// The state of the lanes whose step is taken again as substeps.
    sub: Substeps<N>,
    /// Each lane as a block of its own, with its own substep scratch: a step where only
    /// a few lanes switched a contact takes its substeps for those lanes alone
    /// ([`LONE_REFINE_LANES`]). Empty for a one-lane block.
    lone: Vec<Block<1>>,
    lone_sub: Substeps<1>,
    lone_rk: Stages<1>,
    /// A lone lane's stage-1 rates at the step start (copied out of `a1`, `r1`).
    lone_a1: Rows<1>,
    lone_r1: Vec<Lane<1>>,
    /// The table points of the step last taken as substeps, where the table does not
    /// store them ([`Excitation::step_detail`]).
    detail: StepDetail,
    /// The hydraulic elements (their chamber pressures are states).
    hydraulic: Vec<usize>,
    /// The contact elements whose switching makes a step take substeps.
    contacts: Vec<usize>,
    /// Contacts that some lane cannot integrate stably at this step once closed
    /// ([`crate::integrate::closed_contact_omega_step`]), with those lanes.
    unstable: Vec<(usize, [bool; N])>,
    diverged: [bool; N],
    /// Where each diverged lane left its bounds: step and state.
    divergence: [(usize, Option<usize>); N],
}

impl<'a, const N: usize> Stepper<'a, N> {
    fn new(
        block: &'a Block<N>,
        lane_nets: &[&Network; N],
        count: usize,
        initial_u: &[&[f64]],
        initial_pressure: Option<&[&[f64]]>,
        exc: &'a Excitation,
    ) -> Stepper<'a, N> {
        let pick = |l: usize| l.min(count - 1);
        let (omega, n) = (exc.plan.omega, exc.profile_order);
        let (nc, ne) = (block.coordinates, block.elements.len());
        let mut u = [[0.0; N]; MAX_COORDINATES];
        let mut v = [[0.0; N]; MAX_COORDINATES];
        // Every variant starts at rest in its static equilibrium: absolute velocities
        // q̇ = v + κ·ḣ are zero, so the deviation velocities are −κ·ḣ of the lane's own
        // cam (its eccentricity and profile error move the lift on the base circle too).
        let start = cam_lanes(&exc.points[0], &block.errors, omega, n);
        for l in 0..N {
            for j in 0..nc {
                u[j][l] = initial_u[pick(l)].get(j).copied().unwrap_or(0.0);
                v[j][l] = -block.kappa[j][l] * start.rate[l];
            }
        }
        // Hydraulic chamber pressures (Pa), one slot per element, used only at the
        // hydraulic elements; they start at their static value, the supply pressure,
        // unless given.
        let hydraulic: Vec<usize> = (0..ne)
            .filter(|&e| matches!(block.elements[e].law, BlockLaw::Hydraulic { .. }))
            .collect();
        let mut pr = vec![[0.0; N]; ne];
        for (k, &e) in hydraulic.iter().enumerate() {
            if let BlockLaw::Hydraulic(law::Hydraulic {
                supply_pressure: Lanes(supply),
                ..
            }) = &block.elements[e].law
            {
                for l in 0..N {
                    pr[e][l] = match initial_pressure {
                        Some(p) => p[pick(l)].get(k).copied().unwrap_or(supply[l]),
                        None => supply[l],
                    };
                }
            }
        }
        let h = exc.plan.step;
        let unstable = (0..ne)
            .filter_map(|e| {
                let mask = std::array::from_fn(|l| {
                    crate::integrate::closed_contact_omega_step(lane_nets[l], e, h)
                        > crate::integrate::RK4_STABILITY_LIMIT
                });
                mask.iter().any(|m| *m).then_some((e, mask))
            })
            .collect();
        let contacts = (0..ne)
            .filter(|&e| matches!(block.elements[e].law, BlockLaw::Contact { .. }))
            .collect();
        Stepper {
            block,
            exc,
            count,
            omega,
            profile_order: n,
            u,
            v,
            pr,
            a1: [[0.0; N]; MAX_COORDINATES],
            r1: vec![[0.0; N]; ne],
            force: vec![[0.0; N]; ne],
            defl: vec![[0.0; N]; ne],
            cam: [start; 3],
            rk: Stages::new(ne),
            sub: Substeps::new(ne),
            lone: if N > 1 {
                (0..N)
                    .map(|l| Block::new(&[lane_nets[l]], [block.errors.lane(l)]))
                    .collect()
            } else {
                Vec::new()
            },
            lone_sub: Substeps::new(ne),
            lone_rk: Stages::new(ne),
            lone_a1: [[0.0]; MAX_COORDINATES],
            lone_r1: vec![[0.0]; ne],
            detail: StepDetail::default(),
            hydraulic,
            contacts,
            unstable,
            diverged: [false; N],
            divergence: [(0, None); N],
        }
    }

    /// The cam of every lane at a table point.
    #[inline(always)]
    fn cam_at(&self, p: &ExcitationPoint) -> CamLanes<N> {
        cam_lanes(p, &self.block.errors, self.omega, self.profile_order)
    }

    /// The start of step `step`: the cam at its three table points and the right-hand
    /// side at its start (stage 1), which is also what the metrics read.
    #[inline(always)]
    fn begin<K: Kernel>(&mut self, step: usize) {
        let [p0, p1, p2] = self.exc.step_points(step);
        // The previous step's end is this one's start, the same table point, unless the
        // table wrapped round to the revolution's first point.
        self.cam[0] = if step > 0 && !step.is_multiple_of(self.exc.plan.steps_per_revolution) {
            self.cam[2]
        } else {
            self.cam_at(p0)
        };
        self.cam[1] = self.cam_at(p1);
        self.cam[2] = self.cam_at(p2);
        prefetch_points(self.exc.step_points(step + PREFETCH_STEPS));
        K::rhs(
            self.block,
            &self.cam[0],
            &self.u,
            &self.v,
            &self.pr,
            &mut self.a1,
            &mut self.force,
            &mut self.defl,
            &mut self.r1,
        );
        for (e, mask) in &self.unstable {
            for l in 0..N {
                if mask[l] && !self.diverged[l] && self.force[*e][l] > 0.0 {
                    self.diverged[l] = true;
                    self.divergence[l] = (step, Some(crate::integrate::UNSTABLE_CONTACT_STATE + e));
                }
            }
        }
    }

    /// Takes step `step` from the state [`Stepper::begin`] evaluated.
    #[inline(always)]
    fn advance<K: Kernel>(&mut self, step: usize) {
        let b = self.block;
        let nc = b.coordinates;
        let h = self.exc.plan.step;
        // RK4 over the step; where a contact switched inside it (the contact pattern of
        // the stages differs from the step start's), that lane's step is integrated again
        // as SUBSTEPS substeps from the same start ([`plan::SUBSTEPS`]). The choice is
        // per lane, from the lane's own state only, so results do not depend on the
        // block a variant shares.
        let pattern0 = contact_pattern(&self.contacts, &self.force);
        let switched = stages::<K, N>(
            b,
            [&self.cam[0], &self.cam[1], &self.cam[2]],
            h,
            &self.u,
            &self.v,
            &self.pr,
            &self.a1,
            &self.r1,
            &self.hydraulic,
            &self.contacts,
            Some(&pattern0),
            &mut self.rk,
        );
        let refine = switched.iter().any(|s| *s);
        // A step where few lanes switched takes its substeps for those lanes alone, each
        // in its one-lane block, before the update (they use scratch of their own); else
        // for the whole block, after it (they reuse the trial's stage scratch).
        let alone = refine && N > 1 && switched.iter().filter(|s| **s).count() <= LONE_REFINE_LANES;
        let mut sub_bad = [false; N];
        if alone {
            sub_bad = self.substeps_alone::<K>(step, &switched);
        } else if refine {
            self.sub.u[..nc].copy_from_slice(&self.u[..nc]);
            self.sub.v[..nc].copy_from_slice(&self.v[..nc]);
            for &e in &self.hydraulic {
                self.sub.p[e] = self.pr[e];
            }
        }
        let mut bad = update(
            &mut self.u,
            &mut self.v,
            &mut self.pr,
            &self.a1,
            &self.r1,
            &self.hydraulic,
            &b.deviation_bound,
            &b.bound_lanes,
            h,
            &self.rk,
        );
        if refine {
            if !alone {
                sub_bad = substeps::<K, N>(
                    b,
                    self.exc,
                    self.exc.step_detail(step, &mut self.detail),
                    [&self.cam[0], &self.cam[2]],
                    &self.a1,
                    &self.r1,
                    &self.hydraulic,
                    &self.contacts,
                    &mut self.sub,
                    &mut self.rk,
                );
            }
            // A lane that takes the substeps is judged by their states, not the trial's.
            for l in 0..N {
                bad[l] &= !switched[l];
                bad[l] |= switched[l] & sub_bad[l];
                if switched[l] {
                    for j in 0..nc {
                        self.u[j][l] = self.sub.u[j][l];
                        self.v[j][l] = self.sub.v[j][l];
                    }
                    for &e in &self.hydraulic {
                        self.pr[e][l] = self.sub.p[e][l];
                    }
                }
            }
        }
        if bad.iter().any(|b| *b) {
            self.park(step, &bad);
        }
    }

    /// Step `step` as [`SUBSTEPS`] substeps for each `switched` lane alone, in its
    /// one-lane block, from its step start; leaves each one's end state in that lane of
    /// `sub` and returns the lanes whose state left its bounds. Each lane performs the
    /// operations it would in the block (module doc), so the bits are the block's.
    /// Inlined: a function of its own would be compiled without the run's target
    /// features, its fused multiply-adds library calls.
    #[inline(always)]
    fn substeps_alone<K: Kernel>(&mut self, step: usize, switched: &[bool; N]) -> [bool; N] {
        let nc = self.block.coordinates;
        let mut bad = [false; N];
        for l in (0..N).filter(|&l| switched[l]) {
            for j in 0..nc {
                self.lone_sub.u[j] = [self.u[j][l]];
                self.lone_sub.v[j] = [self.v[j][l]];
                self.lone_a1[j] = [self.a1[j][l]];
            }
            for &e in &self.hydraulic {
                self.lone_sub.p[e] = [self.pr[e][l]];
                self.lone_r1[e] = [self.r1[e][l]];
            }
            let cams = [self.cam[0].lane(l), self.cam[2].lane(l)];
            bad[l] = substeps::<K, 1>(
                &self.lone[l],
                self.exc,
                self.exc.step_detail(step, &mut self.detail),
                [&cams[0], &cams[1]],
                &self.lone_a1,
                &self.lone_r1,
                &self.hydraulic,
                &self.contacts,
                &mut self.lone_sub,
                &mut self.lone_rk,
            )[0];
            for j in 0..nc {
                self.sub.u[j][l] = self.lone_sub.u[j][0];
                self.sub.v[j][l] = self.lone_sub.v[j][0];
            }
            for &e in &self.hydraulic {
                self.sub.p[e][l] = self.lone_sub.p[e][0];
            }
        }
        bad
    }

    /// Marks the `bad` lanes diverged at `step` (recording which state left its bounds
    /// first, for the row's status_detail) and parks them at rest, so that they cost
    /// nothing and poison nothing.
    #[cold]
    fn park(&mut self, step: usize, bad: &[bool; N]) {
        let b = self.block;
        let nc = b.coordinates;
        for l in 0..N {
            if !bad[l] {
                continue;
            }
            if !self.diverged[l] {
                let (u, v, pr) = (&self.u, &self.v, &self.pr);
                let state = (0..nc)
                    .find(|&j| {
                        !((u[j][l].abs() < b.deviation_bound[j]) & (v[j][l].abs() < DIVERGED_RATE))
                    })
                    .or_else(|| {
                        self.hydraulic
                            .iter()
                            .position(|&e| {
                                pr[e][l].is_nan() | (pr[e][l].abs() >= DIVERGED_PRESSURE)
                            })
                            .map(|k| nc + k)
                    });
                self.divergence[l] = (step, state);
            }
            self.diverged[l] = true;
            for j in 0..nc {
                self.u[j][l] = 0.0;
                self.v[j][l] = 0.0;
            }
            for &e in &self.hydraulic {
                self.pr[e][l] = 0.0;
            }
        }
    }
}

/// How many steps ahead [`prefetch_points`] asks for the table points: a revolution's
/// table (eight points a step, 104 bytes each: 10 MB for seed 000 at 3000 rpm) is far
/// larger than the level-2 cache, and every block streams all of it.
const PREFETCH_STEPS: usize = 4;

/// Asks the CPU to bring the table points `p` into the cache before they are read. A
/// hint only: no value changes.
#[inline(always)]
fn prefetch_points(p: [&ExcitationPoint; 3]) {
    #[cfg(target_arch = "x86_64")]
    for point in &p[1..] {
        let at = (*point as *const ExcitationPoint).cast::<i8>();
        // SAFETY: a prefetch reads nothing and faults on no address; both addresses lie
        // inside the point (104 bytes, so at most two cache lines).
        unsafe {
            use std::arch::x86_64::{_mm_prefetch, _MM_HINT_T0};
            _mm_prefetch::<_MM_HINT_T0>(at);
            _mm_prefetch::<_MM_HINT_T0>(
                at.wrapping_add(std::mem::size_of::<ExcitationPoint>() - 1),
            );
        }
    }
}

/// Most switched lanes a step refines one lane at a time ([`Stepper::substeps_alone`]);
/// with more, the whole block takes the substeps. A step's contact switches in a lane or
/// two at a time (a contact opens or closes in one variant, not in sixteen at once), and
/// one lane alone costs a fraction of a block; at several the block is cheaper again.
const LONE_REFINE_LANES: usize = 3;

/// Substep state: the deviations, rates and chamber pressures of a step taken again as
/// substeps, and the stage-1 rates of its substeps after the first.
struct Substeps<const M: usize> {
    u: Rows<M>,
    v: Rows<M>,
    p: Vec<Lane<M>>,
    a1: Rows<M>,
    r1: Vec<Lane<M>>,
}

impl<const M: usize> Substeps<M> {
    fn new(elements: usize) -> Substeps<M> {
        Substeps {
            u: [[0.0; M]; MAX_COORDINATES],
            v: [[0.0; M]; MAX_COORDINATES],
            p: vec![[0.0; M]; elements],
            a1: [[0.0; M]; MAX_COORDINATES],
            r1: vec![[0.0; M]; elements],
        }
    }
}

/// A step of block `b` as [`SUBSTEPS`] RK4 substeps of the state in `s` (set to the step
/// start), whose table points are `points` ([`Excitation::step_detail`]), whose stage-1
/// rates are `a1`, `r1` and whose cam at the step's start and end is `cams`; leaves the
/// end state in `s` and returns the lanes whose state left its bounds in any substep.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn substeps<K: Kernel, const M: usize>(
    b: &Block<M>,
    exc: &Excitation,
    points: &[ExcitationPoint; 2 * SUBSTEPS + 1],
    cams: [&CamLanes<M>; 2],
    a1: &Rows<M>,
    r1: &[Lane<M>],
    hydraulic: &[usize],
    contacts: &[usize],
    s: &mut Substeps<M>,
    rk: &mut Stages<M>,
) -> [bool; M] {
    let hs = exc.plan.step / SUBSTEPS as f64;
    // Not a closure: a closure does not inherit the caller's target features.
    let (omega, n) = (exc.plan.omega, exc.profile_order);
    let mut bad = [false; M];
    for i in 0..SUBSTEPS {
        let q = [&points[2 * i], &points[2 * i + 1], &points[2 * i + 2]];
        let d0 = if i == 0 {
            *cams[0]
        } else {
            cam_lanes(q[0], &b.errors, omega, n)
        };
        let d1 = cam_lanes(q[1], &b.errors, omega, n);
        let d2 = if i + 1 == SUBSTEPS {
            *cams[1]
        } else {
            cam_lanes(q[2], &b.errors, omega, n)
        };
        // The first substep starts at the step's start: its stage 1 is the step's.
        if i > 0 {
            K::rhs(
                b,
                &d0,
                &s.u,
                &s.v,
                &s.p,
                &mut s.a1,
                &mut rk.force,
                &mut rk.defl,
                &mut s.r1,
            );
        }
        let (sa, sr) = if i == 0 { (a1, r1) } else { (&s.a1, &s.r1[..]) };
        stages::<K, M>(
            b,
            [&d0, &d1, &d2],
            hs,
            &s.u,
            &s.v,
            &s.p,
            sa,
            sr,
            hydraulic,
            contacts,
            None,
            rk,
        );
        let sub_bad = update(
            &mut s.u,
            &mut s.v,
            &mut s.p,
            sa,
            sr,
            hydraulic,
            &b.deviation_bound,
            &b.bound_lanes,
            hs,
            rk,
        );
        for l in 0..M {
            bad[l] |= sub_bad[l];
        }
    }
    bad
}

/// One block's integration: the stepper takes the steps, the measurer reads each step's
/// start; recordings `rec[l]` follow lane `l`.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn run_body<K: Kernel, const N: usize>(
    nets: &[&Network],
    errors: &[CamErrors],
    initial_u: &[&[f64]],
    initial_pressure: Option<&[&[f64]]>,
    exc: &Excitation,
    layout: &MetricLayout,
    rec: &mut [Recording],
) -> Vec<(Status, Vec<f64>)> {
    let count = nets.len().min(N);
    assert!(
        count > 0 && errors.len() >= count && initial_u.len() >= count,
        "integrate_block needs 1..=WIDE_LANES variants"
    );
    // Pad a partial block with copies of its last variant; their results are dropped.
    let pick = |l: usize| l.min(count - 1);
    let lane_nets: [&Network; N] = std::array::from_fn(|l| nets[pick(l)]);
    let lane_errors: [CamErrors; N] = std::array::from_fn(|l| errors[pick(l)]);
    let block = Block::new(&lane_nets, lane_errors);
    let mut stepper = Stepper::new(&block, &lane_nets, count, initial_u, initial_pressure, exc);
    let mut measurer = measure::Measurer::new(&lane_nets, exc, layout, &stepper);
    for step in 0..exc.plan.total_steps() {
        stepper.begin::<K>(step);
        measurer.sample(step, &stepper, rec);
        stepper.advance::<K>(step);
    }
    measurer.finish(&stepper)
}
