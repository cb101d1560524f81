//! Regression (session 2): the GPS-only baseline of `experiment landing` landed 0.33–0.47 m off
//! because it handed over to land mode at the edge of its 0.3 m radius while PX4's reposition was
//! still creeping in, and land mode lands where the vehicle is. The baseline now waits until the
//! vehicle has arrived (inside 0.1 m and slower than 0.1 m/s by its estimate, for 1 s).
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
    }
    let mean = offsets.iter().sum::<f64>() / offsets.len() as f64;
    // Measured on these seeds (release build of 9e5d446 + this rule, 2026-12-12): 0.113, 0.157,
    // 0.215, 0.093, 0.128 m, mean 0.141; with session 2's hand-over rule (0.3 m, 0.2 m/s, no
    // settle time) on the same seeds and vehicle 0.282, 0.398, 0.266, 0.343, 0.245 m, mean 0.307.
    // What remains is the hover's and the descent's own wander about the target by the estimate
    // (wind gusts, estimate noise: 0.03–0.2 m in 60 s hovers). 0.2 m lies between the two rules,
    // more than twice the seed-to-seed spread of the mean (≈ 0.02–0.03 m = sample σ / √5) from each.
    assert!(mean < 0.2, "mean estimated rest offset {mean:.3} m over seeds 1-5: {offsets:?}");
}
