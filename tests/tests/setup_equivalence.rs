//! What `rtarm simulate` tunes is what rtarmd runs (issue 8): for every
//! shipped arm and every scheme, the law rtarmd builds from a daemon file
//! and the one `rtarm simulate` builds from the equivalent flags are the
//! same value (gains, units, limits, home, drive data) and give the same
//! torques, bit for bit, at random states.

use std::fmt::Debug;

use proptest::prelude::*;
use rtarm_config::ArmFile;
use rtarm_config::setup::{self, ControlSpec, Setup, SetupTask};
use rtarm_core::control::{ControlLaw, Reference, SCHEME_NAMES, State as JointState};
use rtarm_core::dynamics::Dynamics;
use rtarm_core::linalg::JointVector;
use rtarm_simulate::Request;
use rtarm_tests::{runner, shipped_arms};

/// One way of choosing the gains and limits, as both front ends write it.
struct Variant {
    /// Lines of the daemon file.
    daemon: &'static str,
    /// The same as `rtarm simulate` flags.
    request: fn(&mut Request),
}

const VARIANTS: [Variant; 3] = [
    Variant {
        daemon: "",
        request: |_| {},
    },
    Variant {
        daemon: "[gains]\nomega = 30.0\n",
        request: |r| r.omega = Some(30.0),
    },
    Variant {
        daemon: "[limits]\ntorque = 7.5\n",
        request: |r| r.torque_limit = Some("7.5".into()),
    },
];

/// A joint torque limit for arms whose file gives none (rtarmd needs one).
const TEST_TORQUE_LIMIT: f64 = 100.0;

/// `[limits] torque` for an arm without torque limits, unless `daemon`
/// already sets limits; else nothing.
fn torque_limit(file: &ArmFile, daemon: &str) -> String {
    if file.actuators.iter().any(|a| !a.torque.is_finite()) && !daemon.contains("[limits]") {
        format!("[limits]\ntorque = {TEST_TORQUE_LIMIT:?}\n")
    } else {
        String::new()
    }
}

fn daemon_file(file: &ArmFile, scheme: &str, extra: &str) -> String {
    let n = file.joint_names.len();
    // rtarmd needs finite velocity and position limits on every joint (they
    // do not enter the law): test values where the arm file has none.
    let mut limits = String::new();
    if file.actuators.iter().any(|a| !a.velocity.is_finite()) {
        limits.push_str("velocity = 3.0\n");
    }
    if file
        .actuators
        .iter()
        .any(|a| !a.position.iter().all(|x| x.is_finite()))
    {
        limits.push_str("position = [-3.0, 3.0]\n");
    }
    let extra = match (limits.is_empty(), extra.contains("[limits]\n")) {
        (true, _) => extra.to_string(),
        (false, true) => extra.replacen("[limits]\n", &format!("[limits]\n{limits}"), 1),
        (false, false) => format!("{extra}[limits]\n{limits}"),
    };
    // At most three axes per 1 Mbit/s bus at 2 ms.
    let buses: String = (0..n)
        .collect::<Vec<_>>()
        .chunks(3)
        .enumerate()
        .map(|(b, nodes)| {
            let ids: Vec<String> = nodes.iter().map(|i| (i + 1).to_string()).collect();
            format!("[[bus]]\niface = \"can{b}\"\nnodes = [{}]\n", ids.join(", "))
        })
        .collect();
    format!(
        "arm = {:?}\nperiod_ms = 2.0\nscheme = \"{scheme}\"\n{extra}{buses}",
        file.path.display().to_string()
    )
}

fn request(file: &ArmFile, scheme: &str) -> Request {
    let n = file.joint_names.len();
    let trajectory = if file.joint_names.first().is_some_and(|j| j == "arm1") {
        "semi-ellipse".to_string()
    } else {
        format!("scurve:{}", vec!["0.1"; n].join(","))
    };
    Request {
        scheme: scheme.into(),
        trajectory,
        iterations: 1,
        period: 0.002,
        // rtarmd drives CST drives: a torque drive.
        drive: Some("torque".into()),
        ..Request::default()
    }
}

/// Compares the setup of `other` on the same arm with the one given.
struct Compare<'a> {
    file: &'a ArmFile,
    other: &'a ControlSpec,
    what: String,
}

impl SetupTask for Compare<'_> {
    type Output = ();

    fn run<const N: usize, D>(self, daemon: Setup<N, D>)
    where
        D: Dynamics<N> + Copy + Send + Sync + PartialEq + Debug + 'static,
    {
        let what = &self.what;
        let sim = setup::build_as::<N, D>(self.file, self.other, "the daemon's arm")
            .unwrap_or_else(|e| panic!("{what}: {e}"));
        assert_eq!(daemon.law, sim.law, "{what}: the laws differ");
        assert_eq!(daemon.gains.kp, sim.gains.kp, "{what}");
        assert_eq!(daemon.gains.ki, sim.gains.ki, "{what}");
        assert_eq!(daemon.gains.kd, sim.gains.kd, "{what}");
        assert_eq!(daemon.gains.report.units, sim.gains.report.units, "{what}");
        assert_eq!(daemon.limits, sim.limits, "{what}");
        assert_eq!(daemon.axes, sim.axes, "{what}");
        assert_eq!(daemon.home, sim.home, "{what}");
        assert_eq!(daemon.model, sim.model, "{what}");
        // The same torques at random states (bit for bit).
        let home = daemon.home;
        let result = runner(64).run(&prop::collection::vec(-1.0f64..1.0, 4 * N), |u| {
            let v = |k: usize| JointVector::<N>::from_fn(|i, _| u[k * N + i]);
            let reference = Reference {
                q: home + v(0) * 0.2,
                qd: v(1),
                qdd: v(2) * 5.0,
            };
            let measured = JointState {
                q: reference.q + v(3) * 0.01,
                qd: reference.qd * 0.9,
            };
            // Fresh copies: the PID's integrator starts at zero in both.
            let (mut a, mut b) = (daemon.law, sim.law);
            let ta = a.torque(&daemon.model, &reference, &measured, 0.002);
            let tb = b.torque(&sim.model, &reference, &measured, 0.002);
            prop_assert_eq!(ta, tb);
            Ok(())
        });
        if let Err(e) = result {
            panic!("{what}: {e}");
        }
    }
}

#[test]
fn rtarmd_and_rtarm_simulate_build_the_same_law_for_every_arm_and_scheme() {
    let arms = shipped_arms();
    assert!(arms.len() >= 4, "the four shipped arms");
    let mut compared = 0;
    for file in &arms {
        for scheme in SCHEME_NAMES {
            for (v, variant) in VARIANTS.iter().enumerate() {
                let what = format!("{} {scheme} variant {v}", file.name);
                let extra = format!("{}{}", variant.daemon, torque_limit(file, variant.daemon));
                let text = daemon_file(file, scheme, &extra);
                let path = file.path.with_file_name("rtarmd-test.toml");
                let hi =
                    rtarm_daemon::config::parse(&text, &path, &rtarm_daemon::config::RunOptions::default())
                        .unwrap_or_else(|e| panic!("{what}: the daemon file is refused:\n{e}\n{text}"));
                let mut r = request(file, scheme);
                (variant.request)(&mut r);
                if !torque_limit(file, variant.daemon).is_empty() {
                    r.torque_limit = Some(TEST_TORQUE_LIMIT.to_string());
                }
                let sim = r.control_spec(file).unwrap_or_else(|e| panic!("{what}: {e}"));
                hi.setup(Compare {
                    file,
                    other: &sim,
                    what,
                })
                .unwrap();
                compared += 1;
            }
        }
    }
    assert_eq!(compared, arms.len() * SCHEME_NAMES.len() * VARIANTS.len());
}

#[test]
fn both_front_ends_report_the_same_gains_and_source() {
    for file in shipped_arms() {
        for scheme in SCHEME_NAMES {
            let text = daemon_file(&file, scheme, &torque_limit(&file, ""));
            let hi = rtarm_daemon::config::parse(
                &text,
                &file.path.with_file_name("x.toml"),
                &rtarm_daemon::config::RunOptions::default(),
            )
            .unwrap();
            let mut r = request(&file, scheme);
            if !torque_limit(&file, "").is_empty() {
                r.torque_limit = Some(TEST_TORQUE_LIMIT.to_string());
            }
            let sim = r.control_spec(&file).unwrap();
            struct Report;
            impl SetupTask for Report {
                type Output = String;
                fn run<const N: usize, D>(self, s: Setup<N, D>) -> String {
                    s.gains.report.to_string()
                }
            }
            let a = hi.setup(Report).unwrap();
            let b = setup::build(&file, &sim, Report).unwrap();
            assert_eq!(a, b, "{} {scheme}", file.name);
        }
    }
}
