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
//! 2. Per frame the corner rays are rotated into NED and intersected with the ground (and the
//!    prism where its projection may be). A pixel whose four corners land on the same surface and
//!    whose footprint (the box of the four hits) lies inside one uniform part of a pattern, or
//!    only on the smooth texture, is shaded once (the texture is band-limited to the footprint and,
//!    for speed, evaluated on a lattice of every second pixel corner and interpolated bilinearly).
//!    Any other pixel — an edge of a marker cell, of the quiet zone, of the chessboard, the prism's
//!    silhouette, the horizon — is supersampled with `samples` rays on a Fibonacci lattice
//!    (21 by default: every sample has its own row and column, so an axis-aligned edge is resolved
//!    to 1/21 px in coverage, ≤ 0.024 px in position, with no bias on average).
//! 3. Radiance is averaged in linear units (as a sensor integrates light), then exposure, noise
//!    and gamma are applied ([`crate::camera`] module docs).
//!
//! # Special poses
//! - Rays pointing at or above the horizon see the sky (uniform radiance `light.sky_radiance`).
//! - A camera at or below the ground (camera D ≥ 0 m) is buried: the ground is opaque, so the whole
//!   frame is black (zero radiance, then sensor noise). This is a rendering, not an error.
//! - A camera inside the prism sees its inner faces, unlit (black).
//! - A pose with a NaN or infinite component is refused with [`RenderError::NonFinitePose`].
//!
//! # Determinism
//! Rows are rendered in parallel with rayon; each row's noise comes from its own stream
//! `Rng::derive(frame_seed, row)` where `frame_seed` is one draw from the caller's generator, so
//! the image is bit-identical for any thread count.

use nalgebra::{Isometry3, Matrix3, Vector3};
use rayon::prelude::*;
use touchdown_core::image::GrayImage;
use touchdown_core::rng::Rng;
use touchdown_core::{Body, Camera, Ned, Pose};

use crate::camera::SimCamera;
use crate::scene::{Coverage, GroundBox, PrismFace, Scene};

mod sensor;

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

    /// Radiance of a point sample with footprint `fp_m`.
    #[inline]
    fn shade(&self, hit: &Hit, fp_m: f64) -> f32 {
        match *hit {
            Hit::Sky => self.scene.sky_radiance(),
            Hit::Dark => 0.0,
            Hit::Ground(n, e) => self.scene.ground_albedo(n, e, fp_m),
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
    /// Per-frame traced corners.
    corner_hits: Vec<Hit>,
    /// Texture sampled every second pixel corner, `(W/2+1) × (H/2+1)`; NaN where the corner does
    /// not see the ground.
    tex_grid: Vec<f32>,
    /// Linear radiance of the current frame.
    radiance: Vec<f32>,
    /// Accumulator for motion blur.
    accum: Vec<f32>,
    /// Largest |(x, y)| of a normalised pixel-corner ray: the tangent of the widest field angle.
    max_ray_slope: f64,
    sensor: Sensor,
}

/// Largest spacing (px) of image motion between two motion-blur sub-frames: finer than the
/// anti-aliasing of the edges, so the blur is a smooth smear and not a set of ghost images.
pub const MAX_BLUR_SAMPLE_SPACING_PX: f64 = 0.25;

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

    /// A renderer with explicit options.
    pub fn with_options(scene: &Scene, camera: &SimCamera, options: RenderOptions) -> Result<Self, RenderError> {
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
            scene: scene.clone(),
            camera: camera.clone(),
            options,
            width: w,
            height: h,
            max_ray_slope,
            corner_rays,
            center_rays,
            pattern: sample_pattern(options.samples),
            corner_hits: vec![Hit::Sky; (w + 1) * (h + 1)],
            tex_grid: vec![f32::NAN; (w / 2 + 1) * (h / 2 + 1)],
            radiance: vec![0.0; w * h],
            accum: vec![0.0; w * h],
            sensor: Sensor::new(camera.config()),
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

    /// Renders one frame (no motion blur) into `out` (resized to the camera's size).
    pub fn render(
        &mut self,
        ned_from_camera: &Pose<Ned, Camera>,
        rng: &mut Rng,
        out: &mut GrayImage,
    ) -> Result<(), RenderError> {
        self.render_radiance(ned_from_camera)?;
        let seed = rng.next_u64();
        self.sensor.expose(&self.radiance, self.width, seed, out);
        Ok(())
    }

    /// An upper bound (px) on how far any visible scene point moves in the image between the
    /// camera poses `start` and `end`; infinite when the camera is too close to the scene for a
    /// bound (within 5 cm of the top of the highest object).
    ///
    /// For a point at depth Z seen along a normalised ray (x, y) with |(x, y)| ≤ r, a camera
    /// translation Δp moves it by at most f·|Δp|·(1 + r)/Z pixels and a rotation Δθ by at most
    /// f·Δθ·(1 + r²). Every surface lies at least h (the camera's height above the highest
    /// surface: the ground, or the prism's top) away along the ray, so Z ≥ h/√(1 + r²). The
    /// bound is scaled by 1.25 for lens distortion (which changes the local magnification by far
    /// less than that for every camera the configuration accepts).
    pub fn image_motion_bound_px(&self, start: &Pose<Ned, Camera>, end: &Pose<Ned, Camera>) -> f64 {
        let model = self.camera.model();
        let f = model.fx.max(model.fy);
        let r = self.max_ray_slope;
        let top_m = self.scene.prism().map_or(0.0, |p| p.height_m);
        let height_m = -start.translation().z.max(end.translation().z) - top_m;
        if !(height_m > 0.05) {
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
        let max = self.camera.config().motion_blur_samples.max(1) as usize;
        let motion_px = self.image_motion_bound_px(start, end);
        if !motion_px.is_finite() {
            return max;
        }
        ((motion_px / MAX_BLUR_SAMPLE_SPACING_PX).ceil() as usize).clamp(1, max)
    }

    /// Renders one frame with motion blur: the average of [`Renderer::motion_blur_samples`]
    /// sub-frames at poses interpolated (linearly in position, spherically in attitude) between
    /// the camera pose at the start and at the end of the exposure, each at the centre of its
    /// share of the exposure.
    pub fn render_motion(
        &mut self,
        start: &Pose<Ned, Camera>,
        end: &Pose<Ned, Camera>,
        rng: &mut Rng,
        out: &mut GrayImage,
    ) -> Result<(), RenderError> {
        let n = self.motion_blur_samples(start, end);
        let mut accum = std::mem::take(&mut self.accum);
        accum.iter_mut().for_each(|a| *a = 0.0);
        for k in 0..n {
            let s = (k as f64 + 0.5) / n as f64;
            let pose: Pose<Ned, Camera> = Pose::from_isometry(interpolate(&start.iso, &end.iso, s));
            let r = self.render_radiance(&pose);
            if let Err(e) = r {
                self.accum = accum;
                return Err(e);
            }
            accum.iter_mut().zip(&self.radiance).for_each(|(a, &l)| *a += l / n as f32);
        }
        let seed = rng.next_u64();
        self.sensor.expose(&accum, self.width, seed, out);
        self.accum = accum;
        Ok(())
    }

    /// Renders the linear radiance of a frame (before the sensor) and returns it, row-major.
    pub fn render_radiance(&mut self, ned_from_camera: &Pose<Ned, Camera>) -> Result<&[f32], RenderError> {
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
        let geo = FrameGeometry { scene: &self.scene, r, o, prism, prism_window, buried: o.z >= 0.0 };
        let w = self.width;
        // 1. trace the corner grid
        let corner_rays = &self.corner_rays;
        self.corner_hits.par_chunks_mut(w + 1).zip(corner_rays.par_chunks(w + 1)).for_each(|(hits, rays)| {
            for (h, ray) in hits.iter_mut().zip(rays) {
                *h = geo.trace(ray);
            }
        });
        // 2. the texture on a 2-pixel lattice (see `texture_lattice`)
        let textured = self.scene.is_textured();
        if textured {
            texture_lattice(&self.scene, &self.corner_hits, w, self.height, &mut self.tex_grid);
        }
        // 3. shade pixels
        let tex_grid = &self.tex_grid;
        let tw = w / 2 + 1;
        let corner_hits = &self.corner_hits;
        let center_rays = &self.center_rays;
        let pattern = &self.pattern;
        let all = self.options.supersample_all;
        self.radiance.par_chunks_mut(w).enumerate().for_each(|(j, row)| {
            let top = &corner_hits[j * (w + 1)..(j + 1) * (w + 1)];
            let bot = &corner_hits[(j + 1) * (w + 1)..(j + 2) * (w + 1)];
            let rtop = &corner_rays[j * (w + 1)..(j + 1) * (w + 1)];
            let rbot = &corner_rays[(j + 1) * (w + 1)..(j + 2) * (w + 1)];
            for (i, px) in row.iter_mut().enumerate() {
                let c = [top[i], top[i + 1], bot[i + 1], bot[i]];
                let tex = if textured { interpolate_texture(tex_grid, tw, i, j) } else { None };
                let single = if all { None } else { shade_uniform(&geo, &c, &center_rays[j * w + i], tex) };
                *px = match single {
                    Some(v) => v,
                    None => supersample(&geo, [&rtop[i], &rtop[i + 1], &rbot[i], &rbot[i + 1]], &c, pattern),
                };
            }
        });
        Ok(&self.radiance)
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

/// The camera pose of a vehicle pose through a camera's mount.
pub fn ned_from_camera(camera: &SimCamera, ned_from_body: &Pose<Ned, Body>) -> Pose<Ned, Camera> {
    *ned_from_body * camera.body_from_camera()
}

fn interpolate(a: &Isometry3<f64>, b: &Isometry3<f64>, s: f64) -> Isometry3<f64> {
    let t = a.translation.vector.lerp(&b.translation.vector, s);
    let q = a.rotation.slerp(&b.rotation, s);
    Isometry3::from_parts(t.into(), q)
}

/// Samples the ground texture at every second pixel corner (where the corner sees the ground),
/// with the footprint of a 2-pixel cell. Texture-only pixels are then shaded by bilinear
/// interpolation of this lattice at their centre: the texture is band-limited to ≥ 2 footprints
/// anyway (its octaves fade out below 4 footprints), so the lattice costs little detail and saves
/// three quarters of the texture evaluations, which dominate the frame time.
fn texture_lattice(scene: &Scene, corner_hits: &[Hit], w: usize, h: usize, out: &mut [f32]) {
    let tw = w / 2 + 1;
    let ground = |ci: usize, cj: usize| -> Option<(f64, f64)> {
        match corner_hits.get(cj.min(h) * (w + 1) + ci.min(w)) {
            Some(Hit::Ground(n, e)) => Some((*n, *e)),
            _ => None,
        }
    };
    out.par_chunks_mut(tw).enumerate().for_each(|(gj, row)| {
        for (gi, t) in row.iter_mut().enumerate() {
            let (ci, cj) = (2 * gi, 2 * gj);
            *t = match ground(ci, cj) {
                None => f32::NAN,
                Some((n, e)) => {
                    // footprint: the largest ground step to a lattice neighbour
                    let mut fp = 0.0f64;
                    for (ni, nj) in [(ci + 2, cj), (ci.saturating_sub(2), cj), (ci, cj + 2), (ci, cj.saturating_sub(2))]
                    {
                        if let Some((n2, e2)) = ground(ni, nj) {
                            fp = fp.max((n2 - n).abs().max((e2 - e).abs()));
                        }
                    }
                    scene.texture_albedo(n, e, fp)
                }
            };
        }
    });
}

/// Bilinear interpolation of the texture lattice at the centre of pixel (i, j), which lies at
/// lattice coordinates ((i + ½)/2, (j + ½)/2); `None` if a lattice point is missing.
#[inline]
fn interpolate_texture(grid: &[f32], tw: usize, i: usize, j: usize) -> Option<f32> {
    let (i0, j0) = (i / 2, j / 2);
    let fx = if i.is_multiple_of(2) { 0.25f32 } else { 0.75 };
    let fy = if j.is_multiple_of(2) { 0.25f32 } else { 0.75 };
    if i0 + 1 >= tw {
        return None;
    }
    let a = *grid.get(j0 * tw + i0)?;
    let b = *grid.get(j0 * tw + i0 + 1)?;
    let c = *grid.get((j0 + 1) * tw + i0)?;
    let d = *grid.get((j0 + 1) * tw + i0 + 1)?;
    let v = (a + (b - a) * fx) + ((c + (d - c) * fx) - (a + (b - a) * fx)) * fy;
    if v.is_nan() { None } else { Some(v) }
}

/// Shades a pixel with one sample if its four corners `c` (TL, TR, BR, BL) show one uniform
/// region; `None` when it must be supersampled. `tex` is the interpolated texture at the pixel
/// centre, when available.
#[inline]
fn shade_uniform(geo: &FrameGeometry<'_>, c: &[Hit; 4], center_ray: &[f64; 3], tex: Option<f32>) -> Option<f32> {
    if !(c[0].same_surface(&c[1]) && c[0].same_surface(&c[2]) && c[0].same_surface(&c[3])) {
        return None;
    }
    match c[0] {
        Hit::Sky => Some(geo.scene.sky_radiance()),
        Hit::Dark => Some(0.0),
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
                Coverage::Uniform(a) => Some(a),
                Coverage::Edge => None,
                Coverage::Outside => {
                    if tex.is_some() {
                        return tex;
                    }
                    let fp = (b.n1 - b.n0).max(b.e1 - b.e0);
                    // no decal in the footprint: the texture alone
                    match geo.trace(center_ray) {
                        Hit::Ground(n, e) => Some(geo.scene.texture_albedo(n, e, fp)),
                        _ => None,
                    }
                }
            }
        }
        Hit::Prism(face, _) => {
            let prism = geo.scene.prism()?;
            let light = geo.scene.face_light(face);
            if face != PrismFace::Top {
                return Some(prism.face_albedo(face, [0.0; 2]) * light);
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
                Coverage::Uniform(a) => Some(a * light),
                _ => None,
            }
        }
    }
}

/// Supersamples a pixel: rays blended bilinearly from its corner rays `r` (TL, TR, BL, BR).
#[inline(never)]
fn supersample(geo: &FrameGeometry<'_>, r: [&[f64; 3]; 4], c: &[Hit; 4], pattern: &[[f64; 2]]) -> f32 {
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
        sum += geo.shade(&hit, f);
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
