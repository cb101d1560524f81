//! Chessboard (checkerboard) inner-corner detection with sub-pixel refinement, ordered as
//! OpenCV's `findChessboardCorners` orders them.
//!
//! # Pipeline
//! 1. Saddle response: the image is smoothed with a Gaussian of σ = [`ChessboardScale::sigma_px`] and
//!    `S = I_xy² − I_xx·I_yy` (minus the Hessian determinant) is computed; an X-junction of a
//!    chessboard is a saddle (S > 0), an edge gives S ≈ 0 and a blob S < 0. Local maxima of S
//!    (5×5 non-maximum suppression) above a fraction of the strongest response are candidates.
//! 2. Ring test: the smoothed image is sampled on a circle of radius
//!    [`ChessboardScale::ring_radius_px`] around each candidate and binarised at the ring's mean;
//!    an X-junction gives exactly four arcs (dark, bright, dark, bright) whose boundaries come in
//!    antipodal pairs (the two edge lines through the corner). The two edge directions and which
//!    sectors are dark are kept. This is contrast-normalised, so uneven light does not matter.
//! 3. Grid growing: from a seed corner, neighbours are searched along its edge directions, then the
//!    grid grows by linear prediction (`2·p − p_opposite`, or a parallel step of a neighbouring row)
//!    and nearest-candidate matching within 0.35 of the local step; a match must have one edge
//!    direction along the step. A fully populated `cols × rows` window of the grown grid (either
//!    way round) is kept if the grid does not fold, the dark sectors alternate from corner to corner,
//!    half a step beyond every border corner is inside the image (every border square at least half
//!    visible) and one step beyond any border holds X-junctions for at most half of its corners
//!    (more means the board is larger than the pattern). Boards cut by the image border or larger
//!    than the pattern are **rejected, not guessed**.
//! 4. Sub-pixel refinement of every corner ([`refine_corner`]): the gradient-orthogonality
//!    (Förstner) estimate — for every pixel q of a window around the corner c, the image gradient
//!    g(q) is orthogonal to q − c — solved in weighted least squares, iterated to convergence, on the
//!    original (unsmoothed) image with bilinear interpolation. This is the criterion OpenCV's
//!    `cornerSubPix` solves, so both converge to the same point (the fixture test checks < 0.1 px).
//!    The window half size is [`ChessboardParams::refine_half_window_px`] (5, as `winSize (5, 5)`),
//!    reduced to half the distance to the nearest neighbouring corner for small squares, so the
//!    window never reaches the next corner.
//!
//! Several scales are tried in turn (small σ first), so that heavy blur or very large squares are
//! handled.
//!
//! # Corner order (OpenCV's rule, determined on synthetic boards rotated in steps of 10° and on
//! OpenCV's 9×6 sample photos; see `tools/fixtures/calibration.py` and the tests)
//! Corners are returned row-major, `cols` corners per row, `rows` rows (OpenCV's `patternSize =
//! (cols, rows)`). Of the possible start corners:
//! - the rows always advance clockwise on screen: with `u` the direction from corner 0 to corner 1
//!   and `v` from corner 0 to corner `cols`, `u.x·v.y − u.y·v.x > 0` in pixel coordinates (x right,
//!   y down);
//! - when exactly one of `cols`, `rows` is odd (e.g. 9×6, the paper's 8×5) the board's colours break
//!   the remaining 180° ambiguity: corner 0 is the inner corner next to a **black** corner square of
//!   the board (OpenCV agrees at every rotation we tried);
//! - when both are even or both odd, the start is the one whose first row lies above its last row
//!   (OpenCV does the same for even×even boards and odd×odd boards with black corner squares; for
//!   odd×odd boards with white corner squares OpenCV's choice depends on its internal quad order and
//!   we do not reproduce it), ties broken by the smaller x, then y, of corner 0;
//! - square patterns (`cols == rows`) additionally prefer a black start square when the colours
//!   decide.

// NaN-rejecting checks are written `!(x > 0.0)` on purpose (a NaN must fail them).
#![allow(clippy::neg_cmp_op_on_partial_ord, clippy::nonminimal_bool)]

use touchdown_core::image::GrayImage;

/// Why a detection could not be attempted (a board that is simply not found is `Ok(None)`).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ChessboardError {
    /// The pattern needs at least 2 × 2 inner corners.
    #[error("chessboard pattern must have at least 2×2 inner corners, got {cols}×{rows}")]
    PatternTooSmall {
        /// Requested inner corners per row.
        cols: usize,
        /// Requested rows of inner corners.
        rows: usize,
    },
    /// The image is too small to hold a board.
    #[error("image {width}×{height} is too small for chessboard detection (at least 16×16)")]
    ImageTooSmall {
        /// Image width (px).
        width: usize,
        /// Image height (px).
        height: usize,
    },
    /// A parameter is out of its range.
    #[error("invalid chessboard parameter: {0}")]
    InvalidParameter(&'static str),
}

/// One detection scale: smoothing and ring radius.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ChessboardScale {
    /// Gaussian σ of the smoothing before the saddle response (px).
    pub sigma_px: f64,
    /// Radius of the ring test (px); must be below half the smallest square side in the image.
    pub ring_radius_px: f64,
}

/// Parameters of [`find_chessboard_with`].
#[derive(Debug, Clone, PartialEq)]
pub struct ChessboardParams {
    /// Scales tried in turn until a board is found. Default: σ 1.2 / ring 3.5 px (squares ≥ 8 px),
    /// σ 2.0 / ring 6 px, σ 3.5 / ring 10 px (blurred or large boards).
    pub scales: Vec<ChessboardScale>,
    /// Candidates must have a saddle response of at least this fraction of the strongest one
    /// (default 0.005: the ring test does the real selection, this only drops flat noise).
    pub min_response_ratio: f64,
    /// Minimum contrast (max − min of the ring samples, grey levels) of a corner (default 12).
    pub min_contrast: f64,
    /// Half size of the sub-pixel refinement window (px); the window is `2h+1` square
    /// (default 5, as `cornerSubPix(winSize = (5, 5))`).
    pub refine_half_window_px: usize,
    /// Refinement iterations at most (default 30).
    pub refine_max_iterations: usize,
    /// Refinement stops when the corner moves less than this (px, default 0.001).
    pub refine_epsilon_px: f64,
}

impl Default for ChessboardParams {
    fn default() -> Self {
        Self {
            scales: vec![
                ChessboardScale { sigma_px: 1.2, ring_radius_px: 3.5 },
                ChessboardScale { sigma_px: 2.0, ring_radius_px: 6.0 },
                ChessboardScale { sigma_px: 3.5, ring_radius_px: 10.0 },
            ],
            min_response_ratio: 0.005,
            min_contrast: 12.0,
            refine_half_window_px: 5,
            refine_max_iterations: 30,
            refine_epsilon_px: 0.001,
        }
    }
}

/// Finds the `cols × rows` inner corners of a chessboard (OpenCV's `patternSize = (cols, rows)`)
/// with default parameters. `Ok(None)` when no complete board is visible.
pub fn find_chessboard(img: &GrayImage, cols: usize, rows: usize) -> Result<Option<Vec<[f64; 2]>>, ChessboardError> {
    find_chessboard_with(img, cols, rows, &ChessboardParams::default())
}

/// [`find_chessboard`] with explicit parameters. Corners are in pixels (OpenCV's convention:
/// (0, 0) is the centre of the top-left pixel), row-major in OpenCV's order (see the module docs).
pub fn find_chessboard_with(
    img: &GrayImage,
    cols: usize,
    rows: usize,
    params: &ChessboardParams,
) -> Result<Option<Vec<[f64; 2]>>, ChessboardError> {
    if cols < 2 || rows < 2 {
        return Err(ChessboardError::PatternTooSmall { cols, rows });
    }
    if img.width() < 16 || img.height() < 16 {
        return Err(ChessboardError::ImageTooSmall { width: img.width(), height: img.height() });
    }
    validate(params)?;
    let raw = Plane::from_gray(img);
    for scale in &params.scales {
        let smooth = gaussian_blur(&raw, scale.sigma_px);
        let cands = candidates(&smooth, scale, params);
        if cands.len() < cols * rows {
            continue;
        }
        if let Some(grid) = build_grid(&cands, cols, rows, &raw) {
            let mut corners = order_opencv(&grid, &smooth, cols, rows);
            if corners.len() != cols * rows {
                continue;
            }
            // the window never reaches the neighbouring corners: at most half the distance to
            // the nearest grid neighbour (at least 2 px), so small far-away squares stay refinable
            let spacing = neighbour_spacing(&corners, cols, rows);
            let refined: Vec<[f64; 2]> = corners
                .iter()
                .zip(&spacing)
                .map(|(c, d)| {
                    let h = params.refine_half_window_px.min(((0.5 * d).floor() as usize).max(2));
                    refine_corner_plane(&raw, *c, h, params.refine_max_iterations, params.refine_epsilon_px)
                        .unwrap_or(*c)
                })
                .collect();
            corners = refined;
            return Ok(Some(corners));
        }
    }
    Ok(None)
}

fn validate(p: &ChessboardParams) -> Result<(), ChessboardError> {
    if p.scales.is_empty() {
        return Err(ChessboardError::InvalidParameter("scales is empty"));
    }
    for s in &p.scales {
        if !(s.sigma_px > 0.0 && s.sigma_px <= 20.0) || !(s.ring_radius_px >= 2.0 && s.ring_radius_px <= 50.0) {
            return Err(ChessboardError::InvalidParameter("scale sigma in (0, 20] px and ring radius in [2, 50] px"));
        }
    }
    if !(p.min_response_ratio >= 0.0 && p.min_response_ratio < 1.0) {
        return Err(ChessboardError::InvalidParameter("min_response_ratio in [0, 1)"));
    }
    if !(p.min_contrast >= 0.0 && p.min_contrast < 255.0) {
        return Err(ChessboardError::InvalidParameter("min_contrast in [0, 255)"));
    }
    if p.refine_half_window_px < 1 || p.refine_half_window_px > 50 {
        return Err(ChessboardError::InvalidParameter("refine_half_window_px in [1, 50]"));
    }
    if !(p.refine_epsilon_px > 0.0) {
        return Err(ChessboardError::InvalidParameter("refine_epsilon_px > 0"));
    }
    Ok(())
}

/// Refines corner positions in place with the gradient-orthogonality criterion (as OpenCV's
/// `cornerSubPix` with `zeroZone = (−1, −1)`): window `2·half_window_px + 1` square, Gaussian
/// weights `exp(−(dx² + dy²)/half²)`, at most `max_iterations`, until a step is below
/// `epsilon_px`. A corner whose estimate leaves its window is left where it was.
pub fn refine_corners(
    img: &GrayImage,
    corners: &mut [[f64; 2]],
    half_window_px: usize,
    max_iterations: usize,
    epsilon_px: f64,
) {
    let raw = Plane::from_gray(img);
    for c in corners.iter_mut() {
        if let Some(r) = refine_corner_plane(&raw, *c, half_window_px.max(1), max_iterations, epsilon_px) {
            *c = r;
        }
    }
}

/// Refines one corner (see [`refine_corners`]); `None` when the estimate is singular or leaves
/// the window.
pub fn refine_corner(
    img: &GrayImage,
    corner: [f64; 2],
    half_window_px: usize,
    max_iterations: usize,
    epsilon_px: f64,
) -> Option<[f64; 2]> {
    refine_corner_plane(&Plane::from_gray(img), corner, half_window_px.max(1), max_iterations, epsilon_px)
}

/// A float image (row-major).
struct Plane {
    w: usize,
    h: usize,
    v: Vec<f32>,
}

impl Plane {
    fn from_gray(img: &GrayImage) -> Self {
        Self { w: img.width(), h: img.height(), v: img.data().iter().map(|&p| p as f32).collect() }
    }
    #[inline]
    fn at(&self, x: usize, y: usize) -> f32 {
        self.v[y * self.w + x]
    }
    /// Bilinear sample with border replication.
    fn sample(&self, x: f64, y: f64) -> f64 {
        let xm = (self.w - 1) as f64;
        let ym = (self.h - 1) as f64;
        let x = x.clamp(0.0, xm);
        let y = y.clamp(0.0, ym);
        let x0 = x.floor() as usize;
        let y0 = y.floor() as usize;
        let x1 = (x0 + 1).min(self.w - 1);
        let y1 = (y0 + 1).min(self.h - 1);
        let fx = x - x0 as f64;
        let fy = y - y0 as f64;
        let a = self.at(x0, y0) as f64 * (1.0 - fx) + self.at(x1, y0) as f64 * fx;
        let b = self.at(x0, y1) as f64 * (1.0 - fx) + self.at(x1, y1) as f64 * fx;
        a * (1.0 - fy) + b * fy
    }
}

fn gaussian_blur(src: &Plane, sigma: f64) -> Plane {
    let r = (3.0 * sigma).ceil() as isize;
    let mut k: Vec<f32> = (-r..=r).map(|i| (-(i * i) as f64 / (2.0 * sigma * sigma)).exp() as f32).collect();
    let s: f32 = k.iter().sum();
    k.iter_mut().for_each(|x| *x /= s);
    let (w, h) = (src.w as isize, src.h as isize);
    let mut tmp = vec![0f32; src.v.len()];
    // horizontal pass on a border-replicated copy of each row (no index clamping in the loop)
    let mut pad = vec![0f32; (w + 2 * r) as usize];
    for y in 0..h {
        let row = &src.v[(y * w) as usize..((y + 1) * w) as usize];
        for (i, v) in pad.iter_mut().enumerate() {
            *v = row[(i as isize - r).clamp(0, w - 1) as usize];
        }
        let out_row = &mut tmp[(y * w) as usize..((y + 1) * w) as usize];
        for (x, o) in out_row.iter_mut().enumerate() {
            *o = k.iter().zip(&pad[x..x + k.len()]).map(|(a, b)| a * b).sum();
        }
    }
    let mut out = vec![0f32; src.v.len()];
    for y in 0..h {
        for (i, kv) in k.iter().enumerate() {
            let yy = (y + i as isize - r).clamp(0, h - 1);
            let srow = &tmp[(yy * w) as usize..((yy + 1) * w) as usize];
            let drow = &mut out[(y * w) as usize..((y + 1) * w) as usize];
            for (d, s) in drow.iter_mut().zip(srow) {
                *d += kv * s;
            }
        }
    }
    Plane { w: src.w, h: src.h, v: out }
}

/// A verified X-junction.
#[derive(Debug, Clone, Copy)]
struct Cand {
    p: [f64; 2],
    /// Unit directions of the two edge lines through the corner.
    e: [[f64; 2]; 2],
    /// Mid-direction of one of the two dark sectors (unit).
    dark: [f64; 2],
    response: f64,
}

fn candidates(s: &Plane, scale: &ChessboardScale, params: &ChessboardParams) -> Vec<Cand> {
    let (w, h) = (s.w, s.h);
    let mut resp = vec![0f32; w * h];
    let mut max_r = 0f32;
    for y in 1..h - 1 {
        for x in 1..w - 1 {
            let c = s.at(x, y);
            let ixx = s.at(x + 1, y) - 2.0 * c + s.at(x - 1, y);
            let iyy = s.at(x, y + 1) - 2.0 * c + s.at(x, y - 1);
            let ixy = 0.25 * (s.at(x + 1, y + 1) - s.at(x + 1, y - 1) - s.at(x - 1, y + 1) + s.at(x - 1, y - 1));
            let r = ixy * ixy - ixx * iyy;
            resp[y * w + x] = r;
            max_r = max_r.max(r);
        }
    }
    if max_r <= 0.0 {
        return Vec::new();
    }
    let thr = (params.min_response_ratio as f32) * max_r;
    let border = (scale.ring_radius_px.ceil() as usize + 2).max(3);
    let mut ring = [[0.0; 2]; RING_SAMPLES];
    for (k, o) in ring.iter_mut().enumerate() {
        let a = k as f64 * std::f64::consts::TAU / RING_SAMPLES as f64;
        *o = [scale.ring_radius_px * a.cos(), scale.ring_radius_px * a.sin()];
    }
    let mut out = Vec::new();
    if w <= 2 * border || h <= 2 * border {
        return out;
    }
    for y in border..h - border {
        for x in border..w - border {
            let r = resp[y * w + x];
            if r <= thr {
                continue;
            }
            // 5×5 non-maximum suppression; ties broken by raster order so that exactly one survives
            let mut is_max = true;
            'nms: for dy in -2isize..=2 {
                for dx in -2isize..=2 {
                    if dx == 0 && dy == 0 {
                        continue;
                    }
                    let q = resp[((y as isize + dy) as usize) * w + (x as isize + dx) as usize];
                    let later = dy > 0 || (dy == 0 && dx > 0);
                    if q > r || (q == r && !later) {
                        is_max = false;
                        break 'nms;
                    }
                }
            }
            if !is_max {
                continue;
            }
            // sub-pixel peak of the response (parabola fit) for better ring centring
            let px = parabola_peak(resp[y * w + x - 1], r, resp[y * w + x + 1]);
            let py = parabola_peak(resp[(y - 1) * w + x], r, resp[(y + 1) * w + x]);
            let p = [x as f64 + px, y as f64 + py];
            if let Some((e, dark)) = ring_test(s, p, &ring, params.min_contrast) {
                out.push(Cand { p, e, dark, response: r as f64 });
            }
        }
    }
    out
}

fn parabola_peak(a: f32, b: f32, c: f32) -> f64 {
    let d = (a - 2.0 * b + c) as f64;
    if d.abs() < 1e-12 { 0.0 } else { (0.5 * (a - c) as f64 / d).clamp(-0.5, 0.5) }
}

const RING_SAMPLES: usize = 32;

/// The X-junction test (see module docs). Returns the two edge directions and a dark direction.
fn ring_test(
    s: &Plane,
    p: [f64; 2],
    ring: &[[f64; 2]; RING_SAMPLES],
    min_contrast: f64,
) -> Option<([[f64; 2]; 2], [f64; 2])> {
    let mut v = [0f64; RING_SAMPLES];
    let step = std::f64::consts::TAU / RING_SAMPLES as f64;
    for (val, o) in v.iter_mut().zip(ring) {
        *val = s.sample(p[0] + o[0], p[1] + o[1]);
    }
    let (mn, mx) = v.iter().fold((f64::MAX, f64::MIN), |(a, b), &x| (a.min(x), b.max(x)));
    if mx - mn < min_contrast {
        return None;
    }
    let mean = v.iter().sum::<f64>() / RING_SAMPLES as f64;
    // transitions: angle (interpolated) where the ring crosses its mean
    let mut trans: Vec<(f64, bool)> = Vec::with_capacity(8);
    for k in 0..RING_SAMPLES {
        let a = v[k] - mean;
        let b = v[(k + 1) % RING_SAMPLES] - mean;
        if (a < 0.0) != (b < 0.0) {
            let t = a / (a - b);
            trans.push(((k as f64 + t) * step, b < 0.0)); // true: bright → dark
            if trans.len() > 4 {
                return None;
            }
        }
    }
    if trans.len() != 4 {
        return None;
    }
    // every arc at least 2 samples long (a sector of ≥ 22.5°)
    for i in 0..4 {
        let d = (trans[(i + 1) % 4].0 - trans[i].0).rem_euclid(std::f64::consts::TAU);
        if d < 2.0 * step {
            return None;
        }
    }
    // antipodal pairs: transition i and i+2 differ by π (within 35°: perspective and distortion
    // bend the lines a little at this radius, a random texture blob does not satisfy it)
    let tol = 35f64.to_radians();
    let mut e = [[0.0; 2]; 2];
    for i in 0..2 {
        let a = trans[i].0;
        let b = trans[i + 2].0;
        let d = (b - a - std::f64::consts::PI + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU)
            - std::f64::consts::PI;
        if d.abs() > tol {
            return None;
        }
        let m = a + 0.5 * d; // mean direction of the line (mod π)
        e[i] = [m.cos(), m.sin()];
    }
    // the dark arc starts at a bright→dark transition
    let i0 = trans.iter().position(|t| t.1)?;
    let a0 = trans[i0].0;
    let a1 = trans[(i0 + 1) % 4].0;
    let mid = a0 + 0.5 * (a1 - a0).rem_euclid(std::f64::consts::TAU);
    // the angle between the two lines must not be degenerate (> 20°)
    let cosang = (e[0][0] * e[1][0] + e[0][1] * e[1][1]).abs();
    if cosang > 20f64.to_radians().cos() {
        return None;
    }
    Some((e, [mid.cos(), mid.sin()]))
}

/// A complete grid of corner positions, `ni` along the first axis and `nj` along the second.
struct Grid {
    ni: usize,
    nj: usize,
    /// `p[j * ni + i]`
    p: Vec<[f64; 2]>,
}

impl Grid {
    fn at(&self, i: usize, j: usize) -> [f64; 2] {
        self.p[j * self.ni + i]
    }
}

fn sub(a: [f64; 2], b: [f64; 2]) -> [f64; 2] {
    [a[0] - b[0], a[1] - b[1]]
}
fn add(a: [f64; 2], b: [f64; 2]) -> [f64; 2] {
    [a[0] + b[0], a[1] + b[1]]
}
fn norm(a: [f64; 2]) -> f64 {
    a[0].hypot(a[1])
}
fn dot(a: [f64; 2], b: [f64; 2]) -> f64 {
    a[0] * b[0] + a[1] * b[1]
}
fn cross(a: [f64; 2], b: [f64; 2]) -> f64 {
    a[0] * b[1] - a[1] * b[0]
}

/// Candidate indices binned on a square grid of cells, for radius queries.
struct Buckets {
    cell_px: f64,
    nx: usize,
    ny: usize,
    cells: Vec<Vec<usize>>,
}

impl Buckets {
    fn new(cands: &[Cand], width: usize, height: usize) -> Self {
        let cell_px = 16.0;
        let nx = (width as f64 / cell_px).ceil() as usize + 1;
        let ny = (height as f64 / cell_px).ceil() as usize + 1;
        let mut cells = vec![Vec::new(); nx * ny];
        for (k, c) in cands.iter().enumerate() {
            let cx = ((c.p[0] / cell_px).floor().max(0.0) as usize).min(nx - 1);
            let cy = ((c.p[1] / cell_px).floor().max(0.0) as usize).min(ny - 1);
            cells[cy * nx + cx].push(k);
        }
        Self { cell_px, nx, ny, cells }
    }
    /// Candidate indices in the cells overlapping the disc (a superset of the disc), in a
    /// deterministic order.
    fn around(&self, p: [f64; 2], radius: f64) -> impl Iterator<Item = usize> + '_ {
        let clamp = |v: f64, n: usize| ((v / self.cell_px).floor().max(0.0) as usize).min(n - 1);
        let (x0, x1) = (clamp(p[0] - radius, self.nx), clamp(p[0] + radius, self.nx));
        let (y0, y1) = (clamp(p[1] - radius, self.ny), clamp(p[1] + radius, self.ny));
        (y0..=y1).flat_map(move |y| (x0..=x1).flat_map(move |x| self.cells[y * self.nx + x].iter().copied()))
    }
}

/// Nearest candidate to `pred` within `radius`, not yet used, with an edge along `step`.
fn nearest(
    cands: &[Cand],
    buckets: &Buckets,
    used: &[bool],
    pred: [f64; 2],
    radius: f64,
    step: [f64; 2],
) -> Option<usize> {
    let sn = norm(step);
    let mut best: Option<(usize, f64)> = None;
    for k in buckets.around(pred, radius) {
        if used[k] {
            continue;
        }
        let c = &cands[k];
        let d = norm(sub(c.p, pred));
        if d > radius {
            continue;
        }
        // an edge of the candidate along the step (within 30°)
        let along = c.e.iter().map(|e| dot(*e, step).abs() / sn).fold(0.0, f64::max);
        if along < 30f64.to_radians().cos() {
            continue;
        }
        if best.is_none_or(|(bk, bd)| d < bd || (d == bd && k < bk)) {
            best = Some((k, d));
        }
    }
    best.map(|b| b.0)
}

fn build_grid(cands: &[Cand], cols: usize, rows: usize, raw: &Plane) -> Option<Grid> {
    let max_dim = cols.max(rows) as i32;
    // seeds by decreasing response (deterministic: ties by index)
    let mut order: Vec<usize> = (0..cands.len()).collect();
    order.sort_by(|&a, &b| cands[b].response.total_cmp(&cands[a].response).then(a.cmp(&b)));
    let mut tried_in_grid = vec![false; cands.len()];
    let buckets = Buckets::new(cands, raw.w, raw.h);
    let mut attempts = 0;
    for &seed in &order {
        if tried_in_grid[seed] {
            continue;
        }
        attempts += 1;
        if attempts > 30 {
            break;
        }
        let Some(nodes) = grow(cands, &buckets, seed, max_dim) else { continue };
        for &k in nodes.values() {
            tried_in_grid[k] = true;
        }
        if let Some(g) = to_grid(cands, &nodes, cols, rows, raw) {
            return Some(g);
        }
    }
    None
}

type Nodes = std::collections::BTreeMap<(i32, i32), usize>;

fn grow(cands: &[Cand], buckets: &Buckets, seed: usize, max_dim: i32) -> Option<Nodes> {
    let mut used = vec![false; cands.len()];
    let mut nodes = Nodes::new();
    nodes.insert((0, 0), seed);
    used[seed] = true;
    let s = cands[seed];
    // first neighbours: nearest candidate along ±e0 and ±e1 (within 20°)
    for (axis, e) in s.e.iter().enumerate() {
        for sign in [1.0, -1.0] {
            let dir = [e[0] * sign, e[1] * sign];
            let mut best: Option<(usize, f64)> = None;
            for (k, c) in cands.iter().enumerate() {
                if used[k] {
                    continue;
                }
                let d = sub(c.p, s.p);
                let n = norm(d);
                if n < 3.0 || dot(d, dir) < n * 20f64.to_radians().cos() {
                    continue;
                }
                let along = c.e.iter().map(|ce| dot(*ce, dir).abs()).fold(0.0, f64::max);
                if along < 30f64.to_radians().cos() {
                    continue;
                }
                if best.is_none_or(|(_, bd)| n < bd) {
                    best = Some((k, n));
                }
            }
            if let Some((k, _)) = best {
                let key = if axis == 0 { (sign as i32, 0) } else { (0, sign as i32) };
                nodes.insert(key, k);
                used[k] = true;
            }
        }
    }
    let has_i = nodes.contains_key(&(1, 0)) || nodes.contains_key(&(-1, 0));
    let has_j = nodes.contains_key(&(0, 1)) || nodes.contains_key(&(0, -1));
    if !has_i || !has_j {
        return None;
    }
    // the two first neighbours on one axis must be at similar distances (perspective changes the
    // spacing gradually: a ratio beyond 2 means one of them is not a grid neighbour)
    for (a, b) in [((1, 0), (-1, 0)), ((0, 1), (0, -1))] {
        if let (Some(&ka), Some(&kb)) = (nodes.get(&a), nodes.get(&b)) {
            let da = norm(sub(cands[ka].p, s.p));
            let db = norm(sub(cands[kb].p, s.p));
            if da > 2.0 * db || db > 2.0 * da {
                return None;
            }
        }
    }
    // grow by prediction: a FIFO of nodes whose empty neighbour slots may now be predictable
    let mut queue: std::collections::VecDeque<(i32, i32)> = nodes.keys().copied().collect();
    let mut b = bounds(&nodes);
    while let Some((i, j)) = queue.pop_front() {
        let Some(&kn) = nodes.get(&(i, j)) else { continue };
        let p = cands[kn].p;
        for (di, dj) in [(1, 0), (-1, 0), (0, 1), (0, -1)] {
            let t = (i + di, j + dj);
            if nodes.contains_key(&t) {
                continue;
            }
            let step = if let Some(&ko) = nodes.get(&(i - di, j - dj)) {
                Some(sub(p, cands[ko].p))
            } else {
                let (pi, pj) = (dj, di); // perpendicular offset
                [(pi, pj), (-pi, -pj)].iter().find_map(|&(oi, oj)| {
                    let a = nodes.get(&(i + oi, j + oj))?;
                    let b = nodes.get(&(i + oi + di, j + oj + dj))?;
                    Some(sub(cands[*b].p, cands[*a].p))
                })
            };
            let Some(step) = step else { continue };
            let sn = norm(step);
            if sn < 3.0 {
                continue;
            }
            let pred = add(p, step);
            if let Some(k) = nearest(cands, buckets, &used, pred, 0.35 * sn, step) {
                nodes.insert(t, k);
                used[k] = true;
                b = (b.0.min(t.0), b.1.max(t.0), b.2.min(t.1), b.3.max(t.1));
                if b.1 - b.0 + 1 > max_dim + 2 || b.3 - b.2 + 1 > max_dim + 2 {
                    return None; // far larger than the pattern: not this board
                }
                queue.push_back(t);
                for (ei, ej) in [(1, 0), (-1, 0), (0, 1), (0, -1)] {
                    if nodes.contains_key(&(t.0 + ei, t.1 + ej)) {
                        queue.push_back((t.0 + ei, t.1 + ej));
                    }
                }
            }
        }
    }
    Some(nodes)
}

fn bounds(nodes: &Nodes) -> (i32, i32, i32, i32) {
    let mut b = (i32::MAX, i32::MIN, i32::MAX, i32::MIN);
    for &(i, j) in nodes.keys() {
        b.0 = b.0.min(i);
        b.1 = b.1.max(i);
        b.2 = b.2.min(j);
        b.3 = b.3.max(j);
    }
    b
}

fn to_grid(cands: &[Cand], nodes: &Nodes, cols: usize, rows: usize, raw: &Plane) -> Option<Grid> {
    let (imin, imax, jmin, jmax) = bounds(nodes);
    // every fully populated cols × rows window (either way round) of the grown grid; spurious
    // junctions just outside the board (frame, background) may have been attached to its border
    let mut shapes = vec![(cols as i32, rows as i32)];
    if cols != rows {
        shapes.push((rows as i32, cols as i32));
    }
    for (wi, wj) in shapes {
        for i0 in imin..=imax - wi + 1 {
            for j0 in jmin..=jmax - wj + 1 {
                let full = (i0..i0 + wi).all(|i| (j0..j0 + wj).all(|j| nodes.contains_key(&(i, j))));
                if !full {
                    continue;
                }
                if let Some(g) = window_grid(cands, nodes, (i0, j0), (wi as usize, wj as usize), raw) {
                    return Some(g);
                }
            }
        }
    }
    None
}

fn window_grid(cands: &[Cand], nodes: &Nodes, origin: (i32, i32), size: (usize, usize), raw: &Plane) -> Option<Grid> {
    let (imin, jmin) = origin;
    let (ni, nj) = size;
    let mut p = vec![[0.0; 2]; ni * nj];
    let mut idx = vec![0usize; ni * nj];
    for (&(i, j), &k) in nodes {
        if i < imin || j < jmin || i >= imin + ni as i32 || j >= jmin + nj as i32 {
            continue;
        }
        let g = (j - jmin) as usize * ni + (i - imin) as usize;
        p[g] = cands[k].p;
        idx[g] = k;
    }
    let grid = Grid { ni, nj, p };
    // the grid must not fold: consecutive cells keep the orientation of the first one
    let sign0 = cross(sub(grid.at(1, 0), grid.at(0, 0)), sub(grid.at(0, 1), grid.at(0, 0))).signum();
    for j in 0..nj - 1 {
        for i in 0..ni - 1 {
            let c = cross(sub(grid.at(i + 1, j), grid.at(i, j)), sub(grid.at(i, j + 1), grid.at(i, j)));
            if c.signum() != sign0 || c == 0.0 {
                return None;
            }
        }
    }
    // dark sectors alternate: polarity = sign of (α β) where dark = α u + β v in local grid axes
    let mut pol0 = 0.0;
    for j in 0..nj {
        for i in 0..ni {
            let u =
                if i + 1 < ni { sub(grid.at(i + 1, j), grid.at(i, j)) } else { sub(grid.at(i, j), grid.at(i - 1, j)) };
            let v =
                if j + 1 < nj { sub(grid.at(i, j + 1), grid.at(i, j)) } else { sub(grid.at(i, j), grid.at(i, j - 1)) };
            let d = cands[idx[j * ni + i]].dark;
            let det = cross(u, v);
            let alpha = cross(d, v) / det;
            let beta = cross(u, d) / det;
            let pol = (alpha * beta).signum() * if (i + j) % 2 == 0 { 1.0 } else { -1.0 };
            if i == 0 && j == 0 {
                pol0 = pol;
            } else if pol != pol0 {
                return None;
            }
        }
    }
    // beyond every border corner: half a step must be inside the image (every border square at
    // least half visible, else the board is cut by the image border), and one step must not be a
    // further row of X-junctions (else the board is larger than the pattern).
    // A few junctions there are tolerated (up to half a border): a board frame or the background
    // can make isolated X-like patterns next to the board's edge.
    let mut borders: Vec<Vec<([f64; 2], [f64; 2])>> = vec![Vec::new(); 4];
    for i in 0..ni {
        borders[0].push((grid.at(i, 0), grid.at(i, 1)));
        borders[1].push((grid.at(i, nj - 1), grid.at(i, nj - 2)));
    }
    for j in 0..nj {
        borders[2].push((grid.at(0, j), grid.at(1, j)));
        borders[3].push((grid.at(ni - 1, j), grid.at(ni - 2, j)));
    }
    for border in &borders {
        let mut hits = 0;
        for (edge, inner) in border {
            let step = sub(*edge, *inner);
            let q = add(*edge, step);
            let half = add(*edge, [0.5 * step[0], 0.5 * step[1]]);
            let inside =
                |p: [f64; 2]| p[0] >= 0.0 && p[1] >= 0.0 && p[0] <= (raw.w - 1) as f64 && p[1] <= (raw.h - 1) as f64;
            if !inside(half) {
                return None;
            }
            if !inside(q) {
                continue;
            }
            let r = 0.3 * norm(step);
            if cands
                .iter()
                .any(|c| norm(sub(c.p, q)) < r && c.e.iter().any(|e| dot(*e, step).abs() > 0.85 * norm(step)))
            {
                hits += 1;
            }
        }
        if 2 * hits > border.len() {
            return None;
        }
    }
    Some(grid)
}

/// Mean grey of the quadrilateral cell between grid corners (i, j) and (i+1, j+1), sampled at its
/// centre region.
fn cell_mean(grid: &Grid, img: &Plane, i: usize, j: usize) -> f64 {
    let (a, b, c, d) = (grid.at(i, j), grid.at(i + 1, j), grid.at(i + 1, j + 1), grid.at(i, j + 1));
    let mut acc = 0.0;
    let mut n = 0.0;
    for s in [0.35, 0.5, 0.65] {
        for t in [0.35, 0.5, 0.65] {
            let x = (1.0 - s) * (1.0 - t) * a[0] + s * (1.0 - t) * b[0] + s * t * c[0] + (1.0 - s) * t * d[0];
            let y = (1.0 - s) * (1.0 - t) * a[1] + s * (1.0 - t) * b[1] + s * t * c[1] + (1.0 - s) * t * d[1];
            acc += img.sample(x, y);
            n += 1.0;
        }
    }
    acc / n
}

fn order_opencv(grid: &Grid, img: &Plane, cols: usize, rows: usize) -> Vec<[f64; 2]> {
    let (ni, nj) = (grid.ni, grid.nj);
    // is grid cell (0,0) dark? Compare with a neighbouring cell, which has the other colour.
    let m00 = cell_mean(grid, img, 0, 0);
    let m_other = if ni >= 3 {
        cell_mean(grid, img, 1, 0)
    } else if nj >= 3 {
        cell_mean(grid, img, 0, 1)
    } else {
        // a 2×2 pattern has a single inner cell: compare it with the grey at the four corners
        // (each on a dark/bright junction, so at mid-grey)
        (0..4).map(|k| grid.p[k]).map(|p| img.sample(p[0], p[1])).sum::<f64>() / 4.0
    };
    let cell00_dark = m00 < m_other;
    let colours_decide = (cols % 2) != (rows % 2) || cols == rows;
    // (black start, first row above the last, −x0, −y0): larger is preferred
    type Key = (bool, bool, f64, f64);
    let mut best: Option<(Key, Vec<[f64; 2]>)> = None;
    for along_i in [true, false] {
        let (n_row, n_rows) = if along_i { (ni, nj) } else { (nj, ni) };
        if n_row != cols || n_rows != rows {
            continue;
        }
        for flip_a in [false, true] {
            for flip_b in [false, true] {
                let get = |r: usize, c: usize| {
                    let a = if flip_a { n_row - 1 - c } else { c };
                    let b = if flip_b { n_rows - 1 - r } else { r };
                    if along_i { grid.at(a, b) } else { grid.at(b, a) }
                };
                let p0 = get(0, 0);
                if cross(sub(get(0, 1), p0), sub(get(1, 0), p0)) <= 0.0 {
                    continue; // rows must advance clockwise on screen
                }
                let (ca, cb) = (if flip_a { n_row - 2 } else { 0 }, if flip_b { n_rows - 2 } else { 0 });
                let dark = cell00_dark == ((ca + cb) % 2 == 0);
                let first_row_above = get(n_rows - 1, 0)[1] > p0[1];
                let key = (colours_decide && dark, first_row_above, -p0[0], -p0[1]);
                let better = match &best {
                    None => true,
                    Some((bk, _)) => {
                        (key.0, key.1).cmp(&(bk.0, bk.1)).then(key.2.total_cmp(&bk.2)).then(key.3.total_cmp(&bk.3))
                            == std::cmp::Ordering::Greater
                    }
                };
                if better {
                    let order =
                        (0..n_rows).flat_map(|r| (0..n_row).map(move |c| (r, c))).map(|(r, c)| get(r, c)).collect();
                    best = Some((key, order));
                }
            }
        }
    }
    best.map(|b| b.1).unwrap_or_default()
}

/// Gradient-orthogonality refinement (see [`refine_corners`]).
fn refine_corner_plane(img: &Plane, start: [f64; 2], half: usize, max_iterations: usize, eps: f64) -> Option<[f64; 2]> {
    let h = half as isize;
    let inv_h2 = 1.0 / (half * half) as f64;
    let mut c = start;
    // the window around c, one pixel wider on each side for the central differences; all its
    // samples share c's fractional offset (as OpenCV's getRectSubPix)
    let n = 2 * half + 3;
    let mut patch = vec![0f64; n * n];
    for _ in 0..max_iterations.max(1) {
        for (r, row) in patch.chunks_mut(n).enumerate() {
            let y = c[1] + r as f64 - (h + 1) as f64;
            for (q, v) in row.iter_mut().enumerate() {
                *v = img.sample(c[0] + q as f64 - (h + 1) as f64, y);
            }
        }
        let (mut a11, mut a12, mut a22, mut b1, mut b2) = (0.0, 0.0, 0.0, 0.0, 0.0);
        for dy in -h..=h {
            let r = (dy + h + 1) as usize;
            for dx in -h..=h {
                let q = (dx + h + 1) as usize;
                let (qx, qy) = (c[0] + dx as f64, c[1] + dy as f64);
                let gx = 0.5 * (patch[r * n + q + 1] - patch[r * n + q - 1]);
                let gy = 0.5 * (patch[(r + 1) * n + q] - patch[(r - 1) * n + q]);
                let w = (-((dx * dx + dy * dy) as f64) * inv_h2).exp();
                let (gxx, gxy, gyy) = (w * gx * gx, w * gx * gy, w * gy * gy);
                a11 += gxx;
                a12 += gxy;
                a22 += gyy;
                b1 += gxx * qx + gxy * qy;
                b2 += gxy * qx + gyy * qy;
            }
        }
        let det = a11 * a22 - a12 * a12;
        // a flat or single-edge window has a (near) singular structure tensor: no corner to refine
        if !(det.abs() > 1e-9 * (a11 + a22).powi(2)) || det == 0.0 {
            return None;
        }
        let nx = (a22 * b1 - a12 * b2) / det;
        let ny = (a11 * b2 - a12 * b1) / det;
        let moved = (nx - c[0]).hypot(ny - c[1]);
        c = [nx, ny];
        if !(c[0].is_finite() && c[1].is_finite()) || (c[0] - start[0]).hypot(c[1] - start[1]) > half as f64 {
            return None;
        }
        if moved < eps {
            break;
        }
    }
    Some(c)
}

/// Distance from every corner of a row-major `cols × rows` grid to its nearest grid neighbour.
fn neighbour_spacing(corners: &[[f64; 2]], cols: usize, rows: usize) -> Vec<f64> {
    let mut out = vec![f64::INFINITY; corners.len()];
    for r in 0..rows {
        for c in 0..cols {
            let k = r * cols + c;
            let mut d = f64::INFINITY;
            if c + 1 < cols {
                d = d.min(norm(sub(corners[k + 1], corners[k])));
            }
            if c > 0 {
                d = d.min(norm(sub(corners[k - 1], corners[k])));
            }
            if r + 1 < rows {
                d = d.min(norm(sub(corners[k + cols], corners[k])));
            }
            if r > 0 {
                d = d.min(norm(sub(corners[k - cols], corners[k])));
            }
            out[k] = d;
        }
    }
    out
}
