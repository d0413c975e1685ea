//! The generic recursive Newton–Euler code of `rtarm_core::dynamics`
//! (`rnea.rs` and `ArmModel`'s `inverse_dynamics_terms`), restated operation
//! for operation over any [`Scalar`]. Run on [`crate::scalar::Counted`] it
//! counts what the generic code computes per call, multiplications by the
//! 0 and ±1 entries of the joint rotations included; run on `f64` it is
//! checked against the real generic code (`tests/op_counts.rs`).

use rtarm_core::model::JointKind;

use crate::algebra::{M3, V3};
use crate::arm::{Structure, SymArm};
use crate::scalar::Scalar;

/// `Joint::placement`: (origin rotation · Rz(q), origin translation), or
/// for a prismatic joint (origin rotation, translation + z-column · q).
fn placement<S: Scalar>(arm: &SymArm<S>, i: usize, q: S) -> (M3<S>, V3<S>) {
    match arm.kinds[i] {
        JointKind::Revolute => {
            let (s, c) = (q.sin(), q.cos());
            (arm.rot[i].mul_m(&M3::rot_z(s, c)), arm.trans[i])
        }
        JointKind::Prismatic => (arm.rot[i], arm.trans[i].add(&arm.rot[i].column(2).scale(q))),
    }
}

/// `rnea::inverse_dynamics` (seed 000 eq. 2.2–2.10).
pub fn rnea<S: Scalar>(
    arm: &SymArm<S>,
    q: &[S],
    qd: &[S],
    qdd: &[S],
    velocity: bool,
    gravity: bool,
) -> Vec<S> {
    let n = arm.n();
    let zero = S::constant(0.0);
    let z = V3::new(zero, zero, S::constant(1.0));
    let mut rot = Vec::with_capacity(n);
    let mut pos = Vec::with_capacity(n);
    let mut force = Vec::with_capacity(n);
    let mut moment = Vec::with_capacity(n);
    let mut w = V3::zero();
    let mut wd = V3::zero();
    let mut vd = if gravity { arm.gravity.neg() } else { V3::zero() };
    for i in 0..n {
        let (r, p) = placement(arm, i, q[i]);
        let rt = r.transpose();
        let qdi = if velocity { qd[i] } else { zero };
        let mut vd_i = rt.mul_v(&vd.add(&wd.cross(&p)).add(&w.cross(&w.cross(&p))));
        let w_in = rt.mul_v(&w);
        let (w_i, wd_i) = match arm.kinds[i] {
            JointKind::Revolute => (
                w_in.add(&z.scale(qdi)),
                rt.mul_v(&wd)
                    .add(&w_in.cross(&z.scale(qdi)))
                    .add(&z.scale(qdd[i])),
            ),
            JointKind::Prismatic => {
                vd_i = vd_i.add(
                    &w_in
                        .cross(&z.scale(qdi))
                        .scale(S::constant(2.0))
                        .add(&z.scale(qdd[i])),
                );
                (w_in, rt.mul_v(&wd))
            }
        };
        let com = arm.com[i];
        let vc = vd_i.add(&wd_i.cross(&com)).add(&w_i.cross(&w_i.cross(&com)));
        force.push(vc.scale(arm.mass[i]));
        let inertia = arm.inertia[i];
        moment.push(inertia.mul_v(&wd_i).add(&w_i.cross(&inertia.mul_v(&w_i))));
        rot.push(r);
        pos.push(p);
        w = w_i;
        wd = wd_i;
        vd = vd_i;
    }
    let mut tau = vec![zero; n];
    let mut f = V3::zero();
    let mut nm = V3::zero();
    for i in (0..n).rev() {
        let (f_child, n_child, p_child) = if i + 1 < n {
            (rot[i + 1].mul_v(&f), rot[i + 1].mul_v(&nm), pos[i + 1])
        } else {
            (V3::zero(), V3::zero(), V3::zero())
        };
        let com = arm.com[i];
        nm = moment[i]
            .add(&n_child)
            .add(&com.cross(&force[i]))
            .add(&p_child.cross(&f_child));
        f = force[i].add(&f_child);
        tau[i] = match arm.kinds[i] {
            JointKind::Revolute => nm.z(),
            JointKind::Prismatic => f.z(),
        };
    }
    tau
}

/// `JointMatrix * JointVector` as nalgebra computes it (n² products).
fn mat_vec<S: Scalar>(t: &[Vec<S>], v: &[S], transpose: bool) -> Vec<S> {
    let n = v.len();
    (0..n)
        .map(|r| {
            let at = |c: usize| if transpose { t[c][r] } else { t[r][c] };
            (1..n).fold(at(0) * v[0], |acc, c| acc + at(c) * v[c])
        })
        .collect()
}

/// `ArmModel::inverse_dynamics_terms`: τθ = Tᵀ RNEA(Tθ, Tθ̇, Tθ̈) + G²Jm θ̈,
/// with G²·Jm computed per call from the actuator's gear ratio and rotor
/// inertia, as `Actuator::reflected_inertia` does.
pub fn arm_inverse_dynamics<S: Scalar>(
    s: &Structure,
    arm: &SymArm<S>,
    theta: &[S],
    thetad: &[S],
    thetadd: &[S],
    velocity: bool,
    gravity: bool,
) -> Vec<S> {
    let rotor: Vec<S> = s
        .actuators
        .iter()
        .zip(thetadd)
        .map(|(&(g, jm), &a)| S::constant(g) * S::constant(g) * S::constant(jm) * a)
        .collect();
    let tau = if s.identity_coupling {
        rnea(arm, theta, thetad, thetadd, velocity, gravity)
    } else {
        let t = &arm.coupling;
        let q = mat_vec(t, theta, false);
        let qd = mat_vec(t, thetad, false);
        let qdd = mat_vec(t, thetadd, false);
        mat_vec(t, &rnea(arm, &q, &qd, &qdd, velocity, gravity), true)
    };
    tau.iter().zip(&rotor).map(|(&a, &b)| a + b).collect()
}
