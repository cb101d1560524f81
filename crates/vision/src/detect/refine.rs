//! Sub-pixel corner refinement by edge-line fitting.
//!
//! Each side of the marker's black border separates dark (inside) from light (outside). Along
//! each side we take profiles across the edge, locate the edge in each profile at sub-pixel
//! precision, fit a straight line to those edge points (total least squares, one pass of
//! outlier rejection), and intersect adjacent lines. Perspective maps lines to lines, so with
//! no lens distortion the sides are exactly straight and the fit uses every edge pixel, not the
//! few around each corner that OpenCV's `cornerSubPix` looks at.
//!
//! The edge in a profile is where the intensity crosses the midpoint of the levels found at
//! ±`a` from the steepest point. For a step edge seen through any symmetric blur, and for the
//! box-integrated (anti-aliased) step of a sharp render, that crossing is the edge itself.

use touchdown_core::image::GrayImage;

use super::sample::{bilinear, bilinear_inside, segment_inside};

/// Tunables of the refinement (all in pixels unless stated).
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct RefineParams {
    /// Half-length of the first search across each edge (px); the initial corners of a
    /// thresholded contour are within ≈1 px of the edge, blur can move them further.
    pub search_px: f64,
    /// Minimum intensity step between the two sides of an edge (grey levels).
    pub min_contrast: f64,
    /// Refinement passes (each re-centres the profiles on the previous lines).
    pub passes: usize,
    /// Largest corner move accepted (px), further limited to 1 px + half a cell; beyond it the
    /// refinement is refused and the contour corners are kept.
    pub max_move_px: f64,
}

impl Default for RefineParams {
    fn default() -> Self {
        Self { search_px: 2.5, min_contrast: 10.0, passes: 2, max_move_px: 4.0 }
    }
}

/// Edge profiles per pixel of side in the last pass (the one whose lines give the corners).
const SAMPLES_PER_PX: f64 = 2.0;
/// Most profiles per side in the last pass.
const MAX_SAMPLES: usize = 48;
/// Profiles per pixel of side in the earlier passes: they only re-centre the last pass's
/// profiles, which search ±max(a/2, 1) px around these lines, so a line within a fraction of a
/// pixel is enough. Measured on bench/aruco (session 3): with at most 16 profiles per side in
/// the first pass the recall and false positives are unchanged or better (868 vs 866 markers, 0
/// false positives) and the corner errors the same within the run-to-run spread; 0.5 per px, at
/// most 12, lost 3 small markers (their decode retry needs good refined corners).
const COARSE_SAMPLES_PER_PX: f64 = 2.0;
/// Most profiles per side in the earlier passes.
const COARSE_MAX_SAMPLES: usize = 16;

/// A line `n · p = d` with unit normal `n`.
#[derive(Copy, Clone, Debug)]
struct Line {
    n: [f64; 2],
    d: f64,
}

fn intersect(a: &Line, b: &Line) -> Option<[f64; 2]> {
    let det = a.n[0] * b.n[1] - a.n[1] * b.n[0];
    if det.abs() < 1e-9 {
        return None;
    }
    Some([(a.d * b.n[1] - b.d * a.n[1]) / det, (a.n[0] * b.d - b.n[0] * a.d) / det])
}

/// Total-least-squares line through `pts`.
fn fit_line(pts: &[[f64; 2]]) -> Option<Line> {
    if pts.len() < 2 {
        return None;
    }
    let k = pts.len() as f64;
    let (mx, my) = (pts.iter().map(|p| p[0]).sum::<f64>() / k, pts.iter().map(|p| p[1]).sum::<f64>() / k);
    let (mut sxx, mut sxy, mut syy) = (0.0, 0.0, 0.0);
    for p in pts {
        let (dx, dy) = (p[0] - mx, p[1] - my);
        sxx += dx * dx;
        sxy += dx * dy;
        syy += dy * dy;
    }
    // direction = principal eigenvector of the scatter matrix; normal ⟂ to it
    let theta = 0.5 * (2.0 * sxy).atan2(sxx - syy);
    let (s, c) = theta.sin_cos();
    let n = [-s, c];
    let line = Line { n, d: n[0] * mx + n[1] * my };
    if line.d.is_finite() { Some(line) } else { None }
}

/// An edge located on one profile: its offset along the profile (px) and the two plateau levels
/// the mid-level crossing used (grey levels).
#[derive(Copy, Clone, Debug, PartialEq)]
struct Edge {
    s: f64,
    dark: f64,
    light: f64,
}

/// Step (px) of the steepest-ascent search along a profile.
const STEP: f64 = 0.25;
/// Step (px) of the walk to the mid-level crossing.
const FINE: f64 = 0.125;

/// Sub-pixel position of the edge along `q + s·n` (n points from dark to light), searched in
/// [−range, range]; `a` is the distance at which the two plateau levels are read.
fn edge_offset(img: &GrayImage, q: [f64; 2], n: [f64; 2], range: f64, a: f64, min_contrast: f64) -> Option<Edge> {
    let k = (range / STEP).ceil() as i32;
    // farthest sample: the search reads ±(k + 1)·STEP, the plateaus and the crossing walk at most
    // a + FINE beyond the steepest point (itself within ±k·STEP)
    let reach = (k as f64 + 1.0) * STEP + a + FINE;
    let ends = ([q[0] - reach * n[0], q[1] - reach * n[1]], [q[0] + reach * n[0], q[1] + reach * n[1]]);
    if reach.is_finite() && segment_inside(img, ends.0, ends.1) {
        // the whole profile is inside the image: the same values without a range check per sample
        edge_along(|s| Some(bilinear_inside(img, q[0] + s * n[0], q[1] + s * n[1])), k, a, min_contrast)
    } else {
        edge_along(|s| bilinear(img, q[0] + s * n[0], q[1] + s * n[1]), k, a, min_contrast)
    }
}

/// [`edge_offset`] on a profile given as a function of the offset (`None` off the image).
#[inline(always)]
fn edge_along(at: impl Fn(f64) -> Option<f64>, k: i32, a: f64, min_contrast: f64) -> Option<Edge> {
    // steepest ascent (dark → light) along the profile
    let mut best = (f64::MIN, 0.0);
    let mut prev = at(-(k as f64 + 1.0) * STEP)?;
    let mut cur = at(-(k as f64) * STEP)?;
    for i in -k..=k {
        let s = i as f64 * STEP;
        let next = at(s + STEP)?;
        let g = next - prev;
        if g > best.0 {
            best = (g, s);
        }
        prev = cur;
        cur = next;
    }
    let s_peak = best.1;
    let dark = at(s_peak - a)?;
    let light = at(s_peak + a)?;
    if light - dark < min_contrast {
        return None;
    }
    let mid = 0.5 * (dark + light);
    // the crossing of `mid` nearest to the steepest point, walking out both ways
    let steps = (a / FINE).ceil() as i32;
    let v0 = at(s_peak)?;
    let dir = if v0 < mid { 1.0 } else { -1.0 };
    let mut s0 = s_peak;
    let mut f0 = v0;
    for _ in 0..steps {
        let s1 = s0 + dir * FINE;
        let f1 = at(s1)?;
        if (f0 - mid) * (f1 - mid) <= 0.0 {
            let t = if (f1 - f0).abs() > 1e-12 { (mid - f0) / (f1 - f0) } else { 0.5 };
            return Some(Edge { s: s0 + dir * FINE * t, dark, light });
        }
        s0 = s1;
        f0 = f1;
    }
    None
}

/// Refines the corners of a marker (clockwise TL, TR, BR, BL, dark border inside, light
/// outside). `cell_px` is the approximate side of one cell in pixels; `pts` is scratch.
/// Returns `None` when an edge cannot be measured, in which case the caller keeps its corners.
pub fn refine_corners(
    img: &GrayImage,
    corners: &[[f64; 2]; 4],
    cell_px: f64,
    p: &RefineParams,
    pts: &mut Vec<[f64; 2]>,
) -> Option<[[f64; 2]; 4]> {
    let mut cur = *corners;
    // plateau distance: far enough to clear a box-filtered edge pixel (1.5 px), short of the
    // next cell (whose colour is unknown); blurred edges of small markers get what is possible
    let a = (0.5 * cell_px).clamp(1.0, 2.5);
    let mut range = p.search_px.max(a);
    let passes = p.passes.max(1);
    for pass in 0..passes {
        let (per_px, max_count) = if pass + 1 == passes {
            (SAMPLES_PER_PX, MAX_SAMPLES)
        } else {
            (COARSE_SAMPLES_PER_PX, COARSE_MAX_SAMPLES)
        };
        let mut lines = [Line { n: [0.0, 0.0], d: 0.0 }; 4];
        for (side, line) in lines.iter_mut().enumerate() {
            let (p0, p1) = (cur[side], cur[(side + 1) % 4]);
            let (dx, dy) = (p1[0] - p0[0], p1[1] - p0[1]);
            let len = (dx * dx + dy * dy).sqrt();
            if len.is_nan() || len <= 3.0 {
                return None;
            }
            let d = [dx / len, dy / len];
            let n = [d[1], -d[0]]; // outward for clockwise-on-screen corners
            // stay clear of the corners, where the adjacent side's edge bends the profile
            let margin = (a + 1.0).max(0.5 * cell_px).min(0.25 * len);
            let usable = len - 2.0 * margin;
            let count = ((usable * per_px).round() as usize).clamp(4, max_count);
            pts.clear();
            for k in 0..count {
                let t = margin + usable * (k as f64 + 0.5) / count as f64;
                let q = [p0[0] + d[0] * t, p0[1] + d[1] * t];
                if let Some(e) = edge_offset(img, q, n, range, a, p.min_contrast) {
                    pts.push([q[0] + e.s * n[0], q[1] + e.s * n[1]]);
                }
            }
            if pts.len() < 4 {
                return None;
            }
            let mut l = fit_line(pts)?;
            // one pass of outlier rejection: keep points within 3 robust sigmas (at least 0.25 px,
            // the spread of edge points of a clean render)
            let mut abs_res = [0.0f64; MAX_SAMPLES];
            for (i, q) in pts.iter().enumerate() {
                abs_res[i] = (l.n[0] * q[0] + l.n[1] * q[1] - l.d).abs();
            }
            let mut sorted = abs_res;
            let m = pts.len();
            sorted[..m].sort_by(|x, y| x.total_cmp(y));
            let mad = sorted[m / 2];
            let tol = (3.0 * 1.4826 * mad).max(0.25);
            let mut w = 0;
            for i in 0..m {
                if abs_res[i] <= tol {
                    pts[w] = pts[i];
                    w += 1;
                }
            }
            if w >= 4 && w < m {
                pts.truncate(w);
                l = fit_line(pts)?;
            }
            // orient the normal outward, like n
            if l.n[0] * n[0] + l.n[1] * n[1] < 0.0 {
                l.n = [-l.n[0], -l.n[1]];
                l.d = -l.d;
            }
            *line = l;
        }
        let mut next = cur;
        for i in 0..4 {
            next[i] = intersect(&lines[(i + 3) % 4], &lines[i])?;
        }
        cur = next;
        range = (0.5 * a).max(1.0);
    }
    // contour corners are within about a pixel of the true ones (plus what blur shifts), so a
    // larger move means an edge was mislocated; small markers get a tighter bound (half a cell
    // plus a pixel)
    let max_move = p.max_move_px.min(1.0 + 0.5 * cell_px);
    for i in 0..4 {
        let (dx, dy) = (cur[i][0] - corners[i][0], cur[i][1] - corners[i][1]);
        let moved_sq = dx * dx + dy * dy;
        if moved_sq.is_nan() || moved_sq > max_move * max_move {
            return None;
        }
    }
    Some(cur)
}
