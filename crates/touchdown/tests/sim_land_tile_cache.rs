//! Flights sharing one ground's baked texture tiles (`fly_with_tiles`, as `experiment landing`
//! shares one `TileCache` per ground): a flight with a warm shared cache, or flown at the same
//! time as another flight over the same ground on another thread, is the flight with a cache of
//! its own, byte for byte (every row, every field, and the summary). A tile is a pure function of
//! the texture, so this holds by construction; the test is what would catch a cache that leaked
//! state into the image (a tile baked from the wrong texture, a partial tile, a lookup that
//! depends on what is cached).
#![allow(clippy::unwrap_used)]

use touchdown::cmd::sim_land::{FlightOptions, FlightResult, fly, fly_with_tiles};
use touchdown::config::SimLandConfig;
use touchdown_landing::strategy::Descent;
use touchdown_sim::render::TileCache;

/// A short landing (from 8 m, 3 m off the pad) cut at 6 s: the first whole frame, the
/// acquisition and the tracking windows (≈ 120 frames), at a few seconds of debug-build time.
fn config(descent: Descent) -> SimLandConfig {
    let mut cfg = SimLandConfig::default();
    cfg.landing.start_ned_m = [3.0, 3.0, -8.0];
    cfg.landing.max_duration_s = 6.0;
    cfg.landing.strategy.descent = descent;
    cfg
}

fn options(seed: u64) -> FlightOptions {
    FlightOptions { seed, correction: None, gps_baseline: false, annotate_frames: 0 }
}

/// Every byte a flight produced: the rows (all fields, `{:?}` prints each f64 exactly, NaN as
/// NaN) and the summary as `summary.json` writes it.
fn bytes(f: &FlightResult) -> (String, String) {
    (format!("{:?}", f.rows), serde_json::to_string(&f.summary).unwrap())
}

#[test]
fn a_warm_shared_cache_gives_the_same_flight() {
    let seed = 5;
    let own = fly(&config(Descent::Exp), &options(seed), &mut |_, _, _| {}).unwrap();
    assert!(own.rows.iter().filter(|r| r.image_px > 0).count() > 50, "the flight renders frames");
    assert!(own.rows.iter().any(|r| r.roi.is_some()) && own.rows.iter().any(|r| r.roi.is_none()));
    let expect = bytes(&own);

    let cache = TileCache::default();
    // warmed by another flight over the same ground (same seed, the other descent)
    let other = fly_with_tiles(&config(Descent::Linear), &options(seed), Some(&cache), &mut |_, _, _| {}).unwrap();
    assert_ne!(bytes(&other), expect, "the warm-up flight is another flight");
    let warm = cache.len();
    assert!(warm > 0, "the warm-up baked tiles");
    let shared = fly_with_tiles(&config(Descent::Exp), &options(seed), Some(&cache), &mut |_, _, _| {}).unwrap();
    assert_eq!(bytes(&shared), expect, "warm shared cache vs a cache of its own");
    // the same flight again finds every tile it needs baked
    let before = cache.len();
    let again = fly_with_tiles(&config(Descent::Exp), &options(seed), Some(&cache), &mut |_, _, _| {}).unwrap();
    assert_eq!(bytes(&again), expect);
    assert_eq!(cache.len(), before, "a repeated flight bakes no tile");
}

/// Two flights over the same ground at the same time on two threads, one cold cache between them
/// (the experiment's case: both bake, each uses tiles the other stored), and a flight over another
/// ground in the same cache: each is its own-cache flight.
#[test]
fn concurrent_flights_sharing_a_cold_cache_are_unchanged() {
    let seed = 7;
    let (cfg_a, cfg_b) = (config(Descent::Exp), config(Descent::Linear));
    let a = bytes(&fly(&cfg_a, &options(seed), &mut |_, _, _| {}).unwrap());
    let b = bytes(&fly(&cfg_b, &options(seed), &mut |_, _, _| {}).unwrap());
    let c = bytes(&fly(&cfg_a, &options(seed + 1), &mut |_, _, _| {}).unwrap());
    let cache = TileCache::default();
    let pool = rayon::ThreadPoolBuilder::new().num_threads(2).build().unwrap();
    let ((sa, sb), sc) = pool.install(|| {
        rayon::join(
            || {
                rayon::join(
                    || fly_with_tiles(&cfg_a, &options(seed), Some(&cache), &mut |_, _, _| {}).unwrap(),
                    || fly_with_tiles(&cfg_b, &options(seed), Some(&cache), &mut |_, _, _| {}).unwrap(),
                )
            },
            || fly_with_tiles(&cfg_a, &options(seed + 1), Some(&cache), &mut |_, _, _| {}).unwrap(),
        )
    });
    assert_eq!(bytes(&sa), a);
    assert_eq!(bytes(&sb), b);
    assert_eq!(bytes(&sc), c, "another ground in the same cache");
}
