//! Renderer speed: one 640×480 anti-aliased frame (target ≤ 1 ms on one core), split into its
//! parts so that RESULTS.md can say where the time goes.
//!
//! `cargo bench -p touchdown-sim --bench render`
//!
//! Measured in *thread CPU time* (`/proc/thread-self/schedstat`, nanoseconds the thread ran), on
//! a one-thread rayon pool: the shared 2-core machine this project is built on runs at load 10+,
//! where wall time measures the scheduler, not the renderer.
#![allow(clippy::expect_used)] // set-up failures of a benchmark are programming errors

use criterion::measurement::{Measurement, ValueFormatter};
use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use nalgebra::Vector3;
use std::hint::black_box;
use touchdown_core::euler::EulerZyx;
use touchdown_core::image::{GrayImage, PixelRect};
use touchdown_core::rng::Rng;
use touchdown_core::{Body, Ned, Pose};
use touchdown_sim::camera::{SimCamera, SimCameraConfig};
use touchdown_sim::render::{RenderOptions, Renderer, Sensor, TileCache, ned_from_camera};
use touchdown_sim::scene::{Scene, SceneConfig};

fn vehicle(n: f64, e: f64, d: f64, roll: f64, pitch: f64, yaw: f64) -> Pose<Ned, Body> {
    Pose::from_parts(EulerZyx::from_degrees(roll, pitch, yaw).rotation(), Vector3::new(n, e, d))
}

/// Nanoseconds this thread has run on a CPU (Linux `schedstat`); 0 if unavailable.
fn thread_cpu_ns() -> u64 {
    std::fs::read_to_string("/proc/thread-self/schedstat")
        .ok()
        .and_then(|s| s.split_whitespace().next().and_then(|v| v.parse().ok()))
        .unwrap_or(0)
}

/// Criterion measurement: thread CPU time.
struct ThreadCpu;
struct NsFormatter;

impl ValueFormatter for NsFormatter {
    fn scale_values(&self, typical_ns: f64, values: &mut [f64]) -> &'static str {
        let (k, unit) = if typical_ns < 1e3 {
            (1.0, "ns")
        } else if typical_ns < 1e6 {
            (1e-3, "µs (cpu)")
        } else {
            (1e-6, "ms (cpu)")
        };
        values.iter_mut().for_each(|v| *v *= k);
        unit
    }
    fn scale_throughputs(&self, _typical: f64, _t: &Throughput, _values: &mut [f64]) -> &'static str {
        "n/a"
    }
    fn scale_for_machines(&self, _values: &mut [f64]) -> &'static str {
        "ns"
    }
}

impl Measurement for ThreadCpu {
    type Intermediate = u64;
    type Value = u64;
    fn start(&self) -> u64 {
        thread_cpu_ns()
    }
    fn end(&self, i: u64) -> u64 {
        thread_cpu_ns().saturating_sub(i)
    }
    fn add(&self, a: &u64, b: &u64) -> u64 {
        a + b
    }
    fn zero(&self) -> u64 {
        0
    }
    fn to_f64(&self, v: &u64) -> f64 {
        *v as f64
    }
    fn formatter(&self) -> &dyn ValueFormatter {
        &NsFormatter
    }
}

fn bench(c: &mut Criterion<ThreadCpu>) {
    let cam = SimCamera::new(&SimCameraConfig::default()).expect("camera");
    let textured = Scene::new(&SceneConfig::default(), 1).expect("scene");
    let mut flat_cfg = SceneConfig::default();
    flat_cfg.ground.textured = false;
    let flat = Scene::new(&flat_cfg, 1).expect("scene");
    let poses = [
        ("down_10m", vehicle(0.5, 0.3, -10.0, 0.0, 0.0, 20.0)),
        ("down_3m", vehicle(0.1, 0.1, -3.0, 2.0, -3.0, 20.0)),
        ("oblique_horizon", vehicle(0.0, 0.0, -8.0, 0.0, 45.0, 0.0)),
    ];
    for threads in [1usize] {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().expect("pool");
        let mut g = c.benchmark_group(format!("render_{threads}thread"));
        for (name, pose) in &poses {
            let pc = ned_from_camera(&cam, pose);
            let mut r = Renderer::new(&textured, &cam).expect("renderer");
            let mut rng = Rng::new(1);
            let mut img = GrayImage::default();
            g.bench_function(format!("frame_textured_noisy/{name}"), |b| {
                pool.install(|| b.iter(|| r.render(black_box(&pc), &mut rng, &mut img).expect("render")))
            });
            g.bench_function(format!("radiance_textured/{name}"), |b| {
                pool.install(|| b.iter(|| black_box(r.render_radiance(black_box(&pc)).expect("render").len())))
            });
            let mut rf = Renderer::new(&flat, &cam).expect("renderer");
            g.bench_function(format!("radiance_untextured/{name}"), |b| {
                pool.install(|| b.iter(|| black_box(rf.render_radiance(black_box(&pc)).expect("render").len())))
            });
        }
        let radiance = vec![0.3f32; 640 * 480];
        let noisy = Sensor::new(&SimCameraConfig::default());
        let clean = Sensor::new(&SimCameraConfig::default().without_noise());
        let mut img = GrayImage::default();
        g.bench_function("sensor_noisy", |b| {
            pool.install(|| b.iter(|| noisy.expose(black_box(&radiance), 640, 7, &mut img)))
        });
        g.bench_function("sensor_clean", |b| {
            pool.install(|| b.iter(|| clean.expose(black_box(&radiance), 640, 7, &mut img)))
        });
        g.finish();
    }
    // sensor windowing: the whole frame against the tracking windows of a 10 m and a 20 m view,
    // still and with motion blur (a fast pose change: the configured maximum of sub-frames)
    let mut g = c.benchmark_group("render_window_1thread");
    let pool = rayon::ThreadPoolBuilder::new().num_threads(1).build().expect("pool");
    // (name, exposure start and end, window): 0.11 m and 2–3° of attitude in one exposure
    let windows = [
        (
            "10m",
            vehicle(0.5, 0.3, -10.0, 1.0, -2.0, 20.0),
            vehicle(0.6, 0.25, -10.0, 3.0, -3.0, 21.0),
            PixelRect { x0: 240, y0: 160, width: 160, height: 160 },
        ),
        (
            "20m",
            vehicle(0.5, 0.3, -20.0, 1.0, -2.0, 20.0),
            vehicle(0.6, 0.25, -20.0, 3.0, -3.0, 21.0),
            PixelRect { x0: 290, y0: 210, width: 60, height: 60 },
        ),
    ];
    for (name, v, moved, win) in windows {
        let start = ned_from_camera(&cam, &v);
        let end = ned_from_camera(&cam, &moved);
        let mut r = Renderer::new(&textured, &cam).expect("renderer");
        let blur = r.motion_blur_samples(&start, &end);
        let mut rng = Rng::new(1);
        let mut img = GrayImage::default();
        for (label, window) in [("full", None), ("window", Some(win))] {
            let id = format!("{name}/{label}_{}x{}", window.map_or(640, |w| w.width), window.map_or(480, |w| w.height));
            r.set_window(window);
            g.bench_function(format!("still/{id}"), |b| {
                pool.install(|| b.iter(|| r.render(black_box(&start), &mut rng, &mut img).expect("render")))
            });
            g.bench_function(format!("blur{blur}/{id}"), |b| {
                pool.install(|| {
                    b.iter(|| r.render_motion(black_box(&start), &end, &mut rng, &mut img).expect("render"))
                })
            });
        }
    }
    g.finish();
    // motion-blurred tracking windows as the landing renders them: the exposure of a descent at
    // 1.5 m/s with 0.3 m/s of drift and 10 °/s of yaw, and a fast one (3 m/s, 40 °/s of roll), at
    // 20, 10 and 2 m (the windows of the landing front end around the helipad)
    let mut g = c.benchmark_group("render_blur_1thread");
    let dt = 0.005;
    for (name, height, win) in [
        ("20m", 20.0, PixelRect { x0: 290, y0: 210, width: 60, height: 60 }),
        ("10m", 10.0, PixelRect { x0: 240, y0: 160, width: 160, height: 160 }),
        ("2m", 2.0, PixelRect { x0: 100, y0: 40, width: 440, height: 400 }),
    ] {
        let v = vehicle(0.05, 0.03, -height, 1.0, -2.0, 20.0);
        let descent = vehicle(0.05 + 0.3 * dt, 0.03, -height + 1.5 * dt, 1.0, -2.0, 20.0 + 10.0 * dt);
        let fast = vehicle(0.05 + 3.0 * dt, 0.03, -height, 1.0 + 40.0 * dt, -2.0, 20.0);
        let start = ned_from_camera(&cam, &v);
        let mut r = Renderer::new(&textured, &cam).expect("renderer");
        r.set_window(Some(win));
        let mut rng = Rng::new(1);
        let mut img = GrayImage::default();
        g.bench_function(format!("still/{name}"), |b| {
            pool.install(|| b.iter(|| r.render(black_box(&start), &mut rng, &mut img).expect("render")))
        });
        for (label, moved) in [("descent", descent), ("fast", fast)] {
            let end = ned_from_camera(&cam, &moved);
            r.render_motion(&start, &end, &mut rng, &mut img).expect("render");
            let stats = r.last_stats();
            eprintln!(
                "{name} {label}: whole-image sub-frames {}, passes {}, sub-frames per pixel {:.2}",
                r.motion_blur_samples(&start, &end),
                stats.passes,
                stats.pixels_shaded as f64 / win.area() as f64
            );
            g.bench_function(format!("{label}/{name}"), |b| {
                pool.install(|| {
                    b.iter(|| r.render_motion(black_box(&start), &end, &mut rng, &mut img).expect("render"))
                })
            });
        }
    }
    g.finish();
    // a new renderer's first frame (what every hover and flight of an experiment pays): with a
    // cache of its own it bakes every tile; with a cache shared with a renderer that has rendered
    // the view (another flight over the same scene) it bakes none
    let mut g = c.benchmark_group("first_frame_1thread");
    g.sample_size(10);
    let pc = ned_from_camera(&cam, &vehicle(0.5, 0.3, -10.0, 1.0, -2.0, 20.0));
    let shared = TileCache::default();
    let mut img = GrayImage::default();
    Renderer::with_tile_cache(&textured, &cam, RenderOptions::default(), &shared)
        .expect("renderer")
        .render(&pc, &mut Rng::new(1), &mut img)
        .expect("render");
    g.bench_function("down_10m/own_cache", |b| {
        pool.install(|| {
            b.iter(|| {
                let mut r = Renderer::new(&textured, &cam).expect("renderer");
                r.render(black_box(&pc), &mut Rng::new(1), &mut img).expect("render")
            })
        })
    });
    g.bench_function("down_10m/shared_cache", |b| {
        pool.install(|| {
            b.iter(|| {
                let mut r =
                    Renderer::with_tile_cache(&textured, &cam, RenderOptions::default(), &shared).expect("renderer");
                r.render(black_box(&pc), &mut Rng::new(1), &mut img).expect("render")
            })
        })
    });
    g.finish();
    c.bench_function("renderer_new_640x480", |b| {
        b.iter(|| Renderer::new(black_box(&textured), &cam).expect("renderer"))
    });
}

/// Wall time of a full frame on a 1- and a 2-thread pool (the rows split between threads). On a
/// loaded machine wall time includes waiting for a core, so read it beside the CPU figures.
fn bench_wall(c: &mut Criterion) {
    let cam = SimCamera::new(&SimCameraConfig::default()).expect("camera");
    let textured = Scene::new(&SceneConfig::default(), 1).expect("scene");
    let pc = ned_from_camera(&cam, &vehicle(0.5, 0.3, -10.0, 0.0, 0.0, 20.0));
    let mut g = c.benchmark_group("render_wall");
    for threads in [1usize, 2] {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().expect("pool");
        let mut r = Renderer::new(&textured, &cam).expect("renderer");
        let mut rng = Rng::new(1);
        let mut img = GrayImage::default();
        g.bench_function(format!("frame_textured_noisy/down_10m/{threads}thread"), |b| {
            pool.install(|| b.iter(|| r.render(black_box(&pc), &mut rng, &mut img).expect("render")))
        });
    }
    g.finish();
}

criterion_group! {
    name = wall;
    config = Criterion::default().sample_size(20).measurement_time(std::time::Duration::from_secs(3)).warm_up_time(std::time::Duration::from_secs(1));
    targets = bench_wall
}

criterion_group! {
    name = benches;
    config = Criterion::default().with_measurement(ThreadCpu).sample_size(20).measurement_time(std::time::Duration::from_secs(3)).warm_up_time(std::time::Duration::from_secs(1));
    targets = bench
}
criterion_main!(benches, wall);
