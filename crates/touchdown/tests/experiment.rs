//! `touchdown experiment`: the outputs exist and follow the summary.json contract, the same seed
//! gives the same summary.json bit for bit on 1 and 2 threads, and the paper chain feeds each
//! stage into the next. Small sample and flight counts keep the suite fast; the physics and the
//! rendering are the real ones.
#![allow(clippy::unwrap_used)]

use std::path::PathBuf;

use touchdown::cmd::experiment::{Args, Which, execute};

fn out_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("touchdown-test-experiment-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

fn on_threads<T: Send>(n: usize, f: impl FnOnce() -> T + Send) -> T {
    rayon::ThreadPoolBuilder::new().num_threads(n).build().unwrap().install(f)
}

/// The error model on 1 and 2 threads: identical summary.json; the contract's fields are there;
/// the correction file parses and equals the summary's.
#[test]
fn error_model_is_deterministic_across_thread_counts() {
    let mk = |name: &str| {
        let mut a = Args::new(Which::ErrorModel, out_dir(name));
        // 4 samples per hover: every path (17 hovers, statistics, fit, figures) with fewer renders;
        // the assertions compare two runs and check the contract, not the statistics' precision
        a.samples = 4;
        a.seed = Some(11);
        a
    };
    let a1 = mk("em1");
    let a2 = mk("em2");
    on_threads(1, || execute(&a1)).unwrap();
    on_threads(2, || execute(&a2)).unwrap();
    let j1 = std::fs::read_to_string(a1.out.join("summary.json")).unwrap();
    let j2 = std::fs::read_to_string(a2.out.join("summary.json")).unwrap();
    assert_eq!(j1, j2, "same seed, 1 vs 2 threads");
    let v: serde_json::Value = serde_json::from_str(&j1).unwrap();
    let em = &v["error_model"];
    for k in ["alpha_r", "beta_r", "r2"] {
        assert!(em[k].is_number(), "error_model.{k}: {em}");
    }
    for k in ["beta_theta_deg", "radial_m", "beta_d_m"] {
        for s in ["mean", "median", "var"] {
            assert!(em[k][s].is_number(), "error_model.{k}.{s}");
        }
    }
    for var in ["raw", "mean", "median"] {
        for ax in ["n", "e", "d"] {
            assert!(em["gaussian"][var][ax]["mu"].is_number() && em["gaussian"][var][ax]["sigma"].is_number());
            assert!(em["rmse_m"][var][ax].is_number());
        }
    }
    assert_eq!(em["samples_per_position"].as_array().unwrap().len(), 17);
    let toml = std::fs::read_to_string(a1.out.join("correction.toml")).unwrap();
    let (m, _) = touchdown_landing::correction::CorrectionModel::from_toml_str(&toml).unwrap();
    assert_eq!(m.alpha_r, em["correction"]["alpha_r"].as_f64().unwrap());
    for f in [
        "error_positions.svg",
        "error_scatter.svg",
        "error_boxplots.svg",
        "error_polar.svg",
        "error_radial_fit.svg",
        "error_kde.svg",
        "report.md",
        "hovers/hover_16.csv",
    ] {
        assert!(a1.out.join(f).is_file(), "{f} missing");
    }
    // a hover at 10 m over the pad with the true camera: the vision estimate is within a metre
    // horizontally (the estimator's chain and the simulator agree on frames and signs)
    let raw_mu = em["gaussian"]["raw"]["n"]["mu"].as_f64().unwrap();
    assert!(raw_mu.abs() < 1.0, "raw North error mean {raw_mu} m");
    let _ = std::fs::remove_dir_all(&a1.out);
    let _ = std::fs::remove_dir_all(&a2.out);
}

/// The whole chain with tiny counts: calibration → camera.yaml → error model → correction →
/// landings; two runs with the same seed give identical summary.json; the report has every
/// table and the claims section.
#[test]
fn paper_chain_runs_and_repeats() {
    // short landings (from 8 m, 3 m off the pad) and two groups keep the test at a few hundred
    // frames per flight
    let cfg_dir = out_dir("cfg");
    std::fs::create_dir_all(&cfg_dir).unwrap();
    let cfg = cfg_dir.join("short.toml");
    std::fs::write(&cfg, "[landing]\nstart_ned_m = [3.0, 3.0, -8.0]\nmax_duration_s = 120.0\n").unwrap();
    let mk = |name: &str| {
        let mut a = Args::new(Which::Paper, out_dir(name));
        a.config = Some(cfg.clone());
        a.images = 12;
        // 3 samples per hover: the fewest the error model accepts (it refuses a hover with fewer)
        a.samples = 3;
        a.flights = 2;
        a.groups = vec!["median_bias_exp".into(), "gps_exp".into()];
        a.seed = Some(3);
        a
    };
    let a1 = mk("p1");
    let a2 = mk("p2");
    let s1 = on_threads(2, || execute(&a1)).unwrap();
    let s2 = on_threads(1, || execute(&a2)).unwrap();
    assert_eq!(s1, s2);
    let j1 = std::fs::read_to_string(a1.out.join("summary.json")).unwrap();
    let j2 = std::fs::read_to_string(a2.out.join("summary.json")).unwrap();
    assert_eq!(j1, j2);
    let v: serde_json::Value = serde_json::from_str(&j1).unwrap();
    let cal = &v["calibration"];
    for k in ["fx", "fy", "cx", "cy"] {
        assert!(cal[k].is_number() && cal["true"][k].is_number(), "calibration.{k}");
    }
    assert!(cal["rms_px"].is_number());
    assert_eq!(cal["dist"].as_array().unwrap().len(), 5);
    // the calibration recovers the true focal length: 12 oblique views of an 8×5 board,
    // sub-pixel corners; 2 % is far above its statistical error and far below a degenerate fit
    let (fx, fx_true) = (cal["fx"].as_f64().unwrap(), cal["true"]["fx"].as_f64().unwrap());
    assert!((fx - fx_true).abs() / fx_true < 0.02, "fx {fx} vs true {fx_true}");
    let groups = v["landing"]["groups"].as_array().unwrap();
    assert_eq!(groups.len(), 2);
    assert_eq!(groups[0]["mode"], "median&bias");
    assert_eq!(groups[1]["mode"], "gps");
    for g in groups {
        assert!(g["descent"].is_string() && g["mode"].is_string());
        assert_eq!(g["flights"].as_array().unwrap().len(), 2);
        // paired seeds: flight k has the same seed in every group
        assert_eq!(g["flights"][1]["seed"], groups[0]["flights"][1]["seed"]);
        for k in ["distance_m", "time_s", "rmse_m", "touchdown_error_m"] {
            assert!(g["mean"].get(k).is_some() && g["median"].get(k).is_some(), "{k}");
        }
    }
    let report = std::fs::read_to_string(a1.out.join("report.md")).unwrap();
    for h in ["Table 2", "Table 3", "Table 4", "Table 5", "Table 6", "Table 7", "claims, checked", "*paper*"] {
        assert!(report.contains(h), "report lacks {h}");
    }
    let cam = touchdown::camera_file::load_camera(&a1.out.join("camera.yaml")).unwrap();
    assert_eq!(cam.fx, fx);
    assert!(a1.out.join("flights/median_bias_exp/flight_0.csv").is_file());
    assert!(a1.out.join("landing_timeseries.svg").is_file());
    let _ = std::fs::remove_dir_all(&a1.out);
    let _ = std::fs::remove_dir_all(&a2.out);
    let _ = std::fs::remove_dir_all(&cfg_dir);
}

/// Bad input is refused with a message naming it, before anything runs.
#[test]
fn refuses_bad_arguments() {
    let mut a = Args::new(Which::ErrorModel, out_dir("bad"));
    a.samples = 0;
    let e = execute(&a).unwrap_err();
    assert!(format!("{e:#}").contains("--samples"), "{e:#}");
    let mut a = Args::new(Which::Paper, out_dir("bad2"));
    a.correction = Some("x.toml".into());
    assert!(format!("{:#}", execute(&a).unwrap_err()).contains("--correction"));
    let mut a = Args::new(Which::Landing, out_dir("bad3"));
    a.groups = vec!["median_exp".into()];
    assert!(format!("{:#}", execute(&a).unwrap_err()).contains("unknown landing group `median_exp`"));
}
