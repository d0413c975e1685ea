//! Standard DH, modified DH and general joint transforms, all reduced to
//! joint frames (see [`super`]).

use super::{Joint, JointKind, Link, SerialChain};
use crate::linalg::{Transform, Vec3};

/// One row of a DH table. For a revolute joint `theta` is the constant
/// offset added to q; for a prismatic joint `d` is.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DhParameters {
    /// Revolute or prismatic.
    pub kind: JointKind,
    /// Link length a (m).
    pub a: f64,
    /// Link twist α (rad).
    pub alpha: f64,
    /// Link offset d (m).
    pub d: f64,
    /// Joint angle offset θ (rad).
    pub theta: f64,
}

impl DhParameters {
    /// A revolute row (a, α, d, θ offset).
    pub fn revolute(a: f64, alpha: f64, d: f64, theta: f64) -> Self {
        DhParameters {
            kind: JointKind::Revolute,
            a,
            alpha,
            d,
            theta,
        }
    }

    /// A prismatic row (a, α, d offset, θ).
    pub fn prismatic(a: f64, alpha: f64, d: f64, theta: f64) -> Self {
        DhParameters {
            kind: JointKind::Prismatic,
            a,
            alpha,
            d,
            theta,
        }
    }

    /// The part of a standard-DH row before the motion: Rz(θ₀), and Tz(d₀)
    /// for a prismatic joint.
    fn standard_before_motion(&self) -> Transform {
        let rz = Transform::rot_z(self.theta);
        match self.kind {
            JointKind::Revolute => rz,
            JointKind::Prismatic => rz.then(&Transform::translation(0.0, 0.0, self.d)),
        }
    }

    /// The part of a standard-DH row after the motion: (Tz(d)) Tx(a) Rx(α).
    fn standard_after_motion(&self) -> Transform {
        let d = match self.kind {
            JointKind::Revolute => self.d,
            JointKind::Prismatic => 0.0,
        };
        Transform::translation(self.a, 0.0, d).then(&Transform::rot_x(self.alpha))
    }
}

impl<const N: usize> SerialChain<N> {
    /// Standard (distal) DH: ⁱ⁻¹Tᵢ = Rz(θᵢ) Tz(dᵢ) Tx(aᵢ) Rx(αᵢ). Each link's
    /// inertial data is given in its DH frame `i` (the distal one), as in
    /// Corke's PUMA 560 model; it is re-expressed in joint frames here.
    pub fn from_standard_dh(dh: &[DhParameters; N], links: &[Link; N], gravity: Vec3) -> Self {
        let mut joints = [Joint {
            kind: JointKind::Revolute,
            origin: Transform::IDENTITY,
        }; N];
        let mut joint_links = [Link::MASSLESS; N];
        let mut previous_after = Transform::IDENTITY;
        for i in 0..N {
            joints[i] = Joint {
                kind: dh[i].kind,
                origin: previous_after.then(&dh[i].standard_before_motion()),
            };
            let after = dh[i].standard_after_motion();
            joint_links[i] = links[i].transformed(&after);
            previous_after = after;
        }
        SerialChain {
            joints,
            links: joint_links,
            tool: previous_after,
            gravity,
        }
    }

    /// Modified (proximal, Craig) DH: ⁱ⁻¹Tᵢ = Rx(αᵢ₋₁) Tx(aᵢ₋₁) Rz(θᵢ) Tz(dᵢ),
    /// row `i` holding (aᵢ₋₁, αᵢ₋₁, dᵢ, θᵢ). Link data are in frame `i`.
    pub fn from_modified_dh(dh: &[DhParameters; N], links: &[Link; N], gravity: Vec3) -> Self {
        let mut joints = [Joint {
            kind: JointKind::Revolute,
            origin: Transform::IDENTITY,
        }; N];
        for i in 0..N {
            let p = &dh[i];
            joints[i] = Joint {
                kind: p.kind,
                origin: Transform::rot_x(p.alpha)
                    .then(&Transform::translation(p.a, 0.0, 0.0))
                    .then(&Transform::rot_z(p.theta))
                    .then(&Transform::translation(0.0, 0.0, p.d)),
            };
        }
        SerialChain {
            joints,
            links: *links,
            tool: Transform::IDENTITY,
            gravity,
        }
    }
}

#[cfg(test)]
mod test {
    use super::*;
    use crate::JointVector;
    use crate::linalg::Mat3;
    use core::f64::consts::FRAC_PI_2;

    fn dh_matrix_standard(p: &DhParameters, q: f64) -> Transform {
        let (theta, d) = match p.kind {
            JointKind::Revolute => (p.theta + q, p.d),
            JointKind::Prismatic => (p.theta, p.d + q),
        };
        Transform::rot_z(theta)
            .then(&Transform::translation(0.0, 0.0, d))
            .then(&Transform::translation(p.a, 0.0, 0.0))
            .then(&Transform::rot_x(p.alpha))
    }

    #[test]
    fn standard_dh_tool_pose_matches_product_of_dh_matrices() {
        let dh = [
            DhParameters::revolute(0.0, FRAC_PI_2, 0.3, 0.1),
            DhParameters::prismatic(0.4, 0.0, 0.2, -0.3),
            DhParameters::revolute(0.02, -FRAC_PI_2, 0.15, 0.0),
        ];
        let chain = SerialChain::from_standard_dh(&dh, &[Link::MASSLESS; 3], Vec3::zeros());
        let q = JointVector::<3>::new(0.7, 0.25, -1.2);
        let mut expected = Transform::IDENTITY;
        for i in 0..3 {
            expected = expected.then(&dh_matrix_standard(&dh[i], q[i]));
        }
        let got = chain.tool_pose(&q);
        assert!((got.rotation - expected.rotation).norm() < 1e-14);
        assert!((got.translation - expected.translation).norm() < 1e-14);
    }

    #[test]
    fn standard_dh_links_move_with_their_frames() {
        let dh = [DhParameters::revolute(0.5, FRAC_PI_2, 0.1, 0.0); 2];
        let link = Link::new(
            2.0,
            Vec3::new(-0.2, 0.01, 0.03),
            Mat3::from_diagonal(&Vec3::new(0.1, 0.2, 0.25)),
        )
        .unwrap();
        let chain = SerialChain::from_standard_dh(&dh, &[link; 2], Vec3::zeros());
        let q = JointVector::<2>::new(0.4, -0.9);
        // COM of link 2 in the base frame, by the DH matrices directly.
        let t = dh_matrix_standard(&dh[0], q[0]).then(&dh_matrix_standard(&dh[1], q[1]));
        let expected = t.apply(&link.com);
        let frames = chain.joint_frames(&q);
        let got = frames[1].apply(&chain.links[1].com);
        assert!((got - expected).norm() < 1e-14);
    }

    #[test]
    fn modified_dh_frames_match_craig() {
        let dh = [
            DhParameters::revolute(0.0, 0.0, 0.0, 0.0),
            DhParameters::revolute(0.1, -FRAC_PI_2, 0.05, 0.2),
        ];
        let chain = SerialChain::from_modified_dh(&dh, &[Link::MASSLESS; 2], Vec3::zeros());
        let q = JointVector::<2>::new(0.3, 0.5);
        let expected = Transform::rot_z(0.3)
            .then(&Transform::rot_x(-FRAC_PI_2))
            .then(&Transform::translation(0.1, 0.0, 0.0))
            .then(&Transform::rot_z(0.7))
            .then(&Transform::translation(0.0, 0.0, 0.05));
        let got = chain.joint_frames(&q)[1];
        assert!((got.rotation - expected.rotation).norm() < 1e-14);
        assert!((got.translation - expected.translation).norm() < 1e-14);
    }
}
