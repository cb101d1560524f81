//! Sec. 4.3: the landing evaluation.
//!
//! From the paper's start (the configuration's `landing.start_ned_m`, default (10, 10, −20) NED)
//! the vehicle lands with the four groups of the paper — *without* (no correction, no filter),
//! *bias* (correction, no filter), *mean&bias* and *median&bias* (correction and the sliding
//! window filter) — each with the exponential (Eq. 20) and the linear (Eq. 17) descent, and with
//! the GPS-only baseline. Each flight is `touchdown sim land` ([`crate::cmd::sim_land::fly`]).
//!
//! # Seeds: common random numbers
//! Flight `k` of every group uses the same seed `run_seed(seed, LANDING_STREAM, k)`: the same
//! wind, sensor noise and navigation-error realisations, so the groups differ only by the landing
//! system. The comparison between groups is then paired, which is what Tables 6–7 compare.

use anyhow::{Context, Result};
use serde::Serialize;
use touchdown_core::geodesy::LocalNed;
use touchdown_landing::correction::CorrectionModel;
use touchdown_landing::filter::FilterKind;
use touchdown_landing::strategy::Descent;
use touchdown_sim::render::TileCache;
use touchdown_sim::vehicle::SimVehicle;

use super::stats::{mean, median};
use super::{LANDING_STREAM, finite, par_runs_longest_first, run_seed, stage_bar};
use crate::cmd::sim_land::{FlightOptions, FlightRow, Summary as FlightSummary, fly_with_tiles};
use crate::config::SimLandConfig;
use crate::plot::{Figure, Panel, Series};

/// Bound of each ground's shared tile cache (tiles of [`TileCache::TILE_BYTES`], ≈ 68 kB).
const LANDING_TILE_CAPACITY: usize = touchdown_sim::render::DEFAULT_TILE_CAPACITY;

/// A landing group: what the landing system does.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub enum Mode {
    /// No correction, no filter.
    Without,
    /// Correction, no filter.
    Bias,
    /// Correction and the mean filter.
    MeanBias,
    /// Correction and the median filter.
    MedianBias,
    /// The GPS-only baseline (no camera).
    Gps,
}

impl Mode {
    /// The paper's name of the group.
    pub fn name(self) -> &'static str {
        match self {
            Mode::Without => "without",
            Mode::Bias => "bias",
            Mode::MeanBias => "mean&bias",
            Mode::MedianBias => "median&bias",
            Mode::Gps => "gps",
        }
    }
    /// A file-name-safe name.
    pub fn file_name(self) -> &'static str {
        match self {
            Mode::Without => "without",
            Mode::Bias => "bias",
            Mode::MeanBias => "mean_bias",
            Mode::MedianBias => "median_bias",
            Mode::Gps => "gps",
        }
    }
    fn filter(self) -> FilterKind {
        match self {
            Mode::MeanBias => FilterKind::Mean,
            Mode::MedianBias => FilterKind::Median,
            _ => FilterKind::None,
        }
    }
    fn corrected(self) -> bool {
        matches!(self, Mode::Bias | Mode::MeanBias | Mode::MedianBias)
    }
}

/// The groups flown, in report order: the paper's four modes × (exp, linear), then the GPS
/// baseline (its descent is the autopilot's land mode; `exp` is only a label).
pub fn groups() -> Vec<(Mode, Descent)> {
    let mut g = Vec::new();
    for m in [Mode::Without, Mode::Bias, Mode::MeanBias, Mode::MedianBias] {
        for d in [Descent::Exp, Descent::Linear] {
            g.push((m, d));
        }
    }
    g.push((Mode::Gps, Descent::Exp));
    g
}

/// The group of a file name `<mode>_<descent>` (`median_bias_exp`, `gps_exp`, ...).
pub fn parse_group(name: &str) -> Option<(Mode, Descent)> {
    groups().into_iter().find(|(m, d)| format!("{}_{}", m.file_name(), d.name()) == name)
}

/// Options of the landing experiment.
#[derive(Clone, Debug, PartialEq)]
pub struct LandingOptions {
    /// Flights per group. Default 5 (the paper's).
    pub flights: usize,
    /// Campaign seed.
    pub seed: u64,
    /// The bias correction of the corrected groups.
    pub correction: CorrectionModel,
    /// The groups to fly, in report order. Default [`groups`] (all of them).
    pub groups: Vec<(Mode, Descent)>,
}

/// Mean or median of a group's landed flights.
#[derive(Copy, Clone, Debug, PartialEq, Serialize)]
pub struct GroupStats {
    /// Eq. 29 path length (m).
    pub distance_m: Option<f64>,
    /// Eq. 30 time (s).
    pub time_s: Option<f64>,
    /// Landing RMSE (m).
    pub rmse_m: Option<f64>,
    /// Horizontal touchdown error (m).
    pub touchdown_error_m: Option<f64>,
    /// Landing RMSE (1e-7 degrees, the unit of Tables 6–7).
    pub rmse_1e7_deg: Option<f64>,
}

/// One group of `summary.json`'s `landing.groups`.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct GroupSummary {
    /// `exp` or `linear`.
    pub descent: &'static str,
    /// `without`, `bias`, `mean&bias`, `median&bias` or `gps`.
    pub mode: &'static str,
    /// Per-flight `sim land` summaries.
    pub flights: Vec<FlightSummary>,
    /// Means over the landed flights.
    pub mean: GroupStats,
    /// Medians over the landed flights.
    pub median: GroupStats,
    /// Flights that landed.
    pub landed: usize,
}

/// `summary.json`'s `landing`.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct LandingSummary {
    /// The groups in [`groups`] order.
    pub groups: Vec<GroupSummary>,
    /// Flights per group.
    pub flights_per_group: usize,
    /// The correction used by the corrected groups (file units).
    pub correction: super::error_model::CorrectionToml,
}

/// Everything the experiment produced.
#[derive(Clone, Debug)]
pub struct LandingResult {
    /// The summary.
    pub summary: LandingSummary,
    /// The groups flown (order of `summary.groups` and `rows`).
    pub groups: Vec<(Mode, Descent)>,
    /// The rows of every flight, `[group][flight]`.
    pub rows: Vec<Vec<Vec<FlightRow>>>,
    /// The geodetic reference of the NED frame (for Fig. 15's lat/lon).
    pub home: LocalNed,
}

fn stats_of(flights: &[FlightSummary], f: impl Fn(&[f64]) -> f64) -> GroupStats {
    let landed: Vec<&FlightSummary> = flights.iter().filter(|s| s.landed).collect();
    let col = |g: &dyn Fn(&FlightSummary) -> Option<f64>| -> Option<f64> {
        let v: Vec<f64> = landed.iter().filter_map(|s| g(s)).collect();
        finite(f(&v))
    };
    GroupStats {
        distance_m: col(&|s| s.distance_m),
        time_s: col(&|s| s.time_s),
        rmse_m: col(&|s| s.landing_rmse_m),
        touchdown_error_m: col(&|s| s.touchdown_error_m),
        rmse_1e7_deg: col(&|s| s.landing_rmse_1e7_deg),
    }
}

/// Runs every group's flights in parallel.
pub fn run(cfg: &SimLandConfig, opts: &LandingOptions) -> Result<LandingResult> {
    let gs = opts.groups.clone();
    if gs.is_empty() {
        anyhow::bail!("no landing group to fly");
    }
    let jobs: Vec<(usize, usize)> = (0..gs.len()).flat_map(|g| (0..opts.flights).map(move |k| (g, k))).collect();
    let bar = stage_bar("landings", jobs.len() as u64);
    // flight k of every group flies over the same ground (its seed): one tile cache per ground,
    // shared by those flights on whichever threads they run (the flights are those of caches of
    // their own, bit for bit: a tile is a pure function of the texture)
    let tiles: Vec<TileCache> = (0..opts.flights).map(|_| TileCache::new(LANDING_TILE_CAPACITY)).collect();
    let results = par_runs_longest_first(
        &jobs,
        &bar,
        |&(g, k)| {
            // longest first: the exponential descents take ≈ 10 % more frames than the linear
            // ones (the 73.2 s paper run: 1320–1480 against 1230–1255), the GPS baseline renders
            // no image; then the flights of one ground together, so that its tiles are warm
            let (mode, descent) = gs[g];
            let class = match (mode, descent) {
                (Mode::Gps, _) => 0,
                (_, Descent::Linear) => 1,
                (_, Descent::Exp) => 2,
            };
            (class, std::cmp::Reverse(k))
        },
        |_, &(g, k)| {
            let (mode, descent) = gs[g];
            let mut c = cfg.clone();
            c.landing.strategy.filter = mode.filter();
            c.landing.strategy.descent = descent;
            let fo = FlightOptions {
                seed: run_seed(opts.seed, LANDING_STREAM, k as u64),
                correction: mode.corrected().then_some(opts.correction),
                gps_baseline: mode == Mode::Gps,
                annotate_frames: 0,
            };
            fly_with_tiles(&c, &fo, tiles.get(k), &mut |_, _, _| {})
                .with_context(|| format!("flight {k} of group {} {}", mode.name(), descent.name()))
        },
    )?;
    let mut groups_out = Vec::new();
    let mut rows = Vec::new();
    let mut it = results.into_iter();
    for &(mode, descent) in &gs {
        let flights: Vec<_> = it.by_ref().take(opts.flights).collect();
        let summaries: Vec<FlightSummary> = flights.iter().map(|f| f.summary.clone()).collect();
        groups_out.push(GroupSummary {
            descent: descent.name(),
            mode: mode.name(),
            mean: stats_of(&summaries, mean),
            median: stats_of(&summaries, median),
            landed: summaries.iter().filter(|s| s.landed).count(),
            flights: summaries,
        });
        rows.push(flights.into_iter().map(|f| f.rows).collect());
    }
    let home =
        LocalNed::new(SimVehicle::new(cfg.vehicle.clone(), opts.seed).context("vehicle")?.local_ned().reference())?;
    let c = &opts.correction;
    Ok(LandingResult {
        summary: LandingSummary {
            groups: groups_out,
            flights_per_group: opts.flights,
            correction: super::error_model::CorrectionToml {
                alpha_r: c.alpha_r,
                beta_r_m: c.beta_r,
                beta_theta_deg: c.beta_theta_rad.to_degrees(),
                beta_d_m: c.beta_d_m,
            },
        },
        groups: gs,
        rows,
        home,
    })
}

/// The per-flight log path under the output directory: `flights/<mode>_<descent>/flight_<k>.csv`.
pub fn flight_log_path(mode: Mode, descent: Descent, k: usize) -> String {
    format!("flights/{}_{}/flight_{k}.csv", mode.file_name(), descent.name())
}

/// Figures like Fig. 14 (one per group: top view of every flight and height against time, both
/// descents of a mode side by side in one file) and Fig. 15 (lat, lon, altitude of one flight
/// with its setpoints).
pub fn figures(result: &LandingResult) -> Vec<(String, Figure)> {
    let gs = &result.groups;
    let mut figs = Vec::new();
    for (gi, &(mode, descent)) in gs.iter().enumerate() {
        let mut top = Panel::new(
            format!("{} / {}: trajectories, top view (Fig. 14)", mode.name(), descent.name()),
            "East (m)",
            "North (m)",
        )
        .equal_aspect();
        let mut alt = Panel::new("height above the helipad", "t from the landing start (s)", "height (m)");
        for (k, rows) in result.rows[gi].iter().enumerate() {
            let t0 = rows.first().map(|r| r.t_s).unwrap_or(0.0);
            top = top
                .with(Series::line(format!("flight {k}"), rows.iter().map(|r| (r.p_ned_m.y, r.p_ned_m.x)).collect()));
            alt = alt
                .with(Series::line(format!("flight {k}"), rows.iter().map(|r| (r.t_s - t0, -r.p_ned_m.z)).collect()));
        }
        top = top.with(Series::markers("helipad", vec![(0.0, 0.0)]).color([0, 0, 0]));
        figs.push((format!("landing_{}_{}.svg", mode.file_name(), descent.name()), Figure::new(vec![top, alt])));
    }
    // Fig. 15: the first flight of median&bias / exp
    let fig15 = gs.iter().position(|g| *g == (Mode::MedianBias, Descent::Exp)).and_then(|gi| result.rows[gi].first());
    if let Some(rows) = fig15 {
        let geo = |p: &nalgebra::Vector3<f64>| result.home.geodetic_from_ned(p).ok();
        let t0 = rows.first().map(|r| r.t_s).unwrap_or(0.0);
        let mut lat = Vec::new();
        let mut lon = Vec::new();
        let mut h = Vec::new();
        let mut sp_lat = Vec::new();
        let mut sp_lon = Vec::new();
        let mut sp_h = Vec::new();
        for r in rows {
            let t = r.t_s - t0;
            if let Some(g) = geo(&r.p_ned_m) {
                lat.push((t, g.lat_deg()));
                lon.push((t, g.lon_deg()));
            }
            h.push((t, -r.p_ned_m.z));
            if let Some(g) = geo(&r.setpoint_ned_m).filter(|_| r.command == "goto") {
                sp_lat.push((t, g.lat_deg()));
                sp_lon.push((t, g.lon_deg()));
                sp_h.push((t, -r.setpoint_ned_m.z));
            }
        }
        let pad = result.home.reference();
        let (t_end, pad_lat, pad_lon) = (h.last().map(|p| p.0).unwrap_or(1.0), pad.lat_deg(), pad.lon_deg());
        figs.push((
            "landing_timeseries.svg".to_string(),
            Figure::new(vec![
                Panel::new("latitude (median&bias, exp, flight 0; Fig. 15)", "t (s)", "latitude (deg)")
                    .with(Series::line("vehicle (true)", lat))
                    .with(Series::points("setpoints", sp_lat).size(3))
                    .with(Series::line("helipad", vec![(0.0, pad_lat), (t_end, pad_lat)])),
                Panel::new("longitude", "t (s)", "longitude (deg)")
                    .with(Series::line("vehicle (true)", lon))
                    .with(Series::points("setpoints", sp_lon).size(3))
                    .with(Series::line("helipad", vec![(0.0, pad_lon), (t_end, pad_lon)])),
                Panel::new("height above the helipad", "t (s)", "height (m)")
                    .with(Series::line("vehicle (true)", h))
                    .with(Series::points("setpoints", sp_h).size(3)),
            ]),
        ));
    }
    figs
}
