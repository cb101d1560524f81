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
//!
//! # Clipped levels
//! An 8-bit sensor clips: a white printed beyond 255 (gain, offset, a bright light) or a black
//! pushed below 0 reads as the clip level, the mid-level between the plateaus is no longer the
//! edge's, and every outer edge moves by the same bias `b` (inwards when the white clips, outwards
//! when the black does; bench/aruco/saturation_check.py: 0.06–0.17 px per corner). The bias
//! depends on the unknown true level and edge-spread width, so a single profile cannot tell it.
//! But the black border has two edges of the same two levels with opposite orientation: the
//! outer edge (border → quiet zone) and, where a code cell next to the border is white, the inner
//! edge (border → cell). Both move by `b` towards the dark side, so the border's apparent width
//! is off by 2b, while its true width is known (border cells / cells of the side, through the
//! homography of the fitted outer lines). When at least `CLIP_FRACTION` of a marker's profiles
//! read a clip level, [`refine_corners_in_grid`] measures the inner edges in the middle half of
//! the white cells, takes the median width difference over the marker, and, if it exceeds
//! `CLIP_SIGNIFICANCE` standard deviations of its estimate, moves the four outer lines outwards
//! by `b` and intersects them again. It needs no model of the blur or the true levels; an
//! unclipped marker whose levels are exactly 0 or 255 (a noise-free render) measures no
//! significant bias and is left as it was.

use touchdown_core::image::GrayImage;

use super::homography::Homography;
use super::sample::{QuadCache, bilinear, segment_inside};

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

/// `v.ceil() as i32` without the libm call that `ceil` is on baseline x86-64 (two per profile): for
/// v in [0, 2³¹) the truncation plus one when it is below v; other values take `ceil`.
#[inline(always)]
fn ceil_i32(v: f64) -> i32 {
    if (0.0..2_147_483_647.0).contains(&v) {
        let t = v as i32;
        t + i32::from((t as f64) < v)
    } else {
        v.ceil() as i32
    }
}

/// Sub-pixel position of the edge along `q + s·n` (n points from dark to light), searched in
/// [−range, range]; `a` is the distance at which the two plateau levels are read.
fn edge_offset(img: &GrayImage, q: [f64; 2], n: [f64; 2], range: f64, a: f64, min_contrast: f64) -> Option<Edge> {
    let k = ceil_i32(range / STEP);
    // farthest sample: the search reads ±(k + 1)·STEP, the plateaus and the crossing walk at most
    // a + FINE beyond the steepest point (itself within ±k·STEP)
    let reach = (k as f64 + 1.0) * STEP + a + FINE;
    let ends = ([q[0] - reach * n[0], q[1] - reach * n[1]], [q[0] + reach * n[0], q[1] + reach * n[1]]);
    if reach.is_finite() && segment_inside(img, ends.0, ends.1) {
        // the whole profile is inside the image: the same values without a range check per sample
        let mut cache = QuadCache::new(img);
        edge_along(|s| Some(cache.at(q[0] + s * n[0], q[1] + s * n[1])), k, a, min_contrast)
    } else {
        edge_along(|s| bilinear(img, q[0] + s * n[0], q[1] + s * n[1]), k, a, min_contrast)
    }
}

/// [`edge_offset`] on a profile given as a function of the offset (`None` off the image).
#[inline(always)]
fn edge_along(mut at: impl FnMut(f64) -> Option<f64>, k: i32, a: f64, min_contrast: f64) -> Option<Edge> {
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
    let steps = ceil_i32(a / FINE);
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

/// Levels (grey) at or beyond which a plateau read is taken as clipped by the 8-bit range.
const CLIP_LOW: f64 = 0.5;
/// See [`CLIP_LOW`].
const CLIP_HIGH: f64 = 254.5;
/// Fraction of a marker's last-pass profiles that must read a clipped plateau for the clipping
/// correction to run: below it the clipped reads are a few noisy pixels, whose effect on the
/// mid-level is below the correction's own noise.
const CLIP_FRACTION: f64 = 0.25;
/// Smallest cell (px) for the clipping correction: the inner edge is probed in the middle half
/// of a white cell with the plateau `a` ≥ 1 px on both sides, which needs cells of 4 px or more.
const CLIP_MIN_CELL_PX: f64 = 4.0;
/// Largest edge bias (px, and at most this fraction of a cell) the clipping correction applies;
/// a larger estimate means the inner edges were not measured cleanly (a clipped 8-bit edge moves
/// by at most about half its edge-spread width, ≈ 0.1–0.3 px on the bench), and it is dropped.
const CLIP_MAX_BIAS_PX: f64 = 0.5;
/// See [`CLIP_MAX_BIAS_PX`].
const CLIP_MAX_BIAS_CELLS: f64 = 0.1;
/// Fewest inner-edge points for a bias estimate.
const CLIP_MIN_POINTS: usize = 8;
/// A bias is applied only when it exceeds this many standard deviations of its estimate.
const CLIP_SIGNIFICANCE: f64 = 3.0;

/// The cell layout of a marker (what the clipping correction needs to find its inner edges).
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub struct MarkerGrid {
    /// Cells per side including the black border (marker size + 2 · border cells).
    pub cells: usize,
    /// Width of the black border in cells (≥ 1).
    pub border_cells: usize,
}

/// Point at fraction `t` along side `side` (from corner `side` to the next, clockwise TL, TR, BR,
/// BL) and depth `depth` (fraction of the side, inwards) of the unit square.
fn unit_point(side: usize, t: f64, depth: f64) -> [f64; 2] {
    match side {
        0 => [t, depth],
        1 => [1.0 - depth, t],
        2 => [1.0 - t, 1.0 - depth],
        _ => [depth, 1.0 - t],
    }
}

/// The clipping correction (see the module docs): measures, on each side, the inner edge of the
/// black border where the adjacent code cell is white, compares the border's apparent width with
/// the width the outer lines' own homography predicts, and moves each outer line outwards by the
/// bias that difference reveals. `None` when the inner edges cannot be measured.
#[allow(clippy::too_many_arguments)]
fn clip_corrected(
    img: &GrayImage,
    corners: &[[f64; 2]; 4],
    lines: &[Line; 4],
    g: MarkerGrid,
    mid: f64,
    cell_px: f64,
    p: &RefineParams,
    pts: &mut Vec<[f64; 2]>,
) -> Option<[[f64; 2]; 4]> {
    let (n_cells, bb) = (g.cells, g.border_cells.max(1));
    if n_cells <= 2 * bb {
        return None;
    }
    let unit = [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]];
    let h = Homography::from_pairs(&unit, corners)?;
    let inv = 1.0 / n_cells as f64;
    let a = (0.5 * cell_px).clamp(1.0, 2.5);
    // profiles per white cell: in its middle half, about one per pixel, 2 to 8
    let per_cell = ((0.5 * cell_px).round() as usize).clamp(2, 8);
    // the expected width of the border from the outer line minus the measured one, at every
    // inner-edge point of the marker (pooled: one bias for the whole marker, the sides' own
    // estimates from a few white cells each being noisier than their differences)
    pts.clear();
    for (side, line) in lines.iter().enumerate() {
        let n = line.n;
        // dark (border) outside, light (cell) inside: the profile runs inwards
        let inward = [-n[0], -n[1]];
        for j in bb..n_cells - bb {
            // a white cell next to the border: its centre is lighter than the edges' mid-level
            let centre = h.apply(unit_point(side, (j as f64 + 0.5) * inv, (bb as f64 + 0.5) * inv))?;
            if bilinear(img, centre[0], centre[1]).is_none_or(|v| v <= mid) {
                continue;
            }
            for k in 0..per_cell {
                let t = (j as f64 + 0.25 + 0.5 * (k as f64 + 0.5) / per_cell as f64) * inv;
                let m = h.apply(unit_point(side, t, bb as f64 * inv))?;
                if let Some(e) = edge_offset(img, m, inward, 1.0, a, p.min_contrast) {
                    // the distances from the outer line of the measured and the expected inner edge
                    let measured = line.d - (n[0] * (m[0] + e.s * inward[0]) + n[1] * (m[1] + e.s * inward[1]));
                    let expected = line.d - (n[0] * m[0] + n[1] * m[1]);
                    pts.push([expected - measured, 0.0]);
                }
            }
        }
    }
    if pts.len() < CLIP_MIN_POINTS {
        return None;
    }
    pts.sort_by(|x, y| x[0].total_cmp(&y[0]));
    let k = pts.len();
    let diff = pts[k / 2][0];
    // the spread of the median: 1.4826 · MAD / √k, times 1.25 (the median's efficiency)
    for q in pts.iter_mut() {
        q[1] = (q[0] - diff).abs();
    }
    pts.sort_by(|x, y| x[1].total_cmp(&y[1]));
    let sigma = 1.25 * 1.4826 * pts[k / 2][1] / (k as f64).sqrt();
    // each outer line is `b` inside the true edge and each inner edge `b` outside its true place,
    // and the outer lines' homography shrinks the expected width by 2b·bb/cells
    let b = diff / (2.0 * (1.0 - bb as f64 * inv));
    let cap = CLIP_MAX_BIAS_PX.min(CLIP_MAX_BIAS_CELLS * cell_px);
    // a bias indistinguishable from the measurement's noise is not applied (an unclipped edge at
    // exactly 0 or 255, e.g. a noise-free render, reads as clipped but has no bias)
    if b.is_nan() || b.abs() > cap || b.abs() < CLIP_SIGNIFICANCE * sigma / (2.0 * (1.0 - bb as f64 * inv)) {
        return None;
    }
    let mut moved = *lines;
    for l in moved.iter_mut() {
        l.d += b;
    }
    let mut out = [[0.0; 2]; 4];
    for i in 0..4 {
        out[i] = intersect(&moved[(i + 3) % 4], &moved[i])?;
    }
    Some(out)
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
    refine_corners_in_grid(img, corners, None, cell_px, p, pts)
}

/// [`refine_corners`] for a marker of known layout: with `grid`, a marker whose edge profiles
/// read clipped levels gets the clipping correction of the module docs (without it, or without
/// clipping, the result is [`refine_corners`]'s).
pub fn refine_corners_in_grid(
    img: &GrayImage,
    corners: &[[f64; 2]; 4],
    grid: Option<MarkerGrid>,
    cell_px: f64,
    p: &RefineParams,
    pts: &mut Vec<[f64; 2]>,
) -> Option<[[f64; 2]; 4]> {
    let mut cur = *corners;
    let mut lines = [Line { n: [0.0, 0.0], d: 0.0 }; 4];
    // last pass: profiles whose plateau reads a clip level, profiles, sum of dark and light levels
    let (mut clipped, mut profiles, mut dark_sum, mut light_sum) = (0usize, 0usize, 0.0, 0.0);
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
        let last = pass + 1 == passes;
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
                    if last {
                        profiles += 1;
                        clipped += usize::from(e.dark <= CLIP_LOW || e.light >= CLIP_HIGH);
                        dark_sum += e.dark;
                        light_sum += e.light;
                    }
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
    if let Some(g) = grid
        && profiles > 0
        && clipped as f64 >= CLIP_FRACTION * profiles as f64
        && cell_px >= CLIP_MIN_CELL_PX
    {
        let mid = 0.5 * (dark_sum + light_sum) / profiles as f64;
        if let Some(c) = clip_corrected(img, &cur, &lines, g, mid, cell_px, p, pts) {
            cur = c;
        }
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

#[cfg(test)]
mod tests {
    use super::*;

    /// `ceil_i32` is `ceil() as i32` everywhere: integers, fractions, the range ends, non-finite.
    #[test]
    fn ceil_i32_equals_ceil() {
        let mut rng = touchdown_core::rng::Rng::new(12);
        let special =
            [0.0, -0.0, 0.5, 1.0, 2.5 / STEP, 2.5 / FINE, 1e-300, 2_147_483_646.5, 2_147_483_647.0, 3e9, -0.5, -7.0];
        let random =
            (0..10_000).map(|i| if i % 2 == 0 { rng.below(1 << 20) as f64 / 64.0 } else { rng.below(100) as f64 });
        for v in special.into_iter().chain(random).chain([f64::NAN, f64::INFINITY, f64::NEG_INFINITY]) {
            assert_eq!(ceil_i32(v), v.ceil() as i32, "{v}");
        }
    }
}
