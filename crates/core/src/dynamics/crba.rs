//! Mass matrix by the composite-rigid-body algorithm, in joint frames.

use crate::linalg::{JointMatrix, JointVector, Mat3, Vec3, skew};
use crate::model::{JointKind, SerialChain};

/// M(q) of the chain (no rotor inertia).
///
/// # Real-time
/// O(N²), stack only, no panics.
pub fn mass_matrix<const N: usize>(chain: &SerialChain<N>, q: &JointVector<N>) -> JointMatrix<N> {
    let mut rot = [Mat3::identity(); N];
    let mut pos = [Vec3::zeros(); N];
    // Composite body i..N in frame i: mass, first moment m·c, inertia about the origin.
    let mut mass = [0.0; N];
    let mut first = [Vec3::zeros(); N];
    let mut inertia = [Mat3::zeros(); N];
    for i in 0..N {
        let (r, p) = chain.joints[i].placement(q[i]);
        rot[i] = r;
        pos[i] = p;
        let link = &chain.links[i];
        mass[i] = link.mass;
        first[i] = link.com * link.mass;
        inertia[i] = link.inertia_about_origin();
    }
    for i in (1..N).rev() {
        let (r, p) = (rot[i], pos[i]);
        let h = r * first[i];
        let (sp, sh) = (skew(&p), skew(&h));
        // I_O = R I Rᵀ − [p]×[h]× − [h]×[p]× − m [p]×[p]×
        let moved = r * inertia[i] * r.transpose() - sp * sh - sh * sp - sp * sp * mass[i];
        mass[i - 1] += mass[i];
        first[i - 1] += h + p * mass[i];
        inertia[i - 1] += moved;
    }

    let mut m = JointMatrix::<N>::zeros();
    let z = Vec3::z();
    for i in 0..N {
        // Spatial force (moment n about the origin, force f) needed to give
        // composite body i unit acceleration of joint i.
        let (mut n, mut f) = match chain.joints[i].kind {
            JointKind::Revolute => (inertia[i] * z, z.cross(&first[i])),
            JointKind::Prismatic => (first[i].cross(&z), z * mass[i]),
        };
        m[(i, i)] = component(chain.joints[i].kind, &n, &f);
        for j in (0..i).rev() {
            let (r, p) = (rot[j + 1], pos[j + 1]);
            f = r * f;
            n = r * n + p.cross(&f);
            let v = component(chain.joints[j].kind, &n, &f);
            m[(i, j)] = v;
            m[(j, i)] = v;
        }
    }
    m
}

fn component(kind: JointKind, n: &Vec3, f: &Vec3) -> f64 {
    match kind {
        JointKind::Revolute => n.z,
        JointKind::Prismatic => f.z,
    }
}
