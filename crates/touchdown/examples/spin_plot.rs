//! Draws docs/img/spin.svg: the inter-waypoint spin effect of the simulated PX4-like vehicle.
//!
//! `cargo run --release -p touchdown --example spin_plot -- docs/img/spin.svg [SEED]`
//!
//! From a hover at (10, 10, −20) NED a goto is re-issued every second towards the helipad as a
//! biased vision system would see it (see `touchdown_sim::vehicle::biased_sighting_ne`), for 120 s:
//! (a) bearing bias β_θ = −4° and the estimate 0.5 m beyond the pad (β_r): the vehicle circles;
//! (b) β_θ = −4° alone: it converges nearly straight. Default errors and wind, seed 11 (the seed of
//! the behaviour test `spin_when_biased_gotos_are_reissued_every_second`).

use anyhow::{Context, Result};
use nalgebra::{Vector2, Vector3};
use touchdown::plot::{Figure, Panel, Series, time_series, trajectory_ne};
use touchdown_core::euler::wrap_pi;
use touchdown_core::seams::Autopilot;
use touchdown_sim::vehicle::{SimVehicle, VehicleConfig, biased_sighting_ne};

/// (t, N, E) of the pursuit phase.
fn pursue(beta_deg: f64, radial_m: f64, seed: u64) -> Result<Vec<(f64, f64, f64)>> {
    let mut v = SimVehicle::new(VehicleConfig::default(), seed)?;
    v.arm()?;
    v.takeoff(20.0)?;
    v.run_until(21.0);
    v.goto_ned(&Vector3::new(10.0, 10.0, -20.0), None)?;
    v.step(20.0);
    let t0 = v.time_s();
    let mut out = Vec::new();
    for _ in 0..120 {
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
            v.step(0.1);
        }
    }
    Ok(out)
}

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
    let spin = pursue(-4.0, 0.5, seed)?;
    let straight = pursue(-4.0, 0.0, seed)?;
    let ne = |t: &[(f64, f64, f64)]| t.iter().map(|p| (p.1, p.2)).collect::<Vec<_>>();
    let top = trajectory_ne(
        "gotos re-issued every 1 s at the helipad as a biased vision system sees it (120 s)",
        vec![("β_θ = −4°, β_r = 0.5 m: spins".into(), ne(&spin)), ("β_θ = −4° alone: converges".into(), ne(&straight))],
        vec![("helipad".into(), (0.0, 0.0))],
    );
    // a close-up of the orbit
    let mut zoom = Panel::new("close-up of the helipad (last 60 s)", "East (m)", "North (m)").equal_aspect();
    let last = |t: &[(f64, f64, f64)]| t.iter().filter(|p| p.0 >= 60.0).map(|p| (p.2, p.1)).collect::<Vec<_>>();
    zoom = zoom
        .with(Series::line("β_θ = −4°, β_r = 0.5 m", last(&spin)).size(1))
        .with(Series::line("β_θ = −4° alone", last(&straight)).size(1))
        .with(Series::markers("helipad", vec![(0.0, 0.0)]).color([0, 0, 0]));
    let t: Vec<f64> = spin.iter().map(|p| p.0).collect();
    let wind = time_series(
        "winding about the helipad",
        "angle (deg)",
        &t,
        vec![("β_θ = −4°, β_r = 0.5 m".into(), winding_deg(&spin)), ("β_θ = −4° alone".into(), winding_deg(&straight))],
    );
    let mut fig = Figure::new(vec![top, zoom, wind]);
    fig.panel_height_px = 600;
    fig.write(std::path::Path::new(&path))?;
    eprintln!("wrote {path}");
    Ok(())
}
