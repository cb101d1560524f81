use super::*;
use touchdown_core::euler::EulerZyx;
use touchdown_core::geodesy::Geodetic;
use touchdown_core::messages::{FlightMode, LandedState};

fn home() -> Geodetic {
    Geodetic::from_degrees(40.4, -3.7, 650.0)
}

fn nav(t: f64, n: f64, e: f64, alt: f64, yaw: f64) -> NavState {
    let home = home();
    let local = LocalNed::new(home).unwrap();
    let p = Vector3::new(n, e, -alt);
    NavState {
        t_s: t,
        position: local.geodetic_from_ned(&p).unwrap(),
        home,
        p_ned_m: p,
        v_ned_mps: Vector3::zeros(),
        attitude: EulerZyx::new(0.0, 0.0, yaw),
        armed: true,
        landed_state: LandedState::InAir,
        mode: FlightMode::Loiter,
    }
}

fn pad(n: f64, e: f64, az: f64) -> PadMeasurement {
    PadMeasurement { p_ned_m: Vector3::new(n, e, 0.0), azimuth_rad: az }
}

fn step(s: &mut Strategy, t: f64, nav: &NavState, m: Option<PadMeasurement>) -> Option<Command> {
    s.update(StrategyInput { t_s: t, nav, measurement: m }).unwrap()
}

/// Relative altitude of a goto's target.
fn h_rel(c: &Command) -> f64 {
    match c {
        Command::Goto(g) => g.position.alt_m - home().alt_m,
        other => panic!("not a goto: {other:?}"),
    }
}

#[test]
fn first_update_holds_and_nothing_seen_aborts_after_the_search_timeout() {
    let mut s = Strategy::new(StrategyConfig::default()).unwrap();
    let n = nav(0.0, 10.0, 10.0, 20.0, 0.0);
    assert_eq!(step(&mut s, 0.0, &n, None), Some(Command::Hold));
    let mut t = 0.0;
    while t < 29.9 {
        t += 0.05;
        assert_eq!(step(&mut s, t, &n, None), None, "no command while searching at t={t}");
    }
    let mut last = None;
    while t < 31.0 {
        t += 0.05;
        if let Some(c) = step(&mut s, t, &n, None) {
            last = Some(c);
        }
    }
    assert_eq!(last, Some(Command::Hold));
    assert_eq!(s.phase(), Some(Phase::Aborted { reason: AbortReason::MarkerNeverSeen }));
    assert_eq!(s.setpoints(), 0, "no goto on a guess");
    assert_eq!(step(&mut s, 40.0, &n, Some(pad(0.0, 0.0, 0.0))), None, "final");
}

#[test]
fn decides_at_1hz_once_l_are_buffered_with_eq20_altitude_and_yaw() {
    let cfg = StrategyConfig::default();
    let mut s = Strategy::new(cfg.clone()).unwrap();
    let n = nav(0.0, 10.0, 10.0, 20.0, 0.3);
    step(&mut s, 0.0, &n, None);
    let mut gotos = Vec::new();
    // 20 Hz detections of a pad at (0.2, -0.1) with azimuth 0.1 rad, for 3 s
    for k in 1..=60 {
        let t = k as f64 * 0.05;
        if let Some(c) = step(&mut s, t, &n, Some(pad(0.2, -0.1, 0.1))) {
            gotos.push((t, c));
        }
    }
    // first decision on the 10th detection (t = 0.5), then every second
    let times: Vec<f64> = gotos.iter().map(|g| g.0).collect();
    assert_eq!(times.len(), 3, "{times:?}");
    assert!((times[0] - 0.5).abs() < 1e-9 && (times[1] - 1.5).abs() < 1e-9 && (times[2] - 2.5).abs() < 1e-9);
    let c = gotos[0].1;
    let h = 20.0;
    let expected = h * (1.0 - 0.1 * (-1.0f64 / (h - 0.5 * 2.0)).exp());
    // 1e-9 m: the AMSL round trip (home.alt + h − home.alt) loses ~1e-13 m at 650 m
    assert!((h_rel(&c) - expected).abs() < 1e-9, "{} vs {expected}", h_rel(&c));
    let Command::Goto(g) = c else { unreachable!() };
    assert!((g.yaw_rad.unwrap() - 0.1).abs() < 1e-12, "ψ_set = ψ_UAV + ψ_t^b = filtered ψ_t^n");
    let local = LocalNed::new(home()).unwrap();
    let target = local.ned_from_geodetic(&g.position).unwrap();
    assert!((target.xy() - Vector3::new(0.2, -0.1, 0.0).xy()).norm() < 1e-6, "{target:?}");
    assert_eq!(s.setpoints(), 3);
}

#[test]
fn linear_descent_steps_alpha_per_tick() {
    let cfg = StrategyConfig { descent: Descent::Linear, ..Default::default() };
    assert!((cfg.altitude_setpoint_m(12.0, 12.0) - 11.3).abs() < 1e-12);
}

#[test]
fn exponential_step_is_zero_at_and_below_half_h0_and_setpoint_never_below_ground() {
    let cfg = StrategyConfig::default();
    assert_eq!(cfg.altitude_setpoint_m(1.0, 1.0), 1.0, "h = β0 h0: zero step");
    assert_eq!(cfg.altitude_setpoint_m(0.7, 0.7), 0.7, "below β0 h0: zero step, not a climb");
    let just_above = cfg.altitude_setpoint_m(1.001, 1.001);
    assert!(just_above <= 1.001 && just_above > 1.0009, "continuous at the guard");
    // a pad 3 m above home (on a roof) with the vehicle 3.4 m above home: the linear law
    // would command 2.7 m, below the roof; the clamp keeps min_clearance above it
    let cfg = StrategyConfig { descent: Descent::Linear, h0_m: 0.2, ..Default::default() };
    let mut s = Strategy::new(cfg).unwrap();
    let n = nav(0.0, 0.0, 0.0, 3.4, 0.0);
    step(&mut s, 0.0, &n, None);
    let mut got = None;
    for k in 1..=10 {
        let m = PadMeasurement { p_ned_m: Vector3::new(0.0, 0.0, -3.0), azimuth_rad: 0.0 };
        got = step(&mut s, k as f64 * 0.05, &n, Some(m)).or(got);
    }
    assert!((h_rel(&got.unwrap()) - 3.5).abs() < 1e-6);
}

#[test]
fn switches_to_land_below_h0_only_when_over_the_pad_or_after_the_align_timeout() {
    let mut s = Strategy::new(StrategyConfig::default()).unwrap();
    let over = nav(0.0, 0.1, 0.0, 1.9, 0.0);
    step(&mut s, 0.0, &over, None);
    let mut cmds = Vec::new();
    for k in 1..=10 {
        cmds.extend(step(&mut s, k as f64 * 0.05, &over, Some(pad(0.0, 0.0, 0.0))));
    }
    assert_eq!(cmds, vec![Command::Land]);
    assert_eq!(s.phase(), Some(Phase::Landing { on_vision: true }));

    let mut s = Strategy::new(StrategyConfig::default()).unwrap();
    let off = nav(0.0, 2.0, 0.0, 1.9, 0.0);
    step(&mut s, 0.0, &off, None);
    let mut cmds = Vec::new();
    for k in 1..=300 {
        let t = k as f64 * 0.05;
        if let Some(c) = step(&mut s, t, &off, Some(pad(0.0, 0.0, 0.0))) {
            cmds.push((t, c));
        }
    }
    // gotos that keep the altitude, then a land 10 s after first reaching h0
    let (t_land, _) = cmds.iter().find(|c| c.1 == Command::Land).copied().unwrap();
    assert!((t_land - 10.5).abs() < 1e-9, "{t_land}");
    for (_, c) in cmds.iter().filter(|c| c.0 < t_land) {
        assert!((h_rel(c) - 1.9).abs() < 1e-6, "keeps altitude while aligning");
    }
}

#[test]
fn lost_marker_holds_climbs_to_the_ceiling_then_lands_at_the_last_estimate() {
    let cfg = StrategyConfig { reacquire_ceiling_m: 14.0, ..Default::default() };
    let mut s = Strategy::new(cfg).unwrap();
    let n = nav(0.0, 1.0, 1.0, 10.0, 0.0);
    step(&mut s, 0.0, &n, None);
    for k in 1..=10 {
        step(&mut s, k as f64 * 0.05, &n, Some(pad(0.5, 0.5, 0.0)));
    }
    assert_eq!(s.phase(), Some(Phase::Approaching));
    // detections stop at t = 0.5; lost after 2 s → hold
    let mut cmds = Vec::new();
    let mut alt = 10.0;
    let mut t = 0.5;
    while t < 40.0 {
        t += 0.05;
        // the vehicle reaches each commanded altitude at once
        let c = step(&mut s, t, &nav(t, 3.0, 3.0, alt, 0.0), None);
        if let Some(c) = c {
            if let Command::Goto(_) = c {
                alt = h_rel(&c);
            }
            cmds.push((t, c));
        }
    }
    assert_eq!(cmds[0].1, Command::Hold);
    assert!((cmds[0].0 - 2.55).abs() < 1e-6, "lost 2 s after the last detection: {}", cmds[0].0);
    let climbs: Vec<f64> = cmds.iter().filter(|c| matches!(c.1, Command::Goto(_))).map(|c| h_rel(&c.1)).collect();
    assert!(climbs.len() >= 3, "{climbs:?}");
    for (got, want) in climbs.iter().zip([12.0, 14.0, 14.0]) {
        // 1e-9 m: the AMSL round trip (home.alt + h − home.alt) loses ~1e-13 m at 650 m
        assert!((got - want).abs() < 1e-9, "2 m steps up to the 14 m ceiling: {climbs:?}");
    }
    assert!(matches!(s.phase(), Some(Phase::Fallback { .. })), "{:?}", s.phase());
    // fallback goto targets the last estimate; the vehicle arrives there → land
    let land = step(&mut s, 41.0, &nav(41.0, 0.5, 0.5, alt, 0.0), None);
    assert_eq!(land, Some(Command::Land));
    assert_eq!(s.phase(), Some(Phase::Landing { on_vision: false }));
}

#[test]
fn lost_marker_with_hold_action_aborts_and_reacquisition_resumes_the_approach() {
    let cfg = StrategyConfig { on_lost: LostAction::Hold, lost_timeout_s: 5.0, ..Default::default() };
    let mut s = Strategy::new(cfg.clone()).unwrap();
    let n = nav(0.0, 1.0, 1.0, 10.0, 0.0);
    step(&mut s, 0.0, &n, None);
    for k in 1..=10 {
        step(&mut s, k as f64 * 0.05, &n, Some(pad(0.5, 0.5, 0.0)));
    }
    step(&mut s, 3.0, &n, None);
    assert!(matches!(s.phase(), Some(Phase::Lost { .. })));
    // seen again: back to the approach
    step(&mut s, 3.05, &n, Some(pad(0.5, 0.5, 0.0)));
    assert_eq!(s.phase(), Some(Phase::Approaching));
    let mut t = 3.05;
    while t < 12.0 {
        t += 0.05;
        step(&mut s, t, &n, None);
    }
    assert_eq!(s.phase(), Some(Phase::Aborted { reason: AbortReason::MarkerLost }));
}

#[test]
fn bad_config_names_the_field() {
    let e = Strategy::new(StrategyConfig { h0_m: f64::NAN, ..Default::default() }).unwrap_err();
    assert!(e.to_string().contains("h0_m"), "{e}");
    let e = Strategy::new(StrategyConfig { beta0: 1.5, ..Default::default() }).unwrap_err();
    assert!(e.to_string().contains("beta0"), "{e}");
}
