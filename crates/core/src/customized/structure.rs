//! An arm's *structure slots*: every number of an [`ArmModel`] that the
//! dynamics use, laid out flat, so generated code can say which are fixed
//! (structural zeros, ±1 rotation entries) and which are runtime parameters.
//!
//! Layout for `N` joints ([`slot_count`] values in all):
//! 1. per joint `i`: [`Joint::origin`] rotation, row-major (9), then its
//!    translation (3) — `12 N` values;
//! 2. per link `i`: mass, centre of mass x, y, z, inertia xx, xy, xz, yy,
//!    yz, zz (about the COM, joint frame) — `10 N` values;
//! 3. gravity x, y, z (base frame) — 3 values;
//! 4. per actuator: reflected rotor inertia G²·Jm — `N` values;
//! 5. coupling matrix T, row-major (the identity for
//!    [`Coupling::Identity`]) — `N²` values.
//!
//! rtarm-codegen reads the same layout through [`slot_values`] when it
//! generates code, so the layout has one definition.
//!
//! [`Joint::origin`]: crate::model::Joint::origin

use crate::model::{ArmModel, Coupling, JointKind};

/// What generated code assumes about one structure slot.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Slot {
    /// The code was generated for exactly this value (0 or ±1) and folded it.
    Fixed(f64),
    /// A runtime parameter: any finite value.
    Param,
}

/// Number of structure slots of an `n`-joint arm.
pub const fn slot_count(n: usize) -> usize {
    12 * n + 10 * n + 3 + n + n * n
}

/// Offset of joint `i`'s origin rotation (row-major) in the slots.
pub const fn joint_slot(i: usize) -> usize {
    12 * i
}

/// Offset of link `i`'s mass in the slots (COM and inertia follow).
pub const fn link_slot(n: usize, i: usize) -> usize {
    12 * n + 10 * i
}

/// Offset of the gravity vector in the slots.
pub const fn gravity_slot(n: usize) -> usize {
    22 * n
}

/// Offset of actuator `i`'s reflected rotor inertia in the slots.
pub const fn rotor_slot(n: usize, i: usize) -> usize {
    22 * n + 3 + i
}

/// Offset of coupling entry T\[row\]\[col\] in the slots.
pub const fn coupling_slot(n: usize, row: usize, col: usize) -> usize {
    22 * n + 3 + n + row * n + col
}

/// Writes the structure slots of `model` into `out`.
///
/// Returns `None` when `out.len() != slot_count(N)` or when a link's inertia
/// tensor is not exactly symmetric (generated code stores only its upper
/// triangle).
///
/// # Real-time
/// No allocation, no panics, O(N²). Called when a model is built, not per cycle.
pub fn slot_values<const N: usize>(model: &ArmModel<N>, out: &mut [f64]) -> Option<()> {
    if out.len() != slot_count(N) {
        return None;
    }
    for (i, joint) in model.chain.joints.iter().enumerate() {
        let base = joint_slot(i);
        for r in 0..3 {
            for c in 0..3 {
                *out.get_mut(base + 3 * r + c)? = joint.origin.rotation[(r, c)];
            }
            *out.get_mut(base + 9 + r)? = joint.origin.translation[r];
        }
    }
    for (i, link) in model.chain.links.iter().enumerate() {
        let base = link_slot(N, i);
        let inertia = &link.inertia;
        for (a, b) in [(0, 1), (0, 2), (1, 2)] {
            if inertia[(a, b)] != inertia[(b, a)] {
                return None;
            }
        }
        let values = [
            link.mass,
            link.com.x,
            link.com.y,
            link.com.z,
            inertia[(0, 0)],
            inertia[(0, 1)],
            inertia[(0, 2)],
            inertia[(1, 1)],
            inertia[(1, 2)],
            inertia[(2, 2)],
        ];
        out.get_mut(base..base + 10)?.copy_from_slice(&values);
    }
    let g = gravity_slot(N);
    out.get_mut(g..g + 3)?
        .copy_from_slice(model.chain.gravity.as_slice());
    for (i, actuator) in model.actuators.iter().enumerate() {
        *out.get_mut(rotor_slot(N, i))? = actuator.reflected_inertia();
    }
    for r in 0..N {
        for c in 0..N {
            let t = match &model.coupling {
                Coupling::Identity => f64::from(u8::from(r == c)),
                Coupling::Linear(t) => t[(r, c)],
            };
            *out.get_mut(coupling_slot(N, r, c))? = t;
        }
    }
    Some(())
}

/// Checks `raw` (from [`slot_values`]) against the `slots` generated code
/// assumes, and copies the [`Slot::Param`] values, in slot order, to `params`.
///
/// Returns `None` when a fixed slot holds another value, a parameter is not
/// finite, or the lengths disagree.
///
/// # Real-time
/// No allocation, no panics, O(slots).
pub fn match_slots(raw: &[f64], slots: &[Slot], params: &mut [f64]) -> Option<()> {
    if raw.len() != slots.len() {
        return None;
    }
    let mut next = params.iter_mut();
    for (value, slot) in raw.iter().zip(slots) {
        match slot {
            Slot::Fixed(v) if *value == *v => {}
            Slot::Fixed(_) => return None,
            Slot::Param if value.is_finite() => *next.next()? = *value,
            Slot::Param => return None,
        }
    }
    next.next().is_none().then_some(())
}

/// Whether the model's joint kinds are `kinds`.
///
/// # Real-time
/// No allocation, no panics, O(N).
pub fn kinds_match<const N: usize>(model: &ArmModel<N>, kinds: &[JointKind; N]) -> bool {
    model.chain.joints.iter().zip(kinds).all(|(j, k)| j.kind == *k)
}

#[cfg(test)]
mod test {
    use super::*;
    use crate::linalg::{Mat3, Vec3};
    use crate::model::{DhParameters, Link, SerialChain};

    fn arm() -> ArmModel<2> {
        let dh = [
            DhParameters::revolute(0.0, core::f64::consts::FRAC_PI_2, 0.3, 0.0),
            DhParameters::revolute(0.4, 0.0, 0.0, 0.0),
        ];
        let link = Link::new(
            2.0,
            Vec3::new(0.1, 0.0, 0.0),
            Mat3::from_diagonal(&Vec3::new(0.1, 0.2, 0.3)),
        )
        .unwrap();
        ArmModel::rigid(SerialChain::from_standard_dh(
            &dh,
            &[link; 2],
            Vec3::new(0.0, 0.0, -9.81),
        ))
    }

    #[test]
    fn layout_places_each_quantity_at_its_offset() {
        let model = arm();
        let mut raw = [f64::NAN; slot_count(2)];
        slot_values(&model, &mut raw).unwrap();
        assert_eq!(
            raw[joint_slot(1) + 9],
            0.0,
            "joint 2 origin x is a1 = 0 (standard DH: a of row 1)"
        );
        assert_eq!(raw[link_slot(2, 1)], 2.0);
        assert_eq!(raw[link_slot(2, 1) + 9], model.chain.links[1].inertia[(2, 2)]);
        assert_eq!(raw[gravity_slot(2) + 2], -9.81);
        assert_eq!(raw[coupling_slot(2, 1, 1)], 1.0);
        assert_eq!(raw[coupling_slot(2, 0, 1)], 0.0);
        assert!(raw.iter().all(|v| v.is_finite()));
    }

    #[test]
    fn fixed_slots_must_hold_their_value() {
        let model = arm();
        let mut raw = [0.0; slot_count(2)];
        slot_values(&model, &mut raw).unwrap();
        let mut slots = [Slot::Param; slot_count(2)];
        slots[gravity_slot(2)] = Slot::Fixed(0.0);
        let mut params = [0.0; slot_count(2) - 1];
        assert!(match_slots(&raw, &slots, &mut params).is_some());
        assert_eq!(
            params[gravity_slot(2)],
            0.0,
            "slot after the fixed one moved down by one"
        );
        assert_eq!(params[gravity_slot(2) + 1], -9.81);
        slots[gravity_slot(2) + 2] = Slot::Fixed(0.0);
        assert!(
            match_slots(&raw, &slots, &mut params[..slot_count(2) - 2]).is_none(),
            "-9.81 is not 0"
        );
        slots[gravity_slot(2) + 2] = Slot::Fixed(-9.81);
        assert!(match_slots(&raw, &slots, &mut params[..slot_count(2) - 2]).is_some());
        assert!(
            match_slots(&raw, &slots, &mut params).is_none(),
            "wrong parameter count"
        );
    }

    #[test]
    fn asymmetric_inertia_is_refused() {
        let mut model = arm();
        model.chain.links[0].inertia[(0, 1)] = 1e-9;
        let mut raw = [0.0; slot_count(2)];
        assert!(slot_values(&model, &mut raw).is_none());
    }
}
