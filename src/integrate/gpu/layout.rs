//! The buffers the GPU integrator reads and writes, laid out once.
//!
//! Contract: every struct here is `#[repr(C)]`, `bytemuck::Pod`, made of 4-byte scalar
//! members only, and mirrors the WGSL struct of the same name in `shaders/integrate.wgsl`
//! member by member (so both layouts are the plain C layout: offset = 4 × index, no
//! padding). `tests/shader_validation.rs` checks every size and member offset against
//! naga's reflection of the shader, so the two cannot drift apart silently.
//!
//! Per-lane arrays are indexed `[i * lanes + lane]` (lane innermost) so neighbouring
//! invocations touch neighbouring words.

use bytemuck::{Pod, Zeroable};

/// `NONE` in the shader: no contact slot.
pub const NONE: u32 = u32::MAX;
/// Element law codes (`ElementShape::law`).
pub const LAW_SPRING: u32 = 0;
/// One-sided contact.
pub const LAW_CONTACT: u32 = 1;
/// Gas force on the valve head: `k0` (area) × the table's `gas_pressure`.
pub const LAW_GAS: u32 = 2;
/// Hydraulic lash adjuster: force from its chamber pressure, a state of its own.
pub const LAW_HYDRAULIC: u32 = 3;
/// Regularised Coulomb friction pressed by element `source`'s force (seed 001).
pub const LAW_FRICTION: u32 = 4;
/// Hertz exponent codes (`ElementShape::power`): exact fast paths, then `pow`.
pub const POWER_ONE: u32 = 0;
/// δ^1.5 as δ·sqrt(δ).
pub const POWER_THREE_HALVES: u32 = 1;
/// δ².
pub const POWER_TWO: u32 = 2;
/// `pow(δ, p)`.
pub const POWER_GENERAL: u32 = 3;
/// `ElementShape::flags`: the cam contact whose Hertz stress is reported.
pub const FLAG_HERTZ: u32 = 1;
/// The valve seat.
pub const FLAG_SEAT: u32 = 2;
/// The valve spring.
pub const FLAG_SPRING: u32 = 4;
/// A friction element the cam surface slides under (`cam_friction`).
pub const FLAG_CAM_FRICTION: u32 = 8;
/// A contact whose force has a lever about the camshaft (its lift coefficient in `k7`).
pub const FLAG_CAM_LEVER: u32 = 16;
/// With [`FLAG_CAM_LEVER`]: the lift is projected by cos α.
pub const FLAG_LIFT_COS: u32 = 32;
/// Element forces the shader keeps per invocation (`ef`, the friction normal forces): a
/// network with friction or drive metrics has at most this many elements on the GPU.
pub const SHADER_MAX_ELEMENTS: usize = 64;
/// Size of the shader's per-invocation coordinate arrays.
pub const SHADER_MAX_COORDINATES: usize = 16;
// The shader must hold every network the model allows.
const _: () = assert!(SHADER_MAX_COORDINATES >= crate::model::network::MAX_COORDINATES);
/// Size of the shader's per-invocation chamber-pressure arrays: hydraulic elements a
/// network may have on the GPU (the shipped topologies have at most one).
pub const SHADER_MAX_CHAMBERS: usize = 4;
/// Workgroup size of `main` (`@workgroup_size(64)`).
pub const WORKGROUP_SIZE: u32 = 64;

/// Uniform parameters of one batch at one speed.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Default, Pod, Zeroable)]
pub struct Params {
    /// Lanes (variants) in the batch.
    pub lanes: u32,
    /// Coordinates of the network.
    pub coords: u32,
    /// Elements of the network.
    pub elements: u32,
    /// Monitored contacts (`ContactAcc` slots per lane).
    pub contacts: u32,
    /// Camshaft orders accumulated.
    pub orders: u32,
    /// Steps per camshaft revolution.
    pub steps_per_rev: u32,
    /// Steps before measuring.
    pub settle_steps: u32,
    /// Steps in all.
    pub total_steps: u32,
    /// Most steps one dispatch advances a lane.
    pub chunk_steps: u32,
    /// Valve coordinate.
    pub valve: u32,
    /// 1: compensated (Kahan) update of u, v; 0: plain.
    pub compensated: u32,
    /// Hydraulic chambers (pressure states) of the network, ≤ [`SHADER_MAX_CHAMBERS`];
    /// their `CoordState` slots follow the coordinates'.
    pub chambers: u32,
    /// Step, s.
    pub h: f32,
    /// Camshaft angular velocity, rad/s.
    pub omega: f32,
    /// Profile-error harmonic number n.
    pub profile_order: f32,
    /// Cam angle per step, degrees.
    pub step_angle_deg: f32,
}

/// The structure of one element, shared by every lane.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Default, Pod, Zeroable)]
pub struct ElementShape {
    /// Coordinate of term 0 (unused terms: 0, with a zero coefficient).
    pub coord0: u32,
    /// Coordinate of term 1.
    pub coord1: u32,
    /// Coordinate of term 2.
    pub coord2: u32,
    /// Coordinate of term 3.
    pub coord3: u32,
    /// Projection of term 0: 0 one, 1 cos α, 2 sin α.
    pub proj0: u32,
    /// Projection of term 1.
    pub proj1: u32,
    /// Projection of term 2.
    pub proj2: u32,
    /// Projection of term 3.
    pub proj3: u32,
    /// `LAW_*` code.
    pub law: u32,
    /// Hertz exponent code (`POWER_*`).
    pub power: u32,
    /// Hertz exponent p (for [`POWER_GENERAL`]).
    pub exponent: f32,
    /// Index of its `ContactAcc` slot, or [`NONE`].
    pub contact_slot: u32,
    /// `FLAG_*` bits.
    pub flags: u32,
    /// Index of its chamber-pressure state ([`LAW_HYDRAULIC`]), or [`NONE`].
    pub chamber: u32,
    /// [`LAW_FRICTION`]: the element whose force is the normal force (0 otherwise).
    pub source: u32,
    /// [`LAW_FRICTION`]: the coordinate whose absolute speed is the cross slip, or
    /// [`NONE`].
    pub axial: u32,
}

/// The numbers of one element for one lane.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Default, Pod, Zeroable)]
pub struct ElementParams {
    /// Coefficient of term 0.
    pub c0: f32,
    /// Coefficient of term 1.
    pub c1: f32,
    /// Coefficient of term 2.
    pub c2: f32,
    /// Coefficient of term 3.
    pub c3: f32,
    /// Kinematic excitation E_one.
    pub e_one: f32,
    /// E_cos.
    pub e_cos: f32,
    /// E_sin.
    pub e_sin: f32,
    /// Gap, m.
    pub gap: f32,
    /// Spring: preload. Contact: linear stiffness. Gas: area, m². Hydraulic: plunger
    /// spring preload, N.
    pub k0: f32,
    /// Spring: stiffness. Contact: quadratic stiffness. Hydraulic: plunger area, m².
    pub k1: f32,
    /// Spring: damping. Contact: Hertz coefficient. Hydraulic: chamber volume V0, m³.
    pub k2: f32,
    /// Contact: penetration damping. Hydraulic: bulk modulus, Pa.
    pub k3: f32,
    /// Contact: separation damping. Hydraulic: supply pressure, Pa.
    pub k4: f32,
    /// Contact: 1 / damping depth (1e30 for no fade-in). Hydraulic: check-valve
    /// coefficient C_d·S·sqrt(2/ρ).
    pub k5: f32,
    /// Hydraulic: pressure difference of the check valve's laminar transition, Pa.
    /// Contact: 1 where the closed contact is beyond the step's stability limit, else 0.
    pub k6: f32,
    /// Hydraulic: leakage conductance, m³/(s·Pa).
    pub k7: f32,
}

/// One coordinate of one lane.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Default, Pod, Zeroable)]
pub struct CoordParams {
    /// 1 / mass.
    pub inv_mass: f32,
    /// Kinematic ratio κ.
    pub kappa: f32,
    /// Largest |deviation| before the lane counts as diverged (cpu.rs: a metre, or
    /// 1e5 rad for a rotation, which may turn freely about its axis).
    pub deviation_bound: f32,
}

/// Per-lane numbers that are not per element.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Default, Pod, Zeroable)]
pub struct LaneParams {
    /// Eccentricity sin θ coefficient, m.
    pub ecc_sin: f32,
    /// Eccentricity cos θ coefficient, m.
    pub ecc_cos: f32,
    /// Profile error sin nθ coefficient, m.
    pub prof_sin: f32,
    /// Profile error cos nθ coefficient, m.
    pub prof_cos: f32,
    /// Valve lash, m.
    pub valve_lash: f32,
    /// E* / (π W) of the cam contact, Pa/(N/m)·m.
    pub hertz_k: f32,
    /// 1 / roller radius (0 flat), 1/m.
    pub inv_roller: f32,
    /// Cam lift above which this lane's follower is on the event, m
    /// ([`crate::integrate::event_threshold`]).
    pub event_threshold: f32,
    /// Largest kinematic valve lift, m ([`crate::integrate::kinematic_lift_max`]).
    pub kinematic_lift_max: f32,
    /// Padding.
    pub pad0: f32,
    /// Padding.
    pub pad1: f32,
    /// Padding.
    pub pad2: f32,
}

/// The nominal cam at one half step, f32 ([`crate::integrate::plan::ExcitationPoint`]).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Default, Pod, Zeroable)]
pub struct ExcitationPoint {
    /// Lift, m.
    pub lift: f32,
    /// dh/dt.
    pub lift_rate: f32,
    /// d²h/dt².
    pub lift_accel: f32,
    /// cos α.
    pub cos_pressure: f32,
    /// sin α.
    pub sin_pressure: f32,
    /// 1 / pitch radius.
    pub inv_pitch_radius: f32,
    /// Cam radius of curvature.
    pub cam_radius: f32,
    /// sin θ.
    pub sin_theta: f32,
    /// cos θ.
    pub cos_theta: f32,
    /// sin nθ.
    pub sin_n_theta: f32,
    /// cos nθ.
    pub cos_n_theta: f32,
    /// 1 from the lift peak to the end of the revolution.
    pub after_peak: f32,
    /// p_cyl − p_port, Pa.
    pub gas_pressure: f32,
}

impl From<&crate::integrate::plan::ExcitationPoint> for ExcitationPoint {
    fn from(p: &crate::integrate::plan::ExcitationPoint) -> Self {
        ExcitationPoint {
            lift: p.lift as f32,
            lift_rate: p.lift_rate as f32,
            lift_accel: p.lift_accel as f32,
            cos_pressure: p.cos_pressure as f32,
            sin_pressure: p.sin_pressure as f32,
            inv_pitch_radius: p.inv_pitch_radius as f32,
            cam_radius: p.cam_radius as f32,
            sin_theta: p.sin_theta as f32,
            cos_theta: p.cos_theta as f32,
            sin_n_theta: p.sin_n_theta as f32,
            cos_n_theta: p.cos_n_theta as f32,
            after_peak: p.after_peak as f32,
            gas_pressure: p.gas_pressure as f32,
        }
    }
}

/// One coordinate's state in one lane (deviation and its compensation terms).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Default, Pod, Zeroable)]
pub struct CoordState {
    /// Deviation u = q − κh.
    pub u: f32,
    /// Its rate.
    pub v: f32,
    /// Kahan compensation of u.
    pub u_lo: f32,
    /// Kahan compensation of v.
    pub v_lo: f32,
}

/// One lane's scalar accumulators and step counter.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Default, Pod, Zeroable)]
pub struct LaneAcc {
    /// Peak Hertz stress, Pa.
    pub stress_max: f32,
    /// Measured revolutions in which the seating impact was found.
    pub revs_seated: f32,
    /// 1 once this revolution's seating impact was found.
    pub seat_seated: f32,
    /// Seat closed at the previous sample.
    pub seat_closed_prev: f32,
    /// Seating velocity, m/s.
    pub seating_velocity: f32,
    /// Bounces this revolution.
    pub bounce_rev: f32,
    /// Most bounces in a revolution.
    pub bounce_max: f32,
    /// Largest bounce lift, m.
    pub bounce_height: f32,
    /// Peak seat force, N.
    pub seat_f_max: f32,
    /// Peak valve-spring force, N.
    pub spring_f_max: f32,
    /// Peak |valve acceleration|.
    pub a_peak: f32,
    /// Σ a² (added chunk by chunk).
    pub a_sq: f32,
    /// Largest |lift deviation|, m.
    pub dev_max: f32,
    /// Peak |valve velocity|.
    pub v_max: f32,
    /// 1 once the lane diverged.
    pub diverged: f32,
    /// Steps done.
    pub step: u32,
    /// Peak seat force in the window after first seating, N.
    pub seat_impact_max: f32,
    /// Cam angle since first seating this revolution, deg.
    pub since_seated_deg: f32,
    /// Seat deflection at the previous measured sample, m.
    pub seat_d_prev: f32,
    /// Valve velocity at the previous measured sample, m/s.
    pub valve_v_prev: f32,
    /// Valve acceleration at the previous measured sample, m/s².
    pub valve_a_prev: f32,
    /// Largest valve lift, m.
    pub lift_max: f32,
    /// Valve acceleration at the previous measured sample, m/s².
    pub accel_prev: f32,
    /// Valve acceleration two measured samples back, m/s².
    pub accel_prev2: f32,
    /// Seat force at the previous measured sample, N.
    pub seat_f_prev: f32,
    /// Seat force two measured samples back, N.
    pub seat_f_prev2: f32,
    /// Padding to 16 bytes.
    pub pad0: f32,
    /// Padding to 16 bytes.
    pub pad1: f32,
}

/// One monitored contact's accumulators in one lane; the slots after the contacts' hold
/// one hydraulic chamber each, which uses `f_max`, `f_min` (over every measured step) and
/// `p_max`, `p_min`.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Default, Pod, Zeroable)]
pub struct ContactAcc {
    /// 1 once it separated on the event.
    pub loss: f32,
    /// Loss duration this revolution, deg.
    pub dur_rev: f32,
    /// Worst revolution's loss duration.
    pub dur_max: f32,
    /// Separations this revolution.
    pub cnt_rev: f32,
    /// Worst revolution's separations.
    pub cnt_max: f32,
    /// Separated at the previous sample.
    pub in_loss: f32,
    /// Largest gap, m.
    pub gap_max: f32,
    /// Peak force.
    pub f_max: f32,
    /// Smallest force on the event (f32::MAX until the event is seen).
    pub f_min: f32,
    /// Chamber slots: peak chamber pressure, Pa (−f32::MAX until measured).
    pub p_max: f32,
    /// Chamber slots: lowest chamber pressure, Pa (f32::MAX until measured).
    pub p_min: f32,
    /// Padding.
    /// Deflection at the previous measured sample, m.
    pub d_prev: f32,
    /// Force at the previous measured sample, N.
    pub f_prev: f32,
    /// Force two measured samples back, N.
    pub f_prev2: f32,
    /// Padding to 16 bytes.
    pub pad0: f32,
    /// Padding to 16 bytes.
    pub pad1: f32,
}

/// One camshaft order's running DFT sums in one lane.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Default, Pod, Zeroable)]
pub struct OrderAcc {
    /// Σ a cos kθ.
    pub c: f32,
    /// Σ a sin kθ.
    pub s: f32,
}

/// One lane's rotation and camshaft-drive block (seed 001): what the host sets (the
/// first seven members and the closing cam's last four) and what the shader accumulates over the measured steps
/// (`shaders/integrate.wgsl`, section "friction and rotation"; the CPU twin is
/// [`crate::integrate::rotation::RotationAccumulators`]).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Default, Pod, Zeroable)]
pub struct RotationAcc {
    /// 1: the network has rotation or drive metrics.
    pub enabled: u32,
    /// Tappet rotation coordinate, or [`NONE`] (the drive alone).
    pub tappet: u32,
    /// Valve rotation coordinate, or [`NONE`].
    pub valve: u32,
    /// The lobe's contact element ([`crate::integrate::rotation::RotationSlots::cam_contact`]).
    pub cam_contact: u32,
    /// `[camshaft_drive]` friction coefficient (0 with `[rotation]`).
    pub drive_friction: f32,
    /// Cam base radius r_b, m.
    pub base_radius: f32,
    /// Roller radius r_r (0 flat), m.
    pub roller_radius: f32,
    /// 1 once the first measured sample was taken.
    pub started: f32,
    /// Tappet angle at the first measured sample, rad.
    pub tappet_start: f32,
    /// Valve angle at the first measured sample, rad.
    pub valve_start: f32,
    /// Tappet angle at the end of the latest dispatch, rad.
    pub tappet_end: f32,
    /// Valve angle at the end of the latest dispatch, rad.
    pub valve_end: f32,
    /// Peak drive torque, N·m.
    pub torque_max: f32,
    /// Smallest drive torque, N·m.
    pub torque_min: f32,
    /// Σ torque (compensated).
    pub torque_sum: f32,
    /// Its Kahan compensation.
    pub torque_lo: f32,
    /// Σ cam friction power.
    pub cam_power_sum: f32,
    /// Its Kahan compensation.
    pub cam_power_lo: f32,
    /// Σ friction power of every friction element.
    pub power_sum: f32,
    /// Its Kahan compensation.
    pub power_lo: f32,
    /// A desmodromic closing cam's contact element, or [`NONE`] (its `[camshaft_drive]`
    /// friction, [`crate::model::friction::ClosingCamDrive`]).
    pub closing_contact: u32,
    /// Closing pad centre's distance from the camshaft axis with the valve closed, m.
    pub closing_centre: f32,
    /// Closing pad radius, m.
    pub closing_pad_radius: f32,
    /// Closing pad travel per metre of lobe lift.
    pub closing_lift_ratio: f32,
}

/// Name, size and `(member, offset)` list of a mirrored struct.
pub type StructLayout = (&'static str, usize, Vec<(&'static str, usize)>);

macro_rules! layout_of {
    ($t:ident { $($m:ident),* $(,)? }) => {
        (
            stringify!($t),
            std::mem::size_of::<$t>(),
            vec![$((stringify!($m), std::mem::offset_of!($t, $m))),*],
        )
    };
}

/// Size and member offsets of every mirrored struct, as Rust lays them out, for the test
/// that compares them with naga's reflection of the shader.
pub fn struct_layouts() -> Vec<StructLayout> {
    vec![
        layout_of!(Params {
            lanes,
            coords,
            elements,
            contacts,
            orders,
            steps_per_rev,
            settle_steps,
            total_steps,
            chunk_steps,
            valve,
            compensated,
            chambers,
            h,
            omega,
            profile_order,
            step_angle_deg
        }),
        layout_of!(ElementShape {
            coord0,
            coord1,
            coord2,
            coord3,
            proj0,
            proj1,
            proj2,
            proj3,
            law,
            power,
            exponent,
            contact_slot,
            flags,
            chamber,
            source,
            axial
        }),
        layout_of!(ElementParams {
            c0,
            c1,
            c2,
            c3,
            e_one,
            e_cos,
            e_sin,
            gap,
            k0,
            k1,
            k2,
            k3,
            k4,
            k5,
            k6,
            k7
        }),
        layout_of!(CoordParams {
            inv_mass,
            kappa,
            deviation_bound
        }),
        layout_of!(LaneParams {
            ecc_sin,
            ecc_cos,
            prof_sin,
            prof_cos,
            valve_lash,
            hertz_k,
            inv_roller,
            event_threshold,
            kinematic_lift_max,
            pad0,
            pad1,
            pad2
        }),
        layout_of!(ExcitationPoint {
            lift,
            lift_rate,
            lift_accel,
            cos_pressure,
            sin_pressure,
            inv_pitch_radius,
            cam_radius,
            sin_theta,
            cos_theta,
            sin_n_theta,
            cos_n_theta,
            after_peak,
            gas_pressure
        }),
        layout_of!(CoordState { u, v, u_lo, v_lo }),
        layout_of!(LaneAcc {
            stress_max,
            revs_seated,
            seat_seated,
            seat_closed_prev,
            seating_velocity,
            bounce_rev,
            bounce_max,
            bounce_height,
            seat_f_max,
            spring_f_max,
            a_peak,
            a_sq,
            dev_max,
            v_max,
            diverged,
            step,
            seat_impact_max,
            since_seated_deg,
            seat_d_prev,
            valve_v_prev,
            valve_a_prev,
            lift_max,
            accel_prev,
            accel_prev2,
            seat_f_prev,
            seat_f_prev2,
            pad0,
            pad1
        }),
        layout_of!(ContactAcc {
            loss,
            dur_rev,
            dur_max,
            cnt_rev,
            cnt_max,
            in_loss,
            gap_max,
            f_max,
            f_min,
            p_max,
            p_min,
            d_prev,
            f_prev,
            f_prev2,
            pad0,
            pad1
        }),
        layout_of!(OrderAcc { c, s }),
        layout_of!(RotationAcc {
            enabled,
            tappet,
            valve,
            cam_contact,
            drive_friction,
            base_radius,
            roller_radius,
            started,
            tappet_start,
            valve_start,
            tappet_end,
            valve_end,
            torque_max,
            torque_min,
            torque_sum,
            torque_lo,
            cam_power_sum,
            cam_power_lo,
            power_sum,
            power_lo,
            closing_contact,
            closing_centre,
            closing_pad_radius,
            closing_lift_ratio
        }),
    ]
}
