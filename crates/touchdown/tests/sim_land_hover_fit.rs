//! Sec. 4.2 in miniature: hover at the paper's 17 stations at 10 m (the centre and NE/SE/SW/NW at
//! {2,3,4,5}·√2 m), collect the raw helipad→UAV estimates with the true vector, fit the cylindrical
//! model, write the TOML. Session 1 made `examples/correction.toml` this way (510 samples); it is now
//! made by the full `touchdown experiment error-model` (17 000 samples, see the file's header), so
//! do not point this at it.
//!
//! Ignored by default (it renders ~700 frames). Rerun:
//! ```text
//! TOUCHDOWN_WRITE_CORRECTION=/tmp/correction_miniature.toml \
//!   cargo test --release -p touchdown --test sim_land_hover_fit -- --ignored --nocapture
//! ```

use nalgebra::Vector3;
use touchdown::config::SimLandConfig;
use touchdown_core::mount::MountChain;
use touchdown_core::seams::Autopilot;
use touchdown_landing::correction::{BiasStatistic, FitOptions, FitSample, fit};
use touchdown_landing::estimator::Estimator;
use touchdown_landing::front::ArucoFront;
use touchdown_landing::mission::MarkerFront;
use touchdown_sim::camera::SimCamera;
use touchdown_sim::scene::Scene;
use touchdown_sim::vehicle::SimVehicle;
use touchdown_sim::world::SimWorld;
use touchdown_vision::detect::DetectorParams;

#[test]
#[ignore]
fn static_hover_fit_writes_the_default_correction() {
    let cfg = SimLandConfig::default();
    let seed = 2022;
    let frames_per_station = 30;
    let scene = Scene::new(&cfg.scene, seed).unwrap();
    let camera = SimCamera::new(&cfg.camera).unwrap();
    let believed = SimCamera::new(&cfg.believed_camera()).unwrap();
    let vehicle = SimVehicle::new(cfg.vehicle.clone(), seed).unwrap();
    let mut world = SimWorld::new(&scene, camera, vehicle, seed).unwrap();
    let mount = MountChain::from_config(&cfg.believed_mount()).unwrap();
    let mut est = Estimator::new(cfg.landing.estimator.clone(), mount, None).unwrap();
    let mut front =
        ArucoFront::new(&cfg.landing.estimator.dictionary, DetectorParams::default(), *believed.model(), 1.0).unwrap();
    let mut stations = vec![Vector3::new(0.0, 0.0, -10.0)];
    for (sn, se) in [(1.0, 1.0), (-1.0, 1.0), (-1.0, -1.0), (1.0, -1.0)] {
        for d in [2.0, 3.0, 4.0, 5.0] {
            stations.push(Vector3::new(sn * d, se * d, -10.0));
        }
    }
    let mut samples = Vec::new();
    let mut first = true;
    for st in &stations {
        if first {
            world.fly_to_start(st, Some(0.0), 0.3, 120.0).unwrap();
            first = false;
        } else {
            world.vehicle_mut().goto_ned(st, Some(0.0)).unwrap();
            let t0 = world.time_s();
            // arrival on the estimate (the truth is off by the GPS error)
            let arrived = |w: &SimWorld| {
                let e = w.vehicle().estimate();
                (e.p_ned_m - st).norm() <= 0.3 && e.v_ned_mps.norm() <= 0.2
            };
            while !arrived(&world) {
                world.vehicle_mut().step(0.1);
                assert!(world.time_s() - t0 < 60.0, "station {st:?} not reached");
            }
        }
        for _ in 0..frames_per_station {
            let frame = world.render_next().unwrap();
            let nav = world.nav().unwrap();
            est.push_nav(nav);
            let prior = est.view_prior(frame.t_s);
            let obs = front.observe(&frame.image, &prior).unwrap();
            if let Ok(Some(e)) = est.process(frame.t_s, &obs) {
                samples.push(FitSample {
                    estimated_pad_to_uav_ned_m: e.raw_pad_to_uav_ned_m,
                    true_pad_to_uav_ned_m: world.truth().p_ned_m,
                });
            }
        }
        eprintln!("station {st:?}: {} samples so far", samples.len());
    }
    let f = fit(&samples, &FitOptions::default()).unwrap();
    eprintln!("{f:#?}");
    let model = f.model(BiasStatistic::Median);
    let note = format!(
        "static hover, 17 stations at 10 m, {frames_per_station} frames each, seed {seed}, default sim conditions; \
         tests/sim_land_hover_fit.rs"
    );
    let text = model.to_toml_string(Some(f.record(BiasStatistic::Median, note))).unwrap();
    println!("{text}");
    if let Ok(path) = std::env::var("TOUCHDOWN_WRITE_CORRECTION") {
        std::fs::write(&path, text).unwrap();
        eprintln!("wrote {path}");
    }
    assert!(samples.len() > 17 * frames_per_station / 2, "the helipad was seen on most frames");
}
