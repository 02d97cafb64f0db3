//! The element laws, written once for one value and for a group of lanes.
//!
//! Contract: each law of [`super::network::ElementLaw`] except friction (which lives in
//! [`super::friction`]) is evaluated here and only here, by generic code over [`Real`]: a
//! number type with the four arithmetic operations, a square root, a power, and
//! compare-then-select instead of branches. [`Real`] is implemented for `f64` (the
//! statics, the tests, the trace) and for [`Lanes`] (the CPU integrator's
//! `[f64; LANES]`, one variant per lane, all lanes through the same instructions), so
//! the two can no longer drift apart: the numbers the statics balance are, operation for
//! operation, those the integration steps. The WGSL twin (`shaders/integrate.wgsl`,
//! `force_*`) is held to these laws by `integrate::gpu::law_probe`.
//!
//! Each law's coefficients are kept in the form the evaluation needs ([`Spring`],
//! [`Contact`], [`Gas`], [`Hydraulic`]): reciprocals precomputed (`1/depth`,
//! `1/Δp_t`), the Hertz power picked once per element ([`HertzPower`]), so an evaluation
//! is the same instruction sequence for every lane. Every evaluation is a fixed sequence
//! of IEEE operations in the order written, with no fused multiply-add, so each lane of
//! a [`Lanes`] evaluation has the bits of the `f64` evaluation of its own coefficients —
//! save the 3/2 Hertz power, which each type forms its own way, within 3.4e-16 of the
//! other ([`Real::three_halves_power`] says why).
//!
//! Why compare-and-select and not `f64::max`/`min` or `if`: `max` also orders NaN and
//! costs several instructions per lane, and a branch on one lane's value cannot be
//! taken for all lanes at once; a compare that yields a [`Real::Mask`] and a select are
//! one vector instruction each.

use std::ops::{Add, BitAnd, Div, Mul, Sub};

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
    /// Square root.
    fn sqrt(self) -> Self;
    /// `self` to the power `p` (`f64::powf`).
    fn powf(self, p: f64) -> Self;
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
    fn sqrt(self) -> Self {
        f64::sqrt(self)
    }
    #[inline(always)]
    fn powf(self, p: f64) -> Self {
        f64::powf(self, p)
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
    fn sqrt(self) -> Self {
        Lanes(std::array::from_fn(|l| self.0[l].sqrt()))
    }
    #[inline(always)]
    fn powf(self, p: f64) -> Self {
        Lanes(std::array::from_fn(|l| self.0[l].powf(p)))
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
        self.preload + self.stiffness * delta
    }

    /// Force at deflection `delta` and deflection rate `delta_rate` (N).
    #[inline(always)]
    pub fn force(&self, delta: T, delta_rate: T) -> T {
        self.elastic_force(delta) + self.damping * delta_rate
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
            self.linear * x + self.quadratic * x * x + self.hertz * xp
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
        s * s * (T::splat(3.0) - T::splat(2.0) * s)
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
        let total = elastic + c * fade * delta_rate;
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
        self.spring_preload + self.area * T::select(p.gt(zero), p, zero)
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
        let q = self.area * x_rate + self.check_valve_flow(dp) + self.leakage_flow(dp);
        self.bulk_modulus / self.chamber_volume(x) * q
    }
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
}
