//! Generic recursive Newton–Euler inverse dynamics (seed 000 eq. 2.2–2.10,
//! Luh–Walker–Paul), in joint frames.

use crate::dynamics::Terms;
use crate::linalg::{JointVector, Mat3, Vec3};
use crate::model::{JointKind, SerialChain};

/// τ = M(q) q̈ + [h(q, q̇)] + [g(q)] of the chain (no rotor inertia, no
/// friction: those belong to the actuators).
///
/// # Real-time
/// O(N), stack only, no panics.
pub fn inverse_dynamics<const N: usize>(
    chain: &SerialChain<N>,
    q: &JointVector<N>,
    qd: &JointVector<N>,
    qdd: &JointVector<N>,
    terms: Terms,
) -> JointVector<N> {
    let z = Vec3::z();
    let mut rot = [Mat3::identity(); N];
    let mut pos = [Vec3::zeros(); N];
    let mut force = [Vec3::zeros(); N];
    let mut moment = [Vec3::zeros(); N];

    // Outward recursion: velocities and accelerations of each link.
    let mut w = Vec3::zeros();
    let mut wd = Vec3::zeros();
    // Gravity enters as an upward acceleration of the base (v̇₀ = −g).
    let mut vd = if terms.gravity {
        -chain.gravity
    } else {
        Vec3::zeros()
    };
    for i in 0..N {
        let (r, p) = chain.joints[i].placement(q[i]);
        rot[i] = r;
        pos[i] = p;
        let rt = r.transpose();
        let qdi = if terms.velocity { qd[i] } else { 0.0 };
        // eq. 2.4: ⁱ⁺¹v̇ = R(ⁱv̇ + ⁱω̇ × P + ⁱω × (ⁱω × P))
        let mut vd_i = rt * (vd + wd.cross(&p) + w.cross(&w.cross(&p)));
        let w_in = rt * w;
        let (w_i, wd_i) = match chain.joints[i].kind {
            // eq. 2.2, 2.3
            JointKind::Revolute => (w_in + z * qdi, rt * wd + w_in.cross(&(z * qdi)) + z * qdd[i]),
            JointKind::Prismatic => {
                vd_i += w_in.cross(&(z * qdi)) * 2.0 + z * qdd[i];
                (w_in, rt * wd)
            }
        };
        let link = &chain.links[i];
        // eq. 2.5: v̇c = v̇ + ω̇ × Pc + ω × (ω × Pc)
        let vc = vd_i + wd_i.cross(&link.com) + w_i.cross(&w_i.cross(&link.com));
        // eq. 2.6, 2.7
        force[i] = vc * link.mass;
        moment[i] = link.inertia * wd_i + w_i.cross(&(link.inertia * w_i));
        w = w_i;
        wd = wd_i;
        vd = vd_i;
    }

    // Inward recursion: forces and torques at each joint (eq. 2.8–2.10).
    let mut tau = JointVector::<N>::zeros();
    let mut f = Vec3::zeros();
    let mut n = Vec3::zeros();
    for i in (0..N).rev() {
        let (f_child, n_child, p_child) = if i + 1 < N {
            (rot[i + 1] * f, rot[i + 1] * n, pos[i + 1])
        } else {
            (Vec3::zeros(), Vec3::zeros(), Vec3::zeros())
        };
        let com = chain.links[i].com;
        n = moment[i] + n_child + com.cross(&force[i]) + p_child.cross(&f_child);
        f = force[i] + f_child;
        tau[i] = match chain.joints[i].kind {
            JointKind::Revolute => n.z,
            JointKind::Prismatic => f.z,
        };
    }
    tau
}
