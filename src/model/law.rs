//! The element laws, written once for one value and for a group of lanes.
//!
//! Contract: each law of [`super::network::ElementLaw`] is evaluated here and only here,
//! by generic code over [`Real`]: a number type with the four arithmetic operations, an
//! absolute value, a square root, a power, and compare-then-select instead of branches. [`Real`] is implemented for `f64` (the
//! statics, the tests, the trace) and for [`Lanes`] (the CPU integrator's
//! `[f64; LANES]`, one variant per lane, all lanes through the same instructions), so
//! the two can no longer drift apart: the numbers the statics balance are, operation for
//! operation, those the integration steps. The WGSL twin (`shaders/integrate.wgsl`,
//! `force_*`) is held to these laws by `integrate::gpu::law_probe`.
//!
//! Each law's coefficients are kept in the form the evaluation needs ([`Spring`],
//! [`Contact`], [`Gas`], [`Hydraulic`], [`Friction`]): reciprocals precomputed (`1/depth`,
//! `1/Δp_t`), the Hertz power picked once per element ([`HertzPower`]), so an evaluation
//! is the same instruction sequence for every lane. Every evaluation is a fixed sequence
//! of IEEE operations in the order written, a multiply-add fused exactly where the code
//! writes [`Real::mul_add`] (one rounding, as IEEE 754 defines it, on every instruction
//! path), so each lane of a [`Lanes`] evaluation has the bits of the `f64` evaluation of
//! its own coefficients —
//! save the 3/2 Hertz power, which each type forms its own way, within 3.4e-16 of the
//! other ([`Real::three_halves_power`] says why).
//!
//! Why compare-and-select and not `f64::max`/`min` or `if`: `max` also orders NaN and
//! costs several instructions per lane, and a branch on one lane's value cannot be
//! taken for all lanes at once; a compare that yields a [`Real::Mask`] and a select are
//! one vector instruction each.

use std::ops::{Add, BitAnd, Div, Mul, Sub};

use super::friction::{FrictionLaw, DYNAMIC_VELOCITY_RATIO};
use super::network::{ContactLaw, GasLaw, HydraulicLaw, SpringLaw};

/// A number the element laws can be evaluated in: `f64`, or [`Lanes`] of `f64`.
///
/// Every operation is the IEEE-754 double operation (lane by lane for [`Lanes`]), so a
/// law gives the same bits in either.
pub trait Real:
    Copy + Add<Output = Self> + Sub<Output = Self> + Mul<Output = Self> + Div<Output = Self>
{
    /// The result of a comparison: `bool`, or one per lane.
    type Mask: Copy + BitAnd<Output = Self::Mask>;
    /// The constant `x` (in every lane).
    fn splat(x: f64) -> Self;
    /// `self > other`.
    fn gt(self, other: Self) -> Self::Mask;
    /// `self < other`.
    fn lt(self, other: Self) -> Self::Mask;
    /// `self >= other`.
    fn ge(self, other: Self) -> Self::Mask;
    /// `self <= other`.
    fn le(self, other: Self) -> Self::Mask;
    /// `yes` where `mask` holds, else `no`.
    fn select(mask: Self::Mask, yes: Self, no: Self) -> Self;
    /// Absolute value (the sign bit cleared).
    fn abs(self) -> Self;
    /// Square root.
    fn sqrt(self) -> Self;
    /// `self` to the power `p` (`f64::powf`).
    fn powf(self, p: f64) -> Self;
    /// `self·a + b` with one rounding (IEEE 754 fusedMultiplyAdd, `f64::mul_add`): one
    /// instruction where the code is compiled for FMA, a correctly rounded library call
    /// where not — the same bits either way.
    fn mul_add(self, a: Self, b: Self) -> Self;
    /// `self^(3/2)` for `self >= 0`, the point-contact Hertz power (seed 003), in the
    /// type's own form: `powf(1.5)` for `f64` (within glibc's 0.52 ulp, 1.2e-16
    /// relative, of the exact power; the statics have always balanced that value, so
    /// the start states keep their bits), `x·√x` for [`Lanes`] (two roundings, 2.2e-16
    /// relative; a square root and a product are one vector instruction each where
    /// `powf` is a library call per lane, and the integration has always stepped that
    /// value). The two differ by less than 3.4e-16 of the Hertz term.
    fn three_halves_power(self) -> Self;
}

impl Real for f64 {
    type Mask = bool;
    #[inline(always)]
    fn splat(x: f64) -> Self {
        x
    }
    #[inline(always)]
    fn gt(self, other: Self) -> bool {
        self > other
    }
    #[inline(always)]
    fn lt(self, other: Self) -> bool {
        self < other
    }
    #[inline(always)]
    fn ge(self, other: Self) -> bool {
        self >= other
    }
    #[inline(always)]
    fn le(self, other: Self) -> bool {
        self <= other
    }
    #[inline(always)]
    fn select(mask: bool, yes: Self, no: Self) -> Self {
        if mask {
            yes
        } else {
            no
        }
    }
    #[inline(always)]
    fn abs(self) -> Self {
        f64::abs(self)
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        f64::sqrt(self)
    }
    #[inline(always)]
    fn powf(self, p: f64) -> Self {
        f64::powf(self, p)
    }
    #[inline(always)]
    fn mul_add(self, a: Self, b: Self) -> Self {
        f64::mul_add(self, a, b)
    }
    #[inline(always)]
    fn three_halves_power(self) -> Self {
        f64::powf(self, 1.5)
    }
}

/// `N` values side by side, each lane an independent `f64`; the operations act lane by
/// lane. Passed and returned by value (whole-lane values), which is the form the
/// compiler keeps in vector registers (see `integrate::cpu`).
#[derive(Debug, Clone, Copy, PartialEq)]
#[repr(transparent)]
pub struct Lanes<const N: usize>(pub [f64; N]);

/// One comparison result per lane, all ones for true and zero for false: the form a
/// vector compare produces and a blend consumes (a `bool` per lane would be packed into
/// bytes and unpacked again around every select).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(transparent)]
pub struct LaneMask<const N: usize>(pub [u64; N]);

/// The mask word of a comparison's outcome.
#[inline(always)]
fn mask_word(holds: bool) -> u64 {
    if holds {
        u64::MAX
    } else {
        0
    }
}

impl<const N: usize> Lanes<N> {
    /// The lanes `f(0), f(1), …`.
    #[inline(always)]
    pub fn from_fn(f: impl FnMut(usize) -> f64) -> Self {
        Lanes(std::array::from_fn(f))
    }
}

macro_rules! lane_operator {
    ($trait:ident, $method:ident, $op:tt) => {
        impl<const N: usize> $trait for Lanes<N> {
            type Output = Self;
            #[inline(always)]
            fn $method(self, other: Self) -> Self {
                Lanes(std::array::from_fn(|l| self.0[l] $op other.0[l]))
            }
        }
    };
}
lane_operator!(Add, add, +);
lane_operator!(Sub, sub, -);
lane_operator!(Mul, mul, *);
lane_operator!(Div, div, /);

impl<const N: usize> BitAnd for LaneMask<N> {
    type Output = Self;
    #[inline(always)]
    fn bitand(self, other: Self) -> Self {
        LaneMask(std::array::from_fn(|l| self.0[l] & other.0[l]))
    }
}

impl<const N: usize> Real for Lanes<N> {
    type Mask = LaneMask<N>;
    #[inline(always)]
    fn splat(x: f64) -> Self {
        Lanes([x; N])
    }
    #[inline(always)]
    fn gt(self, other: Self) -> LaneMask<N> {
        LaneMask(std::array::from_fn(|l| mask_word(self.0[l] > other.0[l])))
    }
    #[inline(always)]
    fn lt(self, other: Self) -> LaneMask<N> {
        LaneMask(std::array::from_fn(|l| mask_word(self.0[l] < other.0[l])))
    }
    #[inline(always)]
    fn ge(self, other: Self) -> LaneMask<N> {
        LaneMask(std::array::from_fn(|l| mask_word(self.0[l] >= other.0[l])))
    }
    #[inline(always)]
    fn le(self, other: Self) -> LaneMask<N> {
        LaneMask(std::array::from_fn(|l| mask_word(self.0[l] <= other.0[l])))
    }
    #[inline(always)]
    fn select(mask: LaneMask<N>, yes: Self, no: Self) -> Self {
        Lanes(std::array::from_fn(|l| {
            if mask.0[l] != 0 {
                yes.0[l]
            } else {
                no.0[l]
            }
        }))
    }
    #[inline(always)]
    fn abs(self) -> Self {
        Lanes(std::array::from_fn(|l| self.0[l].abs()))
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        Lanes(std::array::from_fn(|l| self.0[l].sqrt()))
    }
    #[inline(always)]
    fn powf(self, p: f64) -> Self {
        Lanes(std::array::from_fn(|l| self.0[l].powf(p)))
    }
    #[inline(always)]
    fn mul_add(self, a: Self, b: Self) -> Self {
        Lanes(std::array::from_fn(|l| self.0[l].mul_add(a.0[l], b.0[l])))
    }
    #[inline(always)]
    fn three_halves_power(self) -> Self {
        self * self.sqrt()
    }
}

/// A spring-damper's coefficients ([`SpringLaw`]): `F = F0 + k δ + c δ̇`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Spring<T> {
    /// Force at zero deflection, N.
    pub preload: T,
    /// Rate, N/m.
    pub stiffness: T,
    /// Viscous damping, N·s/m.
    pub damping: T,
}

impl Spring<f64> {
    /// The law's coefficients.
    pub fn of(s: &SpringLaw) -> Self {
        Spring {
            preload: s.preload,
            stiffness: s.stiffness,
            damping: s.damping,
        }
    }
}

impl<T: Real> Spring<T> {
    /// Force without the damping, `F0 + k δ` (N).
    #[inline(always)]
    pub fn elastic_force(&self, delta: T) -> T {
        self.stiffness.mul_add(delta, self.preload)
    }

    /// Force at deflection `delta` and deflection rate `delta_rate` (N).
    #[inline(always)]
    pub fn force(&self, delta: T, delta_rate: T) -> T {
        self.damping.mul_add(delta_rate, self.elastic_force(delta))
    }
}

/// The power `x^p` of a contact's Hertz term, in the cheapest exact-enough form for the
/// exponent: chosen once per element (the structure signature fixes the exponent for a
/// block), so the lanes all take one path.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum HertzPower {
    /// `p = 1`: `x`.
    One,
    /// `p = 3/2` (point contact, seed 003): [`Real::three_halves_power`].
    ThreeHalves,
    /// `p = 2`: `x·x`.
    Two,
    /// Any other exponent: `powf`.
    General(f64),
}

impl HertzPower {
    /// The form for exponent `p`.
    pub fn of(p: f64) -> Self {
        if p == 1.0 {
            HertzPower::One
        } else if p == 1.5 {
            HertzPower::ThreeHalves
        } else if p == 2.0 {
            HertzPower::Two
        } else {
            HertzPower::General(p)
        }
    }

    /// The exponent.
    pub fn exponent(self) -> f64 {
        match self {
            HertzPower::One => 1.0,
            HertzPower::ThreeHalves => 1.5,
            HertzPower::Two => 2.0,
            HertzPower::General(p) => p,
        }
    }

    /// `x^p` for `x >= 0`.
    #[inline(always)]
    pub fn of_penetration<T: Real>(self, x: T) -> T {
        match self {
            HertzPower::One => x,
            HertzPower::ThreeHalves => x.three_halves_power(),
            HertzPower::Two => x * x,
            HertzPower::General(p) => x.powf(p),
        }
    }

    /// `p·x^(p−1)`'s power part `x^(p−1)` for `x > 0` (the tangent stiffness).
    #[inline(always)]
    fn derivative_power<T: Real>(self, x: T) -> T {
        match self {
            HertzPower::One => T::splat(1.0),
            HertzPower::ThreeHalves => x.sqrt(),
            HertzPower::Two => x,
            HertzPower::General(p) => x.powf(p - 1.0),
        }
    }
}

/// A one-sided contact's coefficients ([`ContactLaw`]): for `δ > 0`,
/// `F = max(0, k1 δ + k2 δ² + kh δ^p + c·STEP(δ, 0, d)·δ̇)`, else 0.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Contact<T> {
    /// No quadratic or Hertz part (in any lane): the elastic force is `k1·x` and the
    /// power of `x` is not evaluated.
    pub linear_only: bool,
    /// Linear stiffness k1, N/m.
    pub linear: T,
    /// Quadratic stiffness k2, N/m².
    pub quadratic: T,
    /// Hertzian coefficient kh, N/m^p.
    pub hertz: T,
    /// The Hertzian power `x^p`.
    pub power: HertzPower,
    /// Damping while closing, N·s/m.
    pub penetration_damping: T,
    /// Damping while opening, N·s/m.
    pub separation_damping: T,
    /// `1/d` of the damping's fade-in depth `d`, 1/m (infinite for `d <= 0`: the full
    /// damping at any penetration).
    pub inv_depth: T,
}

impl Contact<f64> {
    /// The law's coefficients.
    pub fn of(c: &ContactLaw) -> Self {
        Contact {
            linear_only: c.quadratic == 0.0 && c.hertz == 0.0,
            linear: c.linear,
            quadratic: c.quadratic,
            hertz: c.hertz,
            power: HertzPower::of(c.hertz_exponent),
            penetration_damping: c.penetration_damping,
            separation_damping: c.separation_damping,
            inv_depth: if c.damping_depth > 0.0 {
                1.0 / c.damping_depth
            } else {
                f64::INFINITY
            },
        }
    }
}

impl<T: Real> Contact<T> {
    /// Elastic force at the penetration `x >= 0` (N).
    #[inline(always)]
    pub fn elastic_force_at_penetration(&self, x: T) -> T {
        if self.linear_only {
            self.linear * x
        } else {
            let xp = self.power.of_penetration(x);
            self.hertz
                .mul_add(xp, (self.quadratic * x).mul_add(x, self.linear * x))
        }
    }

    /// Elastic part of the force at deflection `delta` (N; 0 while open).
    #[inline(always)]
    pub fn elastic_force(&self, delta: T) -> T {
        let zero = T::splat(0.0);
        self.elastic_force_at_penetration(T::select(delta.gt(zero), delta, zero))
    }

    /// Tangent stiffness of the elastic part at `delta` (N/m; 0 while open).
    #[inline(always)]
    pub fn tangent_stiffness(&self, delta: T) -> T {
        let zero = T::splat(0.0);
        let closed = delta.gt(zero);
        let x = T::select(closed, delta, zero);
        let exponent = T::splat(self.power.exponent());
        let k = self.linear
            + T::splat(2.0) * self.quadratic * x
            + self.hertz * exponent * self.power.derivative_power(x);
        T::select(closed, k, zero)
    }

    /// The damping's cubic fade-in `s²(3 − 2s)`, `s = min(x/d, 1)`, at penetration
    /// `x >= 0`: continuous force at first touch (the ADAMS `IMPACT` convention; a jump
    /// from 0 to `c δ̇` drops fixed-step RK4 to first order, DESIGN §1).
    #[inline(always)]
    pub fn damping_fade(&self, x: T) -> T {
        let one = T::splat(1.0);
        let s0 = x * self.inv_depth;
        let s = T::select(s0.lt(one), s0, one);
        s * s * T::splat(-2.0).mul_add(s, T::splat(3.0))
    }

    /// Full contact force at deflection `delta` and rate `delta_rate`, damping included
    /// (N); never negative, 0 while open. The damping is `penetration_damping` while
    /// `δ̇ > 0` and `separation_damping` otherwise (seed 002, eqs 1–2).
    #[inline(always)]
    pub fn force(&self, delta: T, delta_rate: T) -> T {
        let zero = T::splat(0.0);
        let closed = delta.gt(zero);
        let x = T::select(closed, delta, zero);
        let elastic = self.elastic_force_at_penetration(x);
        let fade = self.damping_fade(x);
        let c = T::select(
            delta_rate.gt(zero),
            self.penetration_damping,
            self.separation_damping,
        );
        let total = (c * fade).mul_add(delta_rate, elastic);
        T::select(closed & total.gt(zero), total, zero)
    }
}

/// A gas load's coefficient ([`GasLaw`]): `F = A·Δp`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Gas<T> {
    /// Area the pressure difference acts on, m².
    pub area: T,
}

impl Gas<f64> {
    /// The law's coefficient.
    pub fn of(g: &GasLaw) -> Self {
        Gas { area: g.area }
    }
}

impl<T: Real> Gas<T> {
    /// Force under the pressure difference `pressure` across the valve head (Pa) (N).
    #[inline(always)]
    pub fn force(&self, pressure: f64) -> T {
        self.area * T::splat(pressure)
    }
}

/// A hydraulic lash adjuster's coefficients ([`HydraulicLaw`], seed 004, eqs 14–16).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hydraulic<T> {
    /// Plunger area `A`, m².
    pub area: T,
    /// Chamber volume `V0` at zero deflection, m³.
    pub volume: T,
    /// The chamber volume's floor, 1 % of `V0`, m³.
    pub min_volume: T,
    /// Effective bulk modulus β, Pa.
    pub bulk_modulus: T,
    /// Supply pressure `p_s`, gauge, Pa.
    pub supply_pressure: T,
    /// Plunger spring preload `F_s`, N.
    pub spring_preload: T,
    /// Check-valve orifice coefficient `C_d·S·sqrt(2/ρ)`, m³/(s·√Pa).
    pub check_valve_coefficient: T,
    /// Laminar-transition pressure drop `Δp_t`, Pa.
    pub laminar_pressure: T,
    /// `1/Δp_t`, 1/Pa.
    pub inv_laminar_pressure: T,
    /// Check-valve flow at the transition, `C_d·S·sqrt(2/ρ)·sqrt(Δp_t)`, m³/s.
    pub transition_flow: T,
    /// Leakage conductance, m³/(s·Pa).
    pub leakage_conductance: T,
}

impl Hydraulic<f64> {
    /// The law's coefficients.
    pub fn of(h: &HydraulicLaw) -> Self {
        Hydraulic {
            area: h.area,
            volume: h.volume,
            min_volume: 0.01 * h.volume,
            bulk_modulus: h.bulk_modulus,
            supply_pressure: h.supply_pressure,
            spring_preload: h.spring_preload,
            check_valve_coefficient: h.check_valve_coefficient,
            laminar_pressure: h.laminar_pressure,
            inv_laminar_pressure: 1.0 / h.laminar_pressure,
            transition_flow: h.check_valve_coefficient * h.laminar_pressure.sqrt(),
            leakage_conductance: h.leakage_conductance,
        }
    }
}

impl<T: Real> Hydraulic<T> {
    /// Element force at chamber pressure `p`: `F_s + A·max(P, 0)` (N).
    #[inline(always)]
    pub fn force(&self, p: T) -> T {
        let zero = T::splat(0.0);
        self.area
            .mul_add(T::select(p.gt(zero), p, zero), self.spring_preload)
    }

    /// Check-valve flow into the chamber for the pressure drop `dp = p_s − P` (m³/s): 0
    /// for `dp <= 0`, the orifice law `C·sqrt(dp)` from `Δp_t` up, and below it the C¹
    /// cubic `Q_t·s²(5 − 3s)/2`, `s = dp/Δp_t` ([`HydraulicLaw::check_valve_flow`] says
    /// why).
    #[inline(always)]
    pub fn check_valve_flow(&self, dp: T) -> T {
        let s = dp * self.inv_laminar_pressure;
        let laminar =
            self.transition_flow * s * s * (T::splat(5.0) - T::splat(3.0) * s) / T::splat(2.0);
        let orifice = self.check_valve_coefficient * dp.sqrt();
        let open = T::select(dp.ge(self.laminar_pressure), orifice, laminar);
        T::select(dp.le(T::splat(0.0)), T::splat(0.0), open)
    }

    /// Leakage flow into the chamber for the pressure drop `dp = p_s − P` (m³/s;
    /// negative while `P > p_s`).
    #[inline(always)]
    pub fn leakage_flow(&self, dp: T) -> T {
        self.leakage_conductance * dp
    }

    /// Chamber volume at compression `x`, `V0 − A·x` held above 1 % of `V0` (m³).
    #[inline(always)]
    pub fn chamber_volume(&self, x: T) -> T {
        let v = self.volume - self.area * x;
        T::select(v.gt(self.min_volume), v, self.min_volume)
    }

    /// `dP/dt = β/V · (A·ẋ + Q_cv + Q_l)` (Pa/s) at pressure `p`, compression `x` and
    /// compression rate `x_rate` (seed 004, eq 14).
    #[inline(always)]
    pub fn pressure_rate(&self, p: T, x: T, x_rate: T) -> T {
        let dp = self.supply_pressure - p;
        let q = self.area.mul_add(x_rate, self.check_valve_flow(dp)) + self.leakage_flow(dp);
        self.bulk_modulus / self.chamber_volume(x) * q
    }
}

/// A friction element's coefficients ([`FrictionLaw`], seed 001): a regularised Coulomb
/// law pressed by another element's force, `F = N·μ(|S|)·s/|S|` along the slip `s`,
/// `|S| = sqrt(s² + w²)` with the slip `w` across it ([`FrictionLaw`] has the law and
/// the slips).
///
/// The three pieces of `μ(x)/x` ([`Friction::coefficient_per_slip`]) are all evaluated
/// and one selected per lane: each is the very sequence of operations the branch that
/// picks it would run, so a lane has the bits of a branching evaluation, and the pieces
/// a lane does not pick (`μ_d/0` at rest) are discarded, not used.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Friction<T> {
    /// Normal force per unit of the pressing element's force (its absolute value).
    pub normal_ratio: T,
    /// Normal force added whatever that force, N (the valve spring's lateral force on
    /// the guide, [`FrictionLaw::normal_offset`]).
    pub normal_offset: T,
    /// Static coefficient μ_s.
    pub static_coefficient: T,
    /// Dynamic coefficient μ_d.
    pub dynamic_coefficient: T,
    /// Static transition slip speed v_s, m/s.
    pub static_velocity: T,
    /// For the cam contact: the cam base radius r_b, m (the cam surface slides under a
    /// flat tappet at `ω·(r_b + h)`); `None` between two train parts.
    pub drive_radius: Option<T>,
    /// For the cam contact: `b²/12` of the cam width b, m² (the contact line's second
    /// moment about its middle, [`FrictionLaw::cam_width`]); `None` elsewhere.
    pub width_moment: Option<T>,
}

impl Friction<f64> {
    /// The law's coefficients.
    pub fn of(f: &FrictionLaw) -> Self {
        Friction {
            normal_ratio: f.normal_ratio,
            normal_offset: f.normal_offset,
            static_coefficient: f.static_coefficient,
            dynamic_coefficient: f.dynamic_coefficient,
            static_velocity: f.static_velocity,
            drive_radius: f.cam_drive_radius,
            width_moment: f.cam_drive_radius.map(|_| f.cam_width * f.cam_width / 12.0),
        }
    }
}

impl<T: Real> Friction<T> {
    /// Normal force `ratio·|F| + offset` (N) from the pressing element's force `F`.
    #[inline(always)]
    pub fn normal_force(&self, pressing_force: T) -> T {
        self.normal_ratio * pressing_force.abs() + self.normal_offset
    }

    /// The slip along the force (m/s): the coordinates' part `dd`, plus for the cam
    /// contact the cam surface's `ω·(r_b + h)` at camshaft speed `omega` and lift `lift`.
    #[inline(always)]
    pub fn slip(&self, dd: T, omega: f64, lift: T) -> T {
        match self.drive_radius {
            Some(r) => dd + T::splat(omega) * (r + lift),
            None => dd,
        }
    }

    /// The slip across the force (m/s) and, for the cam contact, its lever
    /// `ρ = sqrt(h'² + b²/12)` (m, `h' = ḣ/ω` from the lift rate `rate`): there the
    /// spinning tappet's `ρ·φ̇` (`spin_speed` = φ̇); elsewhere `axial_speed`, the
    /// absolute sliding speed of the axial coordinate in its bore or guide (0 without one).
    #[inline(always)]
    pub fn cross_slip(&self, axial_speed: T, spin_speed: T, omega: f64, rate: T) -> (T, Option<T>) {
        match self.width_moment {
            Some(b2) => {
                let xc = rate / T::splat(omega);
                let rho = (xc * xc + b2).sqrt();
                (rho * spin_speed, Some(rho))
            }
            None => (axial_speed, None),
        }
    }

    /// For the cam contact, the cam friction's lever about the camshaft `r_b + h` (m):
    /// its force `F` adds `F·(r_b + h)` to the drive torque. `None` elsewhere.
    #[inline(always)]
    pub fn drive_lever(&self, lift: T) -> Option<T> {
        self.drive_radius.map(|r| r + lift)
    }

    /// `μ(x)/x`, 1/(m/s), at slip speed `x >= 0`: `μ_s·(3 − y²)/(2·v_s)` up to `v_s`
    /// (`y = x/v_s`; finite at rest, so `F = N·s·μ(x)/x` has no division by a vanishing
    /// slip), the cubic step `(μ_s + (μ_d − μ_s)·t²(3 − 2t))/x` from `v_s` to
    /// `v_d = 2·v_s` (`t = (x − v_s)/(v_d − v_s)`), `μ_d/x` beyond.
    #[inline(always)]
    pub fn coefficient_per_slip(&self, x: T) -> T {
        let (mu_s, mu_d, v_s) = (
            self.static_coefficient,
            self.dynamic_coefficient,
            self.static_velocity,
        );
        let v_d = T::splat(DYNAMIC_VELOCITY_RATIO) * v_s;
        let y = x / v_s;
        let sticking = mu_s * (T::splat(3.0) - y * y) / (T::splat(2.0) * v_s);
        let t = (x - v_s) / (v_d - v_s);
        let step = (mu_s + (mu_d - mu_s) * t * t * (T::splat(3.0) - T::splat(2.0) * t)) / x;
        let sliding = mu_d / x;
        T::select(x.le(v_s), sticking, T::select(x.lt(v_d), step, sliding))
    }

    /// The friction coefficient `μ(x)` at slip speed `x >= 0`.
    #[inline(always)]
    pub fn coefficient(&self, x: T) -> T {
        self.coefficient_per_slip(x) * x
    }

    /// `N·μ(|S|)/|S|` (N·s/m) at normal force `n`, slip `s` along the force and `w`
    /// across it: the force is this times `s`, the cam contact's spin moment this times
    /// `ρ·w`.
    #[inline(always)]
    pub fn force_per_slip(&self, n: T, s: T, w: T) -> T {
        n * self.coefficient_per_slip((s * s + w * w).sqrt())
    }

    /// Force along the slip (N) at normal force `n`, slip `s` along it and `w` across it.
    #[inline(always)]
    pub fn force(&self, n: T, s: T, w: T) -> T {
        self.force_per_slip(n, s, w) * s
    }

    /// Dissipated power `N·μ(|S|)·|S| = N·(μ/|S|)·|S|²` (W).
    #[inline(always)]
    pub fn power(&self, n: T, s: T, w: T) -> T {
        let x2 = s * s + w * w;
        n * self.coefficient_per_slip(x2.sqrt()) * x2
    }
}

/// The lever of the `[camshaft_drive]` friction about the camshaft (m), its Coulomb
/// force `μ·|F_n|` on the lobe's contact: the contact point's distance from the camshaft
/// axis along the contact normal, `(r_b + r_r + h)·cos α − r_r` (an in-line roller of
/// radius `r_r`; `r_b + h` for a flat follower, whose pressure angle is 0;
/// `integrate::rotation::drive_friction_lever` has the geometry).
#[inline(always)]
pub fn drive_friction_lever<T: Real>(base_radius: T, roller_radius: T, lift: T, cos_p: T) -> T {
    (base_radius + roller_radius + lift) * cos_p - roller_radius
}

/// The lever of a desmodromic closing cam's friction about the camshaft (m): its pad's
/// centre is `R = R_0 + r_c − s·h` from the axis (`centre_closed = R_0 + r_c`), the
/// pressure angle `tan α_c = s·|h'|/R` (`lift_slope` = h'), the lever
/// `R·cos α_c − r_c = R²/sqrt(R² + (s·h')²) − r_c`.
#[inline(always)]
pub fn closing_friction_lever<T: Real>(
    centre_closed: T,
    pad_radius: T,
    lift_ratio: T,
    lift: T,
    lift_slope: T,
) -> T {
    let r = centre_closed - lift_ratio * lift;
    let radial = lift_ratio * lift_slope;
    r * r / (r * r + radial * radial).sqrt() - pad_radius
}

/// Lanes from one value per lane: `gather(&each, |law| law.field)`.
fn gather<L, const N: usize>(each: &[L; N], field: impl Fn(&L) -> f64) -> Lanes<N> {
    Lanes::from_fn(|l| field(&each[l]))
}

impl<const N: usize> Spring<Lanes<N>> {
    /// Lane `l` holds `each[l]`'s coefficients.
    pub fn lanes(each: &[Spring<f64>; N]) -> Self {
        Spring {
            preload: gather(each, |s| s.preload),
            stiffness: gather(each, |s| s.stiffness),
            damping: gather(each, |s| s.damping),
        }
    }
}

impl<const N: usize> Contact<Lanes<N>> {
    /// Lane `l` holds `each[l]`'s coefficients. The power is lane 0's: the lanes of a
    /// block share one network structure, exponents included.
    pub fn lanes(each: &[Contact<f64>; N]) -> Self {
        Contact {
            linear_only: each.iter().all(|c| c.linear_only),
            linear: gather(each, |c| c.linear),
            quadratic: gather(each, |c| c.quadratic),
            hertz: gather(each, |c| c.hertz),
            power: each[0].power,
            penetration_damping: gather(each, |c| c.penetration_damping),
            separation_damping: gather(each, |c| c.separation_damping),
            inv_depth: gather(each, |c| c.inv_depth),
        }
    }
}

impl<const N: usize> Gas<Lanes<N>> {
    /// Lane `l` holds `each[l]`'s coefficient.
    pub fn lanes(each: &[Gas<f64>; N]) -> Self {
        Gas {
            area: gather(each, |g| g.area),
        }
    }
}

impl<const N: usize> Hydraulic<Lanes<N>> {
    /// Lane `l` holds `each[l]`'s coefficients.
    pub fn lanes(each: &[Hydraulic<f64>; N]) -> Self {
        Hydraulic {
            area: gather(each, |h| h.area),
            volume: gather(each, |h| h.volume),
            min_volume: gather(each, |h| h.min_volume),
            bulk_modulus: gather(each, |h| h.bulk_modulus),
            supply_pressure: gather(each, |h| h.supply_pressure),
            spring_preload: gather(each, |h| h.spring_preload),
            check_valve_coefficient: gather(each, |h| h.check_valve_coefficient),
            laminar_pressure: gather(each, |h| h.laminar_pressure),
            inv_laminar_pressure: gather(each, |h| h.inv_laminar_pressure),
            transition_flow: gather(each, |h| h.transition_flow),
            leakage_conductance: gather(each, |h| h.leakage_conductance),
        }
    }
}

impl<const N: usize> Friction<Lanes<N>> {
    /// Lane `l` holds `each[l]`'s coefficients. Whether the element is the cam
    /// contact's is lane 0's: the lanes of a block share one network structure.
    pub fn lanes(each: &[Friction<f64>; N]) -> Self {
        let cam = each[0].drive_radius.is_some();
        Friction {
            normal_ratio: gather(each, |f| f.normal_ratio),
            normal_offset: gather(each, |f| f.normal_offset),
            static_coefficient: gather(each, |f| f.static_coefficient),
            dynamic_coefficient: gather(each, |f| f.dynamic_coefficient),
            static_velocity: gather(each, |f| f.static_velocity),
            drive_radius: cam.then(|| gather(each, |f| f.drive_radius.unwrap_or(0.0))),
            width_moment: cam.then(|| gather(each, |f| f.width_moment.unwrap_or(0.0))),
        }
    }
}

#[cfg(test)]
mod tests {
    //! Each lane of a [`Lanes`] evaluation is the `f64` evaluation of its own
    //! coefficients, bit for bit (`to_bits`), on states either side of every compare; the
    //! 3/2 Hertz power alone is formed differently, and agrees within the 3.4e-16 of the
    //! Hertz term that [`Real::three_halves_power`] states.

    // The lane loops index several same-length arrays by the lane number on purpose.
    #![allow(clippy::needless_range_loop)]

    use super::*;

    const N: usize = 8;

    /// Eight states per call, lane `l` the `l`-th, from `values` cycled with an offset.
    fn spread(values: &[f64], offset: usize) -> Lanes<N> {
        Lanes::from_fn(|l| values[(l + offset) % values.len()])
    }

    fn contacts(exponent: f64) -> [Contact<f64>; N] {
        std::array::from_fn(|l| {
            Contact::of(&ContactLaw {
                linear: if l % 3 == 0 {
                    0.0
                } else {
                    1e7 * (1.0 + l as f64)
                },
                quadratic: 1e10 * l as f64,
                hertz: 4.7e10 * (1.0 + 0.1 * l as f64),
                hertz_exponent: exponent,
                penetration_damping: 200.0 * (1 + l) as f64,
                separation_damping: 900.0,
                damping_depth: if l == 5 { 0.0 } else { 5e-6 },
            })
        })
    }

    #[test]
    fn every_lane_is_the_scalar_law_of_its_own_coefficients() {
        let deflections = [-2e-5, 0.0, 1e-9, 2e-6, 5e-6, 7e-6, 3e-5, 1e-3];
        let rates = [-3.0, -0.2, 0.0, 0.4, 2.0];
        let mut compared = 0;
        for exponent in [1.0, 1.1, 1.5, 2.0] {
            let each = contacts(exponent);
            let lanes = Contact::lanes(&each);
            for k in 0..deflections.len() * rates.len() {
                let d = spread(&deflections, k);
                let dd = spread(&rates, k / 3);
                let f = lanes.force(d, dd);
                let k_t = lanes.tangent_stiffness(d);
                for l in 0..N {
                    let scalar = each[l].force(d.0[l], dd.0[l]);
                    if exponent == 1.5 {
                        // x·√x against powf(1.5): 3.4e-16 of the Hertz term.
                        let hertz = each[l].hertz * d.0[l].max(0.0).powf(1.5);
                        assert!(
                            (f.0[l] - scalar).abs() <= 3.4e-16 * hertz,
                            "p = 1.5, lane {l}: {} against {scalar}",
                            f.0[l]
                        );
                    } else {
                        assert_eq!(
                            f.0[l].to_bits(),
                            scalar.to_bits(),
                            "p = {exponent}, lane {l}"
                        );
                    }
                    let tangent = each[l].tangent_stiffness(d.0[l]);
                    assert_eq!(k_t.0[l].to_bits(), tangent.to_bits(), "p = {exponent}");
                    compared += 1;
                }
            }
        }
        let springs: [Spring<f64>; N] = std::array::from_fn(|l| Spring {
            preload: 300.0 - 50.0 * l as f64,
            stiffness: 4e4 * (1 + l) as f64,
            damping: 3.0 * l as f64,
        });
        let spring_lanes = Spring::lanes(&springs);
        let hydraulics: [Hydraulic<f64>; N] = std::array::from_fn(|l| {
            Hydraulic::of(&HydraulicLaw {
                area: 9.5e-5,
                volume: 4e-7 * (1.0 + 0.05 * l as f64),
                bulk_modulus: 1e9,
                supply_pressure: 3e5,
                spring_preload: 10.0,
                check_valve_coefficient: 8.5e-9,
                laminar_pressure: 5e4 * (1 + l) as f64,
                leakage_conductance: 3e-15,
            })
        });
        let hydraulic_lanes = Hydraulic::lanes(&hydraulics);
        let pressures = [-2e5, 0.0, 1e5, 2.7e5, 3e5, 3.5e5, 2e7];
        let compressions = [-1e-4, 0.0, 1e-3, 4.3e-3, 6e-3];
        for k in 0..pressures.len() * compressions.len() {
            let (d, dd) = (spread(&compressions, k), spread(&rates, k));
            let p = spread(&pressures, k / 2);
            let s = spring_lanes.force(d, dd);
            let f = hydraulic_lanes.force(p);
            let rate = hydraulic_lanes.pressure_rate(p, d, dd);
            for l in 0..N {
                let (x, xr, pl) = (d.0[l], dd.0[l], p.0[l]);
                assert_eq!(s.0[l].to_bits(), springs[l].force(x, xr).to_bits());
                assert_eq!(f.0[l].to_bits(), hydraulics[l].force(pl).to_bits());
                let r = hydraulics[l].pressure_rate(pl, x, xr);
                assert_eq!(rate.0[l].to_bits(), r.to_bits(), "lane {l}: P {pl}, x {x}");
                compared += 1;
            }
        }
        assert!(compared > 1000, "{compared}");
    }

    #[test]
    fn every_friction_lane_is_the_scalar_law_of_its_own_coefficients() {
        // Slips either side of v_s = 1 mm/s and v_d = 2·v_s (and on them), both signs.
        let slips = [
            -3.0, -2.1e-3, -2e-3, -1.3e-3, -1e-3, -4e-4, 0.0, 1e-7, 5e-4, 1e-3, 1.5e-3, 2e-3, 0.8,
        ];
        let across = [0.0, 3e-4, -1.2e-3, 2.5];
        let forces = [-800.0, 0.0, 35.0, 1200.0];
        let mut compared = 0;
        for cam in [false, true] {
            let each: [Friction<f64>; N] = std::array::from_fn(|l| {
                Friction::of(&FrictionLaw {
                    normal_element: 0,
                    normal_ratio: [1.0, 0.05][l % 2],
                    normal_offset: if l == 3 { 6.5 } else { 0.0 },
                    static_coefficient: 0.23 - 0.01 * l as f64,
                    dynamic_coefficient: 0.16 - 0.005 * l as f64,
                    static_velocity: 1e-3 * (1.0 + 0.25 * (l / 4) as f64),
                    cam_drive_radius: cam.then_some(0.015 + 1e-4 * l as f64),
                    cam_width: 0.012,
                    axial: None,
                })
            });
            let lanes = Friction::lanes(&each);
            let (omega, lift, rate) = (
                150.0,
                spread(&[0.0, 2e-3, 8e-3], 0),
                spread(&[-0.6, 0.0, 1.1], 1),
            );
            for k in 0..slips.len() * across.len() * forces.len() {
                let dd = spread(&slips, k);
                let axial = spread(&across, k / slips.len());
                let pressing = spread(&forces, k / (slips.len() * across.len()));
                let n = lanes.normal_force(pressing);
                let s = lanes.slip(dd, omega, lift);
                let (w, rho) = lanes.cross_slip(axial, dd, omega, rate);
                let f = lanes.force(n, s, w);
                let p = lanes.power(n, s, w);
                for l in 0..N {
                    let e = &each[l];
                    let nl = e.normal_force(pressing.0[l]);
                    let sl = e.slip(dd.0[l], omega, lift.0[l]);
                    let (wl, rl) = e.cross_slip(axial.0[l], dd.0[l], omega, rate.0[l]);
                    assert_eq!(n.0[l].to_bits(), nl.to_bits(), "lane {l}");
                    assert_eq!(s.0[l].to_bits(), sl.to_bits(), "lane {l}");
                    assert_eq!(w.0[l].to_bits(), wl.to_bits(), "lane {l}");
                    assert_eq!(rho.map(|r| r.0[l].to_bits()), rl.map(f64::to_bits));
                    let fl = e.force(nl, sl, wl);
                    assert_eq!(f.0[l].to_bits(), fl.to_bits(), "lane {l}: s {sl}, w {wl}");
                    assert_eq!(p.0[l].to_bits(), e.power(nl, sl, wl).to_bits(), "lane {l}");
                    compared += 1;
                }
            }
        }
        assert!(compared > 1000, "{compared}");
    }

    /// The selected pieces of `μ(x)/x` are the branching law's, bit for bit, and the law
    /// is continuous at `v_s` and `v_d` (a C¹ transition: no jump for RK4 to step over).
    #[test]
    fn the_friction_coefficient_is_the_branching_law_and_continuous() {
        let law = Friction::of(&FrictionLaw {
            normal_element: 0,
            normal_ratio: 1.0,
            normal_offset: 0.0,
            static_coefficient: 0.23,
            dynamic_coefficient: 0.16,
            static_velocity: 1e-3,
            cam_drive_radius: None,
            cam_width: 0.0,
            axial: None,
        });
        let branching = |x: f64| {
            let (mu_s, mu_d, v_s) = (0.23, 0.16, 1e-3);
            let v_d = DYNAMIC_VELOCITY_RATIO * v_s;
            if x <= v_s {
                let y = x / v_s;
                mu_s * (3.0 - y * y) / (2.0 * v_s)
            } else if x < v_d {
                let t = (x - v_s) / (v_d - v_s);
                (mu_s + (mu_d - mu_s) * t * t * (3.0 - 2.0 * t)) / x
            } else {
                mu_d / x
            }
        };
        for i in 0..=4000 {
            let x = i as f64 * 1e-6;
            assert_eq!(
                law.coefficient_per_slip(x).to_bits(),
                branching(x).to_bits(),
                "x {x}"
            );
        }
        // 1.5·μ_s/v_s at rest; μ_s at v_s; μ_d from v_d on (to rounding, 1e-15).
        assert!((law.coefficient_per_slip(0.0) - 345.0).abs() < 1e-12);
        for (x, mu) in [(1e-3, 0.23), (2e-3, 0.16), (5e-2, 0.16)] {
            assert!((law.coefficient(x) - mu).abs() < 1e-15, "μ({x})");
            let h = 1e-12;
            let jump = law.coefficient(x + h) - law.coefficient(x - h);
            assert!(jump.abs() < 1e-9, "μ jumps by {jump} at {x}");
        }
    }
}
