//! Texture and shading cost: windowed textured frames as the landing's tracking renders them
//! (20 m, 10 m, 2 m), the exact texture function the supersampled edge pixels call, and a
//! whole-frame oblique sequence around the calibration prism (each frame bakes coarse horizon
//! tiles: the session-3 regression in the sparse-feature scan of a coarse tile).
//!
//! `cargo bench -p touchdown-sim --bench texture` (a group: `-- oblique_sequence`)
//!
//! Measured in *thread CPU time* (`/proc/thread-self/schedstat`, nanoseconds the thread ran) on a
//! one-thread rayon pool, reported by criterion as time: on the shared 2-core machine wall time
//! measures the scheduler.
#![allow(clippy::expect_used)] // set-up failures of a benchmark are programming errors

#[path = "../tests/common/mod.rs"]
mod common;

use common::vehicle;
use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;
use std::time::Duration;
use touchdown_core::image::{GrayImage, PixelRect};
use touchdown_core::rng::Rng;
use touchdown_core::{Body, Ned, Pose};
use touchdown_sim::camera::{SimCamera, SimCameraConfig};
use touchdown_sim::render::{RenderOptions, Renderer, TileCache, ned_from_camera};
use touchdown_sim::scene::{PrismConfig, Scene, SceneConfig};

/// Nanoseconds this thread has run on a CPU (first field of Linux `schedstat`; 0 if absent).
fn thread_cpu_ns() -> u64 {
    let s = std::fs::read_to_string("/proc/thread-self/schedstat").unwrap_or_default();
    s.split_whitespace().next().and_then(|v| v.parse().ok()).unwrap_or(0)
}

/// Runs `f` `iters` times on `pool` and returns the thread CPU time it took.
fn cpu_time(pool: &rayon::ThreadPool, iters: u64, mut f: impl FnMut() + Send) -> Duration {
    pool.install(|| {
        let t0 = thread_cpu_ns();
        for _ in 0..iters {
            f();
        }
        Duration::from_nanos(thread_cpu_ns().saturating_sub(t0))
    })
}

/// The calibration experiment's spiral (1.5 turns, radius 2 → 3 m, height 3.5 → 6 m about the
/// default prism at (0, 5)), the camera looking at the board centre 1.8 m up: `frames` vehicle
/// poses whose whole frames see the ground up to the horizon.
fn spiral(frames: usize) -> Vec<Pose<Ned, Body>> {
    (0..frames)
        .map(|k| {
            let s = k as f64 / (frames - 1).max(1) as f64;
            let phi = std::f64::consts::TAU * 1.5 * s;
            let (r, h) = (2.0 + s, 3.5 + 2.5 * s);
            let (n, e) = (r * phi.cos(), 5.0 + r * phi.sin());
            let yaw = (5.0 - e).atan2(-n).to_degrees();
            // the camera looks down the body's −z at pitch 0: nose up by 90° − the depression
            let pitch = 90.0 - (h - 1.8).atan2(r).to_degrees();
            vehicle(n, e, -h, 10.0 * (3.0 * phi).sin(), pitch, yaw)
        })
        .collect()
}

fn bench(c: &mut Criterion) {
    let pool = rayon::ThreadPoolBuilder::new().num_threads(1).build().expect("pool");
    let cam = SimCamera::new(&SimCameraConfig::default()).expect("camera");
    let scene = Scene::new(&SceneConfig::default(), 1).expect("scene");

    // steady-state windowed frames (tiles cached by the first iteration), as `sim land` asks
    // for them once it tracks the pad: the pad's window plus the tracking margins
    let mut g = c.benchmark_group("texture_window_1thread");
    let windows = [
        ("20m_60x60", vehicle(0.5, 0.3, -20.0, 1.0, -2.0, 20.0), PixelRect { x0: 290, y0: 210, width: 60, height: 60 }),
        (
            "10m_160x160",
            vehicle(0.5, 0.3, -10.0, 1.0, -2.0, 20.0),
            PixelRect { x0: 240, y0: 160, width: 160, height: 160 },
        ),
        (
            "2m_440x400",
            vehicle(0.1, -0.2, -2.0, 3.0, -4.0, 75.0),
            PixelRect { x0: 100, y0: 40, width: 440, height: 400 },
        ),
    ];
    for (name, v, win) in windows {
        let pc = ned_from_camera(&cam, &v);
        let mut r = Renderer::new(&scene, &cam).expect("renderer");
        r.set_window(Some(win));
        let mut rng = Rng::new(1);
        let mut img = GrayImage::default();
        g.bench_function(name, |b| {
            b.iter_custom(|iters| {
                cpu_time(&pool, iters, || r.render(black_box(&pc), &mut rng, &mut img).expect("render"))
            })
        });
    }
    g.finish();

    // the exact texture function (what each of the 21 rays of a supersampled edge pixel calls):
    // 4096 points along a line over grass and asphalt, footprints 1–8 mm
    let mut g = c.benchmark_group("texture_exact");
    let pts: Vec<(f64, f64, f64)> = (0..4096)
        .map(|k| (3.0 + k as f64 * 0.0137, -7.0 + k as f64 * 0.0091, 0.001 * (1.0 + (k % 8) as f64)))
        .collect();
    g.bench_function("albedo_x4096", |b| {
        b.iter_custom(|iters| {
            cpu_time(&pool, iters, || {
                let s: f32 = pts.iter().map(|&(n, e, fp)| scene.texture_albedo(n, e, fp)).sum();
                black_box(s);
            })
        })
    });
    g.finish();

    // a whole-frame oblique sequence through one new renderer with its own cache
    let mut g = c.benchmark_group("oblique_sequence_1thread");
    g.sample_size(10);
    let cfg = SceneConfig { calibration_target: Some(PrismConfig::default()), ..Default::default() };
    let prism_scene = Scene::new(&cfg, 1).expect("scene");
    let poses: Vec<_> = spiral(10).iter().map(|v| ned_from_camera(&cam, v)).collect();
    g.bench_function("calibration_spiral_10_frames", |b| {
        b.iter_custom(|iters| {
            cpu_time(&pool, iters, || {
                let cache = TileCache::default();
                let mut r =
                    Renderer::with_tile_cache(&prism_scene, &cam, RenderOptions::default(), &cache).expect("renderer");
                let mut rng = Rng::new(1);
                let mut img = GrayImage::default();
                for pc in &poses {
                    r.render(pc, &mut rng, &mut img).expect("render");
                }
            })
        })
    });
    g.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(20).measurement_time(Duration::from_secs(3)).warm_up_time(Duration::from_secs(1));
    targets = bench
}
criterion_main!(benches);
