//! Vehicle speed: dynamics + flight stack + wind + navigation errors, no rendering.
//!
//! `cargo bench -p touchdown-sim --bench vehicle`
//!
//! Each iteration flies 10 s of simulated time (500 Hz physics, 100 Hz position loop) from a
//! vehicle already airborne: a 30 m goto in cruise, and a hover. The real-time factor is
//! 10 s / (time per iteration). Measured in thread CPU time (`/proc/thread-self/schedstat`) via
//! `iter_custom`, because the shared 2-core machine runs at high load and wall time would measure
//! the scheduler; one thread, so this is one core's speed.

#![allow(clippy::expect_used)] // a failed set-up is the benchmark failing

use std::hint::black_box;
use std::time::Duration;

use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::Vector3;
use touchdown_core::seams::Autopilot;
use touchdown_sim::vehicle::{SimVehicle, VehicleConfig};

/// Nanoseconds this thread has run on a CPU (Linux); falls back to wall time elsewhere.
fn cpu_ns() -> Option<u64> {
    std::fs::read_to_string("/proc/thread-self/schedstat").ok()?.split_whitespace().next()?.parse().ok()
}

fn timed(iters: u64, mut f: impl FnMut()) -> Duration {
    let wall = std::time::Instant::now();
    let c0 = cpu_ns();
    for _ in 0..iters {
        f();
    }
    match (c0, cpu_ns()) {
        (Some(a), Some(b)) => Duration::from_nanos(b.saturating_sub(a)),
        _ => wall.elapsed(),
    }
}

fn airborne() -> SimVehicle {
    let mut v = SimVehicle::new(VehicleConfig::default(), 1).expect("default config is valid");
    v.arm().expect("arm");
    v.takeoff(20.0).expect("takeoff");
    v.run_until(25.0);
    v
}

fn bench(c: &mut Criterion) {
    let start = airborne();
    let mut g = c.benchmark_group("vehicle_10s_sim");
    g.sample_size(20);
    g.bench_function("goto_cruise", |b| {
        b.iter_custom(|iters| {
            timed(iters, || {
                let mut v = start.clone();
                v.goto_ned(&Vector3::new(30.0, 0.0, -20.0), Some(0.5)).expect("goto");
                v.step(10.0);
                black_box(v.truth());
            })
        })
    });
    g.bench_function("hover", |b| {
        b.iter_custom(|iters| {
            timed(iters, || {
                let mut v = start.clone();
                v.step(10.0);
                black_box(v.truth());
            })
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
