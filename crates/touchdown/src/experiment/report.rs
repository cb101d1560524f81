//! A small Markdown writer for the experiment reports.

use std::fmt::Write as _;

/// A Markdown table under construction.
#[derive(Debug, Clone, Default)]
pub struct Table {
    header: Vec<String>,
    rows: Vec<Vec<String>>,
}

impl Table {
    /// A table with the given column headings.
    pub fn new<I: IntoIterator<Item = S>, S: Into<String>>(header: I) -> Self {
        Self { header: header.into_iter().map(Into::into).collect(), rows: Vec::new() }
    }
    /// Appends a row (missing cells are left empty, extra cells are an error of the caller and
    /// are kept so that they show).
    pub fn row<I: IntoIterator<Item = S>, S: Into<String>>(&mut self, cells: I) -> &mut Self {
        self.rows.push(cells.into_iter().map(Into::into).collect());
        self
    }
    /// Renders GitHub-flavoured Markdown.
    pub fn render(&self) -> String {
        let mut s = String::new();
        let cols = self.rows.iter().map(Vec::len).chain([self.header.len()]).max().unwrap_or(0);
        let line = |cells: &[String], s: &mut String| {
            s.push('|');
            for i in 0..cols {
                let _ = write!(s, " {} |", cells.get(i).map(String::as_str).unwrap_or(""));
            }
            s.push('\n');
        };
        line(&self.header, &mut s);
        s.push('|');
        for _ in 0..cols {
            s.push_str("---|");
        }
        s.push('\n');
        for r in &self.rows {
            line(r, &mut s);
        }
        s
    }
}

/// Formats a float with `digits` significant digits, switching to scientific notation for very
/// small or large magnitudes; NaN prints as "–".
pub fn num(x: f64, digits: usize) -> String {
    if !x.is_finite() {
        return "–".into();
    }
    let a = x.abs();
    if a != 0.0 && !(1e-3..1e6).contains(&a) {
        format!("{:.*e}", digits.saturating_sub(1), x)
    } else {
        let int_digits = if a >= 1.0 { a.log10().floor() as usize + 1 } else { 1 };
        format!("{:.*}", digits.saturating_sub(int_digits).max(if a < 1.0 { digits } else { 0 }), x)
    }
}

use super::Summary;
use super::calibration::CalibrationSummary;
use super::error_model::{ErrorAnalysis, ErrorModelSummary, Gauss, Ned, Stat3};
use super::landing::{GroupStats, GroupSummary, LandingSummary};
use super::paper;

const PAPER_NOTE: &str = "Columns marked *paper* are the published AirSim + PX4 SITL figures of Llerena Caña et al. (Sensors 2022, 22, 3625), not ours; ours come from the built-in simulator.";

fn opt(x: Option<f64>, digits: usize) -> String {
    x.map(|v| num(v, digits)).unwrap_or_else(|| "–".into())
}

/// The report's title and the paper note.
pub fn header(paper_run: bool, seed: u64) -> String {
    let title = if paper_run { "touchdown: the paper's experiments (Sec. 4)" } else { "touchdown experiment" };
    format!("# {title}\n\nSeed {seed}. {PAPER_NOTE}\n\n")
}

/// Sec. 4.1 / Table 2.
pub fn calibration_md(c: &CalibrationSummary) -> String {
    let mut t = Table::new(["", "fx (px)", "fy (px)", "cx (px)", "cy (px)", "k1", "k2", "p1", "p2", "k3"]);
    let row = |name: &str, fx: f64, fy: f64, cx: f64, cy: f64, d: &[f64; 5]| {
        let mut r = vec![name.to_string(), num(fx, 5), num(fy, 5), num(cx, 5), num(cy, 5)];
        r.extend(d.iter().map(|v| num(*v, 3)));
        r
    };
    t.row(row("ours, calibrated", c.fx, c.fy, c.cx, c.cy, &c.dist));
    let tc = &c.true_camera;
    t.row(row("ours, true (simulator)", tc.fx, tc.fy, tc.cx, tc.cy, &tc.dist));
    t.row(row(
        "*paper* Table 2",
        paper::table2::FX,
        paper::table2::FY,
        paper::table2::CX,
        paper::table2::CY,
        &paper::table2::DIST,
    ));
    format!(
        "## Camera calibration (Sec. 4.1, Table 2)\n\nA climbing spiral flight around the chessboard prism with a look-at gimbal; {} of {} images show the whole board and were used. Calibration RMS reprojection error {} px; detected corners vs their ideal projection: RMS {} px; calibrated vs true camera on the seen board corners: at most {} px.\n\n{}\n",
        c.views_used,
        c.images,
        num(c.rms_px, 3),
        num(c.corner_rms_px, 3),
        num(c.max_model_error_px, 3),
        t.render()
    )
}

fn stat_cells(s: &Stat3, pick: usize) -> String {
    opt([s.mean, s.median, s.var][pick], 4)
}

fn table3(a: &ErrorAnalysis) -> String {
    let mut t = Table::new(["", "β_θ (deg)", "*paper*", "radial (m)", "*paper*", "β_D (m)", "*paper*"]);
    for (i, (name, p)) in paper::TABLE3.iter().enumerate() {
        t.row([
            name.to_string(),
            stat_cells(&a.beta_theta_deg, i),
            num(p.beta_theta_deg, 4),
            stat_cells(&a.radial_m, i),
            num(p.radial_m, 4),
            stat_cells(&a.beta_d_m, i),
            num(p.beta_d_m, 4),
        ]);
    }
    t.render()
}

fn axis_cells(g: &Ned<Gauss>, k: usize) -> (Option<f64>, Option<f64>) {
    let x = [g.n, g.e, g.d][k];
    (x.mu, x.sigma)
}

fn table4(a: &ErrorAnalysis) -> String {
    let mut t = Table::new(["axis", "variant", "μ (m)", "σ (m)", "*paper* μ (m)", "*paper* σ (m)"]);
    for (k, axis) in ["N", "E", "D"].iter().enumerate() {
        for (v, (name, g)) in
            [("raw", &a.gaussian.raw), ("mean", &a.gaussian.mean), ("median", &a.gaussian.median)].iter().enumerate()
        {
            let (mu, sigma) = axis_cells(g, k);
            let (pmu, psig) = paper::TABLE4[k][v];
            t.row([axis.to_string(), name.to_string(), opt(mu, 3), opt(sigma, 3), num(pmu, 3), num(psig, 3)]);
        }
    }
    t.render()
}

fn table5(a: &ErrorAnalysis) -> String {
    let mut t =
        Table::new(["axis", "raw (m)", "mean (m)", "median (m)", "*paper* raw", "*paper* mean", "*paper* median"]);
    for (k, axis) in ["N", "E", "D"].iter().enumerate() {
        let r = &a.rmse_m;
        let pick = |n: &Ned<Option<f64>>| [n.n, n.e, n.d][k];
        t.row([
            axis.to_string(),
            opt(pick(&r.raw), 3),
            opt(pick(&r.mean), 3),
            opt(pick(&r.median), 3),
            num(paper::TABLE5[k][0], 3),
            num(paper::TABLE5[k][1], 3),
            num(paper::TABLE5[k][2], 3),
        ]);
    }
    t.render()
}

/// Sec. 4.2 / Tables 3–5.
pub fn error_model_md(e: &ErrorModelSummary) -> String {
    let a = &e.fitted;
    let n: usize = e.samples_per_position.iter().sum();
    let mut s = format!(
        "## Error model (Sec. 4.2, Tables 3–5)\n\n17 static hovers at 10 m, {n} vision samples in all ({} to {} per position). Ground truth of the fit: **{}** (the paper's is the commanded position; the other analysis is below).\n\n",
        e.samples_per_position.iter().min().unwrap_or(&0),
        e.samples_per_position.iter().max().unwrap_or(&0),
        e.ground_truth
    );
    s.push_str(&format!(
        "Radial fit (Eq. 23, Fig. 12): α_r = {}, β_r = {} m, r² = {} (*paper*: α_r = {}, β_r = {} m, r² ≈ {}). r² of the angular error against distance: {}.\n\n",
        num(a.alpha_r, 4),
        num(a.beta_r, 4),
        num(a.r2, 3),
        num(paper::radial_fit::ALPHA_R, 4),
        num(paper::radial_fit::BETA_R_M, 4),
        num(paper::radial_fit::R2, 2),
        num(a.r2_angular_vs_distance, 3)
    ));
    s.push_str("### Table 3: stationary error (θ₀ − θ, r₀ − r, D₀ − D)\n\n");
    s.push_str(&table3(a));
    s.push_str("\n### Table 4: Gaussian fit of the per-axis error (estimate − truth)\n\n");
    s.push_str(&table4(a));
    s.push_str("\n### Table 5: RMSE of the per-axis error over all samples\n\n");
    s.push_str(&table5(a));
    s.push_str("\nThe paper's Table 5 values are smaller than its own Table 4 σ, so they cannot be the RMSE of the same per-sample errors; we report the RMSE over all samples, which is ≥ σ.\n\n");
    s.push_str(&format!(
        "Against the other ground truth (**{}**): α_r = {}, β_r = {} m, r² = {}; β_θ median {}°, β_D median {} m; σ N/E/D raw {} / {} / {} m, median-corrected {} / {} / {} m.\n\n",
        e.other_ground_truth,
        num(e.other.alpha_r, 4),
        num(e.other.beta_r, 4),
        num(e.other.r2, 3),
        opt(e.other.beta_theta_deg.median, 4),
        opt(e.other.beta_d_m.median, 4),
        opt(e.other.gaussian.raw.n.sigma, 3),
        opt(e.other.gaussian.raw.e.sigma, 3),
        opt(e.other.gaussian.raw.d.sigma, 3),
        opt(e.other.gaussian.median.n.sigma, 3),
        opt(e.other.gaussian.median.e.sigma, 3),
        opt(e.other.gaussian.median.d.sigma, 3),
    ));
    let c = &e.correction;
    s.push_str(&format!(
        "Fitted correction (`correction.toml`, median statistic): α_r = {}, β_r = {} m, β_θ = {}°, β_D = {} m.\n\nFigures: `error_positions.svg` (Fig. 8), `error_scatter.svg` and `error_boxplots.svg` (Figs. 9–10), `error_polar.svg` (Fig. 11), `error_radial_fit.svg` (Fig. 12), `error_kde.svg` (Fig. 13).\n\n",
        num(c.alpha_r, 4),
        num(c.beta_r_m, 4),
        num(c.beta_theta_deg, 4),
        num(c.beta_d_m, 4)
    ));
    s
}

fn paper_landing(mode: &str, exp: bool, median: bool) -> Option<paper::LandingFigures> {
    let i = paper::GROUPS.iter().position(|g| *g == mode)?;
    let (e, l) = if median { paper::TABLE7[i] } else { paper::TABLE6[i] };
    Some(if exp { e } else { l })
}

fn landing_table(l: &LandingSummary, median: bool) -> String {
    let mut t = Table::new([
        "group",
        "descent",
        "landed",
        "distance (m)",
        "*paper*",
        "time (s)",
        "*paper*",
        "RMSE (m)",
        "RMSE (1e-7 deg)",
        "*paper*",
        "touchdown error (m)",
    ]);
    for g in &l.groups {
        let s: &GroupStats = if median { &g.median } else { &g.mean };
        let p = paper_landing(g.mode, g.descent == "exp", median);
        let pc = |f: fn(&paper::LandingFigures) -> f64| p.map(|p| num(f(&p), 4)).unwrap_or_else(|| "–".into());
        t.row([
            g.mode.to_string(),
            if g.mode == "gps" { "mission LAND".to_string() } else { g.descent.to_string() },
            format!("{}/{}", g.landed, g.flights.len()),
            opt(s.distance_m, 4),
            pc(|p| p.distance_m),
            opt(s.time_s, 4),
            pc(|p| p.time_s),
            opt(s.rmse_m, 3),
            opt(s.rmse_1e7_deg, 3),
            pc(|p| p.rmse_1e7_deg),
            opt(s.touchdown_error_m, 3),
        ]);
    }
    t.render()
}

/// Sec. 4.3 / Tables 6–7.
pub fn landing_md(l: &LandingSummary, correction_origin: &str) -> String {
    let c = &l.correction;
    let mut s = format!(
        "## Landing (Sec. 4.3, Tables 6–7)\n\n{} flights per group from the configured start (default (10, 10, −20) NED); flight k of every group has the same seed (paired comparison). Correction of the corrected groups: {correction_origin} (α_r = {}, β_r = {} m, β_θ = {}°, β_D = {} m). Statistics over the flights that landed; RMSE = last 10 horizontal positions against the pad centre.\n\n",
        l.flights_per_group,
        num(c.alpha_r, 4),
        num(c.beta_r_m, 4),
        num(c.beta_theta_deg, 4),
        num(c.beta_d_m, 4)
    );
    s.push_str("### Table 6: means\n\n");
    s.push_str(&landing_table(l, false));
    s.push_str("\n### Table 7: medians\n\n");
    s.push_str(&landing_table(l, true));
    let outcomes: Vec<String> = l
        .groups
        .iter()
        .flat_map(|g| {
            g.flights
                .iter()
                .filter(|f| !f.landed)
                .map(move |f| format!("{} {} seed {}: {}", g.mode, g.descent, f.seed, f.outcome))
        })
        .collect();
    if !outcomes.is_empty() {
        s.push_str(&format!("\nFlights that did not land: {}.\n", outcomes.join("; ")));
    }
    s.push_str("\nFigures: `landing_<group>_<descent>.svg` (Fig. 14: top view and height of every flight), `landing_timeseries.svg` (Fig. 15). Logs: `flights/<group>_<descent>/flight_<k>.csv`.\n\n");
    s
}

/// Whether one of the paper's claims holds in our simulator.
#[derive(Clone, Debug, PartialEq)]
pub struct Claim {
    /// The claim.
    pub claim: &'static str,
    /// `Some(true)` holds, `Some(false)` fails, `None` not decidable (missing data).
    pub holds: Option<bool>,
    /// The numbers behind the verdict.
    pub evidence: String,
    /// Why it holds or fails here, from the numbers (the cause in our simulator).
    pub why: String,
}

fn group<'a>(l: &'a LandingSummary, mode: &str, descent: &str) -> Option<&'a GroupSummary> {
    l.groups.iter().find(|g| g.mode == mode && g.descent == descent)
}

/// Smallest σ_raw/σ_corrected ratio (over N, E, D) for "about an order of magnitude": the paper's
/// own ratios are 4.0 (E) to 10 (D), so "about an order" is read as at least 4 on every axis.
pub const SIGMA_RATIO_FOR_CLAIM: f64 = 4.0;

/// The paper's three claims, decided from the numbers.
pub fn claims(s: &Summary) -> Vec<Claim> {
    let mut out = Vec::new();
    // 1. correction shrinks σ by about an order of magnitude
    let c1 = s.error_model.as_ref().map(|e| {
        let g = &e.fitted.gaussian;
        let ratios: Vec<Option<f64>> = (0..3)
            .map(|k| {
                let raw = [g.raw.n, g.raw.e, g.raw.d][k].sigma?;
                let cor = [g.median.n, g.median.e, g.median.d][k].sigma?;
                (cor > 0.0).then(|| raw / cor)
            })
            .collect();
        let holds = ratios.iter().all(|r| r.is_some_and(|r| r >= SIGMA_RATIO_FOR_CLAIM));
        let text = ratios.iter().zip(["N", "E", "D"]).map(|(r, a)| format!("{a} ×{}", opt(*r, 3))).collect::<Vec<_>>().join(", ");
        let f = &e.fitted;
        let systematic = format!(
            "systematic error found: α_r = {}, β_r = {} m, r² = {} (paper 0.94), β_θ = {}° (median), β_D = {} m (median)",
            num(f.alpha_r, 3),
            num(f.beta_r, 3),
            num(f.r2, 3),
            opt(f.beta_theta_deg.median, 3),
            opt(f.beta_d_m.median, 3)
        );
        // r² < 0.5: the radial line explains less than half of the radial error's variance
        let why = if f.r2 < 0.5 {
            format!(
                "{systematic}. The pooled σ is the random error of the estimate (navigation noise and the GPS \
                 random walk, pose noise), which a bias correction cannot remove; the correction can only shrink the \
                 position-dependent bias, and there is almost none to shrink in these conditions"
            )
        } else {
            format!("{systematic}: a position-dependent bias is present for the correction to remove")
        };
        (holds, format!("σ_raw / σ_median-corrected: {text} (paper: N ×4.6, E ×4.0, D ×10); threshold ×{SIGMA_RATIO_FOR_CLAIM} on every axis"), why)
    });
    out.push(Claim {
        claim: "the correction shrinks σ by about an order of magnitude",
        holds: c1.as_ref().map(|c| c.0),
        why: c1.as_ref().map(|c| c.2.clone()).unwrap_or_default(),
        evidence: c1.map(|c| c.1).unwrap_or_else(|| "no error-model data".into()),
    });
    // 2. exponential beats linear on distance and time
    let c2 = s.landing.as_ref().map(|l| {
        let mut wins = 0;
        let mut total = 0;
        let mut parts = Vec::new();
        for m in ["without", "bias", "mean&bias", "median&bias"] {
            if let (Some(e), Some(li)) = (group(l, m, "exp"), group(l, m, "linear")) {
                for (what, a, b) in
                    [("distance", e.mean.distance_m, li.mean.distance_m), ("time", e.mean.time_s, li.mean.time_s)]
                {
                    if let (Some(a), Some(b)) = (a, b) {
                        total += 1;
                        if a < b {
                            wins += 1;
                        }
                        parts.push(format!("{m} {what} {} vs {}", num(a, 4), num(b, 4)));
                    }
                }
            }
        }
        // paired per-flight differences (flight k has the same seed in every group)
        let mut dt = Vec::new();
        for m in ["without", "bias", "mean&bias", "median&bias"] {
            if let (Some(e), Some(li)) = (group(l, m, "exp"), group(l, m, "linear")) {
                for (a, b) in e.flights.iter().zip(&li.flights) {
                    if let (Some(a), Some(b)) = (a.time_s, b.time_s) {
                        dt.push(a - b);
                    }
                }
            }
        }
        let why = if dt.is_empty() {
            "no paired flights".to_string()
        } else {
            let lo = dt.iter().copied().fold(f64::INFINITY, f64::min);
            let hi = dt.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            format!(
                "paired flights (same seed), time exp − linear over {} pairs: {} … {} s. Eq. 20 descends by a \
                 fraction of the height each second (fast high up), Eq. 17 at a constant 0.7 m/s; the autopilot's \
                 speed limits (MPC_Z_V_AUTO_DN) and the hand-over height h0 bound both",
                dt.len(),
                num(lo, 3),
                num(hi, 3)
            )
        };
        (
            total > 0 && wins == total,
            format!("exp < linear in {wins} of {total} comparisons of means ({})", parts.join("; ")),
            why,
        )
    });
    out.push(Claim {
        claim: "exponential descent beats linear on distance and time",
        holds: c2.as_ref().map(|c| c.0),
        why: c2.as_ref().map(|c| c.2.clone()).unwrap_or_default(),
        evidence: c2.map(|c| c.1).unwrap_or_else(|| "no landing data".into()),
    });
    // 3. bias + filter is best (lowest mean landing RMSE among the vision groups)
    let c3 = s.landing.as_ref().and_then(|l| {
        let best = l
            .groups
            .iter()
            .filter(|g| g.mode != "gps")
            .filter_map(|g| g.mean.rmse_m.map(|r| (g, r)))
            .min_by(|a, b| a.1.total_cmp(&b.1))?;
        let filtered = matches!(best.0.mode, "mean&bias" | "median&bias");
        let all = l
            .groups
            .iter()
            .map(|g| format!("{} {} {}", g.mode, g.descent, opt(g.mean.rmse_m, 3)))
            .collect::<Vec<_>>()
            .join("; ");
        // the spread of landing RMSE between flights of a group, against the spread of group means
        let means: Vec<f64> = l.groups.iter().filter(|g| g.mode != "gps").filter_map(|g| g.mean.rmse_m).collect();
        let range = means.iter().copied().fold(f64::NEG_INFINITY, f64::max) - best.1;
        let within: Vec<f64> = l
            .groups
            .iter()
            .filter(|g| g.mode != "gps")
            .flat_map(|g| {
                let v: Vec<f64> = g.flights.iter().filter_map(|f| f.landing_rmse_m).collect();
                let m = super::stats::mean(&v);
                v.into_iter().map(move |x| x - m)
            })
            .collect();
        let sd = super::stats::rms(&within);
        let n = l.flights_per_group;
        let why = format!(
            "group means span {} m; the flight-to-flight spread within groups is {} m (RMS), so with {n} flight(s) \
             per group a difference between groups below ≈ {} m (2σ/√n) is not resolved",
            num(range, 3),
            num(sd, 3),
            num(2.0 * sd / (n.max(1) as f64).sqrt(), 3)
        );
        Some((
            filtered,
            format!(
                "lowest mean landing RMSE: {} {} ({} m); all (m): {all}",
                best.0.mode,
                best.0.descent,
                num(best.1, 3)
            ),
            why,
        ))
    });
    out.push(Claim {
        claim: "bias correction + filter lands most accurately",
        holds: c3.as_ref().map(|c| c.0),
        why: c3.as_ref().map(|c| c.2.clone()).unwrap_or_default(),
        evidence: c3.map(|c| c.1).unwrap_or_else(|| "no landed flights".into()),
    });
    out
}

/// The claims section.
pub fn claims_md(s: &Summary) -> String {
    let mut t = Table::new(["the paper's claim", "in our simulator", "numbers", "why"]);
    for c in claims(s) {
        let v = match c.holds {
            Some(true) => "holds",
            Some(false) => "does not hold",
            None => "undecided",
        };
        t.row([c.claim.to_string(), v.to_string(), c.evidence, c.why]);
    }
    format!(
        "## The paper's claims, checked\n\nDecided from the numbers above by `experiment::report::claims` (not written by hand).\n\n{}\n",
        t.render()
    )
}

/// Wall-clock time per stage (informative; not part of summary.json).
pub fn timing_md(stages: &[(&str, f64)], total_s: f64) -> String {
    let parts: Vec<String> = stages.iter().map(|(n, t)| format!("{n} {t:.1} s")).collect();
    format!("---\nWall clock: {total_s:.1} s ({}).\n", parts.join(", "))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn table_renders() {
        let mut t = Table::new(["a", "b"]);
        t.row(["1", "2"]).row(["3"]);
        assert_eq!(t.render(), "| a | b |\n|---|---|\n| 1 | 2 |\n| 3 |  |\n");
    }

    #[test]
    fn numbers() {
        assert_eq!(num(293.3512, 5), "293.35");
        assert_eq!(num(0.153636, 3), "0.154");
        assert_eq!(num(2.4923e-5, 3), "2.49e-5");
        assert_eq!(num(f64::NAN, 3), "–");
    }
}
