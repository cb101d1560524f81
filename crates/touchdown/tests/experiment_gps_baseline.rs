//! Regression (sessions 2–3): the GPS-only baseline of `experiment landing` landed 0.33–0.47 m off
//! because it handed over to PX4's Land *mode* (lands where the vehicle is) at the edge of its
//! 0.3 m radius while the reposition was still creeping in; session 3 then waited at altitude
//! until the vehicle had settled on the pad (11–24 s). The baseline now flies PX4's mission LAND
//! item (`Autopilot::land_at`): move to the pad at altitude, and from NAV_ACC_RAD on descend with
//! the horizontal setpoint on the pad's coordinates all the way down — no wait.
//!
//! What the baseline controls is the vehicle's *estimated* position; the true touchdown error
//! adds the GPS error it cannot see. So the test measures where the vehicle came to rest by its
//! own estimate, relative to the surveyed pad, over the default landing (from (10, 10, −20)) on 5
//! seeds — no images are rendered for the baseline, so the flights are cheap.
#![allow(clippy::unwrap_used)]

use touchdown::cmd::sim_land::{FlightOptions, fly};
use touchdown::config::SimLandConfig;

#[test]
fn gps_baseline_comes_to_rest_at_the_surveyed_pad_by_its_estimate() {
    let cfg = SimLandConfig::default();
    let pad = cfg.landing.surveyed_pad_ned_m;
    let mut offsets = Vec::new();
    for seed in 1..=5 {
        let opts = FlightOptions { seed, correction: None, gps_baseline: true, annotate_frames: 0 };
        let r = fly(&cfg, &opts, &mut |_, _, _| {}).unwrap();
        assert!(r.summary.landed, "seed {seed}: {:?}", r.summary);
        let rest = r.rows.last().unwrap();
        assert!(rest.landed, "seed {seed}: the log ends on the ground");
        offsets.push((rest.est_ned_m.x - pad[0]).hypot(rest.est_ned_m.y - pad[1]));
        // the mission LAND item, once: one move-to-land goto, then land_at
        let commands: Vec<&str> = r.rows.iter().map(|row| row.command).filter(|c| !c.is_empty()).collect();
        assert_eq!(commands, ["goto", "land_at"], "seed {seed}");
        // no wait at altitude: from the baseline's first frame to touchdown took 20.9–21.4 s on
        // these seeds (the 20 m land-speed descent alone ≈ 18 s); waiting to settle took 29.7–43.2 s
        let t0 = r.rows.first().unwrap().t_s;
        let t_land = r.summary.t_land_s.unwrap();
        assert!(t_land - t0 < 27.0, "seed {seed}: {:.1} s from the start to touchdown", t_land - t0);
    }
    let mean = offsets.iter().sum::<f64>() / offsets.len() as f64;
    // Measured on these seeds (release build, 2026-12-12): mission LAND 0.057, 0.088, 0.084, 0.229,
    // 0.177 m, mean 0.127; session 3's settle-then-land-mode rule 0.113, 0.157, 0.215, 0.093, 0.128,
    // mean 0.141; session 2's hand-over rule (0.3 m, 0.2 m/s, no settle time) 0.282, 0.398, 0.266,
    // 0.343, 0.245 m, mean 0.307. What remains is the descent's own wander about the target by the
    // estimate (wind gusts, and the estimate's noise and walk in the second between touchdown and
    // the land detector). 0.2 m separates the faithful rules from session 2's by more than twice
    // the seed-to-seed spread of the mean (≈ 0.03 m = sample σ / √5).
    assert!(mean < 0.2, "mean estimated rest offset {mean:.3} m over seeds 1-5: {offsets:?}");
}
