//! An identified arm file: the source file with each joint's `link` and
//! `actuator` tables replaced by a standard parameter set that reproduces
//! the estimated base parameters.
//!
//! The standard set: the file's own parameters, with each base parameter's
//! difference between the estimate and the file's base value put on one
//! standard parameter that appears in that base parameter only: its
//! representative (ZZ1 for ZZR1) when the link stays physically valid, else
//! the next such parameter that keeps it valid (IA1 for ZZR1). So K φ = φ̂_b
//! exactly while every parameter the data cannot see keeps the file's
//! value. When a link then has a mass ≤ 0 or an inertia
//! that is not positive definite (or breaks the triangle inequality), the
//! minimum-norm correction φ + K⁺(φ̂_b − K φ) is tried instead; a link still
//! invalid keeps the file's values and is reported (its base parameters are
//! then the file's, not the estimate). Friction is clipped to its signs.

use rtarm_config::ArmFile;
use rtarm_config::low::LowArmFile;
use rtarm_core::dynamics::regressor::{PARAMETERS_PER_JOINT, actuator_from_parameters, link_from_parameters};
use rtarm_core::linalg::Transform;
use rtarm_core::model::{Actuator, Link};

use crate::IdentifyError;
use crate::arm::SerialArm;
use crate::classes::BaseParameters;

/// The file and what was done to make it.
#[derive(Clone, Debug)]
pub struct IdentifiedFile {
    /// TOML text, accepted by the config loader.
    pub text: String,
    /// What was clipped, replaced or kept (one line each).
    pub notes: Vec<String>,
    /// The standard parameters written (joint frames).
    pub standard: Vec<f64>,
}

fn valid_link(block: &[f64]) -> Option<Link> {
    let link = link_from_parameters(block).ok()?;
    link.triangle_inequality_excess().is_none().then_some(link)
}

/// Builds the identified file from `source` (the text of `file`) and the
/// estimated base parameters `estimate`.
pub fn identified_file(
    source: &str,
    file: &ArmFile,
    arm: &SerialArm,
    base: &BaseParameters,
    estimate: &[f64],
    provenance: &str,
) -> Result<IdentifiedFile, IdentifyError> {
    let bad = |m: String| IdentifyError::BadLog(format!("cannot write the arm file: {m}"));
    let low: LowArmFile = toml::from_str(source).map_err(|e| bad(e.to_string()))?;
    let n = arm.joints();
    let prior = &arm.standard;
    let residual: Vec<f64> = base
        .regroup(prior)
        .iter()
        .zip(estimate)
        .map(|(b, e)| e - b)
        .collect();
    // Each base parameter's correction goes to a standard parameter that
    // appears in it alone (its representative first, then e.g. IA1 for
    // ZZR1), the first that keeps its link valid and its rotor inertia ≥ 0.
    let p = prior.len();
    let alone_in = |c: usize| -> Option<usize> {
        let rows: Vec<usize> = (0..base.len())
            .filter(|&i| base.regrouping[(i, c)] != 0.0)
            .collect();
        (rows.len() == 1).then(|| rows[0])
    };
    let mut representative = prior.clone();
    for (i, &rep) in base.base.iter().enumerate() {
        let mut candidates = vec![rep];
        candidates.extend((0..p).filter(|&c| c != rep && alone_in(c) == Some(i)));
        let fits = |phi: &[f64], c: usize| {
            let j = c / PARAMETERS_PER_JOINT;
            let k = c % PARAMETERS_PER_JOINT;
            if k < 10 {
                valid_link(&phi[j * PARAMETERS_PER_JOINT..]).is_some()
            } else {
                k != 10 || phi[c] >= 0.0
            }
        };
        let mut placed = false;
        for &c in &candidates {
            let mut trial = representative.clone();
            trial[c] += residual[i] / base.regrouping[(i, c)];
            if fits(&trial, c) {
                representative = trial;
                placed = true;
                break;
            }
        }
        if !placed {
            representative[rep] += residual[i];
        }
    }
    let mut notes = Vec::new();
    let all_valid = |phi: &[f64]| (0..n).all(|j| valid_link(&phi[j * PARAMETERS_PER_JOINT..]).is_some());
    let mut phi = representative.clone();
    if !all_valid(&phi) {
        let pinv = base
            .regrouping
            .clone()
            .pseudo_inverse(1e-10)
            .map_err(|e| bad(e.to_string()))?;
        let delta = pinv * nalgebra::DVector::from_column_slice(&residual);
        let min_norm: Vec<f64> = prior.iter().zip(delta.iter()).map(|(p, d)| p + d).collect();
        if all_valid(&min_norm) {
            notes.push(
                "the representatives' correction made a link invalid: used the minimum-norm correction"
                    .into(),
            );
            phi = min_norm;
        } else {
            for j in 0..n {
                let block = j * PARAMETERS_PER_JOINT..j * PARAMETERS_PER_JOINT + 10;
                if valid_link(&phi[block.start..]).is_none() {
                    notes.push(format!(
                        "{}: the estimate gives no physically valid link; kept the file's (its base parameters are not the estimate's)",
                        arm.joint_names[j]
                    ));
                    phi[block.clone()].copy_from_slice(&prior[block]);
                }
            }
        }
    }
    write(source, file, arm, &low, phi, notes, provenance)
}

/// Builds the identified file from `source` (the text of `file`) with the
/// standard parameters `phi` themselves (e.g. a physically consistent
/// estimate, [`crate::physical`]).
pub fn identified_file_from_standard(
    source: &str,
    file: &ArmFile,
    arm: &SerialArm,
    phi: &[f64],
    provenance: &str,
) -> Result<IdentifiedFile, IdentifyError> {
    let bad = |m: String| IdentifyError::BadLog(format!("cannot write the arm file: {m}"));
    let low: LowArmFile = toml::from_str(source).map_err(|e| bad(e.to_string()))?;
    if phi.len() != arm.standard.len() {
        return Err(bad("wrong number of standard parameters".into()));
    }
    write(source, file, arm, &low, phi.to_vec(), Vec::new(), provenance)
}

/// The source with each joint's link and actuator replaced by `phi`'s.
fn write(
    source: &str,
    file: &ArmFile,
    arm: &SerialArm,
    low: &LowArmFile,
    mut phi: Vec<f64>,
    mut notes: Vec<String>,
    provenance: &str,
) -> Result<IdentifiedFile, IdentifyError> {
    let bad = |m: String| IdentifyError::BadLog(format!("cannot write the arm file: {m}"));
    let mut text = String::new();
    text.push_str(&format!("# Identified by rtarm identify: {provenance}.\n"));
    text.push_str(
        "# Base parameters from the log; what the data cannot see keeps the values of the source file\n",
    );
    text.push_str("# (docs/identification.md). The source follows, with each link and actuator replaced.\n");
    let mut edits: Vec<(std::ops::Range<usize>, String)> = Vec::new();
    for (j, spanned) in low.joint.iter().enumerate() {
        let joint = spanned.get_ref();
        let block = &mut phi[j * PARAMETERS_PER_JOINT..(j + 1) * PARAMETERS_PER_JOINT];
        for (k, name, sign) in [
            (10, "IA", 1.0),
            (11, "FV", 1.0),
            (12, "FC+", 1.0),
            (13, "FC-", -1.0),
        ] {
            if block[k] * sign < 0.0 {
                notes.push(format!(
                    "{}: {name} estimated {:.4e}, clipped to 0",
                    arm.joint_names[j], block[k]
                ));
                block[k] = 0.0;
            }
        }
        let link = valid_link(block).ok_or_else(|| bad(format!("joint {}: invalid link", j + 1)))?;
        let actuator: Actuator =
            actuator_from_parameters(&file.actuators[j], block).map_err(|e| bad(e.to_string()))?;
        // Back to the file's frame: standard DH gives link data in the
        // distal DH frame, after Tz(d) Tx(a) Rx(α) (rtarm_core::model::dh).
        let convention = low.arm.convention.as_ref().map(|c| c.get_ref().as_str());
        let link = if convention == Some("standard-dh") {
            let d = if joint.kind.get_ref() == "prismatic" {
                0.0
            } else {
                joint.d.unwrap_or(0.0)
            };
            let after = Transform::translation(joint.a.unwrap_or(0.0), 0.0, d)
                .then(&Transform::rot_x(joint.alpha_deg.unwrap_or(0.0).to_radians()));
            let rt = after.rotation.transpose();
            link.transformed(&Transform {
                rotation: rt,
                translation: -(rt * after.translation),
            })
        } else {
            link
        };
        let i = link.inertia;
        let link_text = format!(
            "{{ mass = {:e}, com = [{:e}, {:e}, {:e}], inertia = {{ xx = {:e}, yy = {:e}, zz = {:e}, xy = {:e}, xz = {:e}, yz = {:e} }} }}",
            link.mass,
            link.com.x,
            link.com.y,
            link.com.z,
            i[(0, 0)],
            i[(1, 1)],
            i[(2, 2)],
            i[(0, 1)],
            i[(0, 2)],
            i[(1, 2)]
        );
        let mut actuator_text = format!(
            "{{ gear_ratio = {:e}, rotor_inertia = {:e}, viscous = {:e}, coulomb = [{:e}, {:e}]",
            actuator.gear_ratio,
            actuator.rotor_inertia,
            actuator.viscous,
            actuator.coulomb[0],
            actuator.coulomb[1]
        );
        if actuator.position.iter().all(|p| p.is_finite()) {
            actuator_text.push_str(&format!(
                ", position = [{:e}, {:e}]",
                actuator.position[0], actuator.position[1]
            ));
        }
        if actuator.velocity.is_finite() {
            actuator_text.push_str(&format!(", velocity = {:e}", actuator.velocity));
        }
        if actuator.torque.is_finite() {
            actuator_text.push_str(&format!(", torque = {:e}", actuator.torque));
        }
        actuator_text.push_str(" }");
        let link_span = joint
            .link
            .as_ref()
            .map(|l| l.span())
            .ok_or_else(|| bad("a joint has no link".into()))?;
        if !source[link_span.clone()].trim_start().starts_with('{') {
            return Err(bad("write-back needs inline `link = { .. }` tables".into()));
        }
        edits.push((link_span.clone(), link_text));
        match &joint.actuator {
            Some(a) if source[a.span()].trim_start().starts_with('{') => {
                edits.push((a.span(), actuator_text))
            }
            Some(_) => return Err(bad("write-back needs inline `actuator = { .. }` tables".into())),
            None => edits.push((
                link_span.end..link_span.end,
                format!("\nactuator = {actuator_text}"),
            )),
        }
    }
    edits.sort_by_key(|(r, _)| r.start);
    let mut at = 0;
    for (range, replacement) in edits {
        text.push_str(&source[at..range.start]);
        text.push_str(&replacement);
        at = range.end;
    }
    text.push_str(&source[at..]);
    Ok(IdentifiedFile {
        text,
        notes,
        standard: phi,
    })
}
