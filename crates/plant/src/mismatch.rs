//! Wrong models on purpose: copies of an arm with scaled inertial
//! parameters, for the ±20 % studies of seed 003 §5.2.

use rtarm_core::model::ArmModel;

/// A copy whose link inertia tensors (about the centres of mass) are
/// multiplied by `factor`; masses and centres of mass unchanged.
pub fn scale_link_inertia<const N: usize>(arm: &ArmModel<N>, factor: f64) -> ArmModel<N> {
    let mut out = *arm;
    for link in out.chain.links.iter_mut() {
        link.inertia *= factor;
    }
    out
}

/// A copy whose links are all `factor` times heavier: masses and inertia
/// tensors scaled, centres of mass kept. The chain's M(q), h and g all
/// scale by `factor` (the rotor inertias do not).
pub fn scale_link_mass<const N: usize>(arm: &ArmModel<N>, factor: f64) -> ArmModel<N> {
    arm.with_link_mass_scaled(factor)
}

/// A copy with `extra` kg added at the flange origin of the last link
/// (a payload the model may not know).
pub fn add_payload<const N: usize>(arm: &ArmModel<N>, extra: f64) -> ArmModel<N> {
    let mut out = *arm;
    if let Some(last) = out.chain.links.last_mut() {
        let tool = arm.chain.tool.translation;
        let total = last.mass + extra;
        if total > 0.0 {
            let com = (last.com * last.mass + tool * extra) / total;
            // Parallel-axis terms about the new centre of mass.
            let shift = |m: f64, d: rtarm_core::Vec3| {
                (rtarm_core::Mat3::identity() * d.dot(&d) - d * d.transpose()) * m
            };
            last.inertia = last.inertia + shift(last.mass, last.com - com) + shift(extra, tool - com);
            last.com = com;
            last.mass = total;
        }
    }
    out
}
