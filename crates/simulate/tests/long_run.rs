//! Learning that stays converged (issue 13): on the shipped arms with
//! their papers' laws, a new noise seed every repetition, the designed
//! learning filter and the guard keep the error at its floor where the
//! papers' laws, unguarded, diverge.
//!
//! A single repetition's RMSE scatters about ±15 % around the floor (its
//! own sensor noise) and the best is the luckiest of them, so the floor is
//! judged on medians of 20 repetitions; the raw last-to-best ratio is
//! checked too. The 2000-repetition figures of docs/results/long-run.md
//! come from `scripts/long-run` (release build); the `#[ignore]`d test
//! below runs the same horizon:
//! `cargo test --release -p rtarm-simulate --test long_run -- --ignored`.

use rtarm_simulate::{Request, simulate_file};

fn arm(path: &str) -> rtarm_config::ArmFile {
    let root = concat!(env!("CARGO_MANIFEST_DIR"), "/../..");
    rtarm_config::load_arm(&std::path::Path::new(root).join(path)).unwrap()
}

/// The system RMSE of every repetition.
fn run(path: &str, mut request: Request) -> Vec<f64> {
    request.seed = 1;
    let file = arm(path);
    let sim = simulate_file(&file, &request, &mut |_| {}).unwrap();
    sim.report.iterations.iter().map(|i| i.rmse_system).collect()
}

fn palletizer(iterations: usize, design: bool, guard: bool) -> Vec<f64> {
    run(
        "config/arms/palletizer.toml",
        Request {
            scheme: "passivity".into(),
            trajectory: "scurve:1.2,0.4,-0.3@2s".into(),
            period: 0.01,
            iterations,
            ilc: Some("p-type".into()),
            ilc_lead: Some(10),
            ilc_design: Some(design),
            ilc_guard: Some(guard),
            ..Request::default()
        },
    )
}

fn delta(iterations: usize, design: bool, guard: bool) -> Vec<f64> {
    run(
        "config/arms/delta-isir88.toml",
        Request {
            scheme: "pd".into(),
            trajectory: "semi-ellipse".into(),
            period: 0.001,
            iterations,
            ilc: Some("pd-type".into()),
            ilc_design: Some(design),
            ilc_guard: Some(guard),
            ..Request::default()
        },
    )
}

fn median(v: &[f64]) -> f64 {
    let mut v = v.to_vec();
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// (first, best, last, median of the last 20, best median of 20 in a row).
fn summary(r: &[f64]) -> (f64, f64, f64, f64, f64) {
    let best = r.iter().copied().fold(f64::INFINITY, f64::min);
    let floor = r.windows(20).map(median).fold(f64::INFINITY, f64::min);
    (r[0], best, r[r.len() - 1], median(&r[r.len() - 20..]), floor)
}

#[test]
fn palletizer_p_type_stays_converged_with_the_design_and_the_guard() {
    // The paper's law as the issue ran it (lead 10, Φ = K_p), unguarded:
    // 2.9x below repetition 1 at repetition 31, above it by 41.
    let paper = palletizer(60, false, false);
    let (first, best, last, ..) = summary(&paper);
    assert!(
        last > 2.0 * first && best < first / 30.0,
        "the paper's law diverges: {paper:?}"
    );

    let designed = palletizer(120, true, true);
    let (first, best, last, recent, floor) = summary(&designed);
    println!(
        "designed + guard: first {first:.3e} best {best:.3e} last {last:.3e} recent {recent:.3e} floor {floor:.3e}"
    );
    assert!(best <= first / 30.0, "{designed:?}");
    assert!(recent <= 1.2 * floor, "{recent} vs {floor}");
    assert!(last <= 1.6 * best, "{last} vs {best}");
}

#[test]
fn the_guard_alone_holds_the_palletizer_near_its_best() {
    let guarded = palletizer(120, false, true);
    let (first, best, last, ..) = summary(&guarded);
    println!("guard alone: first {first:.3e} best {best:.3e} last {last:.3e}");
    assert!(best <= first / 30.0);
    assert!(last <= 1.5 * best, "{last} vs {best}: {guarded:?}");
}

#[test]
fn delta_pd_type_stays_converged_with_the_design() {
    let designed = delta(150, true, true);
    let (first, best, last, recent, floor) = summary(&designed);
    println!(
        "delta designed + guard: first {first:.3e} best {best:.3e} last {last:.3e} recent {recent:.3e} floor {floor:.3e}"
    );
    assert!(best <= first / 4.0, "{designed:?}");
    assert!(recent <= 1.2 * floor, "{recent} vs {floor}");
    assert!(last <= 1.5 * best, "{last} vs {best}");
}

#[test]
fn cmu_ct_p_type_converges_with_the_coupled_design_and_is_held_by_the_guard() {
    let request = |design: bool, guard: bool| Request {
        scheme: "ct".into(),
        trajectory: "t1".into(),
        period: 0.001,
        iterations: 30,
        ilc: Some("p-type".into()),
        ilc_design: Some(design),
        ilc_guard: Some(guard),
        ..Request::default()
    };
    // The paper's law stops on the error bound; designed for the arm with
    // its joints coupled through M⁻¹ (docs/ilc.md) it converges unguarded.
    let before = run("config/arms/cmu-ddarm2.toml", request(false, false));
    assert!(before.len() < 30, "the run stops on the error bound: {before:?}");
    let designed = run("config/arms/cmu-ddarm2.toml", request(true, false));
    let (first, best, last, ..) = summary(&designed);
    println!("cmu designed: first {first:.3e} best {best:.3e} last {last:.3e}");
    assert_eq!(designed.len(), 30);
    assert!(last <= first / 3.0 && last <= 1.5 * best, "{designed:?}");
    let guarded = run("config/arms/cmu-ddarm2.toml", request(true, true));
    let (first, best, last, ..) = summary(&guarded);
    println!("cmu designed + guard: first {first:.3e} best {best:.3e} last {last:.3e}");
    assert_eq!(guarded.len(), 30);
    assert!(last <= 1.5 * best && best <= first, "{guarded:?}");
}

#[test]
#[ignore = "2000 repetitions per arm: minutes in a release build"]
fn two_thousand_repetitions() {
    for (name, r) in [
        ("palletizer", palletizer(2000, true, true)),
        ("palletizer guard alone", palletizer(2000, false, true)),
        ("delta", delta(2000, true, true)),
        ("delta guard alone", delta(2000, false, true)),
    ] {
        let (first, best, last, recent, floor) = summary(&r);
        println!(
            "{name}: first {first:.3e} best {best:.3e} ({:.1}x) last/best {:.2} recent/floor {:.2}",
            first / best,
            last / best,
            recent / floor
        );
        assert!(recent <= 1.2 * floor && last <= 1.5 * best, "{name}");
    }
}
