//! `touchdown sim fly` end to end: outputs, determinism, bad plans, refusals.
#![allow(clippy::expect_used)] // a failed expectation is the test failing

use std::path::{Path, PathBuf};

use touchdown::cmd::sim_fly::{Args, fly};

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("touchdown-simfly-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("scratch dir");
    d
}

fn args(dir: &Path, plan: &str, seed: u64) -> Args {
    let plan_path = dir.join("plan.toml");
    std::fs::write(&plan_path, plan).expect("write plan");
    Args { plan: plan_path, out: dir.join("out"), seed, config: None, log_hz: 20.0 }
}

const PLAN: &str =
    "steps = [ {takeoff_m = 10.0}, {goto = [6.0, 4.0, -12.0], yaw_deg = 45.0}, {hold_s = 2.0}, {land = true} ]";

#[test]
fn flight_outputs_and_bit_identical_csv_for_the_same_seed() {
    let a = scratch("a");
    let b = scratch("b");
    let c = scratch("c");
    let sa = fly(&args(&a, PLAN, 7)).expect("flight a");
    fly(&args(&b, PLAN, 7)).expect("flight b");
    fly(&args(&c, PLAN, 8)).expect("flight c");
    let csv_a = std::fs::read(a.join("out/flight.csv")).expect("csv a");
    let csv_b = std::fs::read(b.join("out/flight.csv")).expect("csv b");
    let csv_c = std::fs::read(c.join("out/flight.csv")).expect("csv c");
    assert_eq!(csv_a, csv_b, "same seed, same bytes");
    assert_ne!(csv_a, csv_c, "another seed, another flight");
    let text = String::from_utf8(csv_a).expect("utf8");
    let header = text.lines().next().expect("header");
    assert!(header.starts_with("t,n,e,d,vn,ve,vd,roll,pitch,yaw,est_n,est_e,est_d,landed,"), "{header}");
    // landed at the end, disarmed, every step done
    assert!(sa.landed && !sa.armed, "{sa:?}");
    assert!(sa.steps.iter().all(|s| s.outcome == "done"), "{:?}", sa.steps);
    let last: Vec<&str> = text.lines().last().expect("row").split(',').collect();
    assert_eq!(last[13], "1");
    // the vehicle landed near where it hovered (the goto target, within the GPS error + drift)
    let (n, e): (f64, f64) = (last[1].parse().expect("n"), last[2].parse().expect("e"));
    assert!((n - 6.0).hypot(e - 4.0) < 2.0, "landed at {n}, {e}");
    for f in ["summary.json", "trajectory.svg", "timeseries.svg"] {
        let bytes = std::fs::read(a.join("out").join(f)).expect(f);
        assert!(bytes.len() > 200, "{f} is {} bytes", bytes.len());
    }
    let summary: serde_json::Value =
        serde_json::from_slice(&std::fs::read(a.join("out/summary.json")).expect("summary")).expect("json");
    assert_eq!(summary["seed"], 7);
    assert_eq!(summary["landed"], true);
    for d in [a, b, c] {
        let _ = std::fs::remove_dir_all(d);
    }
}

#[test]
fn bad_plans_name_the_step_and_key() {
    let d = scratch("bad");
    let cases = [
        ("steps = [ {takeoff_m = 10.0}, {goto = [1.0, 2.0, -5.0], speed = 3.0} ]", "step 1"),
        ("steps = [ {takeoff_m = 10.0}, {goto = [1.0, 2.0, 3.0]} ]", "below the ground"),
        ("steps = [ {takeoff_m = nan} ]", "takeoff_m"),
        ("steps = [ {takeoff_m = 10.0}, {hold_s = -1.0} ]", "hold_s"),
        ("steps = [ {fly = true} ]", "no action"),
    ];
    for (plan, needle) in cases {
        let e = fly(&args(&d, plan, 1)).expect_err(plan);
        let m = format!("{e:#}");
        assert!(m.contains(needle), "{plan}: {m}");
        // a bad plan is refused before anything is flown or written
        assert!(!d.join("out/flight.csv").exists(), "{plan} wrote a log");
    }
    let _ = std::fs::remove_dir_all(d);
}

#[test]
fn goto_before_takeoff_is_refused_like_px4_and_the_log_is_kept() {
    let d = scratch("refuse");
    let e = fly(&args(&d, "steps = [ {goto = [1.0, 2.0, -5.0]} ]", 1)).expect_err("refused");
    let m = format!("{e:#}");
    assert!(m.contains("step 0 (goto)") && m.contains("DO_REPOSITION") && m.contains("disarmed"), "{m}");
    // what was flown so far (the vehicle on the ground) is written, with the error in the summary
    assert!(d.join("out/flight.csv").exists());
    let summary: serde_json::Value =
        serde_json::from_slice(&std::fs::read(d.join("out/summary.json")).expect("summary")).expect("json");
    assert!(summary["error"].as_str().is_some_and(|s| s.contains("DO_REPOSITION")), "{summary}");
    let _ = std::fs::remove_dir_all(d);
}

#[test]
fn vehicle_config_with_unknown_or_bad_keys_is_rejected() {
    let d = scratch("cfg");
    let cfg = d.join("vehicle.toml");
    std::fs::write(&cfg, "[px4]\nMPC_XY_CRUISE = 50.0\n").expect("write");
    let mut a = args(&d, PLAN, 1);
    a.config = Some(cfg.clone());
    let m = format!("{:#}", fly(&a).expect_err("cruise above MPC_XY_VEL_MAX"));
    assert!(m.contains("MPC_XY_CRUISE"), "{m}");
    std::fs::write(&cfg, "[px4]\nMPC_XY_CRUSE = 4.0\n").expect("write");
    let m = format!("{:#}", fly(&a).expect_err("typo"));
    assert!(m.contains("MPC_XY_CRUSE"), "{m}");
    std::fs::write(&cfg, "[px4]\nMPC_XY_CRUISE = 3.0\n[wind]\nmean_speed_mps = 0.0\n").expect("write");
    let s = fly(&a).expect("valid config");
    // cruise is 3 m/s now (7 m goto: it may not reach it, but never exceeds it by more than the
    // tracking error)
    assert!(s.max_horizontal_speed_mps < 3.3, "{}", s.max_horizontal_speed_mps);
    let _ = std::fs::remove_dir_all(d);
}

#[test]
fn example_vehicle_config_is_the_default() {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../examples/vehicle.toml");
    let cfg = touchdown::cmd::sim_fly::load_vehicle_config(&path).expect("example config");
    let mut d = touchdown_sim::vehicle::VehicleConfig::default();
    // the file rounds the motor thrust to 0.1 mN
    d.airframe.max_thrust_per_motor_n = 7.0664;
    assert_eq!(cfg, d);
}
