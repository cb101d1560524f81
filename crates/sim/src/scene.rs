//! The simulated world the camera looks at: a ground plane (D = 0) with a procedural texture, the
//! printed helipad at the NED origin, optional distractors, and the calibration prism of the
//! paper's Sec. 4.1.
//!
//! # Conventions
//! - Ground points are `(n, e)` in NED metres on the plane D = 0.
//! - A *decal* (marker, square, ring) has a local 2-D frame with `x` towards East and `y` towards
//!   North when its yaw is 0; a yaw ψ turns it clockwise seen from above (like a vehicle yaw), so
//!   its x axis points along NED `(−sin ψ, cos ψ)`.
//! - The helipad marker frame is the marker frame {t} of DESIGN.md (x East, y North, z up); its
//!   cell `(row, col)` has row 0 at the North edge and col 0 at the West edge, exactly as OpenCV's
//!   `generateImageMarker` draws row 0 at the image top, so a camera looking down with the image
//!   top North sees it upright.
//! - Albedos are linear reflectances in [0, 1] (white paper ≈ 0.85, black ink ≈ 0.04).
//! - The prism frame {p}: origin at the centre of its footprint on the ground, x along its length
//!   (NED `(cos ψ, sin ψ, 0)`), y along its width, z down; the box is
//!   `[−L/2, L/2] × [−W/2, W/2] × [−H, 0]`, the chessboard is printed on the top face z = −H.
//!
//! # Texture
//! The ground albedo is a continuous function of the ground point, evaluated analytically per
//! sample and deterministic from the seed: two materials (grass-like, darker and finer;
//! asphalt/dirt-like, brighter) blended by a 25 m-scale noise, each a sum of value-noise octaves,
//! plus random dark and bright blobs (one chance per 3 m cell), thin dark cracks along a noise
//! level set, and clutter (sticks and stones, one chance per 1 m cell). Features finer than the
//! sample footprint are faded to their mean (octaves) or widened to the footprint (edges), which is
//! the renderer's anti-aliasing for the texture.

use std::ops::ControlFlow;

use serde::{Deserialize, Serialize};
use touchdown_vision::dictionary::{Dictionary, DictionaryError};

/// Ground texture parameters (TOML `[scene.ground]`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GroundConfig {
    /// Procedural texture on (true) or a uniform ground of `mean_albedo` (false). Default true.
    pub textured: bool,
    /// Mean ground albedo. Default 0.2 (grass ≈ 0.15–0.25, asphalt ≈ 0.1–0.3).
    pub mean_albedo: f64,
    /// Contrast multiplier of the noise octaves (0 = flat). Default 1.
    pub contrast: f64,
    /// Probability that a 3 m cell holds a dark or bright blob (0.2–0.9 m radius). Default 0.35.
    pub blob_probability: f64,
    /// Crack half-width as a fraction of the crack noise range (0 = no cracks). Default 0.012
    /// (lines of ≈2–5 cm).
    pub crack_width: f64,
    /// Probability that a 1 m cell holds a piece of clutter (stick or stone). Default 0.12.
    pub clutter_probability: f64,
}

impl Default for GroundConfig {
    fn default() -> Self {
        Self {
            textured: true,
            mean_albedo: 0.2,
            contrast: 1.0,
            blob_probability: 0.35,
            crack_width: 0.012,
            clutter_probability: 0.12,
        }
    }
}

/// The printed helipad at the NED origin (TOML `[scene.helipad]`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct HelipadConfig {
    /// Predefined dictionary name (as `touchdown_vision::dictionary`). Default `"5x5_1000"`.
    pub dictionary: String,
    /// Marker id. Default 68 (the paper).
    pub id: u32,
    /// Marker side including its black border (m). Default 1.0 (the paper's MS).
    pub size_m: f64,
    /// Width of the white quiet zone around the marker (m). Default 0.25 (≈1.75 cells of a 5×5
    /// marker, wider than OpenCV's sub-pixel refinement window at any useful range).
    pub quiet_zone_m: f64,
    /// Albedo of the white paper (quiet zone, white cells). Default 0.85.
    pub white_albedo: f64,
    /// Albedo of the black ink. Default 0.04.
    pub black_albedo: f64,
    /// Surrounding pad art: a dark 3.5 m square with a white ring (radius 1.45–1.6 m) and a white
    /// "H" north of the marker. Default false.
    pub pad_art: bool,
}

impl Default for HelipadConfig {
    fn default() -> Self {
        Self {
            dictionary: "5x5_1000".into(),
            id: 68,
            size_m: 1.0,
            quiet_zone_m: 0.25,
            white_albedo: 0.85,
            black_albedo: 0.04,
            pad_art: false,
        }
    }
}

/// A distractor on the ground (TOML `[[scene.distractors]]`, with `kind = "marker"` or `"square"`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum DistractorConfig {
    /// Another printed marker with a white quiet zone of 0.2 × its size.
    Marker {
        /// Predefined dictionary name.
        dictionary: String,
        /// Marker id.
        id: u32,
        /// Side including the black border (m).
        size_m: f64,
        /// Centre `[n, e]` (m).
        center_ne_m: [f64; 2],
        /// Yaw (degrees, see the module conventions).
        #[serde(default)]
        yaw_deg: f64,
    },
    /// A uniform square (e.g. a dark tarp or a manhole cover).
    Square {
        /// Side (m).
        size_m: f64,
        /// Centre `[n, e]` (m).
        center_ne_m: [f64; 2],
        /// Yaw (degrees).
        #[serde(default)]
        yaw_deg: f64,
        /// Albedo. Default 0.03 (black).
        #[serde(default = "default_square_albedo")]
        albedo: f64,
    },
}

fn default_square_albedo() -> f64 {
    0.03
}

/// The calibration target of Sec. 4.1 (TOML `[scene.calibration_target]`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PrismConfig {
    /// Centre of the footprint `[n, e]` on the ground (m). Default `[0, 5]`.
    pub center_ne_m: [f64; 2],
    /// Yaw of the prism's length axis from North (degrees). Default 0.
    pub yaw_deg: f64,
    /// Length, width, height (m). Default `[1.8, 1.2, 1.8]` (the paper).
    pub size_m: [f64; 3],
    /// Chessboard squares along the length. Default 9.
    pub squares_along_length: u32,
    /// Chessboard squares along the width. Default 6.
    pub squares_along_width: u32,
    /// Square side (m). Default 0.2.
    pub square_m: f64,
    /// Albedo of the side faces. Default 0.6.
    pub side_albedo: f64,
}

impl Default for PrismConfig {
    fn default() -> Self {
        Self {
            center_ne_m: [0.0, 5.0],
            yaw_deg: 0.0,
            size_m: [1.8, 1.2, 1.8],
            squares_along_length: 9,
            squares_along_width: 6,
            square_m: 0.2,
            side_albedo: 0.6,
        }
    }
}

/// Lighting: a sun plus sky ambient. Surfaces facing up receive irradiance 1, so the radiance of
/// the ground equals its albedo.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LightConfig {
    /// Sun elevation above the horizon (degrees). Default 55.
    pub sun_elevation_deg: f64,
    /// Sun azimuth from North towards East (degrees). Default 135 (south-east).
    pub sun_azimuth_deg: f64,
    /// Fraction of the up-facing irradiance that comes from the sky (diffuse). Default 0.35.
    pub ambient_fraction: f64,
    /// Radiance of the sky (white diffuse surface = 1). Default 1.0.
    pub sky_radiance: f64,
}

impl Default for LightConfig {
    fn default() -> Self {
        Self { sun_elevation_deg: 55.0, sun_azimuth_deg: 135.0, ambient_fraction: 0.35, sky_radiance: 1.0 }
    }
}

/// The whole scene (TOML `[scene]`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct SceneConfig {
    /// Ground texture.
    pub ground: GroundConfig,
    /// The helipad at the NED origin.
    pub helipad: HelipadConfig,
    /// Distractors. Default none.
    pub distractors: Vec<DistractorConfig>,
    /// The calibration prism; default none (the calibration experiment adds it).
    pub calibration_target: Option<PrismConfig>,
    /// Lighting.
    pub light: LightConfig,
}

/// Why a scene cannot be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SceneError {
    /// A number is NaN or infinite.
    #[error("scene configuration: `{field}` is not finite ({value})")]
    NotFinite {
        /// The field.
        field: &'static str,
        /// Its value.
        value: f64,
    },
    /// A number is out of its range.
    #[error("scene configuration: `{field}` = {value} is out of range ({expected})")]
    OutOfRange {
        /// The field.
        field: &'static str,
        /// Its value.
        value: f64,
        /// What is expected.
        expected: &'static str,
    },
    /// The dictionary is unknown.
    #[error(transparent)]
    Dictionary(#[from] DictionaryError),
    /// The id is not in the dictionary.
    #[error("marker id {id} is not in dictionary {dictionary} ({len} markers)")]
    UnknownId {
        /// The dictionary.
        dictionary: String,
        /// The id.
        id: u32,
        /// Its number of markers.
        len: usize,
    },
    /// The chessboard does not fit on the prism's top face.
    #[error("chessboard of {cols}×{rows} squares of {square_m} m does not fit the {length_m}×{width_m} m top face")]
    ChessboardTooLarge {
        /// Squares along the length.
        cols: u32,
        /// Squares along the width.
        rows: u32,
        /// Square side (m).
        square_m: f64,
        /// Face length (m).
        length_m: f64,
        /// Face width (m).
        width_m: f64,
    },
}

/// An axis-aligned box on the ground `[n0, n1] × [e0, e1]` (m): a sample's footprint.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct GroundBox {
    /// Smallest north (m).
    pub n0: f64,
    /// Largest north (m).
    pub n1: f64,
    /// Smallest east (m).
    pub e0: f64,
    /// Largest east (m).
    pub e1: f64,
}

/// What a region of a surface looks like.
#[derive(Copy, Clone, Debug, PartialEq)]
pub enum Coverage {
    /// Not touched by the pattern: look underneath.
    Outside,
    /// Entirely inside one uniform part of the pattern, of this albedo.
    Uniform(f32),
    /// The region straddles an edge: sample it finely.
    Edge,
}

/// A grid of cells, `white[row * cols + col]`, row 0 at local +y (North), col 0 at local −x (West).
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct CellGrid {
    cols: usize,
    rows: usize,
    cell_m: f64,
    white: Vec<bool>,
    white_albedo: f32,
    black_albedo: f32,
}

impl CellGrid {
    fn half_x(&self) -> f64 {
        self.cols as f64 * self.cell_m / 2.0
    }
    fn half_y(&self) -> f64 {
        self.rows as f64 * self.cell_m / 2.0
    }
    /// The cell `(row, col)` of a local point, clamped to the grid (`floor_i64` rather than
    /// `f64::floor`, a libm call on baseline x86-64: the same integer for every input, NaN → 0
    /// and ±∞ → the clamp).
    #[inline]
    fn cell_of(&self, x: f64, y: f64) -> (usize, usize) {
        let c = floor_i64((x + self.half_x()) / self.cell_m).clamp(0, self.cols as i64 - 1) as usize;
        let r = floor_i64((self.half_y() - y) / self.cell_m).clamp(0, self.rows as i64 - 1) as usize;
        (r, c)
    }
    fn albedo(&self, r: usize, c: usize) -> f32 {
        if self.white.get(r * self.cols + c).copied().unwrap_or(false) { self.white_albedo } else { self.black_albedo }
    }
    fn sample(&self, x: f64, y: f64) -> Option<f32> {
        if x.abs() > self.half_x() || y.abs() > self.half_y() {
            return None;
        }
        let (r, c) = self.cell_of(x, y);
        Some(self.albedo(r, c))
    }
    /// Coverage of the local box `[x0, x1] × [y0, y1]`.
    fn coverage(&self, x0: f64, x1: f64, y0: f64, y1: f64) -> Coverage {
        let (hx, hy) = (self.half_x(), self.half_y());
        if x1 < -hx || x0 > hx || y1 < -hy || y0 > hy {
            return Coverage::Outside;
        }
        if x0 < -hx || x1 > hx || y0 < -hy || y1 > hy {
            return Coverage::Edge;
        }
        let (r0, c0) = self.cell_of(x0, y1);
        let (r1, c1) = self.cell_of(x1, y0);
        let a = self.albedo(r0, c0);
        for r in r0..=r1 {
            for c in c0..=c1 {
                if self.albedo(r, c) != a {
                    return Coverage::Edge;
                }
            }
        }
        Coverage::Uniform(a)
    }
}

#[derive(Clone, Debug, PartialEq)]
enum Shape {
    Cells(CellGrid),
    Rect { half_x: f64, half_y: f64, albedo: f32 },
    Ring { r_in: f64, r_out: f64, albedo: f32 },
}

/// A decal's bounding rectangle: `|x| ≤ half_x`, `|y| ≤ half_y` in its frame, the local point of
/// a ground point `(n, e)` being `x = (n − c_n)·ex_n + (e − c_e)·ex_e`, `y` likewise with `ey`.
#[derive(Copy, Clone, Debug, PartialEq)]
pub(crate) struct DecalRect {
    /// Centre `[n, e]` (m).
    pub(crate) center_ne: [f64; 2],
    /// Local x axis in `(n, e)`.
    pub(crate) ex: [f64; 2],
    /// Local y axis in `(n, e)`.
    pub(crate) ey: [f64; 2],
    /// Half extent along local x (m).
    pub(crate) half_x: f64,
    /// Half extent along local y (m).
    pub(crate) half_y: f64,
}

/// A flat pattern lying on the ground.
#[derive(Clone, Debug, PartialEq)]
struct Decal {
    center_n: f64,
    center_e: f64,
    /// Local x axis in (n, e).
    ex: (f64, f64),
    /// Local y axis in (n, e).
    ey: (f64, f64),
    /// Radius of a circle (about the centre) containing the shape (m).
    bound_m: f64,
    shape: Shape,
}

impl Decal {
    fn new(center_ne: [f64; 2], yaw_rad: f64, shape: Shape) -> Self {
        let (s, c) = yaw_rad.sin_cos();
        let bound_m = match &shape {
            Shape::Cells(g) => g.half_x().hypot(g.half_y()),
            Shape::Rect { half_x, half_y, .. } => half_x.hypot(*half_y),
            Shape::Ring { r_out, .. } => *r_out,
        };
        Self { center_n: center_ne[0], center_e: center_ne[1], ex: (-s, c), ey: (c, s), bound_m, shape }
    }
    /// Half extents (m) of the shape's bounding rectangle along its local x and y axes.
    fn half_extents(&self) -> (f64, f64) {
        match &self.shape {
            Shape::Cells(g) => (g.half_x(), g.half_y()),
            Shape::Rect { half_x, half_y, .. } => (*half_x, *half_y),
            Shape::Ring { r_out, .. } => (*r_out, *r_out),
        }
    }
    fn local(&self, n: f64, e: f64) -> (f64, f64) {
        let (dn, de) = (n - self.center_n, e - self.center_e);
        (dn * self.ex.0 + de * self.ex.1, dn * self.ey.0 + de * self.ey.1)
    }
    fn sample(&self, n: f64, e: f64) -> Option<f32> {
        let (x, y) = self.local(n, e);
        match &self.shape {
            Shape::Cells(g) => g.sample(x, y),
            Shape::Rect { half_x, half_y, albedo } => (x.abs() <= *half_x && y.abs() <= *half_y).then_some(*albedo),
            Shape::Ring { r_in, r_out, albedo } => {
                let r = x.hypot(y);
                (r >= *r_in && r <= *r_out).then_some(*albedo)
            }
        }
    }
    fn coverage(&self, b: &GroundBox) -> Coverage {
        let (cn, ce) = ((b.n0 + b.n1) / 2.0, (b.e0 + b.e1) / 2.0);
        let (hn, he) = ((b.n1 - b.n0) / 2.0, (b.e1 - b.e0) / 2.0);
        let (dn, de) = (cn - self.center_n, ce - self.center_e);
        // quick reject with the bounding circle
        if dn.abs() - hn > self.bound_m || de.abs() - he > self.bound_m {
            return Coverage::Outside;
        }
        let (x, y) = self.local(cn, ce);
        // half extents of the box in the local frame (axis-aligned hull of the rotated box)
        let hx = hn * self.ex.0.abs() + he * self.ex.1.abs();
        let hy = hn * self.ey.0.abs() + he * self.ey.1.abs();
        let (x0, x1, y0, y1) = (x - hx, x + hx, y - hy, y + hy);
        match &self.shape {
            Shape::Cells(g) => g.coverage(x0, x1, y0, y1),
            Shape::Rect { half_x, half_y, albedo } => {
                if x1 < -half_x || x0 > *half_x || y1 < -half_y || y0 > *half_y {
                    Coverage::Outside
                } else if x0 >= -half_x && x1 <= *half_x && y0 >= -half_y && y1 <= *half_y {
                    Coverage::Uniform(*albedo)
                } else {
                    Coverage::Edge
                }
            }
            Shape::Ring { r_in, r_out, albedo } => {
                let dx = (x0.abs().min(x1.abs())) * if x0 * x1 <= 0.0 { 0.0 } else { 1.0 };
                let dy = (y0.abs().min(y1.abs())) * if y0 * y1 <= 0.0 { 0.0 } else { 1.0 };
                let rmin = dx.hypot(dy);
                let rmax = x0.abs().max(x1.abs()).hypot(y0.abs().max(y1.abs()));
                if rmax < *r_in || rmin > *r_out {
                    Coverage::Outside
                } else if rmin >= *r_in && rmax <= *r_out {
                    Coverage::Uniform(*albedo)
                } else {
                    Coverage::Edge
                }
            }
        }
    }
}

/// The calibration prism, resolved.
#[derive(Clone, Debug, PartialEq)]
pub struct Prism {
    /// Footprint centre `[n, e]` (m).
    pub center_ne_m: [f64; 2],
    /// cos and sin of the yaw.
    cos_sin_yaw: (f64, f64),
    /// Half length, half width, height (m).
    pub half_length_m: f64,
    /// Half width (m).
    pub half_width_m: f64,
    /// Height (m).
    pub height_m: f64,
    board: CellGrid,
    side_albedo: f32,
}

/// Which face of the prism a ray hits (in the prism frame {p}).
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub enum PrismFace {
    /// z = −H, the chessboard.
    Top,
    /// x = +L/2.
    Front,
    /// x = −L/2.
    Back,
    /// y = +W/2.
    Right,
    /// y = −W/2.
    Left,
    /// z = 0 (only seen from inside).
    Bottom,
}

impl Prism {
    /// NED → prism-frame coordinates of a point.
    pub fn to_local(&self, p_ned: [f64; 3]) -> [f64; 3] {
        let (c, s) = self.cos_sin_yaw;
        let (dn, de) = (p_ned[0] - self.center_ne_m[0], p_ned[1] - self.center_ne_m[1]);
        [c * dn + s * de, -s * dn + c * de, p_ned[2]]
    }
    /// NED → prism-frame components of a direction.
    pub fn dir_to_local(&self, d_ned: [f64; 3]) -> [f64; 3] {
        let (c, s) = self.cos_sin_yaw;
        [c * d_ned[0] + s * d_ned[1], -s * d_ned[0] + c * d_ned[1], d_ned[2]]
    }
    /// Prism-frame → NED coordinates of a point.
    pub fn to_ned(&self, p: [f64; 3]) -> [f64; 3] {
        let (c, s) = self.cos_sin_yaw;
        [self.center_ne_m[0] + c * p[0] - s * p[1], self.center_ne_m[1] + s * p[0] + c * p[1], p[2]]
    }
    /// The outward unit normal of a face in NED.
    pub fn normal_ned(&self, face: PrismFace) -> [f64; 3] {
        let local = match face {
            PrismFace::Top => [0.0, 0.0, -1.0],
            PrismFace::Bottom => [0.0, 0.0, 1.0],
            PrismFace::Front => [1.0, 0.0, 0.0],
            PrismFace::Back => [-1.0, 0.0, 0.0],
            PrismFace::Right => [0.0, 1.0, 0.0],
            PrismFace::Left => [0.0, -1.0, 0.0],
        };
        let (c, s) = self.cos_sin_yaw;
        [c * local[0] - s * local[1], s * local[0] + c * local[1], local[2]]
    }
    /// Ray–box intersection in the prism frame: the entry distance and face, or — for an origin
    /// inside the box — `Some((exit distance, face))` flagged by `inside = true`.
    pub(crate) fn intersect_local(&self, o: [f64; 3], d: [f64; 3]) -> Option<(f64, PrismFace, bool)> {
        let lo = [-self.half_length_m, -self.half_width_m, -self.height_m];
        let hi = [self.half_length_m, self.half_width_m, 0.0];
        let faces = [
            (PrismFace::Back, PrismFace::Front),
            (PrismFace::Left, PrismFace::Right),
            (PrismFace::Top, PrismFace::Bottom),
        ];
        let mut t_near = f64::NEG_INFINITY;
        let mut t_far = f64::INFINITY;
        let mut f_near = PrismFace::Top;
        let mut f_far = PrismFace::Bottom;
        for k in 0..3 {
            if d[k] == 0.0 {
                if o[k] < lo[k] || o[k] > hi[k] {
                    return None;
                }
                continue;
            }
            let inv = 1.0 / d[k];
            let (mut t0, mut t1) = ((lo[k] - o[k]) * inv, (hi[k] - o[k]) * inv);
            let (mut fa, mut fb) = faces[k];
            if t0 > t1 {
                std::mem::swap(&mut t0, &mut t1);
                std::mem::swap(&mut fa, &mut fb);
            }
            if t0 > t_near {
                t_near = t0;
                f_near = fa;
            }
            if t1 < t_far {
                t_far = t1;
                f_far = fb;
            }
        }
        if t_near > t_far || t_far <= 0.0 {
            return None;
        }
        if t_near > 0.0 { Some((t_near, f_near, false)) } else { Some((t_far, f_far, true)) }
    }
    /// Albedo of a point on the top face (prism-frame x, y), or the side albedo.
    pub(crate) fn face_albedo(&self, face: PrismFace, p_local: [f64; 2]) -> f32 {
        match face {
            PrismFace::Top => self.board.sample(p_local[1], -p_local[0]).unwrap_or(self.side_albedo),
            _ => self.side_albedo,
        }
    }
    /// Coverage of the top-face box `[x0, x1] × [y0, y1]` (prism-frame coordinates).
    pub(crate) fn top_coverage(&self, x0: f64, x1: f64, y0: f64, y1: f64) -> Coverage {
        // The board grid's local frame: its x is the prism y, its y is −(prism x), so that board
        // row 0 lies at prism x = −L/2.
        match self.board.coverage(y0, y1, -x1, -x0) {
            Coverage::Outside => Coverage::Uniform(self.side_albedo),
            c => c,
        }
    }
    /// The chessboard's inner corners in NED, row-major: corner `(i, j)` (i along the length,
    /// j along the width, both from 0) at prism-frame `(−L_b/2 + (i+1)·s, −W_b/2 + (j+1)·s, −H)`
    /// where `L_b × W_b` is the board size; index `j · (cols − 1) + i`. This is OpenCV's object
    /// point grid `(i·s, j·s, 0)` in a board frame at the first corner with x along the prism
    /// length, y along its width and z down (into the board).
    pub fn chessboard_corners_ned(&self) -> Vec<[f64; 3]> {
        let s = self.board.cell_m;
        let (cols, rows) = (self.board.rows, self.board.cols); // along length, along width
        let (hl, hw) = (cols as f64 * s / 2.0, rows as f64 * s / 2.0);
        let mut out = Vec::with_capacity((cols - 1) * (rows - 1));
        for j in 1..rows {
            for i in 1..cols {
                out.push(self.to_ned([-hl + i as f64 * s, -hw + j as f64 * s, -self.height_m]));
            }
        }
        out
    }
    /// Inner corners along the length and along the width (8 × 5 by default).
    pub fn chessboard_inner_corners(&self) -> (usize, usize) {
        (self.board.rows - 1, self.board.cols - 1)
    }
}

/// A scene resolved from its configuration and a seed: everything the renderer needs.
#[derive(Clone, Debug, PartialEq)]
pub struct Scene {
    config: SceneConfig,
    /// Ground patterns, topmost first.
    decals: Vec<Decal>,
    /// Box `[n0, n1, e0, e1]` containing every decal (quick reject for texture-only samples).
    decal_bounds: [f64; 4],
    texture: Texture,
    prism: Option<Prism>,
    /// Irradiance factor of each prism face (ground = 1), indexed like [`PrismFace`].
    face_light: [f32; 6],
    marker_half_m: f64,
}

fn marker_grid(dictionary: &str, id: u32, size_m: f64, white: f32, black: f32) -> Result<CellGrid, SceneError> {
    let dict = Dictionary::predefined(dictionary)?;
    if id as usize >= dict.len() {
        return Err(SceneError::UnknownId { dictionary: dictionary.to_string(), id, len: dict.len() });
    }
    let n = dict.marker_size();
    let cells = n + 2;
    let mut bits = vec![false; cells * cells];
    for r in 0..n {
        for c in 0..n {
            bits[(r + 1) * cells + c + 1] = dict.bit(id, r, c).unwrap_or(false);
        }
    }
    Ok(CellGrid {
        cols: cells,
        rows: cells,
        cell_m: size_m / cells as f64,
        white: bits,
        white_albedo: white,
        black_albedo: black,
    })
}

fn check_finite(field: &'static str, v: f64) -> Result<(), SceneError> {
    if v.is_finite() { Ok(()) } else { Err(SceneError::NotFinite { field, value: v }) }
}
fn check_range(field: &'static str, v: f64, ok: bool, expected: &'static str) -> Result<(), SceneError> {
    check_finite(field, v)?;
    if ok { Ok(()) } else { Err(SceneError::OutOfRange { field, value: v, expected }) }
}
fn check_albedo(field: &'static str, v: f64) -> Result<(), SceneError> {
    check_range(field, v, (0.0..=1.0).contains(&v), "an albedo in [0, 1]")
}

impl Scene {
    /// Builds and validates a scene; `seed` fixes the ground texture.
    pub fn new(config: &SceneConfig, seed: u64) -> Result<Self, SceneError> {
        let g = &config.ground;
        check_albedo("ground.mean_albedo", g.mean_albedo)?;
        check_range("ground.contrast", g.contrast, g.contrast >= 0.0, ">= 0")?;
        check_range(
            "ground.blob_probability",
            g.blob_probability,
            (0.0..=1.0).contains(&g.blob_probability),
            "[0, 1]",
        )?;
        check_range("ground.crack_width", g.crack_width, (0.0..=0.5).contains(&g.crack_width), "[0, 0.5]")?;
        check_range(
            "ground.clutter_probability",
            g.clutter_probability,
            (0.0..=1.0).contains(&g.clutter_probability),
            "[0, 1]",
        )?;
        let h = &config.helipad;
        check_range("helipad.size_m", h.size_m, h.size_m > 0.0, "> 0")?;
        check_range("helipad.quiet_zone_m", h.quiet_zone_m, h.quiet_zone_m >= 0.0, ">= 0")?;
        check_albedo("helipad.white_albedo", h.white_albedo)?;
        check_albedo("helipad.black_albedo", h.black_albedo)?;
        let l = &config.light;
        check_range(
            "light.sun_elevation_deg",
            l.sun_elevation_deg,
            l.sun_elevation_deg > 0.0 && l.sun_elevation_deg <= 90.0,
            "(0, 90]",
        )?;
        check_finite("light.sun_azimuth_deg", l.sun_azimuth_deg)?;
        check_range("light.ambient_fraction", l.ambient_fraction, (0.0..=1.0).contains(&l.ambient_fraction), "[0, 1]")?;
        check_range("light.sky_radiance", l.sky_radiance, l.sky_radiance >= 0.0, ">= 0")?;

        let (white, black) = (h.white_albedo as f32, h.black_albedo as f32);
        let mut decals = Vec::new();
        let marker = marker_grid(&h.dictionary, h.id, h.size_m, white, black)?;
        let half = h.size_m / 2.0;
        decals.push(Decal::new([0.0, 0.0], 0.0, Shape::Cells(marker)));
        let qz = half + h.quiet_zone_m;
        decals.push(Decal::new([0.0, 0.0], 0.0, Shape::Rect { half_x: qz, half_y: qz, albedo: white }));
        if h.pad_art {
            // the art scales with the marker (designed for 1 m): an H north of the quiet zone
            let k = h.size_m;
            let bar = |x0: f64, x1: f64, y0: f64, y1: f64| {
                Decal::new(
                    [(y0 + y1) / 2.0 * k, (x0 + x1) / 2.0 * k],
                    0.0,
                    Shape::Rect { half_x: (x1 - x0) / 2.0 * k, half_y: (y1 - y0) / 2.0 * k, albedo: white },
                )
            };
            let lift = h.quiet_zone_m - 0.25; // keep the H clear of a wider quiet zone
            decals.push(bar(-0.2, -0.12, 0.85 + lift, 1.35 + lift));
            decals.push(bar(0.12, 0.2, 0.85 + lift, 1.35 + lift));
            decals.push(bar(-0.12, 0.12, 1.06 + lift, 1.14 + lift));
            let r0 = (1.45 * k).max(qz * std::f64::consts::SQRT_2 + 0.1 * k).max((1.4 + lift) * k);
            decals.push(Decal::new([0.0, 0.0], 0.0, Shape::Ring { r_in: r0, r_out: r0 + 0.15 * k, albedo: white }));
            let pad = r0 + 0.3 * k;
            decals.push(Decal::new([0.0, 0.0], 0.0, Shape::Rect { half_x: pad, half_y: pad, albedo: 0.12 }));
        }
        for d in &config.distractors {
            match d {
                DistractorConfig::Marker { dictionary, id, size_m, center_ne_m, yaw_deg } => {
                    check_range("distractors.size_m", *size_m, *size_m > 0.0, "> 0")?;
                    check_finite("distractors.center_ne_m", center_ne_m[0])?;
                    check_finite("distractors.center_ne_m", center_ne_m[1])?;
                    check_finite("distractors.yaw_deg", *yaw_deg)?;
                    let grid = marker_grid(dictionary, *id, *size_m, white, black)?;
                    let yaw = yaw_deg.to_radians();
                    decals.push(Decal::new(*center_ne_m, yaw, Shape::Cells(grid)));
                    let q = size_m * 0.7;
                    decals.push(Decal::new(*center_ne_m, yaw, Shape::Rect { half_x: q, half_y: q, albedo: white }));
                }
                DistractorConfig::Square { size_m, center_ne_m, yaw_deg, albedo } => {
                    check_range("distractors.size_m", *size_m, *size_m > 0.0, "> 0")?;
                    check_finite("distractors.center_ne_m", center_ne_m[0])?;
                    check_finite("distractors.center_ne_m", center_ne_m[1])?;
                    check_finite("distractors.yaw_deg", *yaw_deg)?;
                    check_albedo("distractors.albedo", *albedo)?;
                    let s = size_m / 2.0;
                    decals.push(Decal::new(
                        *center_ne_m,
                        yaw_deg.to_radians(),
                        Shape::Rect { half_x: s, half_y: s, albedo: *albedo as f32 },
                    ));
                }
            }
        }
        let prism = match &config.calibration_target {
            None => None,
            Some(p) => Some(build_prism(p, white, black)?),
        };
        let sun = {
            let (se, ce) = l.sun_elevation_deg.to_radians().sin_cos();
            let (sa, ca) = l.sun_azimuth_deg.to_radians().sin_cos();
            [ce * ca, ce * sa, -se] // towards the sun, NED
        };
        let mut face_light = [1.0f32; 6];
        if let Some(p) = &prism {
            let up_sun = -sun[2];
            for (k, f) in [
                PrismFace::Top,
                PrismFace::Front,
                PrismFace::Back,
                PrismFace::Right,
                PrismFace::Left,
                PrismFace::Bottom,
            ]
            .into_iter()
            .enumerate()
            {
                let nrm = p.normal_ned(f);
                let cos = (nrm[0] * sun[0] + nrm[1] * sun[1] + nrm[2] * sun[2]).max(0.0);
                // irradiance relative to an up-facing surface: ambient scales with the visible sky
                // (half for a vertical face), the sun with the cosine
                let sky_view = (1.0 - nrm[2]) / 2.0;
                let e = l.ambient_fraction * sky_view + (1.0 - l.ambient_fraction) * cos / up_sun;
                face_light[k] = if f == PrismFace::Bottom { 0.0 } else { e as f32 };
            }
        }
        let mut decal_bounds = [f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY];
        for d in &decals {
            decal_bounds[0] = decal_bounds[0].min(d.center_n - d.bound_m);
            decal_bounds[1] = decal_bounds[1].max(d.center_n + d.bound_m);
            decal_bounds[2] = decal_bounds[2].min(d.center_e - d.bound_m);
            decal_bounds[3] = decal_bounds[3].max(d.center_e + d.bound_m);
        }
        Ok(Self {
            config: config.clone(),
            decals,
            decal_bounds,
            texture: Texture::new(g, seed),
            prism,
            face_light,
            marker_half_m: half,
        })
    }

    /// The configuration.
    pub fn config(&self) -> &SceneConfig {
        &self.config
    }
    /// The calibration prism, if any.
    pub fn prism(&self) -> Option<&Prism> {
        self.prism.as_ref()
    }
    /// The helipad marker's corners in NED (TL, TR, BR, BL as DESIGN: north-west first).
    pub fn marker_corners_ned(&self) -> [[f64; 3]; 4] {
        let h = self.marker_half_m;
        // marker (x, y) = (East, North)
        [[h, -h, 0.0], [h, h, 0.0], [-h, h, 0.0], [-h, -h, 0.0]]
    }
    /// Sky radiance.
    pub fn sky_radiance(&self) -> f32 {
        self.config.light.sky_radiance as f32
    }
    /// Irradiance factor of a prism face (ground = 1).
    pub fn face_light(&self, face: PrismFace) -> f32 {
        let k = match face {
            PrismFace::Top => 0,
            PrismFace::Front => 1,
            PrismFace::Back => 2,
            PrismFace::Right => 3,
            PrismFace::Left => 4,
            PrismFace::Bottom => 5,
        };
        self.face_light[k]
    }

    /// Ground albedo at a point, for a sample whose footprint is `footprint_m` wide (the texture
    /// fades detail finer than that).
    pub fn ground_albedo(&self, n: f64, e: f64, footprint_m: f64) -> f32 {
        self.decal_albedo(n, e).unwrap_or_else(|| self.texture.albedo(n, e, footprint_m))
    }

    /// [`Scene::ground_albedo`] with the texture's lattice cells remembered in `memo`: the same
    /// value, bit for bit.
    pub(crate) fn ground_albedo_memo(&self, n: f64, e: f64, footprint_m: f64, memo: &mut NoiseMemo) -> f32 {
        self.decal_albedo(n, e).unwrap_or_else(|| self.texture.albedo_memo(n, e, footprint_m, memo))
    }

    /// The albedo of the topmost decal at a point, `None` where no decal is.
    #[inline]
    fn decal_albedo(&self, n: f64, e: f64) -> Option<f32> {
        self.decals.iter().find_map(|d| {
            let near = (n - d.center_n).abs() <= d.bound_m && (e - d.center_e).abs() <= d.bound_m;
            if near { d.sample(n, e) } else { None }
        })
    }

    /// The ground texture alone (ignoring decals) at a point, for a footprint of `footprint_m`.
    pub fn texture_albedo(&self, n: f64, e: f64, footprint_m: f64) -> f32 {
        self.texture.albedo(n, e, footprint_m)
    }

    /// The smooth part of the texture (material blend and octaves) at a point for a footprint
    /// (m): [`Scene::texture_albedo`] is [`Scene::texture_finish`] of it.
    #[cfg(test)]
    pub(crate) fn texture_base(&self, n: f64, e: f64, footprint_m: f64) -> f64 {
        self.texture.base(n, e, footprint_m.max(1e-4))
    }

    /// The smooth part split by octave (see `Texture::base_parts`): `(α, g)` with
    /// `texture_base(p, fp) = α + Σ_k octave_weight(k, fp)·g_k` for the octaves `need`ed.
    /// `memo` remembers lattice cells between calls (the same values with a fresh one).
    pub(crate) fn texture_base_parts(
        &self,
        n: f64,
        e: f64,
        need: [bool; OCTAVES],
        memo: &mut NoiseMemo,
    ) -> (f64, [f64; OCTAVES]) {
        self.texture.base_parts(n, e, need, memo)
    }

    /// The texture's crack noise at a point (fp-independent; cracks where it is near 0);
    /// `memo` as for [`Scene::texture_base_parts`].
    pub(crate) fn texture_crack_noise(&self, n: f64, e: f64, memo: &mut NoiseMemo) -> f64 {
        self.texture.crack_noise_memo(n, e, memo)
    }

    /// `|crack noise|` from which on a footprint of `footprint_m` shows no crack; `None` when
    /// the texture has no cracks.
    pub(crate) fn texture_crack_reach(&self, footprint_m: f64) -> Option<f64> {
        self.texture.crack_reach(footprint_m.max(1e-4))
    }

    /// The crack parameters `(w, k)`: no crack shows where `|crack noise| ≥ w + max(k·fp, w/2)`
    /// (the reach of [`Scene::texture_crack_reach`]); `None` without cracks.
    pub(crate) fn texture_crack_params(&self) -> Option<(f64, f64)> {
        (self.texture.textured && self.texture.crack_w > 0.0)
            .then_some((self.texture.crack_w, 1.5 / CRACK_WAVELENGTH_M))
    }

    /// The texture's sharp terms (blobs, cracks, clutter) over a smooth albedo `base`, with the
    /// crack noise `crack_noise` when given (else evaluated): exactly [`Scene::texture_albedo`]
    /// when `base` and the noise are exact.
    pub(crate) fn texture_finish(&self, base: f64, n: f64, e: f64, footprint_m: f64, crack_noise: Option<f64>) -> f32 {
        if !self.texture.textured {
            return self.texture.mean as f32;
        }
        self.texture.finish(base, n, e, footprint_m.max(1e-4), crack_noise)
    }

    /// Calls `f(n0, n1, e0, e1)` with a box around each blob and piece of clutter that can
    /// change the texture inside the ground box `b` for footprints up to `fp_max_m` (blobs
    /// first, then clutter; cells in increasing north, then east index), until `f` breaks;
    /// returns whether it did. A feature's box lies inside its own cell (3 m for blobs, 1 m for
    /// clutter, widened by 1 nm), whatever the footprint, and the cells visited are those that
    /// meet `b`.
    pub(crate) fn texture_sparse_features(
        &self,
        b: &GroundBox,
        fp_max_m: f64,
        f: impl FnMut(f64, f64, f64, f64) -> ControlFlow<()>,
    ) -> ControlFlow<()> {
        if self.texture.textured { self.texture.sparse_features(b, fp_max_m, f) } else { ControlFlow::Continue(()) }
    }

    /// The ground texture's identity, bit for bit (every parameter and the seed): scenes with the
    /// same key have the same texture function, so the renderer's baked texture tiles can be
    /// shared between them.
    pub(crate) fn texture_key(&self) -> [u64; 7] {
        // destructured field by field: a new texture parameter must be added here to compile
        let Texture { textured, mean, contrast, blob_p, crack_w, clutter_p, seed } = self.texture;
        [
            textured as u64,
            mean.to_bits(),
            contrast.to_bits(),
            blob_p.to_bits(),
            crack_w.to_bits(),
            clutter_p.to_bits(),
            seed,
        ]
    }

    /// True when the ground has a procedural texture (false: uniform albedo).
    pub fn is_textured(&self) -> bool {
        self.texture.textured
    }

    /// Each decal's bounding rectangle in its own frame (without the rectangles that lie inside
    /// another decal's of the same orientation): a ground box whose axis-aligned hull in a decal's
    /// frame misses that decal's rectangle gets [`Coverage::Outside`] from that decal, by the same
    /// test [`Scene::ground_coverage`] makes. So a box that misses every rectangle in its frame is
    /// texture only. Tighter than the square around each decal's bounding circle that the renderer
    /// used until session 5 (±1.06 m for the default ±0.75 m helipad, twice its area).
    pub(crate) fn decal_rects(&self) -> Vec<DecalRect> {
        let rects: Vec<DecalRect> = self
            .decals
            .iter()
            .map(|d| {
                let (half_x, half_y) = d.half_extents();
                DecalRect {
                    center_ne: [d.center_n, d.center_e],
                    ex: [d.ex.0, d.ex.1],
                    ey: [d.ey.0, d.ey.1],
                    half_x,
                    half_y,
                }
            })
            .collect();
        // a rectangle inside another one of the same centre and axes: the hull of a ground box is
        // the same in both frames, so missing the larger one means missing the smaller one
        let inside = |a: &DecalRect, b: &DecalRect| {
            a.center_ne == b.center_ne && a.ex == b.ex && a.ey == b.ey && a.half_x <= b.half_x && a.half_y <= b.half_y
        };
        let mut out = Vec::new();
        for (k, r) in rects.iter().enumerate() {
            // the first of two equal rectangles is kept
            let covered = rects.iter().enumerate().any(|(m, o)| m != k && inside(r, o) && (!inside(o, r) || m < k));
            if !covered {
                out.push(*r);
            }
        }
        out
    }

    /// Coverage of a ground box by the sharp patterns (decals): `Uniform` if one decal covers it
    /// uniformly, `Edge` if an edge of a decal may cross it, `Outside` if only texture is there.
    pub fn ground_coverage(&self, b: &GroundBox) -> Coverage {
        let [n0, n1, e0, e1] = self.decal_bounds;
        if b.n1 < n0 || b.n0 > n1 || b.e1 < e0 || b.e0 > e1 {
            return Coverage::Outside;
        }
        for d in &self.decals {
            match d.coverage(b) {
                Coverage::Outside => continue,
                c => return c,
            }
        }
        Coverage::Outside
    }
}

fn build_prism(p: &PrismConfig, white: f32, black: f32) -> Result<Prism, SceneError> {
    check_finite("calibration_target.center_ne_m", p.center_ne_m[0])?;
    check_finite("calibration_target.center_ne_m", p.center_ne_m[1])?;
    check_finite("calibration_target.yaw_deg", p.yaw_deg)?;
    for &s in &p.size_m {
        check_range("calibration_target.size_m", s, s > 0.0, "> 0")?;
    }
    check_range("calibration_target.square_m", p.square_m, p.square_m > 0.0, "> 0")?;
    check_albedo("calibration_target.side_albedo", p.side_albedo)?;
    let (cols, rows) = (p.squares_along_length, p.squares_along_width);
    let eps = 1e-9; // 9 × 0.2 is 1.8000000000000003 in floating point
    if cols < 2
        || rows < 2
        || cols > 64
        || rows > 64
        || cols as f64 * p.square_m > p.size_m[0] + eps
        || rows as f64 * p.square_m > p.size_m[1] + eps
    {
        return Err(SceneError::ChessboardTooLarge {
            cols,
            rows,
            square_m: p.square_m,
            length_m: p.size_m[0],
            width_m: p.size_m[1],
        });
    }
    // board grid frame: x along prism y (width, `cols_grid` = rows), y = −prism x; row 0 at
    // prism x = −L/2. Square (i along length, j along width) is black when i + j is even.
    let (gc, gr) = (rows as usize, cols as usize);
    let mut bits = vec![false; gc * gr];
    for r in 0..gr {
        for c in 0..gc {
            bits[r * gc + c] = (r + c) % 2 == 1;
        }
    }
    let board =
        CellGrid { cols: gc, rows: gr, cell_m: p.square_m, white: bits, white_albedo: white, black_albedo: black };
    Ok(Prism {
        center_ne_m: p.center_ne_m,
        cos_sin_yaw: (p.yaw_deg.to_radians().cos(), p.yaw_deg.to_radians().sin()),
        half_length_m: p.size_m[0] / 2.0,
        half_width_m: p.size_m[1] / 2.0,
        height_m: p.size_m[2],
        board,
        side_albedo: p.side_albedo as f32,
    })
}

/// The procedural ground texture (see the module docs).
#[derive(Clone, Debug, PartialEq)]
struct Texture {
    textured: bool,
    mean: f64,
    contrast: f64,
    blob_p: f64,
    crack_w: f64,
    clutter_p: f64,
    seed: u64,
}

#[inline]
fn mix64(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// Lattice hash: the two indices are spread by odd constants, combined with the seed, and mixed by
/// one multiply–xorshift round (enough to decorrelate neighbouring lattice values; the texture
/// needs no cryptographic quality, and it is the inner loop of the renderer).
#[inline]
fn hash2(ix: i64, iy: i64, seed: u64) -> u64 {
    hash_spread(spread_x(ix) ^ spread_y(iy) ^ seed)
}

/// Multiplier spreading the first lattice index of [`hash2`].
const HASH_X: u64 = 0x9E37_79B9_7F4A_7C15;
/// Multiplier spreading the second lattice index of [`hash2`].
const HASH_Y: u64 = 0xC2B2_AE3D_27D4_EB4F;

/// The first index spread: `spread_x(i + 1) = spread_x(i) + HASH_X` (wrapping), so a lattice
/// cell's four corners need two products, not eight.
#[inline]
fn spread_x(ix: i64) -> u64 {
    (ix as u64).wrapping_mul(HASH_X)
}
/// The second index spread (see [`spread_x`]).
#[inline]
fn spread_y(iy: i64) -> u64 {
    (iy as u64).wrapping_mul(HASH_Y)
}
/// The mixing round of [`hash2`] over the combined spread indices and seed.
#[inline]
fn hash_spread(mut z: u64) -> u64 {
    z = (z ^ (z >> 32)).wrapping_mul(0xD6E8_FEB8_6659_FD93);
    z ^ (z >> 29)
}

#[inline]
fn unit(h: u64) -> f64 {
    (h >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
}

/// `x.floor()` as an integer without a libm call (baseline x86-64 has no rounding instruction);
/// saturates far outside any scene (|x| > 9.2e18).
#[inline]
fn floor_i64(x: f64) -> i64 {
    let i = x as i64;
    if (i as f64) > x { i - 1 } else { i }
}

/// Value noise in [0, 1] with quintic interpolation (C² continuous), lattice spacing 1.
#[inline]
fn value_noise(x: f64, y: f64, seed: u64) -> f64 {
    let (ix, iy) = (floor_i64(x), floor_i64(y));
    noise_in_cell(x, y, ix, iy, &lattice_corners(ix, iy, seed))
}

/// [`value_noise`] remembering the lattice corners of the last cell in `memo` (`(ix, iy)` and
/// the corner values): the same value, without the four hashes when the cell is the last one.
#[inline]
fn value_noise_memo(x: f64, y: f64, seed: u64, memo: &mut Option<(i64, i64, [f64; 4])>) -> f64 {
    let (ix, iy) = (floor_i64(x), floor_i64(y));
    let corners = match memo {
        Some((jx, jy, c)) if *jx == ix && *jy == iy => *c,
        _ => {
            let c = lattice_corners(ix, iy, seed);
            *memo = Some((ix, iy, c));
            c
        }
    };
    noise_in_cell(x, y, ix, iy, &corners)
}

/// The lattice values `[(ix, iy), (ix+1, iy), (ix, iy+1), (ix+1, iy+1)]` of [`value_noise`].
#[inline]
fn lattice_corners(ix: i64, iy: i64, seed: u64) -> [f64; 4] {
    // hash2 of the four corners, the index products shared ((i + 1)·K = i·K + K, wrapping)
    let (x0, y0) = (spread_x(ix), spread_y(iy));
    let (x1, y1) = (x0.wrapping_add(HASH_X), y0.wrapping_add(HASH_Y));
    [
        unit(hash_spread(x0 ^ y0 ^ seed)),
        unit(hash_spread(x1 ^ y0 ^ seed)),
        unit(hash_spread(x0 ^ y1 ^ seed)),
        unit(hash_spread(x1 ^ y1 ^ seed)),
    ]
}

/// Quintic interpolation of a lattice cell's corner values at `(x, y)` in cell `(ix, iy)`.
#[inline]
fn noise_in_cell(x: f64, y: f64, ix: i64, iy: i64, corners: &[f64; 4]) -> f64 {
    let (fx, fy) = (ix as f64, iy as f64);
    let (tx, ty) = (x - fx, y - fy);
    let sx = tx * tx * tx * (tx * (tx * 6.0 - 15.0) + 10.0);
    let sy = ty * ty * ty * (ty * (ty * 6.0 - 15.0) + 10.0);
    let [a, b, c, d] = *corners;
    let top = a + (b - a) * sx;
    let bot = c + (d - c) * sx;
    top + (bot - top) * sy
}

/// The lattice cells last used by each noise of the texture (material blend, five octaves,
/// cracks), for a sequence of nearby points such as a row of texels: the same values as without
/// it, fewer hashes. Belongs to one caller (no shared state).
#[derive(Clone, Debug, Default)]
pub(crate) struct NoiseMemo {
    material: Option<(i64, i64, [f64; 4])>,
    octaves: [Option<(i64, i64, [f64; 4])>; OCTAVES],
    crack: Option<(i64, i64, [f64; 4])>,
}

/// Smooth step from 1 (x ≤ e0) to 0 (x ≥ e1), for e0 < e1.
#[inline]
fn fade_out(x: f64, e0: f64, e1: f64) -> f64 {
    let t = ((x - e0) / (e1 - e0)).clamp(0.0, 1.0);
    1.0 - t * t * (3.0 - 2.0 * t)
}

/// Weight of a detail of wavelength `lambda_m` for a sample footprint `fp` given as
/// `inv_2fp = 1 / (2 fp)`: 1 when it is resolved (wavelength ≥ 4 footprints), 0 when it would
/// alias (≤ 2 footprints), a smooth step between.
#[inline]
fn detail_weight(lambda_m: f64, inv_2fp: f64) -> f64 {
    let t = (lambda_m * inv_2fp - 1.0).clamp(0.0, 1.0);
    t * t * (3.0 - 2.0 * t)
}

impl Texture {
    fn new(g: &GroundConfig, seed: u64) -> Self {
        Self {
            textured: g.textured,
            mean: g.mean_albedo,
            contrast: g.contrast,
            blob_p: g.blob_probability,
            crack_w: g.crack_width,
            clutter_p: g.clutter_probability,
            seed: mix64(seed ^ 0x7E47_0BE5_5EED_0001),
        }
    }

    fn albedo(&self, n: f64, e: f64, footprint_m: f64) -> f32 {
        if !self.textured {
            return self.mean as f32;
        }
        let fp = footprint_m.max(1e-4);
        self.finish(self.base(n, e, fp), n, e, fp, None)
    }

    /// [`Texture::albedo`] with the lattice cells of its noises remembered in `memo` (the same
    /// value, bit for bit, with any memo: `value_noise_memo` is `value_noise`; fewer hashes for
    /// a sequence of nearby points such as the samples of a supersampled pixel).
    fn albedo_memo(&self, n: f64, e: f64, footprint_m: f64, memo: &mut NoiseMemo) -> f32 {
        if !self.textured {
            return self.mean as f32;
        }
        let fp = footprint_m.max(1e-4);
        let NoiseMemo { material, octaves, crack } = memo;
        let base = self.base_with(n, e, fp, |k, x, y, seed| match k {
            0 => value_noise_memo(x, y, seed, material),
            k => value_noise_memo(x, y, seed, &mut octaves[(k - 1).min(OCTAVES - 1)]),
        });
        // the crack noise `finish` would evaluate, with its lattice cell remembered
        let crack_noise = (self.crack_w > 0.0).then(|| {
            let lam = CRACK_WAVELENGTH_M;
            value_noise_memo(n / lam + 5.1, e / lam - 3.3, self.seed ^ 3, crack) - 0.5
        });
        self.finish(base, n, e, fp, crack_noise)
    }

    /// The smooth part: the material blend and the noise octaves (before blobs, cracks and
    /// clutter), for a footprint `fp ≥ 1e-4` m.
    fn base(&self, n: f64, e: f64, fp: f64) -> f64 {
        self.base_with(n, e, fp, |_, x, y, seed| value_noise(x, y, seed))
    }

    /// [`Texture::base`] with its value noises from `noise(k, x, y, seed)` (`k` = 0 for the
    /// material blend, 1 + octave for the octaves): one arithmetic for the plain and the
    /// memoised evaluation.
    #[inline(always)]
    fn base_with(&self, n: f64, e: f64, fp: f64, mut noise: impl FnMut(usize, f64, f64, u64) -> f64) -> f64 {
        let s = self.seed;
        // material blend: 0 = grass-like, 1 = asphalt/dirt-like
        let m = noise(0, n * (1.0 / 25.0) + 0.37, e * (1.0 / 25.0) + 0.71, s ^ 1);
        let w_asphalt = 1.0 - fade_out(m, 0.4, 0.6);
        // octaves: rotated lattices so that no axis dominates, wavelength ÷2.7 per octave
        // (multiplications by the reciprocal wavelength: no divisions in the inner loop)
        let mut octs = 0.0;
        let mut lambda = 6.0;
        let mut inv_lambda = 1.0 / 6.0;
        let mut amp = 0.5;
        let inv_2fp = 0.5 / fp;
        let (mut x, mut y) = (n, e);
        for k in 0..5u64 {
            let w = detail_weight(lambda, inv_2fp);
            if w > 0.0 {
                let v = noise(1 + k as usize, x * inv_lambda, y * inv_lambda, s.wrapping_add(k * 0x1000_0001));
                octs += amp * w * (v - 0.5);
            }
            // rotate by ≈ 37° between octaves
            let (xr, yr) = (0.8 * x - 0.6 * y, 0.6 * x + 0.8 * y);
            x = xr + 13.7;
            y = yr - 7.3;
            lambda /= 2.7;
            inv_lambda *= 2.7;
            amp *= 0.62;
        }
        let grass = self.mean * 0.85 * (1.0 + 1.2 * self.contrast * octs);
        let asphalt = self.mean * 1.3 * (1.0 + 0.7 * self.contrast * octs);
        grass + (asphalt - grass) * w_asphalt
    }

    /// The smooth part split by octave: `(α, g)` such that
    /// `base(p, fp) = α + Σ_k w_k(fp)·g_k` with `w_k` = [`Texture::octave_weights`]; octaves
    /// with `need[k] == false` are left at `g_k = 0` (not evaluated).
    fn base_parts(&self, n: f64, e: f64, need: [bool; OCTAVES], memo: &mut NoiseMemo) -> (f64, [f64; OCTAVES]) {
        let s = self.seed;
        let m = value_noise_memo(n * (1.0 / 25.0) + 0.37, e * (1.0 / 25.0) + 0.71, s ^ 1, &mut memo.material);
        let w_asphalt = 1.0 - fade_out(m, 0.4, 0.6);
        // `base` is affine in the octave sum: a(octs) = α + γ·octs
        let a_of = |octs: f64| {
            let grass = self.mean * 0.85 * (1.0 + 1.2 * self.contrast * octs);
            let asphalt = self.mean * 1.3 * (1.0 + 0.7 * self.contrast * octs);
            grass + (asphalt - grass) * w_asphalt
        };
        let alpha = a_of(0.0);
        let gamma = a_of(1.0) - alpha;
        let mut g = [0.0; OCTAVES];
        let mut inv_lambda = 1.0 / 6.0;
        let mut amp = 0.5;
        let (mut x, mut y) = (n, e);
        for ((k, gk), slot) in g.iter_mut().enumerate().zip(memo.octaves.iter_mut()) {
            if need[k] {
                let v = value_noise_memo(x * inv_lambda, y * inv_lambda, s.wrapping_add(k as u64 * 0x1000_0001), slot);
                *gk = gamma * amp * (v - 0.5);
            }
            let (xr, yr) = (0.8 * x - 0.6 * y, 0.6 * x + 0.8 * y);
            x = xr + 13.7;
            y = yr - 7.3;
            inv_lambda *= 2.7;
            amp *= 0.62;
        }
        (alpha, g)
    }

    /// The crack noise (centred on 0): cracks lie where it is near 0.
    fn crack_noise(&self, n: f64, e: f64) -> f64 {
        let lam = CRACK_WAVELENGTH_M;
        value_noise(n / lam + 5.1, e / lam - 3.3, self.seed ^ 3) - 0.5
    }

    /// [`Texture::crack_noise`] with the last lattice cell remembered.
    fn crack_noise_memo(&self, n: f64, e: f64, memo: &mut NoiseMemo) -> f64 {
        let lam = CRACK_WAVELENGTH_M;
        value_noise_memo(n / lam + 5.1, e / lam - 3.3, self.seed ^ 3, &mut memo.crack) - 0.5
    }

    /// `|crack noise|` at and beyond which a sample of footprint `fp ≥ 1e-4` m shows no crack
    /// (the crack term is exactly 0 there); `None` without cracks.
    fn crack_reach(&self, fp: f64) -> Option<f64> {
        if self.crack_w > 0.0 {
            let w = self.crack_w;
            let fp_n = fp * 1.5 / CRACK_WAVELENGTH_M;
            Some(w + fp_n.max(w * 0.5))
        } else {
            None
        }
    }

    /// The sharp, sparse parts over the smooth albedo `a` (blobs, cracks, clutter), clamped:
    /// `albedo = finish(base(p, fp), p, fp, None)`. `crack_noise` replaces the crack noise at the
    /// point when given.
    fn finish(&self, mut a: f64, n: f64, e: f64, fp: f64, crack_noise: Option<f64>) -> f32 {
        let s = self.seed;
        // blobs, one chance per 3 m cell, entirely inside their cell
        if let Some(b) = self.blob_of_cell(floor_i64(n * (1.0 / 3.0)), floor_i64(e * (1.0 / 3.0))) {
            let d2 = (n - b.pn) * (n - b.pn) + (e - b.pe) * (e - b.pe);
            let edge = fp.max(0.03);
            let r_out = b.r + edge / 2.0;
            // beyond the blob's soft edge `inside` is exactly 0: skip the square root
            if d2 < r_out * r_out {
                let inside = fade_out(d2.sqrt(), b.r - edge / 2.0, r_out);
                a += (b.target - a) * inside * 0.8;
            }
        }

        // cracks along a level set of a 4 m noise
        if self.crack_w > 0.0 {
            let lam = CRACK_WAVELENGTH_M;
            let c = match crack_noise {
                Some(c) => c,
                None => self.crack_noise(n, e),
            };
            // noise slope ≈ 1.5 per wavelength: footprint in noise units
            let fp_n = fp * 1.5 / lam;
            let w = self.crack_w;
            let k = fade_out(c.abs(), w, w + fp_n.max(w * 0.5)) * (w / (w + fp_n)).min(1.0);
            a *= 1.0 - 0.75 * k;
        }

        // clutter, one chance per 1 m cell: a rotated rectangle inside its cell
        let (ikn, ike) = (floor_i64(n), floor_i64(e));
        let (kn, ke) = (ikn as f64, ike as f64);
        let h = hash2(ikn, ike, s ^ 4);
        if unit(h) < self.clutter_p {
            let h2 = mix64(h);
            let len = 0.1 + 0.3 * unit(h2);
            let wid = 0.02 + 0.08 * unit(mix64(h2 ^ 1));
            let (pn, pe) = (kn + 0.5, ke + 0.5);
            let (dn, de) = (n - pn, e - pe);
            let edge = fp.max(0.01);
            let (u_out, v_out) = (len / 2.0 + edge / 2.0, wid / 2.0 + edge / 2.0);
            // `inside` is exactly 0 unless |u| < u_out and |v| < v_out, which needs
            // dn² + de² = u² + v² < u_out² + v_out²: most points skip the sin/cos
            if dn * dn + de * de < u_out * u_out + v_out * v_out {
                let ang = std::f64::consts::PI * unit(mix64(h2 ^ 2));
                let (sa, ca) = ang.sin_cos();
                let u = (dn * ca + de * sa).abs();
                let v = (-dn * sa + de * ca).abs();
                let inside = fade_out(u, len / 2.0 - edge / 2.0, u_out) * fade_out(v, wid / 2.0 - edge / 2.0, v_out);
                let target = 0.02 + 0.6 * unit(mix64(h2 ^ 3));
                a += (target - a) * inside;
            }
        }
        a.clamp(0.0, 1.0) as f32
    }

    /// The blob of 3 m cell `(icn, ice)`, if the cell has one.
    fn blob_of_cell(&self, icn: i64, ice: i64) -> Option<Blob> {
        let cell = 3.0;
        let (cn, ce) = (icn as f64, ice as f64);
        let h = hash2(icn, ice, self.seed ^ 2);
        if unit(h) >= self.blob_p {
            return None;
        }
        let h2 = mix64(h);
        let r = 0.2 + 0.7 * unit(h2);
        let pn = cn * cell + r + (cell - 2.0 * r) * unit(mix64(h2 ^ 1));
        let pe = ce * cell + r + (cell - 2.0 * r) * unit(mix64(h2 ^ 2));
        let target = if unit(mix64(h2 ^ 3)) < 0.5 { 0.05 } else { 0.5 };
        Some(Blob { pn, pe, r, target })
    }

    /// Calls `f(n0, n1, e0, e1)` with a box around every blob and piece of clutter that can
    /// change the albedo of a point of the ground box `b` for footprints up to `fp_max` m (the
    /// term is exactly 0 outside these boxes), blobs first, cells in increasing north then east
    /// index, until `f` breaks; returns whether it did.
    fn sparse_features(
        &self,
        b: &GroundBox,
        fp_max: f64,
        mut f: impl FnMut(f64, f64, f64, f64) -> ControlFlow<()>,
    ) -> ControlFlow<()> {
        let fp = fp_max.max(1e-4);
        // blobs: the soft disc of radius r + edge/2, within the blob's own cell
        if self.blob_p > 0.0 {
            let edge = fp.max(0.03);
            // cells as `finish` assigns them (floor is monotonic, so these are all the cells of
            // the box's points); the clip to the cell is widened by 1 nm for the rounding of n/3
            let third = 1.0 / 3.0;
            for icn in floor_i64(b.n0 * third)..=floor_i64(b.n1 * third) {
                for ice in floor_i64(b.e0 * third)..=floor_i64(b.e1 * third) {
                    if let Some(bl) = self.blob_of_cell(icn, ice) {
                        let r = bl.r + edge / 2.0;
                        let (c0, c1) = (icn as f64 * 3.0 - 1e-9, ice as f64 * 3.0 - 1e-9);
                        let (c0e, c1e) = (c0 + 3.0 + 2e-9, c1 + 3.0 + 2e-9);
                        f((bl.pn - r).max(c0), (bl.pn + r).min(c0e), (bl.pe - r).max(c1), (bl.pe + r).min(c1e))?;
                    }
                }
            }
        }
        // clutter: the disc of radius √(u_out² + v_out²) about the cell centre, within the cell
        if self.clutter_p > 0.0 {
            let edge = fp.max(0.01);
            for ikn in floor_i64(b.n0)..=floor_i64(b.n1) {
                for ike in floor_i64(b.e0)..=floor_i64(b.e1) {
                    let h = hash2(ikn, ike, self.seed ^ 4);
                    if unit(h) < self.clutter_p {
                        let h2 = mix64(h);
                        let len = 0.1 + 0.3 * unit(h2);
                        let wid = 0.02 + 0.08 * unit(mix64(h2 ^ 1));
                        let r = (len / 2.0 + edge / 2.0).hypot(wid / 2.0 + edge / 2.0);
                        let (kn, ke) = (ikn as f64, ike as f64);
                        f(
                            (kn + 0.5 - r).max(kn),
                            (kn + 0.5 + r).min(kn + 1.0),
                            (ke + 0.5 - r).max(ke),
                            (ke + 0.5 + r).min(ke + 1.0),
                        )?;
                    }
                }
            }
        }
        ControlFlow::Continue(())
    }
}

/// Wavelength of the crack noise (m).
const CRACK_WAVELENGTH_M: f64 = 4.0;

/// Number of noise octaves of the texture.
pub(crate) const OCTAVES: usize = 5;

/// Wavelength (m) of octave `k` (6 m, ÷2.7 per octave, as the loop of `Texture::base` steps it).
pub(crate) fn octave_wavelength_m(k: usize) -> f64 {
    let mut lambda = 6.0;
    for _ in 0..k {
        lambda /= 2.7;
    }
    lambda
}

/// Weight of octave `k` for a footprint (m), as `Texture::base` applies it.
#[cfg(test)]
pub(crate) fn octave_weight(k: usize, footprint_m: f64) -> f64 {
    detail_weight(octave_wavelength_m(k), 0.5 / footprint_m.max(1e-4))
}

/// A blob of the texture: centre, radius (m) and target albedo.
#[derive(Copy, Clone, Debug)]
struct Blob {
    pn: f64,
    pe: f64,
    r: f64,
    target: f64,
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn marker_is_upright_seen_from_above() {
        let scene = Scene::new(&SceneConfig::default(), 1).unwrap();
        let dict = Dictionary::predefined("5x5_1000").unwrap();
        // cell centre of inner cell (r, c): x = East = −0.5 + (c + 1.5)/7, y = North = 0.5 − (r + 1.5)/7
        for r in 0..5 {
            for c in 0..5 {
                let east = -0.5 + (c as f64 + 1.5) / 7.0;
                let north = 0.5 - (r as f64 + 1.5) / 7.0;
                let a = scene.ground_albedo(north, east, 0.001);
                let white = dict.bit(68, r, c).unwrap();
                assert_eq!(a, if white { 0.85 } else { 0.04 }, "cell {r},{c}");
            }
        }
        // black border and white quiet zone
        assert_eq!(scene.ground_albedo(0.45, 0.0, 0.001), 0.04);
        assert_eq!(scene.ground_albedo(0.6, 0.6, 0.001), 0.85);
    }

    #[test]
    fn coverage_finds_edges_and_uniform_cells() {
        let scene = Scene::new(&SceneConfig::default(), 1).unwrap();
        let cell = 1.0 / 7.0;
        // inside the black border cell at the north-west corner
        let b = GroundBox { n0: 0.5 - 0.9 * cell, n1: 0.5 - 0.1 * cell, e0: -0.5 + 0.1 * cell, e1: -0.5 + 0.9 * cell };
        assert_eq!(scene.ground_coverage(&b), Coverage::Uniform(0.04));
        // straddling the marker's outer edge
        let b = GroundBox { n0: 0.49, n1: 0.51, e0: 0.0, e1: 0.01 };
        assert_eq!(scene.ground_coverage(&b), Coverage::Edge);
        // far away: texture only
        let b = GroundBox { n0: 10.0, n1: 10.1, e0: 3.0, e1: 3.1 };
        assert_eq!(scene.ground_coverage(&b), Coverage::Outside);
    }

    #[test]
    fn texture_is_deterministic_continuous_and_seeded() {
        let a = Scene::new(&SceneConfig::default(), 7).unwrap();
        let b = Scene::new(&SceneConfig::default(), 7).unwrap();
        let c = Scene::new(&SceneConfig::default(), 8).unwrap();
        let mut diff = 0.0f64;
        let mut jump = 0.0f64;
        let mut sum = 0.0;
        let mut sum2 = 0.0;
        let n = 2000;
        for i in 0..n {
            let (pn, pe) = (5.0 + i as f64 * 0.0371, -20.0 + i as f64 * 0.0213);
            let x = a.ground_albedo(pn, pe, 0.005);
            assert_eq!(x, b.ground_albedo(pn, pe, 0.005));
            diff += (x - c.ground_albedo(pn, pe, 0.005)).abs() as f64;
            // a 0.1 mm step changes the albedo very little: continuous (edges are ≥ 1 cm wide)
            jump = jump.max((x - a.ground_albedo(pn + 1e-4, pe, 0.005)).abs() as f64);
            sum += x as f64;
            sum2 += (x as f64).powi(2);
        }
        assert!(diff / n as f64 > 0.01, "seeds give different textures");
        // at 1 cm edge width a 0.1 mm step moves at most ≈1/100 of the largest contrast (≈0.6)
        assert!(jump < 0.02, "max jump {jump}");
        let mean = sum / n as f64;
        let sd = (sum2 / n as f64 - mean * mean).sqrt();
        assert!((0.1..0.35).contains(&mean), "mean {mean}");
        assert!(sd > 0.03, "texture has contrast, sd {sd}");
    }

    #[test]
    fn prism_corners_and_faces() {
        let cfg = SceneConfig { calibration_target: Some(PrismConfig::default()), ..Default::default() };
        let scene = Scene::new(&cfg, 1).unwrap();
        let p = scene.prism().unwrap();
        let corners = p.chessboard_corners_ned();
        assert_eq!(corners.len(), 40);
        assert_eq!(p.chessboard_inner_corners(), (8, 5));
        // first corner: 0.2 m in from the −x/−y corner of the top face
        assert!((corners[0][0] - (-0.7)).abs() < 1e-12 && (corners[0][1] - (5.0 - 0.4)).abs() < 1e-12);
        assert!((corners[0][2] + 1.8).abs() < 1e-12);
        // ray straight down onto the top face
        let hit = p.intersect_local(p.to_local([0.05, 5.05, -10.0]), [0.0, 0.0, 1.0]).unwrap();
        assert_eq!(hit.1, PrismFace::Top);
        assert!((hit.0 - 8.2).abs() < 1e-12);
        let bad = PrismConfig { square_m: 0.25, ..Default::default() };
        let cfg = SceneConfig { calibration_target: Some(bad), ..Default::default() };
        assert!(matches!(Scene::new(&cfg, 1), Err(SceneError::ChessboardTooLarge { .. })));
    }

    #[test]
    fn bad_values_are_named() {
        let mut cfg = SceneConfig::default();
        cfg.helipad.size_m = f64::NAN;
        assert!(matches!(Scene::new(&cfg, 1), Err(SceneError::NotFinite { field: "helipad.size_m", .. })));
        let mut cfg = SceneConfig::default();
        cfg.helipad.id = 5000;
        assert!(matches!(Scene::new(&cfg, 1), Err(SceneError::UnknownId { .. })));
        let mut cfg = SceneConfig::default();
        cfg.helipad.dictionary = "7x7_9".into();
        assert!(matches!(Scene::new(&cfg, 1), Err(SceneError::Dictionary(_))));
    }
}
