//! Draws docs/img/spin.svg: what re-issuing biased gotos every second does to the simulated
//! PX4-like vehicle.
//!
//! `cargo run --release -p touchdown --example spin_plot -- docs/img/spin.svg [SEED]`
//!
//! From a hover at (10, 10, −20) NED a goto is re-issued every second towards the helipad as a
//! biased vision system would see it (see `touchdown_sim::vehicle::biased_sighting_ne`):
//! (1, 2) the bearing bias β_θ = ±4° alone and a control run without bias, in calm air with a
//! perfect estimate: the approach is a logarithmic spiral, drawn beside the geometry's prediction
//! (the runs of the behaviour test `bearing_bias_alone_turns_the_approach_into_a_log_spiral`);
//! (3, 4) β_θ = −4° with the estimate 0.5 m or 1 m beyond the pad (β_r), default errors and wind,
//! 120 s, seed 11 (the seed of `spin_when_biased_gotos_are_reissued_every_second`).

use anyhow::{Context, Result};
use nalgebra::{Vector2, Vector3};
use touchdown::plot::{Figure, Panel, Series, time_series, trajectory_ne};
use touchdown_core::euler::wrap_pi;
use touchdown_core::seams::Autopilot;
use touchdown_sim::vehicle::{NavErrorConfig, SimVehicle, VehicleConfig, WindConfig, biased_sighting_ne};

/// (t, N, E) of the pursuit phase, sampled every 0.1 s, for `duration_s` or until within
/// `stop_within_m` of the pad.
fn pursue(
    cfg: VehicleConfig,
    beta_deg: f64,
    radial_m: f64,
    seed: u64,
    duration_s: f64,
    stop_within_m: f64,
) -> Result<Vec<(f64, f64, f64)>> {
    let mut v = SimVehicle::new(cfg, seed)?;
    v.arm()?;
    v.takeoff(20.0)?;
    v.run_until(21.0);
    v.goto_ned(&Vector3::new(10.0, 10.0, -20.0), None)?;
    v.step(20.0);
    let t0 = v.time_s();
    let mut out = Vec::new();
    for _ in 0..(duration_s.round() as usize) {
        let target = biased_sighting_ne(
            &v.estimate().p_ned_m.xy(),
            &v.truth().p_ned_m.xy(),
            &Vector2::zeros(),
            beta_deg.to_radians(),
            radial_m,
        );
        v.goto_ned(&Vector3::new(target.x, target.y, -20.0), None)?;
        for _ in 0..10 {
            let p = v.truth().p_ned_m;
            out.push((v.time_s() - t0, p.x, p.y));
            if p.xy().norm() < stop_within_m {
                return Ok(out);
            }
            v.step(0.1);
        }
    }
    Ok(out)
}

/// Cumulative change of the compass bearing atan2(E, N) of the vehicle seen from the pad (deg),
/// counted while clear of the centre.
fn winding_deg(track: &[(f64, f64, f64)]) -> Vec<f64> {
    let mut acc = 0.0;
    let mut out = vec![0.0];
    for w in track.windows(2) {
        let (a, b) = (w[0], w[1]);
        if a.1.hypot(a.2) > 0.1 && b.1.hypot(b.2) > 0.1 {
            acc += wrap_pi(b.2.atan2(b.1) - a.2.atan2(a.1));
        }
        out.push(acc.to_degrees());
    }
    out
}

fn main() -> Result<()> {
    let mut args = std::env::args().skip(1);
    let path = args.next().unwrap_or_else(|| "docs/img/spin.svg".into());
    let seed: u64 = args.next().map(|s| s.parse()).transpose().context("seed")?.unwrap_or(11);
    let ne = |t: &[(f64, f64, f64)]| t.iter().map(|p| (p.1, p.2)).collect::<Vec<_>>();

    // (1, 2) the bearing bias alone, calm air and a perfect estimate: only geometry and autopilot
    let ideal = VehicleConfig { wind: WindConfig::calm(), nav: NavErrorConfig::perfect(), ..VehicleConfig::default() };
    let minus = pursue(ideal.clone(), -4.0, 0.0, seed, 30.0, 0.5)?;
    let control = pursue(ideal.clone(), 0.0, 0.0, seed, 30.0, 0.5)?;
    let plus = pursue(ideal, 4.0, 0.0, seed, 30.0, 0.5)?;
    // the continuous pursuit at a constant angle δ: φ(r) = φ0 − tan δ · ln(r0/r)
    let (n0, e0) = (minus[0].1, minus[0].2);
    let (r0, phi0) = (n0.hypot(e0), e0.atan2(n0));
    let spiral: Vec<(f64, f64)> = (0..=200)
        .map(|i| {
            let r = r0 * (0.5 / r0).powf(f64::from(i) / 200.0);
            let phi = phi0 - (-4f64).to_radians().tan() * (r0 / r).ln();
            (r * phi.cos(), r * phi.sin())
        })
        .collect();
    let top = trajectory_ne(
        "bearing bias alone: gotos every 1 s at the pad rotated by β_θ about the vehicle (calm, perfect estimate)",
        vec![
            ("β_θ = −4°".into(), ne(&minus)),
            ("no bias (control)".into(), ne(&control)),
            ("β_θ = +4°".into(), ne(&plus)),
            ("log spiral of β_θ = −4° (geometry)".into(), spiral),
        ],
        vec![("helipad".into(), (0.0, 0.0))],
    );
    let vs_log = |t: &[(f64, f64, f64)]| {
        let w = winding_deg(t);
        t.iter().zip(w).map(|(p, w)| ((r0 / p.1.hypot(p.2)).ln(), w)).collect::<Vec<_>>()
    };
    let x_max = (r0 / 0.5).ln();
    let slope = (4f64).to_radians().tan().to_degrees();
    let bearing = Panel::new(
        "bearing of the vehicle seen from the pad against ln(r0/r): a log spiral is a straight line of slope −tan δ",
        "ln(r0 / r)",
        "bearing turned (deg)",
    )
    .with(Series::line("β_θ = −4°", vs_log(&minus)))
    .with(Series::line("no bias (control)", vs_log(&control)))
    .with(Series::line("β_θ = +4°", vs_log(&plus)))
    .with(
        Series::line("geometry, β_θ = −4°: tan 4° · ln(r0/r)", vec![(0.0, 0.0), (x_max, slope * x_max)])
            .color([0, 0, 0]),
    )
    .with(Series::line("geometry, β_θ = +4°", vec![(0.0, 0.0), (x_max, -slope * x_max)]).color([120, 120, 120]));

    // (3, 4) with a radial bias too: default errors and wind, two minutes
    let swing = pursue(VehicleConfig::default(), -4.0, 1.0, seed, 120.0, 0.0)?;
    let jitter = pursue(VehicleConfig::default(), -4.0, 0.5, seed, 120.0, 0.0)?;
    let last = |t: &[(f64, f64, f64)]| t.iter().filter(|p| p.0 >= 60.0).map(|p| (p.2, p.1)).collect::<Vec<_>>();
    let zoom = Panel::new(
        "β_θ = −4° with β_r: close-up of the helipad (last 60 s, default errors and wind)",
        "East (m)",
        "North (m)",
    )
    .equal_aspect()
    .with(Series::line("β_r = 1 m: swings about the pad", last(&swing)).size(1))
    .with(Series::line("β_r = 0.5 m: jitters over it", last(&jitter)).size(1))
    .with(Series::markers("helipad", vec![(0.0, 0.0)]).color([0, 0, 0]));
    let t: Vec<f64> = swing.iter().map(|p| p.0).collect();
    let wind = time_series(
        "winding about the helipad (β_θ = −4° with β_r)",
        "angle (deg)",
        &t,
        vec![("β_r = 1 m".into(), winding_deg(&swing)), ("β_r = 0.5 m".into(), winding_deg(&jitter))],
    );
    let mut fig = Figure::new(vec![top, bearing, zoom, wind]);
    fig.panel_height_px = 600;
    fig.write(std::path::Path::new(&path))?;
    eprintln!("wrote {path}");
    Ok(())
}
