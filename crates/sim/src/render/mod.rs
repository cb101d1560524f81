//! The renderer: per-pixel rays through the true (distorted) camera, intersected with the ground
//! plane and the calibration prism, anti-aliased, then passed through the sensor model of
//! [`crate::camera`].
//!
//! # How a frame is made
//! 1. Rays through every pixel *corner* (a `(W+1) × (H+1)` grid, pixel (u, v) spans
//!    `[u−½, u+½] × [v−½, v+½]`) and every pixel centre are computed once per camera by inverting
//!    the distortion (Newton, [`crate::camera::SimCamera::undistort_px`]). They are kept as
//!    `(x, y, 1)` in the camera frame, so for an undistorted camera a ray anywhere inside a pixel
//!    is exactly the bilinear blend of its corner rays (with distortion the blend is off by the
//!    distortion's second derivative over one pixel, < 1e-4 px for Table 2).
//! 2. Per frame, in bands of 16 pixel rows, the corner and centre rays are projected onto the
//!    ground plane in f32 relative to the camera's ground point (the ground point is a projective
//!    function of the normalised ray). A pixel whose corners and centre clearly see the ground,
//!    whose footprint box (the box of its four corners' ground points) misses every decal's
//!    bounding rectangle (tested in the decal's own frame: the same test the exact path makes, so
//!    the class is a speed decision only) and whose rays miss the prism's window is *plain
//!    ground*: its radiance is the ground texture at its centre for its footprint, from the
//!    baked texture pyramid
//!    (`pyramid` module: exact in the footprint dependence and in the sharp terms, interpolated
//!    only in the smooth octaves, far below the sensor noise). A pixel whose corners all clearly
//!    see the sky is sky.
//! 3. Every other pixel takes the exact path: its four corner rays are traced in f64 against the
//!    ground and the prism; a pixel whose four corners land on the same surface and whose
//!    footprint lies inside one uniform part of a pattern, or only on the texture, is shaded once;
//!    any other pixel — an edge of a marker cell, of the quiet zone, of the chessboard, the
//!    prism's silhouette, the horizon — is supersampled with `samples` rays on a Fibonacci
//!    lattice (21 by default: every sample has its own row and column, so an axis-aligned edge is
//!    resolved to 1/21 px in coverage, ≤ 0.024 px in position, with no bias on average), each
//!    sample shaded with the exact texture.
//! 4. Radiance is averaged in linear units (as a sensor integrates light), then exposure, noise
//!    and gamma are applied ([`crate::camera`] module docs).
//!
//! # Sensor windowing
//! [`Renderer::set_window`] restricts the following frames to a rectangle of pixels, as a
//! machine-vision sensor's windowing does: only the window's pixels are projected, classified,
//! shaded and exposed, and only the texture tiles of the 8 × 8-pixel cells that meet it are
//! prepared; every other pixel of the image (and of [`Renderer::render_radiance`]) is 0. Every
//! step above is a function of the pixel alone (its rays, the pose, the texture), and the noise
//! of row `j` is the stream `Rng::derive(frame_seed, j)` consumed left to right, advanced past
//! the columns left of the window, so inside the window the frame is the whole frame's, byte for
//! byte (`tests/render_window.rs`); the number of motion-blur sub-frames of a pixel is its cell's
//! (below) for the same reason. [`Renderer::last_stats`] counts the work done.
//!
//! # Motion blur
//! [`Renderer::render_motion`] averages, for each pixel, sub-frames rendered at the centres of
//! equal shares of the exposure (poses interpolated linearly in position, spherically in
//! attitude). How many is decided per cell of [`BLUR_CELL_PX`] × [`BLUR_CELL_PX`] pixels
//! (aligned to pixel (0, 0), one band of rows high): enough that consecutive sub-frames are at
//! most [`MAX_BLUR_SAMPLE_SPACING_PX`] apart by the cell's own motion bound
//! ([`Renderer::cell_motion_bound_px`]: the whole-image bound's construction on the cell's four
//! corners), at most the camera's `motion_blur_samples`. Until session 4 the whole image took
//! the count of its worst corner, so the tracking window in the image centre — where a
//! descent's or a yaw's image motion is a fraction of the corners' — was rendered up to 8 times
//! for sub-pixel blur. A pass renders only the cells that have its time (a cell of `n`
//! sub-frames has the times `(2k + 1)/(2n)`; passes of equal times are shared), and a cell adds
//! its sub-frames in the order of `k` with the weight `1/n`, so a cell is the same whichever
//! cells share its passes, and a still exposure (start = end) is the still frame to the bit.
//! Where a cell needs the whole image's count its pixels are the session-3 render's bit for bit;
//! a cell with less motion takes fewer sub-frames, and its error against a brute-force
//! reference (128 sub-frames, every pixel supersampled) is one still frame's anti-aliasing
//! rather than an average over several lattice positions: `tests/render_blur.rs` states and
//! asserts the bounds (mean, max radiance error; 50 % crossing of the marker's edges).
//!
//! # Special poses
//! - Rays pointing at or above the horizon see the sky (uniform radiance `light.sky_radiance`).
//! - A camera at or below the ground (camera D ≥ 0 m) is buried: the ground is opaque, so the whole
//!   frame is black (zero radiance, then sensor noise). This is a rendering, not an error.
//! - A camera inside the prism sees its inner faces, unlit (black).
//! - A pose with a NaN or infinite component is refused with [`RenderError::NonFinitePose`].
//!
//! # Determinism
//! Bands of rows are rendered in parallel with rayon; each row's noise comes from its own stream
//! `Rng::derive(frame_seed, row)` where `frame_seed` is one draw from the caller's generator, and
//! the texture pyramid's values do not depend on which tiles happen to be cached (nor on which
//! renderers share the [`TileCache`] and in which order they ran), so the image is bit-identical
//! for any thread count, any rendering history and any window.

use std::ops::Range;

use nalgebra::{Isometry3, Matrix3, Vector3};
use rayon::prelude::*;
use touchdown_core::image::{GrayImage, PixelRect};
use touchdown_core::rng::Rng;
use touchdown_core::{Body, Camera, Ned, Pose};

use crate::camera::SimCamera;
use crate::scene::{Coverage, GroundBox, NoiseMemo, PrismFace, Scene};

mod pyramid;
mod sensor;

use pyramid::{TexturePyramid, TileCursor, TileKey, TileRect};

pub use pyramid::{DEFAULT_TILE_CAPACITY, TileCache};
pub use sensor::Sensor;

/// Why a frame cannot be rendered.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RenderError {
    /// A pose component is NaN or infinite.
    #[error("camera pose is not finite")]
    NonFinitePose,
    /// A pixel's ray could not be computed (the distortion is not invertible there).
    #[error("no viewing ray through pixel ({u_px}, {v_px}): the distortion cannot be inverted there")]
    NoRay {
        /// Pixel x (px).
        u_px: f64,
        /// Pixel y (px).
        v_px: f64,
    },
    /// `samples` outside 1..=256.
    #[error("supersampling count {0} is outside 1..=256")]
    BadSampleCount(usize),
}

/// Options of the renderer.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct RenderOptions {
    /// Samples per supersampled pixel, on a Fibonacci lattice when the count is a Fibonacci number
    /// (else a rank-1 lattice with generator ≈ 0.618·N). Default 21.
    pub samples: usize,
    /// Supersample every pixel (reference mode for tests; slow). Default false.
    pub supersample_all: bool,
}

impl Default for RenderOptions {
    fn default() -> Self {
        Self { samples: 21, supersample_all: false }
    }
}

/// A surface a ray hits.
#[derive(Copy, Clone, Debug, PartialEq)]
enum Hit {
    Sky,
    /// Ground point (n, e).
    Ground(f64, f64),
    /// Prism face and the hit point's (x, y) in the prism frame (z is not needed: the top face
    /// is the only patterned one). Kept to 24 bytes, like `Ground`, because the corner grid
    /// holds (W+1)·(H+1) hits and is streamed twice per frame.
    Prism(PrismFace, [f64; 2]),
    /// Nothing visible: buried camera or inside the prism.
    Dark,
}

impl Hit {
    fn same_surface(&self, other: &Hit) -> bool {
        match (self, other) {
            (Hit::Sky, Hit::Sky) | (Hit::Dark, Hit::Dark) | (Hit::Ground(..), Hit::Ground(..)) => true,
            (Hit::Prism(a, _), Hit::Prism(b, _)) => a == b,
            _ => false,
        }
    }
}

/// Everything about the current pose that the per-pixel work needs.
struct FrameGeometry<'a> {
    scene: &'a Scene,
    /// NED ← camera rotation.
    r: Matrix3<f64>,
    /// Camera centre in NED (m).
    o: Vector3<f64>,
    /// Camera centre in the prism frame, and the rotation prism ← camera.
    prism: Option<(Vector3<f64>, Matrix3<f64>)>,
    /// Normalised-coordinate box `[x0, x1] × [y0, y1]` that contains the prism's projection, or
    /// `None` when every ray must be tested (prism partly behind the camera).
    prism_window: Option<[f64; 4]>,
    buried: bool,
}

impl FrameGeometry<'_> {
    /// Traces a camera-frame ray `(x, y, 1)`.
    #[inline]
    fn trace(&self, ray: &[f64; 3]) -> Hit {
        if self.buried {
            return Hit::Dark;
        }
        let d = self.r * Vector3::new(ray[0], ray[1], ray[2]);
        let mut t_ground = f64::INFINITY;
        if d.z > 0.0 {
            t_ground = -self.o.z / d.z;
        }
        if let Some((o_p, r_p)) = &self.prism {
            let inside_window = match self.prism_window {
                None => true,
                Some([x0, x1, y0, y1]) => ray[0] >= x0 && ray[0] <= x1 && ray[1] >= y0 && ray[1] <= y1,
            };
            if inside_window {
                let dp = r_p * Vector3::new(ray[0], ray[1], ray[2]);
                if let Some((t, face, inside)) =
                    self.scene.prism().and_then(|p| p.intersect_local([o_p.x, o_p.y, o_p.z], [dp.x, dp.y, dp.z]))
                {
                    if inside {
                        return Hit::Dark;
                    }
                    if t < t_ground {
                        let p = o_p + dp * t;
                        return Hit::Prism(face, [p.x, p.y]);
                    }
                }
            }
        }
        if t_ground.is_finite() {
            let p = self.o + d * t_ground;
            Hit::Ground(p.x, p.y)
        } else {
            Hit::Sky
        }
    }

    /// Radiance of a point sample with footprint `fp_m` (`memo`: the texture's lattice cells of
    /// the last samples, which do not change the value).
    #[inline]
    fn shade(&self, hit: &Hit, fp_m: f64, memo: &mut NoiseMemo) -> f32 {
        match *hit {
            Hit::Sky => self.scene.sky_radiance(),
            Hit::Dark => 0.0,
            Hit::Ground(n, e) => self.scene.ground_albedo_memo(n, e, fp_m, memo),
            Hit::Prism(face, p) => match self.scene.prism() {
                Some(prism) => prism.face_albedo(face, p) * self.scene.face_light(face),
                None => 0.0,
            },
        }
    }
}

/// A renderer for one scene and one camera; owns its ray tables and scratch buffers.
#[derive(Clone, Debug)]
pub struct Renderer {
    scene: Scene,
    camera: SimCamera,
    options: RenderOptions,
    width: usize,
    height: usize,
    /// Pixel-corner rays `(x, y, 1)`, `(W+1) × (H+1)`, row-major.
    corner_rays: Vec<[f64; 3]>,
    /// Pixel-centre rays, `W × H`.
    center_rays: Vec<[f64; 3]>,
    /// Sample offsets inside a pixel, in [0, 1)².
    pattern: Vec<[f64; 2]>,
    /// Pixel-corner rays in f32, `x` and `y` apart (the plain-ground pass).
    corner_x: Vec<f32>,
    corner_y: Vec<f32>,
    /// Pixel-centre rays in f32.
    center_x: Vec<f32>,
    center_y: Vec<f32>,
    /// The baked ground texture.
    pyramid: TexturePyramid,
    /// Linear radiance of the current frame.
    radiance: Vec<f32>,
    /// Accumulator for motion blur.
    accum: Vec<f32>,
    /// The part of `accum` that may hold non-zero values (the last motion-blurred window).
    accum_dirty: PixelRect,
    /// Largest |(x, y)| of a normalised pixel-corner ray: the tangent of the widest field angle.
    max_ray_slope: f64,
    sensor: Sensor,
    /// The window rendered (sensor windowing); `None`: the whole image.
    window: Option<PixelRect>,
    /// The part of `radiance` that may hold non-zero values (the last pass's window).
    radiance_dirty: PixelRect,
    /// Work done since the last public render call began.
    stats: RenderStats,
    /// Band scratch buffers kept between passes (one per band job running at once).
    scratch: ScratchPool,
}

/// Work counters of the last [`Renderer::render`], [`Renderer::render_motion`] or
/// [`Renderer::render_radiance`] call (summed over motion-blur sub-frames): what sensor windowing
/// and the per-cell sub-frame count save, counted rather than timed.
#[derive(Copy, Clone, Debug, Default, PartialEq, Eq)]
pub struct RenderStats {
    /// Radiance passes: 1, or the distinct sub-frame times of a motion-blurred frame's cells
    /// (each pass shades only the cells that have its time).
    pub passes: usize,
    /// Pixels shaded, over all passes (a motion-blurred pixel once per sub-frame of its cell).
    pub pixels_shaded: usize,
    /// Of those, pixels that took the exact path (traced corners, maybe supersampled).
    pub pixels_exact: usize,
    /// Of those, pixels inside one uniform part of a decal found so without tracing their
    /// corners (the exact path's value; module docs, step 2).
    pub pixels_uniform_decal: usize,
    /// Texture tiles this renderer baked (before the pixel pass and after it for missed lookups).
    pub tiles_baked: usize,
    /// Texture lookups whose tile was not in the frame's table and that took the exact fallback
    /// (four texels evaluated; same value, ≈ 4× the cost).
    pub texture_fallbacks: usize,
}

/// Largest spacing (px) of image motion between two motion-blur sub-frames: finer than the
/// anti-aliasing of the edges, so the blur is a smooth smear and not a set of ghost images.
pub const MAX_BLUR_SAMPLE_SPACING_PX: f64 = 0.25;

/// Spacing (px) of the image grid on which [`Renderer::image_motion_bound_px`] follows points.
pub const MOTION_GRID_PX: usize = 40;

fn sample_pattern(n: usize) -> Vec<[f64; 2]> {
    // Fibonacci numbers get the Fibonacci lattice; others the rank-1 lattice with the closest
    // generator to N/φ that is coprime with N.
    let fib = [1usize, 2, 3, 5, 8, 13, 21, 34, 55, 89, 144, 233];
    let g = match fib.iter().position(|&f| f == n) {
        Some(i) if i > 0 => fib[i - 1],
        _ => {
            let mut g = ((n as f64) / 1.618_033_988_75).round().max(1.0) as usize;
            while gcd(g, n) != 1 {
                g += 1;
            }
            g
        }
    };
    (0..n).map(|k| [(k as f64 + 0.5) / n as f64, (((k * g) % n) as f64 + 0.5) / n as f64]).collect()
}

fn gcd(a: usize, b: usize) -> usize {
    if b == 0 { a } else { gcd(b, a % b) }
}

impl Renderer {
    /// A renderer with the default options.
    pub fn new(scene: &Scene, camera: &SimCamera) -> Result<Self, RenderError> {
        Self::with_options(scene, camera, RenderOptions::default())
    }

    /// A renderer with explicit options and its own tile cache of [`DEFAULT_TILE_CAPACITY`] tiles.
    pub fn with_options(scene: &Scene, camera: &SimCamera, options: RenderOptions) -> Result<Self, RenderError> {
        Self::with_tile_cache(scene, camera, options, &TileCache::default())
    }

    /// A renderer whose baked texture tiles live in `cache`, shared with every other renderer
    /// given the same cache (on any thread): a renderer of a scene with a texture seen before
    /// starts with its tiles baked. The images are the same as with a cache of its own, bit for
    /// bit ([`TileCache`]).
    pub fn with_tile_cache(
        scene: &Scene,
        camera: &SimCamera,
        options: RenderOptions,
        cache: &TileCache,
    ) -> Result<Self, RenderError> {
        if !(1..=256).contains(&options.samples) {
            return Err(RenderError::BadSampleCount(options.samples));
        }
        let m = camera.model();
        let (w, h) = (m.width as usize, m.height as usize);
        let ray = |u: f64, v: f64| -> Result<[f64; 3], RenderError> {
            let (x, y) = camera.undistort_px(u, v).ok_or(RenderError::NoRay { u_px: u, v_px: v })?;
            Ok([x, y, 1.0])
        };
        let mut corner_rays = Vec::with_capacity((w + 1) * (h + 1));
        for j in 0..=h {
            for i in 0..=w {
                corner_rays.push(ray(i as f64 - 0.5, j as f64 - 0.5)?);
            }
        }
        let mut center_rays = Vec::with_capacity(w * h);
        for j in 0..h {
            for i in 0..w {
                center_rays.push(ray(i as f64, j as f64)?);
            }
        }
        let max_ray_slope = corner_rays.iter().map(|r| r[0].hypot(r[1])).fold(0.0, f64::max);
        Ok(Self {
            corner_x: corner_rays.iter().map(|r| r[0] as f32).collect(),
            corner_y: corner_rays.iter().map(|r| r[1] as f32).collect(),
            center_x: center_rays.iter().map(|r| r[0] as f32).collect(),
            center_y: center_rays.iter().map(|r| r[1] as f32).collect(),
            scene: scene.clone(),
            camera: camera.clone(),
            options,
            width: w,
            height: h,
            max_ray_slope,
            corner_rays,
            center_rays,
            pattern: sample_pattern(options.samples),
            pyramid: TexturePyramid::new(scene, cache.clone()),
            radiance: vec![0.0; w * h],
            accum: vec![0.0; w * h],
            accum_dirty: PixelRect::default(),
            sensor: Sensor::new(camera.config()),
            window: None,
            radiance_dirty: PixelRect::default(),
            stats: RenderStats::default(),
            scratch: ScratchPool::default(),
        })
    }

    /// The scene.
    pub fn scene(&self) -> &Scene {
        &self.scene
    }
    /// The camera.
    pub fn camera(&self) -> &SimCamera {
        &self.camera
    }
    /// The tile cache (a handle: clone it to share it with the next renderer).
    pub fn tile_cache(&self) -> &TileCache {
        self.pyramid.cache()
    }

    /// Restricts the following renders to `window` (clipped to the image; `None`: the whole
    /// image), as a sensor's windowing does: pixels outside it are 0. Inside it the image is
    /// the whole-image render's, pixel for pixel, and only the window's pixels are rendered (the
    /// cost scales with its area; see the module docs).
    pub fn set_window(&mut self, window: Option<PixelRect>) {
        self.window = window.map(|w| w.intersect(&PixelRect::full(self.width, self.height)));
    }

    /// The window set by [`Renderer::set_window`] (clipped), `None` for the whole image.
    pub fn window(&self) -> Option<PixelRect> {
        self.window
    }

    /// The window as a rectangle: the whole image when none is set.
    fn active_window(&self) -> PixelRect {
        self.window.unwrap_or(PixelRect::full(self.width, self.height))
    }

    /// Work counters of the last render call (see [`RenderStats`]).
    pub fn last_stats(&self) -> RenderStats {
        self.stats
    }

    /// Renders one frame (no motion blur) into `out` (resized to the camera's size).
    pub fn render(
        &mut self,
        ned_from_camera: &Pose<Ned, Camera>,
        rng: &mut Rng,
        out: &mut GrayImage,
    ) -> Result<(), RenderError> {
        self.stats = RenderStats::default();
        self.radiance_pass(ned_from_camera)?;
        let seed = rng.next_u64();
        self.sensor.expose_window(&self.radiance, self.width, seed, Some(self.active_window()), out);
        Ok(())
    }

    /// An upper bound (px) on how far any visible scene point moves in the image between the
    /// camera poses `start` and `end`; infinite when the camera is too close to the scene for a
    /// bound (within 5 cm of the top of the highest object).
    ///
    /// Every visible point lies, along its pixel's ray, between the plane of the highest surface
    /// (the prism's top, or the ground) and infinity; its image motion between two nearby poses
    /// is the rotation's motion plus a translation part proportional to the inverse depth, so it
    /// lies between the motions of the points where the ray meets that plane, the ground and
    /// infinity. Those are computed exactly (through the true, distorted camera) for the pixel
    /// corners of a grid every [`MOTION_GRID_PX`] px over the whole image, borders included; the
    /// largest is scaled by 1.25 for pixels between grid nodes (the motion field of a plane is a
    /// ratio of affine functions of the ray, smooth at that scale) plus 0.01 px. Where a point
    /// leaves the front of the camera the analytic bound
    /// ([`Renderer::image_motion_bound_analytic_px`]) is used.
    pub fn image_motion_bound_px(&self, start: &Pose<Ned, Camera>, end: &Pose<Ned, Camera>) -> f64 {
        let Some(motion) = MotionField::new(self, start, end) else {
            return f64::INFINITY;
        };
        let (w, h) = (self.width, self.height);
        let grid = |n: usize| -> Vec<usize> {
            (0..=n).step_by(MOTION_GRID_PX).chain((!n.is_multiple_of(MOTION_GRID_PX)).then_some(n)).collect()
        };
        let (cols, rows) = (grid(w), grid(h));
        let nodes = rows.iter().flat_map(|&cj| cols.iter().map(move |&ci| (ci, cj)));
        self.bound_from_nodes(start, end, nodes.map(|(ci, cj)| motion.at_corner(self, ci, cj)))
    }

    /// 1.25 × the largest of the grid nodes' motions (px) + 0.01 px, or the analytic bound when
    /// a node has none (a point leaves the front of the camera).
    fn bound_from_nodes(
        &self,
        start: &Pose<Ned, Camera>,
        end: &Pose<Ned, Camera>,
        nodes: impl IntoIterator<Item = Option<f64>>,
    ) -> f64 {
        let mut worst = 0.0f64;
        for m in nodes {
            match m {
                Some(m) => worst = worst.max(m),
                None => return self.image_motion_bound_analytic_px(start, end),
            }
        }
        1.25 * worst + 0.01
    }

    /// An upper bound (px) on how far any visible scene point seen by a pixel of the
    /// [`BLUR_CELL_PX`]-square cell `(cell_x, cell_y)` (pixels `[16·cell_x, 16·cell_x + 16)` ×
    /// `[16·cell_y, 16·cell_y + 16)`, clipped to the image) moves in the image between `start` and
    /// `end`: the bound of [`Renderer::image_motion_bound_px`] with the cell's four corners as the
    /// grid (1.25 × their largest motion + 0.01 px; the motion field is smooth over 16 px, where
    /// the whole-image bound trusts it over 40 px), or the analytic whole-image bound where a
    /// point leaves the front of the camera. Infinite as the whole-image bound is.
    pub fn cell_motion_bound_px(
        &self,
        start: &Pose<Ned, Camera>,
        end: &Pose<Ned, Camera>,
        cell_x: usize,
        cell_y: usize,
    ) -> f64 {
        let Some(motion) = MotionField::new(self, start, end) else {
            return f64::INFINITY;
        };
        let (c0, c1) = ((cell_x * BLUR_CELL_PX).min(self.width), ((cell_x + 1) * BLUR_CELL_PX).min(self.width));
        let (r0, r1) = ((cell_y * BLUR_CELL_PX).min(self.height), ((cell_y + 1) * BLUR_CELL_PX).min(self.height));
        let corners = [(c0, r0), (c1, r0), (c0, r1), (c1, r1)];
        self.bound_from_nodes(start, end, corners.map(|(ci, cj)| motion.at_corner(self, ci, cj)))
    }

    /// Number of sub-frames [`Renderer::render_motion`] averages for the pixels of the
    /// [`BLUR_CELL_PX`]-square cell `(cell_x, cell_y)`: enough that consecutive sub-frames are at
    /// most [`MAX_BLUR_SAMPLE_SPACING_PX`] apart by [`Renderer::cell_motion_bound_px`], at least
    /// 1, at most the camera's `motion_blur_samples`.
    pub fn cell_motion_blur_samples(
        &self,
        start: &Pose<Ned, Camera>,
        end: &Pose<Ned, Camera>,
        cell_x: usize,
        cell_y: usize,
    ) -> usize {
        self.sub_frames_for(self.cell_motion_bound_px(start, end, cell_x, cell_y))
    }

    /// Sub-frames for an image motion bound (px).
    fn sub_frames_for(&self, motion_px: f64) -> usize {
        let max = self.camera.config().motion_blur_samples.max(1) as usize;
        if !motion_px.is_finite() {
            return max;
        }
        ((motion_px / MAX_BLUR_SAMPLE_SPACING_PX).ceil() as usize).clamp(1, max)
    }

    /// The sub-frame count of every [`BLUR_CELL_PX`] cell that meets `win` (non-empty), row-major
    /// over the cells `cx0..cx0 + ncx` × `cy0..cy0 + ncy`: the values of
    /// [`Renderer::cell_motion_blur_samples`], with each corner's motion computed once.
    fn cell_sub_frames(&self, start: &Pose<Ned, Camera>, end: &Pose<Ned, Camera>, win: &PixelRect) -> CellCounts {
        let (cx0, cy0) = (win.x0 / BLUR_CELL_PX, win.y0 / BLUR_CELL_PX);
        let (ncx, ncy) = (win.x1().div_ceil(BLUR_CELL_PX) - cx0, win.y1().div_ceil(BLUR_CELL_PX) - cy0);
        let uniform = |n: usize| CellCounts { cx0, cy0, ncx, ncy, n: vec![n; ncx * ncy] };
        let Some(motion) = MotionField::new(self, start, end) else {
            return uniform(self.sub_frames_for(f64::INFINITY));
        };
        // corner motions of the cells' grid lines (clipped to the image), row-major
        let node = |k: usize, n: usize| (k * BLUR_CELL_PX).min(n);
        let mut nodes = Vec::with_capacity((ncx + 1) * (ncy + 1));
        for b in 0..=ncy {
            for a in 0..=ncx {
                nodes.push(motion.at_corner(self, node(cx0 + a, self.width), node(cy0 + b, self.height)));
            }
        }
        let mut n = Vec::with_capacity(ncx * ncy);
        for b in 0..ncy {
            for a in 0..ncx {
                let k = b * (ncx + 1) + a;
                let corners = [nodes[k], nodes[k + 1], nodes[k + ncx + 1], nodes[k + ncx + 2]];
                n.push(self.sub_frames_for(self.bound_from_nodes(start, end, corners)));
            }
        }
        CellCounts { cx0, cy0, ncx, ncy, n }
    }

    /// The analytic bound of [`Renderer::image_motion_bound_px`], looser but valid for any
    /// pose change: for a point at depth Z seen along a normalised ray (x, y) with
    /// |(x, y)| ≤ r, a camera translation Δp moves it by at most f·|Δp|·(1 + r)/Z pixels and a
    /// rotation Δθ by at most f·Δθ·(1 + r²). Every surface lies at least h (the camera's height
    /// above the highest surface: the ground, or the prism's top) away along the ray, so
    /// Z ≥ h/√(1 + r²). The bound is scaled by 1.25 for lens distortion (which changes the local
    /// magnification by far less than that for every camera the configuration accepts).
    pub fn image_motion_bound_analytic_px(&self, start: &Pose<Ned, Camera>, end: &Pose<Ned, Camera>) -> f64 {
        let model = self.camera.model();
        let f = model.fx.max(model.fy);
        let r = self.max_ray_slope;
        let top_m = self.scene.prism().map_or(0.0, |p| p.height_m);
        let height_m = -start.translation().z.max(end.translation().z) - top_m;
        if height_m.is_nan() || height_m <= 0.05 {
            return f64::INFINITY;
        }
        let dp_m = (end.translation() - start.translation()).norm();
        let dtheta_rad = start.iso.rotation.angle_to(&end.iso.rotation);
        1.25 * f * (dtheta_rad * (1.0 + r * r) + dp_m * (1.0 + r) * (1.0 + r * r).sqrt() / height_m)
    }

    /// Number of sub-frames [`Renderer::render_motion`] uses for an exposure from `start` to
    /// `end`: enough that consecutive sub-frames are at most [`MAX_BLUR_SAMPLE_SPACING_PX`] apart
    /// in the image, at least 1 (no measurable motion: one render at mid-exposure), at most the
    /// camera's `motion_blur_samples`.
    pub fn motion_blur_samples(&self, start: &Pose<Ned, Camera>, end: &Pose<Ned, Camera>) -> usize {
        self.sub_frames_for(self.image_motion_bound_px(start, end))
    }

    /// Renders one frame with motion blur: each pixel is the average of its cell's
    /// [`Renderer::cell_motion_blur_samples`] sub-frames at poses interpolated (linearly in
    /// position, spherically in attitude) between the camera pose at the start and at the end of
    /// the exposure, each at the centre of its share of the exposure (module docs, "Motion
    /// blur").
    pub fn render_motion(
        &mut self,
        start: &Pose<Ned, Camera>,
        end: &Pose<Ned, Camera>,
        rng: &mut Rng,
        out: &mut GrayImage,
    ) -> Result<(), RenderError> {
        self.motion_pass(start, end)?;
        let seed = rng.next_u64();
        self.sensor.expose_window(&self.accum, self.width, seed, Some(self.active_window()), out);
        Ok(())
    }

    /// The linear radiance of [`Renderer::render_motion`]'s frame (before the sensor), row-major,
    /// `W × H`: inside the window the whole frame's values, 0 outside.
    pub fn render_motion_radiance(
        &mut self,
        start: &Pose<Ned, Camera>,
        end: &Pose<Ned, Camera>,
    ) -> Result<&[f32], RenderError> {
        self.motion_pass(start, end)?;
        Ok(&self.accum)
    }

    /// The motion-blurred radiance of the window into `self.accum` (0 outside it).
    fn motion_pass(&mut self, start: &Pose<Ned, Camera>, end: &Pose<Ned, Camera>) -> Result<(), RenderError> {
        self.stats = RenderStats::default();
        for p in [start, end] {
            let iso = &p.iso;
            if !(iso.translation.vector.iter().all(|c| c.is_finite())
                && iso.rotation.coords.iter().all(|c| c.is_finite()))
            {
                return Err(RenderError::NonFinitePose);
            }
        }
        let win = self.active_window();
        let w = self.width;
        let mut accum = std::mem::take(&mut self.accum);
        if !win.contains_rect(&self.accum_dirty) {
            let dirty = self.accum_dirty;
            for_window_rows(&mut accum, w, &dirty, |_, a| a.fill(0.0));
        }
        self.accum_dirty = win;
        for_window_rows(&mut accum, w, &win, |_, a| a.fill(0.0));
        if win.is_empty() {
            self.accum = accum;
            return Ok(());
        }
        // each cell's count comes from its own motion bound: a function of the cell and the
        // poses, not of the window, so that the window's pixels are the whole frame's
        let counts = self.cell_sub_frames(start, end, &win);
        // the distinct sub-frame times (2k + 1) / (2n) of the counts present, as fractions, in
        // increasing order: a cell adds its sub-frames in the order of its k, whatever else the
        // window holds
        let mut present = counts.n.clone();
        present.sort_unstable();
        present.dedup();
        let mut times: Vec<(usize, usize)> =
            present.iter().flat_map(|&n| (0..n).map(move |k| (2 * k + 1, 2 * n))).collect();
        times.sort_by(|a, b| (a.0 * b.1).cmp(&(b.0 * a.1)));
        times.dedup_by(|a, b| a.0 * b.1 == b.0 * a.1);
        let mut active = vec![false; counts.n.len()];
        for (num, den) in times {
            // a cell of n sub-frames has this time when num/den = (2k + 1)/(2n) for some k
            let mut region: Option<PixelRect> = None;
            for (k, (on, &n)) in active.iter_mut().zip(&counts.n).enumerate() {
                let q = num * 2 * n;
                *on = q % den == 0 && (q / den) % 2 == 1;
                if *on {
                    let cell = counts.cell_rect(k).intersect(&win);
                    region = Some(region.map_or(cell, |r| bounding_rect(&r, &cell)));
                }
            }
            let Some(region) = region else { continue };
            // the same value as (k + 0.5) / n: both are the correctly rounded fraction
            let s = num as f64 / den as f64;
            let pose: Pose<Ned, Camera> = Pose::from_isometry(interpolate(&start.iso, &end.iso, s));
            let mask = CellMask { counts: &counts, active: &active };
            if let Err(e) = self.radiance_pass_in(&pose, region, Some(&mask)) {
                self.accum = accum;
                return Err(e);
            }
            let radiance = &self.radiance;
            for_window_rows(&mut accum, w, &region, |j, a| {
                for (c, n, run) in mask.runs(j, &region) {
                    let src = &radiance[j * w + run.start..j * w + run.end];
                    let dst = &mut a[run.start - region.x0..run.end - region.x0];
                    debug_assert!(counts.n[c] == n);
                    dst.iter_mut().zip(src).for_each(|(a, &l)| *a += l / n as f32);
                }
            });
        }
        self.accum = accum;
        Ok(())
    }

    /// Renders the linear radiance of a frame (before the sensor) and returns it, row-major,
    /// `W × H`: inside the window ([`Renderer::set_window`]) the whole frame's values, 0 outside.
    pub fn render_radiance(&mut self, ned_from_camera: &Pose<Ned, Camera>) -> Result<&[f32], RenderError> {
        self.stats = RenderStats::default();
        self.radiance_pass(ned_from_camera)?;
        Ok(&self.radiance)
    }

    /// One radiance pass over the window into `self.radiance` (0 outside the window); adds to
    /// the work counters.
    fn radiance_pass(&mut self, ned_from_camera: &Pose<Ned, Camera>) -> Result<(), RenderError> {
        let win = self.active_window();
        self.radiance_pass_in(ned_from_camera, win, None)
    }

    /// One radiance pass over the pixels of `region` (inside the window) and, with a `mask`,
    /// only of its active cells, into `self.radiance`: 0 outside the window, the values of other
    /// passes elsewhere in it. Adds to the work counters.
    fn radiance_pass_in(
        &mut self,
        ned_from_camera: &Pose<Ned, Camera>,
        region: PixelRect,
        mask: Option<&CellMask<'_>>,
    ) -> Result<(), RenderError> {
        let iso = &ned_from_camera.iso;
        let finite =
            iso.translation.vector.iter().all(|c| c.is_finite()) && iso.rotation.coords.iter().all(|c| c.is_finite());
        if !finite {
            return Err(RenderError::NonFinitePose);
        }
        let r = *ned_from_camera.rotation().q.to_rotation_matrix().matrix();
        let o = ned_from_camera.translation();
        let prism = self.scene.prism().map(|p| {
            let op = p.to_local([o.x, o.y, o.z]);
            // prism ← camera rotation: columns are camera axes in the prism frame
            let mut rp = Matrix3::zeros();
            for k in 0..3 {
                let c = r.column(k);
                let d = p.dir_to_local([c[0], c[1], c[2]]);
                rp.set_column(k, &Vector3::new(d[0], d[1], d[2]));
            }
            (Vector3::new(op[0], op[1], op[2]), rp)
        });
        let prism_window = self.prism_window(&r, &o);
        let buried = o.z >= 0.0;
        let geo = FrameGeometry { scene: &self.scene, r, o, prism, prism_window, buried };
        let w = self.width;
        let win = self.active_window();
        // values left from an earlier, different window are cleared: only `win` is written now
        if !win.contains_rect(&self.radiance_dirty) {
            let dirty = self.radiance_dirty;
            for_window_rows(&mut self.radiance, w, &dirty, |_, row| row.fill(0.0));
        }
        self.radiance_dirty = win;
        self.stats.passes += 1;
        let region = region.intersect(&win);
        if buried {
            // the ground is opaque: every ray is dark
            for_window_rows(&mut self.radiance, w, &region, |_, row| row.fill(0.0));
            return Ok(());
        }
        if region.is_empty() {
            return Ok(());
        }
        let plane = GroundPlane::new(&self.scene, &r, &o, prism_window, self.options.supersample_all);
        // 1. the texture tiles this frame needs, baked before the pixel pass
        let textured = self.scene.is_textured();
        self.pyramid.begin_frame([o.x, o.y]);
        if textured {
            let rects = self.tile_rects(&plane, &region);
            self.stats.tiles_baked += self.pyramid.prepare(&self.scene, &rects, MAX_TILE_TABLE);
        }
        // 2. shade the rows
        let ctx = RowContext {
            geo: &geo,
            plane: &plane,
            pyramid: &self.pyramid,
            textured,
            flat_albedo: self.scene.texture_albedo(0.0, 0.0, 1.0),
            corner_x: &self.corner_x,
            corner_y: &self.corner_y,
            center_x: &self.center_x,
            center_y: &self.center_y,
            corner_rays: &self.corner_rays,
            center_rays: &self.center_rays,
            pattern: &self.pattern,
            width: w,
        };
        // the bands of BAND_ROWS rows (aligned to row 0) that meet the region
        let (b0, b1) = (region.y0 / BAND_ROWS, region.y1().div_ceil(BAND_ROWS));
        let rows_end = (b1 * BAND_ROWS).min(self.height) * w;
        let (missed, counts): (Vec<TileKey>, PassCounts) = self.radiance[b0 * BAND_ROWS * w..rows_end]
            .par_chunks_mut(w * BAND_ROWS)
            .enumerate()
            .map_init(
                || self.scratch.take(w),
                |scratch, (b, band)| {
                    let j0 = (b0 + b) * BAND_ROWS;
                    let rows = region.y0.max(j0) - j0..region.y1().min(j0 + BAND_ROWS) - j0;
                    let mut missed = Vec::new();
                    let mut counts = PassCounts::default();
                    let mut shade = |cols: Range<usize>| {
                        let c = ctx.shade_band(j0, band, rows.clone(), cols, scratch.get(w), &mut missed);
                        counts = counts + c;
                    };
                    match mask {
                        None => shade(region.x0..region.x1()),
                        // the band is one row of cells: its runs of active cells
                        Some(m) => m.runs(j0, &region).for_each(|(.., run)| shade(run)),
                    }
                    (missed, counts)
                },
            )
            .reduce(
                || (Vec::new(), PassCounts::default()),
                |(mut a, ca), (b, cb)| {
                    a.extend(b);
                    (a, ca + cb)
                },
            );
        self.stats.pixels_shaded += counts.shaded;
        self.stats.pixels_exact += counts.exact;
        self.stats.pixels_uniform_decal += counts.uniform_decal;
        // 3. tiles the lookups missed (rare: slivers between the pre-pass samples) are baked for
        //    the next frames; this frame already used their exact values
        self.stats.texture_fallbacks += missed.len();
        if !missed.is_empty() {
            self.stats.tiles_baked += self.pyramid.bake_missed(&self.scene, missed);
        }
        Ok(())
    }

    /// Tiles of the texture pyramid the plain-ground pixels of this frame's window need: from the
    /// ground points of every 8th pixel corner, the box of each 8 × 8-pixel cell that meets the
    /// window and the pyramid levels of its footprint range.
    fn tile_rects(&self, plane: &GroundPlane, win: &PixelRect) -> Vec<TileRect> {
        const STEP: usize = 8;
        let (w, h) = (self.width, self.height);
        // the grid of the whole image, cut to the cells whose pixels [xs[a], xs[a+1]) meet the
        // window: corner indices from the last grid line at or left of x0 to the first at or
        // right of x1
        let grid = |n: usize, lo: usize, hi: usize| -> Vec<usize> {
            let (first, last) = (lo / STEP * STEP, hi.div_ceil(STEP) * STEP);
            (first..=last.min(n)).step_by(STEP).chain((last > n && !n.is_multiple_of(STEP)).then_some(n)).collect()
        };
        if win.is_empty() {
            return Vec::new();
        }
        let xs = grid(w, win.x0, win.x1());
        let ys = grid(h, win.y0, win.y1());
        let project_row = |cj: usize| -> Vec<Option<(f32, f32)>> {
            xs.iter()
                .map(|&ci| {
                    let k = cj * (w + 1) + ci;
                    plane.project(self.corner_x[k], self.corner_y[k])
                })
                .collect()
        };
        let rows: Vec<Vec<Option<(f32, f32)>>> = ys.par_iter().map(|&cj| project_row(cj)).collect();
        let mut rects: Vec<TileRect> = Vec::new();
        for b in 0..ys.len().saturating_sub(1) {
            let cell_h = (ys[b + 1] - ys[b]) as f32;
            for a in 0..xs.len().saturating_sub(1) {
                let cell_w = (xs[a + 1] - xs[a]) as f32;
                let pts = [rows[b][a], rows[b][a + 1], rows[b + 1][a], rows[b + 1][a + 1]];
                let mut bx = [f32::INFINITY, f32::NEG_INFINITY, f32::INFINITY, f32::NEG_INFINITY];
                let mut all = true;
                for p in pts {
                    match p {
                        Some((n, e)) => bx = [bx[0].min(n), bx[1].max(n), bx[2].min(e), bx[3].max(e)],
                        None => all = false,
                    }
                }
                if !all {
                    // a cell across the horizon: its ground pixels fall back to exact texels
                    continue;
                }
                // mean footprint of the cell's pixels, and a range around it for the variation
                // of the footprint inside the cell
                let extent = (bx[1] - bx[0]).max(bx[3] - bx[2]);
                // (an affine map scales a pixel's box to the cell's; the footprint changes by a
                // few per cent over 8 px: pixels of the cell that fall into a neighbouring level
                // miss, take exact texels and get their tiles baked for the next frames — a
                // wider margin would bake a second, four times denser level for most cells)
                let l0 = pyramid::level_of(0.97 * extent / cell_w.max(cell_h));
                let l1 = pyramid::level_of(1.03 * extent / cell_w.min(cell_h).max(1.0));
                for l in l0..=l1 {
                    let r = self.pyramid.tile_rect(l, bx[0], bx[1], bx[2], bx[3]);
                    let same = rects.last().is_some_and(|q| {
                        q.level == r.level && q.i0 == r.i0 && q.i1 == r.i1 && q.j0 == r.j0 && q.j1 == r.j1
                    });
                    if !same {
                        rects.push(r);
                    }
                }
            }
        }
        rects
    }

    /// The normalised-plane box containing the prism's projection, or `None` if the prism is
    /// (partly) behind the camera's image plane, in which case every ray is tested.
    fn prism_window(&self, r: &Matrix3<f64>, o: &Vector3<f64>) -> Option<[f64; 4]> {
        let p = self.scene.prism()?;
        let rt = r.transpose();
        let mut b = [f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY];
        for &sx in &[-1.0, 1.0] {
            for &sy in &[-1.0, 1.0] {
                for &z in &[-p.height_m, 0.0] {
                    let v = p.to_ned([sx * p.half_length_m, sy * p.half_width_m, z]);
                    let pc = rt * (Vector3::new(v[0], v[1], v[2]) - o);
                    if pc.z <= 1e-6 {
                        return None;
                    }
                    let (x, y) = (pc.x / pc.z, pc.y / pc.z);
                    b = [b[0].min(x), b[1].max(x), b[2].min(y), b[3].max(y)];
                }
            }
        }
        // a small margin for rounding
        let m = 1e-9;
        Some([b[0] - m, b[1] + m, b[2] - m, b[3] + m])
    }

    /// Ideal projection of the helipad marker's corners (TL, TR, BR, BL) through the true camera;
    /// `None` if a corner is not in front of the camera.
    pub fn marker_corners_px(&self, ned_from_camera: &Pose<Ned, Camera>) -> Option<[[f64; 2]; 4]> {
        let c = self.scene.marker_corners_ned();
        let mut out = [[0.0; 2]; 4];
        for (o, p) in out.iter_mut().zip(c.iter()) {
            *o = self.project_ned(ned_from_camera, p)?;
        }
        Some(out)
    }

    /// Ideal projection of the chessboard's inner corners (order of
    /// [`crate::scene::Prism::chessboard_corners_ned`]); `None` without a prism, and `None` for a
    /// corner behind the camera. Occlusion is not considered.
    pub fn chessboard_corners_px(&self, ned_from_camera: &Pose<Ned, Camera>) -> Option<Vec<Option<[f64; 2]>>> {
        let p = self.scene.prism()?;
        Some(p.chessboard_corners_ned().iter().map(|c| self.project_ned(ned_from_camera, c)).collect())
    }

    /// Projects a NED point through the true camera.
    pub fn project_ned(&self, ned_from_camera: &Pose<Ned, Camera>, p_ned: &[f64; 3]) -> Option<[f64; 2]> {
        let pc = ned_from_camera.iso.inverse_transform_point(&nalgebra::Point3::new(p_ned[0], p_ned[1], p_ned[2]));
        self.camera.model().project(&[pc.x, pc.y, pc.z])
    }

    /// True when every marker corner projects inside the image (pixel-centre convention, the image
    /// spans `[−½, W−½] × [−½, H−½]`).
    pub fn marker_fully_visible(&self, ned_from_camera: &Pose<Ned, Camera>) -> bool {
        let (w, h) = (self.width as f64, self.height as f64);
        self.marker_corners_px(ned_from_camera)
            .is_some_and(|c| c.iter().all(|p| p[0] >= -0.5 && p[0] <= w - 0.5 && p[1] >= -0.5 && p[1] <= h - 0.5))
    }
}

/// Side (px) of the square cells, aligned to pixel (0, 0), each of which gets its own number of
/// motion-blur sub-frames ([`Renderer::cell_motion_blur_samples`]). Equal to the rows of a band
/// of the pixel pass, so that a band is one row of cells.
pub const BLUR_CELL_PX: usize = 16;

/// The pose change of one exposure, as the motion bounds follow points with it.
struct MotionField {
    /// NED ← camera rotation at the start, and camera ← NED at the end.
    rs: nalgebra::UnitQuaternion<f64>,
    re_inv: nalgebra::UnitQuaternion<f64>,
    /// Camera centres at the start and at the end (NED, m).
    os: Vector3<f64>,
    oe: Vector3<f64>,
    /// Down coordinates (m) of the planes a visible point lies between: the ground and, with a
    /// prism, its top.
    planes_d: [f64; 2],
    n_planes: usize,
}

impl MotionField {
    /// `None` when the camera is within 5 cm of the top of the highest object (no bound).
    fn new(r: &Renderer, start: &Pose<Ned, Camera>, end: &Pose<Ned, Camera>) -> Option<Self> {
        let top_m = r.scene.prism().map_or(0.0, |p| p.height_m);
        let height_m = -start.translation().z.max(end.translation().z) - top_m;
        if height_m.is_nan() || height_m <= 0.05 {
            return None;
        }
        Some(Self {
            rs: start.iso.rotation,
            re_inv: end.iso.rotation.inverse(),
            os: start.iso.translation.vector,
            oe: end.iso.translation.vector,
            planes_d: [0.0, -top_m],
            n_planes: if top_m > 0.0 { 2 } else { 1 },
        })
    }

    /// The largest image motion (px) of the points seen through pixel corner `(ci, cj)` (corner
    /// grid index: the corner at pixel coordinates `(ci − ½, cj − ½)`) at infinity and where its
    /// ray meets each plane; `None` when one of them leaves the front of the camera.
    fn at_corner(&self, r: &Renderer, ci: usize, cj: usize) -> Option<f64> {
        let Some(ray) = r.corner_rays.get(cj * (r.width + 1) + ci) else {
            return Some(0.0);
        };
        let px = [ci as f64 - 0.5, cj as f64 - 0.5];
        let model = r.camera.model();
        let d = self.rs * Vector3::new(ray[0], ray[1], ray[2]);
        // the point at infinity: rotation only; then where the ray meets each plane
        let far = self.re_inv * d;
        let mut pts = [[far.x, far.y, far.z]; 3];
        let mut n = 1;
        if d.z > 0.0 {
            for &plane in &self.planes_d[..self.n_planes] {
                let t = (plane - self.os.z) / d.z;
                if t > 0.0 {
                    let q = self.re_inv * (self.os + d * t - self.oe);
                    pts[n] = [q.x, q.y, q.z];
                    n += 1;
                }
            }
        }
        let mut worst = 0.0f64;
        for q in &pts[..n] {
            let p = model.project(q)?;
            worst = worst.max((p[0] - px[0]).hypot(p[1] - px[1]));
        }
        Some(worst)
    }
}

/// The smallest rectangle holding two non-empty rectangles.
fn bounding_rect(a: &PixelRect, b: &PixelRect) -> PixelRect {
    let (x0, y0) = (a.x0.min(b.x0), a.y0.min(b.y0));
    PixelRect { x0, y0, width: a.x1().max(b.x1()) - x0, height: a.y1().max(b.y1()) - y0 }
}

/// The cells of a [`CellCounts`] a pass shades.
struct CellMask<'a> {
    counts: &'a CellCounts,
    /// Per cell of `counts`: shaded by this pass.
    active: &'a [bool],
}

impl CellMask<'_> {
    /// The runs of columns of row `j` inside `rect` that belong to active cells, merged over
    /// neighbouring cells of the same count: `(first cell index, count, columns)`.
    fn runs(&self, j: usize, rect: &PixelRect) -> impl Iterator<Item = (usize, usize, Range<usize>)> + '_ {
        let c = self.counts;
        let cy = j / BLUR_CELL_PX;
        let row = cy.checked_sub(c.cy0).filter(|&b| b < c.ncy);
        let (x0, x1) = (rect.x0, rect.x1());
        let mut a = 0;
        std::iter::from_fn(move || {
            let b = row?;
            while a < c.ncx {
                let k = b * c.ncx + a;
                let start = ((c.cx0 + a) * BLUR_CELL_PX).max(x0);
                if !self.active[k] || start >= x1 {
                    a += 1;
                    continue;
                }
                let n = c.n[k];
                a += 1;
                while a < c.ncx && self.active[b * c.ncx + a] && c.n[b * c.ncx + a] == n {
                    a += 1;
                }
                let end = ((c.cx0 + a) * BLUR_CELL_PX).min(x1);
                if end > start {
                    return Some((k, n, start..end));
                }
            }
            None
        })
    }
}

/// Sub-frame counts of the [`BLUR_CELL_PX`] cells `cx0..cx0 + ncx` × `cy0..cy0 + ncy`.
struct CellCounts {
    cx0: usize,
    cy0: usize,
    ncx: usize,
    ncy: usize,
    /// Row-major counts.
    n: Vec<usize>,
}

impl CellCounts {
    /// The pixels of cell `k` (not clipped to the image).
    fn cell_rect(&self, k: usize) -> PixelRect {
        let (a, b) = (k % self.ncx.max(1), k / self.ncx.max(1));
        PixelRect {
            x0: (self.cx0 + a) * BLUR_CELL_PX,
            y0: (self.cy0 + b) * BLUR_CELL_PX,
            width: BLUR_CELL_PX,
            height: BLUR_CELL_PX,
        }
    }
}

const _: () = assert!(BAND_ROWS == BLUR_CELL_PX, "a band of the pixel pass is one row of blur cells");

/// The camera pose of a vehicle pose through a camera's mount.
pub fn ned_from_camera(camera: &SimCamera, ned_from_body: &Pose<Ned, Body>) -> Pose<Ned, Camera> {
    *ned_from_body * camera.body_from_camera()
}

fn interpolate(a: &Isometry3<f64>, b: &Isometry3<f64>, s: f64) -> Isometry3<f64> {
    let t = a.translation.vector.lerp(&b.translation.vector, s);
    let q = a.rotation.slerp(&b.rotation, s);
    Isometry3::from_parts(t.into(), q)
}

/// Largest number of entries of the per-frame tile table (a guard against pathological views;
/// beyond it lookups fall back to exact texels).
const MAX_TILE_TABLE: usize = 1 << 20;

/// Smallest `d_z` (the down component of a normalised ray `(x, y, 1)` in NED) that the f32 pass
/// trusts to mean "towards the ground" (or, negated, "towards the sky"): the f32 rotation of a
/// ray is within ≈ 1e-6 of the f64 one, so beyond 1e-5 both agree on the side of the horizon.
const DZ_EPS: f32 = 1e-5;

/// The ground plane as a projective map of the normalised ray, in f32 and relative to the
/// camera's ground point: `d = R·(x, y, 1)`, `t = h / d_z`, ground point `t·(d_n, d_e)`.
struct GroundPlane {
    r: [f32; 9],
    /// Camera height above the ground (m).
    h: f32,
    /// Decal rectangles relative to the camera's ground point, grown by the f32 rounding margin.
    decal_rects: Vec<DecalRectF32>,
    /// Prism window in normalised coordinates grown by the f32 rounding margin, when there is a
    /// prism; `Some(None)`: a prism whose window is unknown (every pixel takes the exact path).
    prism_window: Option<Option<[f32; 4]>>,
    /// Every pixel takes the exact path (reference mode).
    exact_only: bool,
}

impl GroundPlane {
    fn new(
        scene: &Scene,
        r: &Matrix3<f64>,
        o: &Vector3<f64>,
        prism_window: Option<[f64; 4]>,
        exact_only: bool,
    ) -> Self {
        let rf = [
            r[(0, 0)] as f32,
            r[(0, 1)] as f32,
            r[(0, 2)] as f32,
            r[(1, 0)] as f32,
            r[(1, 1)] as f32,
            r[(1, 2)] as f32,
            r[(2, 0)] as f32,
            r[(2, 1)] as f32,
            r[(2, 2)] as f32,
        ];
        let decal_rects = scene
            .decal_rects()
            .iter()
            .map(|d| {
                let c = [d.center_ne[0] - o.x, d.center_ne[1] - o.y];
                // f32 ground points are within a few ulp (≈ 1e-6 relative) of the f64 trace near
                // the rectangle: a margin of 1e-5 of the distance, plus 1 µm, keeps the f32 test
                // conservative
                let far = (c[0].abs() + d.half_x.max(d.half_y)).max(c[1].abs() + d.half_x.max(d.half_y)).max(o.z.abs());
                let m = 1e-5 * far + 1e-6;
                let aligned = |a: [f64; 2]| (a[0] == 0.0 && a[1].abs() == 1.0) || (a[1] == 0.0 && a[0].abs() == 1.0);
                let aabb = (aligned(d.ex) && aligned(d.ey)).then(|| {
                    // half extents along north and east: local x runs along north or along east
                    let (hn, he) = if d.ex[0] == 0.0 { (d.half_y, d.half_x) } else { (d.half_x, d.half_y) };
                    [(c[0] - hn - m) as f32, (c[0] + hn + m) as f32, (c[1] - he - m) as f32, (c[1] + he + m) as f32]
                });
                DecalRectF32 {
                    c: c.map(|v| v as f32),
                    ex: d.ex.map(|v| v as f32),
                    ey: d.ey.map(|v| v as f32),
                    half: [(d.half_x + m) as f32, (d.half_y + m) as f32],
                    aabb,
                }
            })
            .collect();
        let prism_window = scene.prism().map(|_| {
            prism_window.map(|b| {
                // the ray tables in f32 are within 1 ulp (≈ 1e-7 relative) of the f64 ones
                let m = 1e-6 * (1.0 + b.iter().fold(0.0f64, |m, v| m.max(v.abs())));
                [(b[0] - m) as f32, (b[1] + m) as f32, (b[2] - m) as f32, (b[3] + m) as f32]
            })
        });
        Self { r: rf, h: (-o.z) as f32, decal_rects, prism_window, exact_only }
    }

    /// `d_z` of a ray.
    #[inline]
    fn dz(&self, x: f32, y: f32) -> f32 {
        self.r[6] * x + self.r[7] * y + self.r[8]
    }

    /// The ground point of a ray relative to the camera's ground point, when it clearly points
    /// at the ground.
    #[inline]
    fn project(&self, x: f32, y: f32) -> Option<(f32, f32)> {
        let dz = self.dz(x, y);
        if dz.is_nan() || dz <= DZ_EPS {
            return None;
        }
        let t = self.h / dz;
        Some((t * (self.r[0] * x + self.r[1] * y + self.r[2]), t * (self.r[3] * x + self.r[4] * y + self.r[5])))
    }

    /// True when a ray may see the prism.
    #[inline]
    fn in_prism_window(&self, x: f32, y: f32) -> bool {
        match self.prism_window {
            None => false,
            Some(None) => true,
            Some(Some([x0, x1, y0, y1])) => x >= x0 && x <= x1 && y >= y0 && y <= y1,
        }
    }
}

/// Pixels shaded by a pass (see [`RenderStats`]).
#[derive(Copy, Clone, Debug, Default)]
struct PassCounts {
    shaded: usize,
    exact: usize,
    uniform_decal: usize,
}

impl std::ops::Add for PassCounts {
    type Output = Self;
    fn add(self, o: Self) -> Self {
        Self {
            shaded: self.shaded + o.shaded,
            exact: self.exact + o.exact,
            uniform_decal: self.uniform_decal + o.uniform_decal,
        }
    }
}

/// Calls `f(row, pixels)` with the part of each row of `rect` in a row-major `buf` of width `w`
/// (nothing for an empty `rect`).
fn for_window_rows(buf: &mut [f32], w: usize, rect: &PixelRect, mut f: impl FnMut(usize, &mut [f32])) {
    if rect.is_empty() {
        return;
    }
    for j in rect.y0..rect.y1() {
        if let Some(row) = buf.get_mut(j * w + rect.x0..j * w + rect.x1()) {
            f(j, row);
        }
    }
}

/// Rows of pixels shaded together; inside a band, pixels go in blocks of
/// `BAND_ROWS × BLOCK_COLS`, so that the texture tiles a block reads stay in cache.
const BAND_ROWS: usize = 16;
/// Columns of a block (see [`BAND_ROWS`]).
const BLOCK_COLS: usize = 16;

/// f32 ground points of one row of rays: `(n, e, d_z)`, `n = e = NaN` where the ray does not
/// clearly see the ground.
type RayRow = [Vec<f32>; 3];

/// Per-thread buffers of the band pass: the projected corner rows and centre rows of a band and
/// the rows' prism masks.
struct BandScratch {
    corners: Vec<RayRow>,
    centers: Vec<RayRow>,
    prism: Vec<Vec<bool>>,
    /// Per pixel of the row being shaded: the footprint box `[n0, n1, e0, e1]` of its corners,
    /// and its class (see [`classify_row`]).
    boxes: Vec<[Vec<f32>; 4]>,
    class: Vec<Vec<u8>>,
    /// Image width the buffers are made for (px).
    width: usize,
}

impl BandScratch {
    fn new(w: usize) -> Self {
        let v = |n: usize| [vec![0.0; n], vec![0.0; n], vec![0.0; n]];
        Self {
            corners: (0..=BAND_ROWS).map(|_| v(w + 1)).collect(),
            centers: (0..BAND_ROWS).map(|_| v(w)).collect(),
            prism: (0..BAND_ROWS).map(|_| vec![false; w + 1]).collect(),
            boxes: (0..BAND_ROWS).map(|_| [vec![0.0; w], vec![0.0; w], vec![0.0; w], vec![0.0; w]]).collect(),
            class: (0..BAND_ROWS).map(|_| vec![0; w]).collect(),
            width: w,
        }
    }
}

/// Band scratch buffers reused from pass to pass: a band job takes one (or makes one, the first
/// time) and gives it back when it ends, so that a pass allocates nothing. What a band reads of a
/// scratch it has written first in the same band, so reuse does not change any value.
#[derive(Default)]
struct ScratchPool(std::sync::Mutex<Vec<BandScratch>>);

impl ScratchPool {
    /// A scratch of this pool for rows `w` pixels wide, handed back on drop.
    fn take(&self, w: usize) -> PooledScratch<'_> {
        let mut pool = self.0.lock().unwrap_or_else(std::sync::PoisonError::into_inner);
        let s = pool.pop().filter(|s| s.width == w);
        PooledScratch { pool: self, scratch: s }
    }
}

impl Clone for ScratchPool {
    /// A clone starts with no buffers (they are scratch, not state).
    fn clone(&self) -> Self {
        Self::default()
    }
}

impl std::fmt::Debug for ScratchPool {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("ScratchPool")
    }
}

/// A [`BandScratch`] on loan from a [`ScratchPool`].
struct PooledScratch<'p> {
    pool: &'p ScratchPool,
    scratch: Option<BandScratch>,
}

impl PooledScratch<'_> {
    /// The scratch, made for width `w` if the pool had none.
    fn get(&mut self, w: usize) -> &mut BandScratch {
        self.scratch.get_or_insert_with(|| BandScratch::new(w))
    }
}

impl Drop for PooledScratch<'_> {
    fn drop(&mut self) {
        if let Some(s) = self.scratch.take() {
            self.pool.0.lock().unwrap_or_else(std::sync::PoisonError::into_inner).push(s);
        }
    }
}

/// Pixel class: needs the exact path.
const CLASS_EXACT: u8 = 0;
/// Pixel class: plain ground (texture only).
const CLASS_PLAIN: u8 = 1;
/// Pixel class: sky at every corner.
const CLASS_SKY: u8 = 2;
/// Pixel class: clearly on the ground, with a decal rectangle in its footprint box: its box,
/// grown by the f32 margin, is looked up in the decals ([`RowContext::decide_decals`]) before
/// the exact path.
const CLASS_DECAL: u8 = 3;

/// Neighbouring pixels of a row whose decal coverage [`RowContext::decide_decals`] first tries
/// to decide at once (one lookup of the box around their footprints). 8: the fewest instructions
/// for the seed-1 `sim land` of 4, 8 and 16 (callgrind: 33.16, 32.65, 33.08 G), and fewer than
/// halving an undecided run down to single pixels (32.93 G).
const DECAL_RUN_PX: usize = 8;

/// Smallest `d_z` of a pixel's corner and centre rays for [`RowContext::decide_decals`]: the f32
/// ground points' error is ≈ 3e-7·(distance)·(1 + 1/d_z) / d_z (the rays' and the rotation's f32
/// rounding, ≈ 3e-7 in each component, magnified by `t = h / d_z`), within the margin
/// `1e-5·distance` for `d_z ≥ 0.1` (rays up to 84° from the vertical) with a factor 3 to spare.
const DECAL_FAST_MIN_DZ: f32 = 0.1;

/// Classifies a row of pixels from its projected corner rows `top`, `bot` and centre row `mid`
/// (straight-line code over the row, so that it vectorises): the corners' footprint boxes, and
/// whether the pixel is plain ground (all corners and the centre clearly on the ground, the box
/// clear of every decal rectangle), sky (every corner clearly above the horizon) or needs the exact
/// path. The prism and the reference mode are applied by the caller.
fn classify_row(
    plane: &GroundPlane,
    top: &RayRow,
    bot: &RayRow,
    mid: &RayRow,
    cols: Range<usize>,
    boxes: &mut [Vec<f32>; 4],
    class: &mut [u8],
) {
    let [tn, te, tz] = top;
    let [bn, be, bz] = bot;
    let mz = &mid[2];
    let w = class.len().min(cols.end);
    let [b0, b1, b2, b3] = boxes;
    for i in cols.start..w.min(tn.len().saturating_sub(1)).min(bn.len().saturating_sub(1)).min(mz.len()) {
        let zmin = tz[i].min(tz[i + 1]).min(bz[i]).min(bz[i + 1]).min(mz[i]);
        let zmax = tz[i].max(tz[i + 1]).max(bz[i]).max(bz[i + 1]);
        b0[i] = tn[i].min(tn[i + 1]).min(bn[i]).min(bn[i + 1]);
        b1[i] = tn[i].max(tn[i + 1]).max(bn[i]).max(bn[i + 1]);
        b2[i] = te[i].min(te[i + 1]).min(be[i]).min(be[i + 1]);
        b3[i] = te[i].max(te[i + 1]).max(be[i]).max(be[i + 1]);
        class[i] = if zmin > DZ_EPS {
            CLASS_PLAIN
        } else if zmax < -DZ_EPS {
            CLASS_SKY
        } else {
            CLASS_EXACT
        };
    }
    let end = w.min(b0.len()).min(b1.len()).min(b2.len()).min(b3.len());
    for d in &plane.decal_rects {
        match d.aabb {
            Some([n0, n1, e0, e1]) => {
                for i in cols.start..end {
                    let meets = b1[i] >= n0 && b0[i] <= n1 && b3[i] >= e0 && b2[i] <= e1;
                    if meets && class[i] == CLASS_PLAIN {
                        class[i] = CLASS_DECAL;
                    }
                }
            }
            None => {
                for i in cols.start..end {
                    if class[i] == CLASS_PLAIN && d.meets(b0[i], b1[i], b2[i], b3[i]) {
                        class[i] = CLASS_DECAL;
                    }
                }
            }
        }
    }
}

/// A decal's bounding rectangle ([`crate::scene::DecalRect`]) in f32, its centre relative to the
/// camera's ground point and its half extents grown by the f32 rounding margin.
#[derive(Copy, Clone, Debug)]
struct DecalRectF32 {
    c: [f32; 2],
    ex: [f32; 2],
    ey: [f32; 2],
    half: [f32; 2],
    /// For a decal whose axes are the north and east axes (the helipad's): the rectangle as a
    /// box `[n0, n1, e0, e1]` with the same margin. There the decal's frame test is the box test
    /// exactly (`x = dn·(±0) + de·(±1)` is `±de` in f64), and four comparisons are cheaper.
    aabb: Option<[f32; 4]>,
}

impl DecalRectF32 {
    /// True unless the ground box `[n0, n1] × [e0, e1]` (relative to the camera's ground point)
    /// clearly misses the rectangle: its axis-aligned hull in the decal's frame — the box
    /// [`Scene::ground_coverage`] tests in f64 — is separated from the rectangle by more than the
    /// f32 rounding of this test (`1e-6` of the magnitudes involved: a few f32 operations of
    /// ≈ 6e-8 relative error each) and of the box itself (in the half extents).
    #[inline]
    fn meets(&self, n0: f32, n1: f32, e0: f32, e1: f32) -> bool {
        let (dn, de) = (0.5 * (n0 + n1) - self.c[0], 0.5 * (e0 + e1) - self.c[1]);
        let (hn, he) = (0.5 * (n1 - n0), 0.5 * (e1 - e0));
        let tol = 1e-6 * (dn.abs() + de.abs() + hn + he);
        let x = dn * self.ex[0] + de * self.ex[1];
        let y = dn * self.ey[0] + de * self.ey[1];
        let hx = hn * self.ex[0].abs() + he * self.ex[1].abs();
        let hy = hn * self.ey[0].abs() + he * self.ey[1].abs();
        x.abs() <= self.half[0] + hx + tol && y.abs() <= self.half[1] + hy + tol
    }
}

/// Projects rays onto the ground: `(n, e, d_z)` per ray, `n = e = NaN` where `d_z ≤ DZ_EPS`;
/// ray `k` of `xs`, `ys` goes to entry `at + k` of `out`'s rows.
#[inline]
fn project_rays(plane: &GroundPlane, xs: &[f32], ys: &[f32], out: &mut RayRow, at: usize) {
    let [on, oe, odz] = out;
    let (on, oe, odz) = (&mut on[at..], &mut oe[at..], &mut odz[at..]);
    let r = &plane.r;
    for ((((&x, &y), n), e), dz) in xs.iter().zip(ys).zip(on.iter_mut()).zip(oe.iter_mut()).zip(odz.iter_mut()) {
        let z = r[6] * x + r[7] * y + r[8];
        let t = if z > DZ_EPS { plane.h / z } else { f32::NAN };
        *n = t * (r[0] * x + r[1] * y + r[2]);
        *e = t * (r[3] * x + r[4] * y + r[5]);
        *dz = z;
    }
}

/// What the row pass needs, shared by all rows of a frame.
struct RowContext<'a> {
    geo: &'a FrameGeometry<'a>,
    plane: &'a GroundPlane,
    pyramid: &'a TexturePyramid,
    textured: bool,
    flat_albedo: f32,
    corner_x: &'a [f32],
    corner_y: &'a [f32],
    center_x: &'a [f32],
    center_y: &'a [f32],
    corner_rays: &'a [[f64; 3]],
    center_rays: &'a [[f64; 3]],
    pattern: &'a [[f64; 2]],
    width: usize,
}

impl<'a> RowContext<'a> {
    /// The plain-ground texture of a pixel: centre `(n, e)` relative to the camera's ground
    /// point, footprint `fp` (the larger side of the box of its four corners' ground points).
    #[inline]
    fn texture(&self, n: f32, e: f32, fp: f32, cursor: &mut TileCursor<'a>, missed: &mut Vec<TileKey>) -> f32 {
        if self.textured { self.pyramid.sample(self.geo.scene, n, e, fp, cursor, missed) } else { self.flat_albedo }
    }

    /// Shades the pixels `rows × cols` of the band of pixel rows starting at row `j0` (`band`
    /// holds the band's whole rows; `rows` counts from `j0`); every pixel's value depends on the
    /// pixel alone, not on which others are shaded with it. Returns what was shaded.
    fn shade_band(
        &self,
        j0: usize,
        band: &mut [f32],
        rows: Range<usize>,
        cols: Range<usize>,
        s: &mut BandScratch,
        missed: &mut Vec<TileKey>,
    ) -> PassCounts {
        let mut cursor = TileCursor::new();
        // the texture's lattice cells of the last supersampled points (values do not depend on it)
        let mut memo = NoiseMemo::default();
        let w = self.width;
        let rows = rows.start..rows.end.min(band.len() / w.max(1));
        let (x0, x1) = (cols.start, cols.end.min(w));
        let mut counts = PassCounts::default();
        if rows.is_empty() || x0 >= x1 {
            return counts;
        }
        // the corner rays x0..=x1 and centre rays x0..x1 of the rows
        for r in rows.start..=rows.end {
            let c = (j0 + r) * (w + 1);
            let out = &mut s.corners[r];
            project_rays(self.plane, &self.corner_x[c + x0..c + x1 + 1], &self.corner_y[c + x0..c + x1 + 1], out, x0);
        }
        for r in rows.clone() {
            let c = (j0 + r) * w;
            let out = &mut s.centers[r];
            project_rays(self.plane, &self.center_x[c + x0..c + x1], &self.center_y[c + x0..c + x1], out, x0);
        }
        let prism = self.plane.prism_window.is_some();
        if prism {
            for r in rows.clone() {
                let (c0, c1) = ((j0 + r) * (w + 1), (j0 + r + 1) * (w + 1));
                for (i, p) in s.prism[r].iter_mut().enumerate().take(x1 + 1).skip(x0) {
                    *p = self.plane.in_prism_window(self.corner_x[c0 + i], self.corner_y[c0 + i])
                        || self.plane.in_prism_window(self.corner_x[c1 + i], self.corner_y[c1 + i]);
                }
            }
        }
        for r in rows.clone() {
            classify_row(
                self.plane,
                &s.corners[r],
                &s.corners[r + 1],
                &s.centers[r],
                x0..x1,
                &mut s.boxes[r],
                &mut s.class[r],
            );
        }
        // plain-ground pixels of a block row: (column, n, e, fp), then their fetched texels
        let mut plain = [(0usize, 0.0f32, 0.0f32, 0.0f32); BLOCK_COLS];
        let mut fetched = [pyramid::Fetched::default(); BLOCK_COLS];
        counts.shaded = rows.len() * (x1 - x0);
        for c0 in (x0..x1).step_by(BLOCK_COLS) {
            let c1 = (c0 + BLOCK_COLS).min(x1);
            for r in rows.clone() {
                let (top, bot, mid) = (&s.corners[r], &s.corners[r + 1], &s.centers[r]);
                let mask = &s.prism[r];
                let row = &mut band[r * w..(r + 1) * w];
                let mut np = 0;
                let [b0, b1, b2, b3] = &s.boxes[r];
                let classes = &s.class[r];
                let in_prism = |i: usize| prism && (mask[i] || mask[i + 1]);
                // the decal pixels decided without tracing (see `decide_decals`)
                let mut decided = [None; BLOCK_COLS];
                if !self.plane.exact_only {
                    let candidate = |i: usize| classes[i] == CLASS_DECAL && !in_prism(i);
                    self.decide_decals(c0..c1, [top, bot, mid], &s.boxes[r], candidate, &mut decided);
                }
                for i in c0..c1 {
                    let class = if self.plane.exact_only || in_prism(i) { CLASS_EXACT } else { classes[i] };
                    let plain_pixel = match (class, decided[i - c0]) {
                        (CLASS_PLAIN, _) | (CLASS_DECAL, Some(Coverage::Outside)) => true,
                        (CLASS_SKY, _) => {
                            row[i] = self.geo.scene.sky_radiance();
                            false
                        }
                        (CLASS_DECAL, Some(Coverage::Uniform(a))) => {
                            counts.uniform_decal += 1;
                            row[i] = a;
                            false
                        }
                        _ => {
                            counts.exact += 1;
                            row[i] = self.shade_exact(j0 + r, i, [top, bot, mid], &mut cursor, missed, &mut memo);
                            false
                        }
                    };
                    if plain_pixel && let Some(p) = plain.get_mut(np) {
                        *p = (i, mid[0][i], mid[1][i], (b1[i] - b0[i]).max(b3[i] - b2[i]));
                        np += 1;
                    }
                }
                if !self.textured {
                    for &(i, ..) in &plain[..np] {
                        row[i] = self.flat_albedo;
                    }
                    continue;
                }
                for (f, &(_, n, e, fp)) in fetched.iter_mut().zip(&plain[..np]) {
                    *f = self.pyramid.fetch(self.geo.scene, n, e, fp, &mut cursor, missed);
                }
                for (f, &(i, n, e, fp)) in fetched.iter().zip(&plain[..np]) {
                    row[i] = self.pyramid.resolve(self.geo.scene, f, n, e, fp);
                }
            }
        }
        counts
    }

    /// Decides the decals' coverage of the footprints of the `candidate` pixels among `cols` (all
    /// in one block, `cols.len() ≤ BLOCK_COLS`) of a row (`rows`: its corner rows and centre row,
    /// `boxes`: its footprint boxes), without tracing, where that is safe; `out[i − cols.start]`
    /// is the outcome, `None` where the exact path must decide.
    ///
    /// The f32 footprint box grown by the f32 ground points' error bound (1e-5 of the distance
    /// plus 1 µm, as for the decal rectangles) holds the box the exact path traces in f64, and
    /// [`Scene::ground_coverage`] is monotone in the box (a box inside a box that misses a decal
    /// misses it; a box inside a box inside one uniform part of a decal is inside it). So
    /// `Uniform(a)` and `Outside` of a grown box — or of the grown box around the footprints of
    /// a run of [`DECAL_RUN_PX`] neighbouring pixels, tried first — are each of its pixels' exact
    /// outcome: shaded once with `a`, or the texture the plain pass looks up (the exact path's
    /// `Uniform::Texture` lookup), so each pixel's value is the exact path's, bit for bit.
    /// Pixels with grazing rays (`d_z < DECAL_FAST_MIN_DZ`, where the f32 error bound does not
    /// hold) and pixels whose own grown box is `Edge` are left to the exact path.
    #[inline]
    fn decide_decals(
        &self,
        cols: Range<usize>,
        rows: [&RayRow; 3],
        boxes: &[Vec<f32>; 4],
        candidate: impl Fn(usize) -> bool,
        out: &mut [Option<Coverage>; BLOCK_COLS],
    ) {
        let [[_, _, tz], [_, _, bz], [_, _, mz]] = rows;
        let [b0, b1, b2, b3] = boxes;
        let c0 = cols.start;
        let mut fast = [false; BLOCK_COLS];
        let mut any = false;
        for i in cols.clone() {
            if candidate(i) {
                let zmin = tz[i].min(tz[i + 1]).min(bz[i]).min(bz[i + 1]).min(mz[i]);
                fast[i - c0] = zmin >= DECAL_FAST_MIN_DZ;
                any |= fast[i - c0];
            }
        }
        if !any {
            return;
        }
        let grown = |n0: f32, n1: f32, e0: f32, e1: f32| -> Coverage {
            let b = [n0, n1, e0, e1].map(f64::from);
            let far = b.iter().fold(f64::from(self.plane.h), |m, v| m.max(v.abs()));
            let m = 1e-5 * far + 1e-6;
            let (on, oe) = (self.geo.o.x, self.geo.o.y);
            self.geo.scene.ground_coverage(&GroundBox {
                n0: on + b[0] - m,
                n1: on + b[1] + m,
                e0: oe + b[2] - m,
                e1: oe + b[3] + m,
            })
        };
        for g0 in cols.clone().step_by(DECAL_RUN_PX) {
            let g1 = (g0 + DECAL_RUN_PX).min(cols.end);
            if g1 - g0 > 1 && fast[g0 - c0..g1 - c0].iter().all(|&f| f) {
                let mut u = [f32::INFINITY, f32::NEG_INFINITY, f32::INFINITY, f32::NEG_INFINITY];
                for i in g0..g1 {
                    u = [u[0].min(b0[i]), u[1].max(b1[i]), u[2].min(b2[i]), u[3].max(b3[i])];
                }
                let c = grown(u[0], u[1], u[2], u[3]);
                if c != Coverage::Edge {
                    out[g0 - c0..g1 - c0].fill(Some(c));
                    continue;
                }
            }
            for i in (g0..g1).filter(|&i| fast[i - c0]) {
                let c = grown(b0[i], b1[i], b2[i], b3[i]);
                if c != Coverage::Edge {
                    out[i - c0] = Some(c);
                }
            }
        }
    }

    /// The exact path of a pixel: its corners traced in f64, one sample where they show one
    /// uniform region, else supersampling.
    #[inline(never)]
    fn shade_exact(
        &self,
        j: usize,
        i: usize,
        rows: [&RayRow; 3],
        cursor: &mut TileCursor<'a>,
        missed: &mut Vec<TileKey>,
        memo: &mut NoiseMemo,
    ) -> f32 {
        let w = self.width;
        let geo = self.geo;
        let r = self.corner_rays;
        let (k0, k1) = (j * (w + 1) + i, (j + 1) * (w + 1) + i);
        let rays = [&r[k0], &r[k0 + 1], &r[k1], &r[k1 + 1]];
        let c = [geo.trace(rays[0]), geo.trace(rays[1]), geo.trace(rays[3]), geo.trace(rays[2])];
        let shade = if self.plane.exact_only { Uniform::Edge } else { shade_uniform(geo, &c) };
        match shade {
            Uniform::Value(v) => v,
            Uniform::Edge => supersample(geo, rays, &c, self.pattern, memo),
            Uniform::Texture(b) => {
                let [[tn, te, tz], [bn, be, bz], [mn, me, mz]] = rows;
                let zmin = tz[i].min(tz[i + 1]).min(bz[i]).min(bz[i + 1]).min(mz[i]);
                if zmin > DZ_EPS {
                    // the same texture lookup as the plain-ground pass
                    let fp = (tn[i].max(tn[i + 1]).max(bn[i]).max(bn[i + 1])
                        - tn[i].min(tn[i + 1]).min(bn[i]).min(bn[i + 1]))
                    .max(
                        te[i].max(te[i + 1]).max(be[i]).max(be[i + 1]) - te[i].min(te[i + 1]).min(be[i]).min(be[i + 1]),
                    );
                    return self.texture(mn[i], me[i], fp, cursor, missed);
                }
                // grazing rays the f32 pass does not trust: the exact texture at the centre
                let fp = (b.n1 - b.n0).max(b.e1 - b.e0);
                match geo.trace(&self.center_rays[j * w + i]) {
                    Hit::Ground(n, e) => geo.scene.texture_albedo(n, e, fp),
                    _ => supersample(geo, rays, &c, self.pattern, memo),
                }
            }
        }
    }
}

/// How a pixel whose corners were traced is shaded.
enum Uniform {
    /// One value for the whole pixel.
    Value(f32),
    /// Ground texture only (no decal in the footprint box).
    Texture(GroundBox),
    /// An edge may cross the pixel: supersample.
    Edge,
}

/// Classifies a pixel by its four traced corners `c` (TL, TR, BR, BL).
#[inline]
fn shade_uniform(geo: &FrameGeometry<'_>, c: &[Hit; 4]) -> Uniform {
    if !(c[0].same_surface(&c[1]) && c[0].same_surface(&c[2]) && c[0].same_surface(&c[3])) {
        return Uniform::Edge;
    }
    match c[0] {
        Hit::Sky => Uniform::Value(geo.scene.sky_radiance()),
        Hit::Dark => Uniform::Value(0.0),
        Hit::Ground(..) => {
            let mut b =
                GroundBox { n0: f64::INFINITY, n1: f64::NEG_INFINITY, e0: f64::INFINITY, e1: f64::NEG_INFINITY };
            for h in c {
                if let Hit::Ground(n, e) = *h {
                    b.n0 = b.n0.min(n);
                    b.n1 = b.n1.max(n);
                    b.e0 = b.e0.min(e);
                    b.e1 = b.e1.max(e);
                }
            }
            match geo.scene.ground_coverage(&b) {
                Coverage::Uniform(a) => Uniform::Value(a),
                Coverage::Edge => Uniform::Edge,
                Coverage::Outside => Uniform::Texture(b),
            }
        }
        Hit::Prism(face, _) => {
            let Some(prism) = geo.scene.prism() else {
                return Uniform::Edge;
            };
            let light = geo.scene.face_light(face);
            if face != PrismFace::Top {
                return Uniform::Value(prism.face_albedo(face, [0.0; 2]) * light);
            }
            let (mut x0, mut x1, mut y0, mut y1) = (f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY);
            for h in c {
                if let Hit::Prism(_, p) = *h {
                    x0 = x0.min(p[0]);
                    x1 = x1.max(p[0]);
                    y0 = y0.min(p[1]);
                    y1 = y1.max(p[1]);
                }
            }
            match prism.top_coverage(x0, x1, y0, y1) {
                Coverage::Uniform(a) => Uniform::Value(a * light),
                _ => Uniform::Edge,
            }
        }
    }
}

/// Supersamples a pixel: rays blended bilinearly from its corner rays `r` (TL, TR, BL, BR).
#[inline(never)]
fn supersample(
    geo: &FrameGeometry<'_>,
    r: [&[f64; 3]; 4],
    c: &[Hit; 4],
    pattern: &[[f64; 2]],
    memo: &mut NoiseMemo,
) -> f32 {
    // footprint of one sample: the pixel's extent over √N
    let mut fp = 0.0f64;
    let (mut n0, mut n1, mut e0, mut e1) = (f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY);
    let mut on_ground = 0;
    for h in c {
        if let Hit::Ground(n, e) = *h {
            on_ground += 1;
            n0 = n0.min(n);
            n1 = n1.max(n);
            e0 = e0.min(e);
            e1 = e1.max(e);
        }
    }
    if on_ground == 4 {
        fp = (n1 - n0).max(e1 - e0) / (pattern.len() as f64).sqrt();
    }
    let mut sum = 0.0f32;
    for s in pattern {
        let (a, b) = (s[0], s[1]);
        let mut ray = [0.0; 3];
        for k in 0..3 {
            let top = r[0][k] + (r[1][k] - r[0][k]) * a;
            let bot = r[2][k] + (r[3][k] - r[2][k]) * a;
            ray[k] = top + (bot - top) * b;
        }
        let hit = geo.trace(&ray);
        let f = if fp > 0.0 {
            fp
        } else if let Hit::Ground(n, e) = hit {
            // horizon or silhouette pixel: estimate from the distance
            let d = (n - geo.o.x).hypot(e - geo.o.y).hypot(geo.o.z);
            d * 2e-3
        } else {
            0.0
        };
        sum += geo.shade(&hit, f, memo);
    }
    sum / pattern.len() as f32
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn fibonacci_pattern_has_distinct_rows_and_columns() {
        let p = sample_pattern(21);
        let mut xs: Vec<usize> = p.iter().map(|s| (s[0] * 21.0) as usize).collect();
        let mut ys: Vec<usize> = p.iter().map(|s| (s[1] * 21.0) as usize).collect();
        xs.sort();
        ys.sort();
        assert_eq!(xs, (0..21).collect::<Vec<_>>());
        assert_eq!(ys, (0..21).collect::<Vec<_>>());
        let p = sample_pattern(16);
        let mut ys: Vec<usize> = p.iter().map(|s| (s[1] * 16.0) as usize).collect();
        ys.sort();
        assert_eq!(ys, (0..16).collect::<Vec<_>>());
    }
}
