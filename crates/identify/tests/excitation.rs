//! Exciting trajectories: within the limits, better than random, and read
//! back by the setup stage as a `file:` trajectory.

use rtarm_config::setup::TrajectorySpec;
use rtarm_identify::SerialArm;
use rtarm_identify::classes::{StackOptions, base_parameters};
use rtarm_identify::excitation::{ExciteOptions, excite, to_csv};

fn arm() -> (rtarm_config::ArmFile, SerialArm) {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config/arms/cmu-ddarm2.toml");
    let file = rtarm_config::load_arm(&path).unwrap();
    let arm = SerialArm::from_file(&file).unwrap();
    (file, arm)
}

fn options() -> ExciteOptions {
    ExciteOptions {
        harmonics: 3,
        candidates: 6,
        refinements: 30,
        ..ExciteOptions::default()
    }
}

#[test]
fn the_search_stays_within_the_limits_and_improves_on_random_candidates() {
    let (_, arm) = arm();
    let base = base_parameters(&arm, &StackOptions::default());
    let o = options();
    let e = excite(&arm, &base, &o, &mut |_| {});
    assert!(e.condition.is_finite() && e.condition <= e.condition_random);
    assert!(
        e.torque_ratio <= o.margin,
        "torque {:.2} of a limit",
        e.torque_ratio
    );
    // A finer grid than the search's: within the limits (small slack for
    // maxima between its grid points).
    for k in 0..5000 {
        let [q, qd, qdd] = e.trajectory.sample(o.period * k as f64 / 5000.0);
        for (i, l) in arm.limits.iter().enumerate() {
            assert!(
                q[i] >= l.position[0] && q[i] <= l.position[1],
                "joint {i} at {}",
                q[i]
            );
            assert!(qd[i].abs() <= l.velocity * (o.margin + 0.01));
            assert!(qdd[i].abs() <= o.acceleration * (o.margin + 0.01));
        }
    }
    // Same seed, same trajectory.
    let again = excite(&arm, &base, &o, &mut |_| {});
    assert_eq!(again.trajectory, e.trajectory);
}

#[test]
fn the_csv_is_a_file_trajectory_of_the_setup_stage() {
    let (file, arm) = arm();
    let base = base_parameters(&arm, &StackOptions::default());
    let e = excite(
        &arm,
        &base,
        &ExciteOptions {
            refinements: 0,
            ..options()
        },
        &mut |_| {},
    );
    let path = std::env::temp_dir().join(format!("rtarm-excite-{}.csv", std::process::id()));
    std::fs::write(&path, to_csv(&e.trajectory, 0.004, 3.0)).unwrap();
    let spec = TrajectorySpec::parse(&format!("file:{}", path.display()), 6, &file.name).unwrap();
    let _ = std::fs::remove_file(&path);
    let TrajectorySpec::File { time, rows, .. } = &spec else {
        panic!("{spec:?}")
    };
    assert_eq!(time.len(), 751);
    let [q, qd, qdd] = e.trajectory.sample(time[100]);
    for j in 0..6 {
        assert!((rows[100][j] - q[j]).abs() < 1e-9);
        assert!((rows[100][6 + j] - qd[j]).abs() < 1e-9);
        assert!((rows[100][12 + j] - qdd[j]).abs() < 1e-9);
    }
}
