//! Issue 24 item 5: the tuner's τ against `egi sync --reference gnss` — agreement on a
//! simulated drive of known delay, a warning where they differ beyond their uncertainties,
//! and the tuner's uncertainty from its score's spread over τ.

use egi_calib::gnss_sync::{estimate_delay_gnss, GnssSyncOptions};
use egi_datasets::sim::{simulate, SimSpec};
use egi_host::tune::{tuner_tau_std_ms, TauCheck};
use egi_tuner::output::Leaderboard;

#[test]
fn tuner_and_gnss_sync_agree_on_a_simulated_delay_and_a_constructed_gap_warns() {
    let mut spec = SimSpec::preset("default");
    spec.imu_delay_s = Some(0.040);
    let d = simulate(&spec).expect("simulate");
    let opts = GnssSyncOptions { lever_arm_body_m: d.meta.lever_arm_body_m.unwrap_or([0.0; 3]), ..Default::default() };
    let r = estimate_delay_gnss(&d.imu, &d.gnss, &opts).expect("GNSS-referenced estimate");
    eprintln!("sync {:.1} ± {:.1} ms (peak {:.2})", r.delay_ms, r.delay_std_ms, r.peak_corr);
    // a tuner that recovered the true delay to its 1 ms grid: no disagreement
    let ok = TauCheck::new(40.3, 1.0, r.delay_ms, r.delay_std_ms, r.peak_corr);
    assert!(!ok.disagree, "{}", ok.text());
    assert!(ok.text().starts_with("τ check:") && ok.text().contains("best.toml holds the tuner's"), "{}", ok.text());
    // the walk's case: the tuner −57 ms, the sync +228 ± 50 ms
    let bad = TauCheck::new(-57.0, 5.0, 228.0, 50.0, 0.4);
    assert!(bad.disagree);
    let t = bad.text();
    assert!(t.contains("τ disagreement") && t.contains("-57.0 ± 5.0 ms") && t.contains("228.0 ± 50.0 ms"), "{t}");
    assert!(t.contains("best.toml holds the tuner's -57.0 ms"), "{t}");
    let f = bad.to_file();
    assert!(!f.agree && f.held == "tuner" && f.gnss_sync_ms == 228.0);
    // within 2 combined σ is agreement
    assert!(!TauCheck::new(0.0, 3.0, 8.0, 3.0, 0.9).disagree);
    assert!(TauCheck::new(0.0, 3.0, 9.0, 3.0, 0.9).disagree);
}

fn entry(id: u64, tau: f64, nhc: f64, score: f64) -> serde_json::Value {
    serde_json::json!({
        "id": id, "phase": "tau", "base": false,
        "params": [["nhc_std_m_s", nhc], ["imu_time_offset_ms", tau]],
        "score": score, "diverged": false, "reason": null, "validation_score": null
    })
}

#[test]
fn the_tuner_tau_uncertainty_is_the_spread_of_scores_within_the_noise() {
    // a parabola in τ around 10 ms on the refinement's 1 ms grid, plus a candidate of another
    // NHC σ that must not count
    let mut entries = Vec::new();
    for (k, t) in (5..=15).enumerate() {
        let t = t as f64;
        entries.push(entry(k as u64, t, 0.1, 1.0 + 1e-4 * (t - 10.0).powi(2)));
    }
    entries.push(entry(99, 30.0, 0.2, 1.0));
    let lb: Leaderboard = serde_json::from_value(serde_json::json!({
        "objective": "rmse", "strategy": "sobol", "seed": 1, "backend": "cpu",
        "parameters": ["nhc_std_m_s", "imu_time_offset_ms"], "best_id": 5, "entries": entries
    }))
    .expect("leaderboard");
    // noise 0.1 % of the score: 1e-4·Δτ² ≤ 1e-3 → |Δτ| ≤ 3 ms
    assert_eq!(tuner_tau_std_ms(&lb, 5, None), Some(3.0));
    // a score noise of 1e-2: the whole ±5 ms refined
    assert_eq!(tuner_tau_std_ms(&lb, 5, Some(1e-2)), Some(5.0));
    // tiny noise: never below the grid step
    assert_eq!(tuner_tau_std_ms(&lb, 5, Some(1e-12)), Some(1.0));
}
