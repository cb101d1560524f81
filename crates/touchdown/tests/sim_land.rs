//! `touchdown sim land` end to end: the CLI contract (files, summary fields, exit status), the
//! never-seen marker outcome, the GPS baseline, and determinism.

use std::path::PathBuf;
use std::process::Command;

use touchdown::cmd::sim_land::{FlightOptions, flight_log, fly};
use touchdown::config::SimLandConfig;

fn out_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("touchdown-sim-land-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

/// A cheap world for the tests: a 160×120 camera (same 95° field of view), no motion blur, a
/// start 8 m up.
const SMALL: &str = r#"
[camera]
width_px = 160
height_px = 120
motion_blur_samples = 1
[landing]
start_ned_m = [3.0, 3.0, -8.0]
max_duration_s = 120.0
"#;

#[test]
fn never_seen_marker_ends_without_landing_and_exits_non_zero() {
    // the pad carries id 5, the landing system looks for 68: nothing is ever seen
    let cfg = format!("{SMALL}\n[scene.helipad]\nid = 5\n[landing.strategy]\nsearch_timeout_s = 3.0\n");
    let dir = out_dir("never-seen");
    std::fs::create_dir_all(&dir).unwrap();
    let cfg_path = dir.join("cfg.toml");
    std::fs::write(&cfg_path, cfg).unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_touchdown"))
        .args(["sim", "land", "--config"])
        .arg(&cfg_path)
        .arg("--out")
        .arg(dir.join("out"))
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2), "stderr: {}", String::from_utf8_lossy(&out.stderr));
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("out/summary.json")).unwrap()).unwrap();
    assert_eq!(summary["landed"], false);
    assert_eq!(summary["setpoints"], 0, "no goto on a guess");
    assert_eq!(summary["detections"], 0);
    assert_eq!(summary["outcome"], "aborted_marker_never_seen");
    let keys: Vec<&str> = summary.as_object().unwrap().keys().map(|k| k.as_str()).collect();
    for k in [
        "landed",
        "touchdown_error_m",
        "landing_rmse_m",
        "time_s",
        "distance_m",
        "t_start_s",
        "t_land_s",
        "setpoints",
        "detections",
        "seed",
        "descent",
        "filter",
        "correction",
    ] {
        assert!(keys.contains(&k), "summary.json lacks {k}");
    }
    let csv = std::fs::read_to_string(dir.join("out/flight.csv")).unwrap();
    assert!(csv.starts_with("t,n,e,d,vn,ve,vd,roll,pitch,yaw,est_n,est_e,est_d,landed,"));
}

#[test]
fn gps_baseline_lands_near_the_pad_and_is_deterministic() {
    let cfg = SimLandConfig::from_toml_str(SMALL, "test").unwrap();
    let opts = FlightOptions { seed: 11, correction: None, gps_baseline: true, annotate_frames: 0 };
    let a = fly(&cfg, &opts, &mut |_, _, _| {}).unwrap();
    assert!(a.summary.landed, "{:?}", a.summary);
    // the nav error model's GPS random walk has σ = 0.3 m per axis (vehicle defaults): a landing
    // within 2 m is 4.7 σ of the 2-D radial distribution
    let e = a.summary.touchdown_error_m.unwrap();
    assert!(e < 2.0, "touchdown error {e} m");
    assert_eq!(a.summary.detections, 0, "the baseline does not look");
    // the start (3, 3) m is 4.2 m from the pad, inside PX4's NAV_ACC_RAD (10 m, the baseline's
    // `nav_acc_rad_m`): the mission LAND (land_at the pad) goes out at once, no goto first
    assert_eq!(a.summary.setpoints, 0);
    assert!(a.rows.iter().any(|r| r.command == "land_at"), "the baseline lands with land_at");
    let t = a.summary.time_s.unwrap();
    assert!(t > 5.0 && t < 60.0, "an 8 m land at ≤ 1.5 m/s: {t} s");
    let b = fly(&cfg, &opts, &mut |_, _, _| {}).unwrap();
    assert_eq!(flight_log(&a.rows).unwrap().csv(), flight_log(&b.rows).unwrap().csv(), "same seed, same bytes");
    assert_eq!(a.summary.touchdown_error_m, b.summary.touchdown_error_m);
}
