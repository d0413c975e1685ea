//! The seeds' experiments reproduce the papers' orderings and ratios (not
//! their hardware numbers). Each test runs the library experiment on the
//! shipped arm file and asserts what the paper reports.

use rtarm_config::load_arm;
use rtarm_core::ilc::{Convergence, QFilter};
use rtarm_core::linalg::JointVector;
use rtarm_experiments::delta::DeltaStudy;
use rtarm_experiments::direct_drive::DirectDriveStudy;
use rtarm_experiments::palletizer::PalletizerStudy;

fn arm_file(name: &str) -> rtarm_config::ArmFile {
    let path = format!("{}/../../config/arms/{name}", env!("CARGO_MANIFEST_DIR"));
    load_arm(path.as_ref()).unwrap()
}

fn khosla() -> DirectDriveStudy {
    DirectDriveStudy::new(&arm_file("cmu-ddarm2.toml")).unwrap()
}

fn palletizer() -> PalletizerStudy {
    PalletizerStudy::new(&arm_file("palletizer.toml")).unwrap()
}

fn delta() -> DeltaStudy {
    DeltaStudy::new(&arm_file("delta-isir88.toml")).unwrap()
}

/// Largest entry among the first three joints (the positioning joints
/// Table 1 reports).
fn max3(v: &JointVector<6>) -> f64 {
    v[0].max(v[1]).max(v[2])
}

#[test]
fn seed003_ct_beats_rct_and_ijc_on_t1() {
    let runs = khosla().table_1().unwrap();
    let get = |s: &str| &runs.iter().find(|r| r.scheme == s).unwrap().result;
    let (ct, rct, ijc) = (get("ct"), get("rct"), get("ijc"));
    for r in [ct, rct, ijc] {
        assert!(r.completed(), "{r:?}");
    }
    println!("T1 max error CT {:?}", ct.max_error);
    println!("T1 max error RCT {:?}", rct.max_error);
    println!("T1 max error IJC {:?}", ijc.max_error);
    // Table 1: CT has the smallest maximum error; leaving out h (RCT)
    // costs accuracy on every positioning joint even at this low speed.
    assert!(max3(&ct.max_error) < max3(&rct.max_error));
    assert!(max3(&ct.max_error) < max3(&ijc.max_error));
    for j in 0..3 {
        assert!(ct.max_error[j] < rct.max_error[j], "joint {}", j + 1);
    }
    // IJC, without gravity and coupling compensation, is far off.
    assert!(max3(&ijc.max_error) > 3.0 * max3(&ct.max_error));
    assert!(max3(&ct.max_velocity_error) < max3(&ijc.max_velocity_error));
}

#[test]
fn seed003_ct_on_the_identified_model_tracks_t1_within_1_5x_the_true_model() {
    let k = khosla();
    let id = k.identify().unwrap();
    println!(
        "identified: condition {:.1}, {} of {} well excited (worst {} {:.2} %), validation {:.2e}",
        id.condition,
        id.well_excited,
        id.base,
        id.worst_name,
        100.0 * id.worst_well_excited,
        id.validation_relative
    );
    // The excitation identifies what the paper's did: most base parameters
    // to under 1 %, those within 5 % of the truth.
    assert!(
        id.well_excited >= id.base / 3 && id.worst_well_excited < 0.25,
        "{id:?}"
    );
    let get = |runs: &[rtarm_experiments::direct_drive::SchemeRun], s: &str| {
        runs.iter().find(|r| r.scheme == s).unwrap().result.clone()
    };
    let truth = k.table_1().unwrap();
    let on_id = k.table_1_on(&id.file).unwrap();
    let (ct, ct_id) = (get(&truth, "ct"), get(&on_id, "ct"));
    assert!(ct_id.completed(), "{ct_id:?}");
    println!(
        "T1 max error CT true {:?}, identified {:?}",
        ct.max_error, ct_id.max_error
    );
    assert!(max3(&ct_id.max_error) <= 1.5 * max3(&ct.max_error));
    // The identified model is not the truth: the laws see a different model.
    assert_ne!(ct_id.max_error, ct.max_error);
    let ijc_id = get(&on_id, "ijc");
    assert!(max3(&ct_id.max_error) < max3(&ijc_id.max_error));
}

#[test]
fn seed003_fed_beats_rfed_on_t2() {
    let runs = khosla().feedforward().unwrap();
    let get = |s: &str| &runs.iter().find(|r| r.scheme == s).unwrap().result;
    let (ct, fed, rfed) = (get("ct"), get("fed"), get("rfed"));
    println!(
        "T2 max error CT {:?}\nFED {:?}\nRFED {:?}",
        ct.max_error, fed.max_error, rfed.max_error
    );
    assert!(ct.completed() && fed.completed() && rfed.completed());
    // The off-diagonal inertia matters: RFED (constant diagonal J instead
    // of D(q_d)) loses accuracy on both moving joints.
    assert!(max3(&fed.max_error) < max3(&rfed.max_error));
    assert!(fed.max_error[0] < rfed.max_error[0]);
    assert!(fed.max_error[1] < 0.5 * rfed.max_error[1]);
    // With an accurate model CT and FED are both good: within a few times
    // each other and both well under RFED's worst joint.
    assert!(max3(&ct.max_error) < 5.0 * max3(&fed.max_error));
    assert!(max3(&ct.max_error) < max3(&rfed.max_error));
}

#[test]
fn seed003_ijc_degrades_with_the_sampling_period_far_more_than_ct() {
    let runs = khosla().sampling_periods(&[0.002, 0.005]).unwrap();
    let get = |s: &str, p: f64| {
        let r = &runs
            .iter()
            .find(|r| r.scheme == s && (r.period - p).abs() < 1e-9)
            .unwrap()
            .result;
        assert!(r.failure.is_none(), "{s} at {p}: {:?}", r.failure);
        max3(&r.max_error)
    };
    let (ct2, ct5, ijc2, ijc5) = (
        get("ct", 0.002),
        get("ct", 0.005),
        get("ijc", 0.002),
        get("ijc", 0.005),
    );
    println!("CT {ct2:.2e} → {ct5:.2e}, IJC {ijc2:.2e} → {ijc5:.2e}");
    // §5.2: CT deteriorates only marginally, IJC becomes unacceptable.
    assert!(ct5 < 1.3 * ct2, "CT {ct2} → {ct5}");
    assert!(ijc5 > 2.0 * ijc2, "IJC {ijc2} → {ijc5}");
    assert!(ijc5 - ijc2 > 20.0 * (ct5 - ct2).abs());
}

#[test]
fn seed003_ct_stays_stable_with_twenty_percent_inertia_error() {
    let k = khosla();
    let nominal = k.inertia_error(&[1.0]).unwrap();
    let runs = k.inertia_error(&[0.8, 1.2]).unwrap();
    let base = max3(&nominal[0].result.max_error);
    for r in &runs {
        println!(
            "factor {}: max {:?} final {:?}",
            r.factor, r.result.max_error, r.result.final_error
        );
        assert!(r.result.completed(), "factor {}", r.factor);
        // Errors grow with the model error but stay bounded...
        assert!(max3(&r.result.max_error) > base);
        assert!(max3(&r.result.max_error) < 10.0 * base);
        // ...and the arm comes to rest once the reference holds (a static
        // offset from the wrong gravity term remains): no instability.
        let trace = r.result.trace.as_ref().unwrap();
        let at_rest = trace.velocity.last().unwrap().amax();
        assert!(
            at_rest < 0.01,
            "factor {}: still moving at {at_rest} rad/s",
            r.factor
        );
        assert!(r.result.final_error.max() <= r.result.max_error.max());
    }
}

#[test]
fn seed000_passivity_beats_pid_beats_feedforward() {
    let runs = palletizer().compare().unwrap();
    let rmse = |s: &str| runs.iter().find(|r| r.scheme == s).unwrap().result.system_rmse;
    let (ff, pid, passivity) = (rmse("ff"), rmse("pid"), rmse("passivity"));
    println!(
        "system RMSE (°): FF {:.4} PID {:.4} passivity {:.4}",
        ff.to_degrees(),
        pid.to_degrees(),
        passivity.to_degrees()
    );
    assert!(passivity < pid && pid < ff);
    // §5: FF alone drifts by degrees, PID stays under a degree per joint.
    assert!(ff > 5.0 * pid);
    assert!(pid > 2.0 * passivity);
}

#[test]
fn seed000_ilc_lowers_the_system_rmse_tenfold_within_20_iterations() {
    let mut p = palletizer();
    // The paper's law (no Q-filter), Table 5.3.
    let pure = p.ilc(4.5, 10, 20).unwrap();
    assert_eq!(pure.len(), 20);
    let first = pure[0].result.system_rmse;
    let best = pure
        .iter()
        .map(|i| i.result.system_rmse)
        .fold(f64::INFINITY, f64::min);
    println!("pure: {first:.3e} → best {best:.3e} ({:.1}x)", first / best);
    assert!(best < first / 10.0, "{first} → {best}");
    assert!(
        pure[4].result.system_rmse < first / 10.0,
        "tenfold by iteration 5"
    );
    // With a mild zero-phase Q-filter the gain holds to the 20th iteration.
    p.q_filter = QFilter::ForwardBackward { alpha: 0.3 };
    let filtered = p.ilc(4.5, 10, 20).unwrap();
    let last = filtered.last().unwrap().result.system_rmse;
    println!("Q-filtered: {first:.3e} → {last:.3e} ({:.1}x)", first / last);
    assert!(last < first / 10.0);
    assert!(filtered.iter().all(|i| i.convergence != Convergence::Diverging));
}

#[test]
fn seed000_ilc_beyond_its_bound_diverges_and_says_so() {
    // Φ = 12 V/° is past the bound Φ ≤ 7 of eq. 5.3.
    let runs = palletizer().ilc(12.0, 10, 5).unwrap();
    let rmse: Vec<f64> = runs.iter().map(|i| i.result.system_rmse).collect();
    println!("Φ = 12: {rmse:?}");
    assert!(runs.iter().any(|i| i.convergence == Convergence::Diverging));
    assert!(rmse.last().unwrap() > &(5.0 * rmse[0]));
}

#[test]
fn seed000_sweep_separates_the_bound() {
    let cells = palletizer().sweep(&[4.5, 9.0], &[10], 5).unwrap();
    let at = |phi: f64| cells.iter().find(|c| c.phi == phi).unwrap();
    println!("{cells:?}");
    assert!(!at(4.5).diverged && at(9.0).diverged);
    assert!(at(4.5).system_rmse < 0.1 * at(9.0).system_rmse);
}

#[test]
fn seed001_ilc_starts_worse_overtakes_feedforward_and_ends_lower() {
    let runs = delta().compare(48, 1.0).unwrap();
    assert_eq!(runs.len(), 48);
    for (axis, pick) in [("x", 0usize), ("z", 2)] {
        let ff: Vec<f64> = runs.iter().map(|i| i.feedforward.rmse_xyz[pick]).collect();
        let ilc: Vec<f64> = runs.iter().map(|i| i.learning.rmse_xyz[pick]).collect();
        println!(
            "{axis}: FF {:.3} → {:.3} mm, ILC {:.3} → {:.3} mm",
            ff[0] * 1e3,
            ff[47] * 1e3,
            ilc[0] * 1e3,
            ilc[47] * 1e3
        );
        // Table 2: at first the model-based FF is better...
        assert!(ilc[0] > ff[0], "{axis}");
        // ...ILC overtakes it within 15 iterations and stays ahead...
        let over = ilc.iter().zip(&ff).position(|(l, f)| l < f).unwrap();
        assert!(over < 15, "{axis}: overtakes at iteration {}", over + 1);
        assert!(ilc[over..].iter().zip(&ff[over..]).all(|(l, f)| l < f), "{axis}");
        // ...and ends at least 15 % lower.
        assert!(ilc[47] < 0.85 * ff[47], "{axis}");
    }
    assert!(
        runs.iter()
            .skip(1)
            .all(|i| i.convergence != Convergence::Diverging)
    );
}

#[test]
fn seed001_ilc_beyond_its_bound_is_reported_diverging() {
    // Λ and Γ sixty times the paper's: Λ ≈ 2 K_p, past the low-frequency bound.
    let runs = delta().compare(6, 60.0).unwrap();
    let verdicts: Vec<Convergence> = runs.iter().map(|i| i.convergence).collect();
    println!("{verdicts:?}");
    assert!(verdicts.contains(&Convergence::Diverging));
    assert!(runs.last().unwrap().learning.joint.system_rmse > 2.0 * runs[0].learning.joint.system_rmse);
}

/// The palletizer file's `[gains.passivity]` K_D is what the reproduction
/// documents: M ë + (K_D + b + k_t²/R) ė + K_P e = 0 critically damped at
/// the start of the S-curve (eq. 4.4 per joint, M with the rotor).
#[test]
fn seed000_passivity_kd_of_the_file_is_critically_damped_at_the_start() {
    use rtarm_core::customized::{Selected, select3};
    use rtarm_core::dynamics::Dynamics;
    let p = palletizer();
    let g = p.passivity_gains().unwrap();
    let m = Selected::new(&p.arm, select3(&p.arm)).mass_matrix(&p.start);
    let back_emf = p.back_emf();
    for i in 0..3 {
        let inertia = m[(i, i)] + p.motors[i].inertia;
        let damping = g.kv[i] + back_emf[i] + p.motors[i].viscous;
        let zeta = damping / (2.0 * (g.kp[i] * inertia).sqrt());
        assert!((zeta - 1.0).abs() < 1e-8, "joint {}: ζ = {zeta}", i + 1);
    }
}
