//! Per-frame cost of the landing system proper (no detection): the Fig. 5 chain with nav
//! interpolation and the correction, and one strategy update (filter push; a 1 Hz decision every
//! 20th call as at 20 Hz), and the correction fit on a Sec. 4.2-sized data set.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::{UnitQuaternion, Vector3};
use std::hint::black_box;
use touchdown_core::euler::EulerZyx;
use touchdown_core::frames::{Camera, Marker};
use touchdown_core::geodesy::{Geodetic, LocalNed};
use touchdown_core::messages::{FlightMode, LandedState, MarkerObservation, NavState};
use touchdown_core::mount::MountChain;
use touchdown_core::pose::{Pose, Rotation};
use touchdown_landing::correction::{CorrectionModel, FitOptions, FitSample, fit};
use touchdown_landing::estimator::{Estimator, EstimatorConfig};
use touchdown_landing::strategy::{Strategy, StrategyConfig, StrategyInput};

fn nav(t: f64) -> NavState {
    let home = Geodetic::from_degrees(40.33, -3.77, 650.0);
    let p = Vector3::new(10.0 - 0.1 * t, 10.0, -20.0 + 0.2 * t);
    NavState {
        t_s: t,
        position: LocalNed::new(home).unwrap().geodetic_from_ned(&p).unwrap(),
        home,
        p_ned_m: p,
        v_ned_mps: Vector3::zeros(),
        attitude: EulerZyx::new(0.01, -0.02, 0.3 + 0.01 * t),
        armed: true,
        landed_state: LandedState::InAir,
        mode: FlightMode::Loiter,
    }
}

fn bench(c: &mut Criterion) {
    let m = CorrectionModel { alpha_r: 0.02, beta_r: 0.03, beta_theta_rad: -0.07, beta_d_m: 0.4 };
    let mut est = Estimator::new(EstimatorConfig::default(), MountChain::default(), Some(m)).unwrap();
    for k in 0..40 {
        est.push_nav(nav(k as f64 * 0.05));
    }
    let obs = MarkerObservation {
        id: 68,
        corners_px: [[0.0; 2]; 4],
        camera_from_marker: Pose::<Camera, Marker>::from_parts(
            Rotation::from_quaternion(UnitQuaternion::from_euler_angles(3.1, 0.02, 0.3)),
            Vector3::new(0.5, -0.4, 19.0),
        ),
        reprojection_error_px: 0.1,
        ambiguity_ratio: 4.0,
    };
    c.bench_function("estimator: chain + correction + WGS84 at an interpolated nav state", |b| {
        b.iter(|| est.process(black_box(1.23), black_box(&[obs])).unwrap())
    });
    let e = est.process(1.23, &[obs]).unwrap().unwrap();
    let n = nav(1.0);
    c.bench_function("strategy: 20 updates (one 1 Hz decision)", |b| {
        b.iter(|| {
            let mut s = Strategy::new(StrategyConfig::default()).unwrap();
            for k in 0..20 {
                let input = StrategyInput { t_s: k as f64 * 0.05, nav: &n, measurement: Some(e.measurement()) };
                black_box(s.update(input).unwrap());
            }
        })
    });
    let samples: Vec<FitSample> = (0..17_000)
        .map(|i| {
            let a = i as f64 * 0.37;
            let r = 2.0 + (i % 4) as f64;
            let gt = Vector3::new(r * a.sin(), r * a.cos(), -10.0);
            FitSample { estimated_pad_to_uav_ned_m: m.distort(&gt), true_pad_to_uav_ned_m: gt }
        })
        .collect();
    c.bench_function("correction fit, 17000 samples (the paper's 17 stations x 1000)", |b| {
        b.iter(|| fit(black_box(&samples), &FitOptions::default()).unwrap())
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
