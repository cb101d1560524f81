//! ArUco marker detection (the paper's Sec. 2.1, following OpenCV's `ArucoDetector`).
//!
//! Pipeline, per frame:
//! 1. adaptive mean threshold (inverted, constant C) at each window size
//!    `adaptive_thresh_win_size_min..=max` step `step`, from running row sums ([`threshold`]);
//! 2. connected components of each binary image by run-length labelling ([`runs`]); the outer
//!    border of each component that can hold a marker (bounding box large enough for
//!    `min_marker_perimeter_rate`, at least one hole: the white cells) is followed as Suzuki's
//!    algorithm does ([`contours`] is the full tracer, kept for reference and benches);
//! 3. Douglas–Peucker approximation and OpenCV's convex-quadrilateral rules ([`quad`]);
//! 4. candidates sorted by size, largest first; one too close to an accepted marker is skipped
//!    (OpenCV's near-duplicate rule, `min_marker_distance_rate`), one identical to a candidate
//!    that already failed is not decoded again;
//! 5. perspective removal by the homography of Eq. 3, Otsu binarisation, border check and
//!    identification in all four rotations within `floor(max_correction_bits ×
//!    error_correction_rate)` bits ([`bits`]);
//! 6. sub-pixel corner refinement by fitting lines to the sub-pixel edge of the black border
//!    ([`refine`]).
//!
//! [`ArucoDetector`] owns every buffer: after the first frames of a given size, detection
//! allocates nothing.
//!
//! # Differences from OpenCV (on purpose)
//! - One threshold window of 7 px by default instead of OpenCV's three (3, 13, 23). Measured on
//!   bench/aruco (720 frames, markers 12–400 px, blur, noise, clutter), the single 7-px window
//!   finds more markers than OpenCV's three windows in every size bucket (bench/RESULTS.md) at
//!   a third of the cost; OpenCV's windows remain available through the parameters.
//! - Only outer borders of components are candidates (OpenCV also follows hole borders, e.g.
//!   the inside of a quiet zone; their quads fail the black-border check), and only of
//!   components with a hole and a bounding box that can hold `min_marker_perimeter_rate`.
//! - Corner refinement is on by default ([`CornerRefinement::Edges`]; OpenCV's default is none,
//!   which leaves integer corners half a pixel inside the marker).
//! - The threshold box is clipped at the image edges instead of replicating the border.
//! - Near-duplicates: instead of grouping candidates and decoding the largest of each group, every
//!   candidate is tried largest first and suppressed only by an *accepted* marker, so a group whose
//!   largest member fails to decode can still be found through another member.
//! - Bits are sampled with bilinear interpolation at cell-centred sample points rather than by
//!   nearest-neighbour warping.
//! - Clipped levels: when a marker's edge profiles read the 8-bit clip levels, the common bias
//!   that clipping gives every outer edge is measured on the black border's inner edges (the
//!   border's apparent width against its known width) and removed ([`refine`] module docs).
//!   OpenCV has no such step.

pub mod bits;
pub mod contours;
pub mod homography;
pub mod quad;
pub mod refine;
pub mod runs;
pub mod sample;
pub mod threshold;

use touchdown_core::image::{GrayImage, PixelRect};

use crate::dictionary::Dictionary;

pub use quad::QuadRejection;
pub use refine::RefineParams;

/// Corner refinement after identification.
#[derive(Copy, Clone, Debug, PartialEq, Eq, Default)]
pub enum CornerRefinement {
    /// Integer corners of the contour polygon (OpenCV `CORNER_REFINE_NONE`).
    None,
    /// Lines fitted to the sub-pixel edge of each side, intersected (our own method; plays the
    /// role of OpenCV's `CORNER_REFINE_SUBPIX`/`CONTOUR`). The default.
    #[default]
    Edges,
}

/// Detector parameters. Names follow OpenCV's `aruco::DetectorParameters` where the meaning is
/// the same; defaults are OpenCV's unless stated.
#[derive(Clone, Debug, PartialEq)]
pub struct DetectorParams {
    /// Smallest adaptive-threshold window (px, odd, ≥ 3). Default 7 (OpenCV: 3; see the module
    /// docs for why one window).
    pub adaptive_thresh_win_size_min: usize,
    /// Largest adaptive-threshold window (px, ≤ 255). Default 7 (OpenCV: 23).
    pub adaptive_thresh_win_size_max: usize,
    /// Window size step (px, ≥ 1). Default 10 (OpenCV's; with min = max = 7 one window).
    pub adaptive_thresh_win_size_step: usize,
    /// Threshold constant C (grey levels): a pixel is dark when it is at least C below its
    /// window mean. Default 7.
    pub adaptive_thresh_constant: f64,
    /// Minimum contour length as a fraction of max(width, height). Default 0.03.
    pub min_marker_perimeter_rate: f64,
    /// Maximum contour length as a fraction of max(width, height). Default 4.0.
    pub max_marker_perimeter_rate: f64,
    /// Douglas–Peucker tolerance as a fraction of the contour length. Default 0.03.
    pub polygonal_approx_accuracy_rate: f64,
    /// Shortest quadrilateral side as a fraction of the contour length. Default 0.05.
    pub min_corner_distance_rate: f64,
    /// Minimum distance of any corner to the image edge (px). Default 3.
    pub min_distance_to_border: u32,
    /// Two candidates whose mean corner distance is below this fraction of the smaller
    /// perimeter are the same marker. Default 0.125 (OpenCV ≥ 4.8.1).
    pub min_marker_distance_rate: f64,
    /// Width of the black border in cells. Default 1.
    pub marker_border_bits: usize,
    /// Samples per cell side when removing the perspective. Default 4.
    pub perspective_remove_pixel_per_cell: usize,
    /// Fraction of each cell side ignored at its edges. Default 0.13.
    pub perspective_remove_ignored_margin_per_cell: f64,
    /// Border cells allowed to be white, as a fraction of `marker_size²` (OpenCV's rule).
    /// Default 0.35.
    pub max_erroneous_bits_in_border_rate: f64,
    /// Below this grey-level standard deviation the marker interior is uniform (no Otsu).
    /// Default 5.
    pub min_otsu_std_dev: f64,
    /// Fraction of the dictionary's `max_correction_bits` that may be corrected. Default 0.6.
    pub error_correction_rate: f64,
    /// Soft-decision limit on corrected bits (ours, not OpenCV's): a cell may be corrected only
    /// when its mean intensity is within this fraction of the marker's contrast (difference of
    /// the Otsu class means) from the Otsu threshold. A cell at its class's level is ≈ 0.5 away.
    /// Default 0.35; 0.5 or more accepts every correction (OpenCV's behaviour).
    pub max_corrected_cell_margin: f64,
    /// Corner refinement. Default [`CornerRefinement::Edges`] (OpenCV's default is none).
    pub corner_refinement: CornerRefinement,
    /// Tunables of the edge refinement.
    pub refine: RefineParams,
    /// Keep the candidates that were not identified (see [`ArucoDetector::rejected`]).
    /// Default false.
    pub report_rejected: bool,
    /// Largest image accepted (pixels). Default 100 000 000 (the scratch buffers take about
    /// 5 bytes per pixel).
    pub max_image_pixels: u64,
}

impl Default for DetectorParams {
    fn default() -> Self {
        Self {
            adaptive_thresh_win_size_min: 7,
            adaptive_thresh_win_size_max: 7,
            adaptive_thresh_win_size_step: 10,
            adaptive_thresh_constant: 7.0,
            min_marker_perimeter_rate: 0.03,
            max_marker_perimeter_rate: 4.0,
            polygonal_approx_accuracy_rate: 0.03,
            min_corner_distance_rate: 0.05,
            min_distance_to_border: 3,
            min_marker_distance_rate: 0.125,
            marker_border_bits: 1,
            perspective_remove_pixel_per_cell: 4,
            perspective_remove_ignored_margin_per_cell: 0.13,
            max_erroneous_bits_in_border_rate: 0.35,
            min_otsu_std_dev: 5.0,
            error_correction_rate: 0.6,
            max_corrected_cell_margin: MARGIN_DEFAULT,
            corner_refinement: CornerRefinement::Edges,
            refine: RefineParams::default(),
            report_rejected: false,
            max_image_pixels: 100_000_000,
        }
    }
}

/// Errors of the detector.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DetectError {
    /// A parameter is out of its valid range.
    #[error("invalid detector parameter {name}: {reason}")]
    InvalidParam {
        /// Parameter name (as in [`DetectorParams`]).
        name: &'static str,
        /// What is wrong.
        reason: String,
    },
    /// The image exceeds [`DetectorParams::max_image_pixels`].
    #[error("image {width}×{height} exceeds the detector's limit of {max_pixels} pixels")]
    ImageTooLarge {
        /// Image width (px).
        width: usize,
        /// Image height (px).
        height: usize,
        /// The limit.
        max_pixels: u64,
    },
}

impl DetectorParams {
    /// The largest adaptive-threshold window the detector runs (px; `None` when the window
    /// sequence `min | 1, + step, …, ≤ max` is empty).
    pub fn largest_threshold_window_px(&self) -> Option<usize> {
        let first = self.adaptive_thresh_win_size_min | 1;
        let step = self.adaptive_thresh_win_size_step.max(1);
        (first <= self.adaptive_thresh_win_size_max)
            .then(|| first + (self.adaptive_thresh_win_size_max - first) / step * step)
    }

    /// Margin (px) around a marker, measured from the bounding box of the corners
    /// [`ArucoDetector::detect`] reports for it, such that [`ArucoDetector::detect_in`] on a
    /// window holding that margin (e.g. [`PixelRect::around_points`] of the corners grown by it)
    /// reads no pixel outside the window for this marker and reports it to the bit as `detect`
    /// does on the whole image (given a quiet zone that separates the marker's dark component
    /// from other dark shapes). Default parameters: 14 px; OpenCV's windows 3..=23: 14 px.
    ///
    /// Every stage of `detect_in` that reads pixels outside the marker is one term; the margin is
    /// the largest (each is a requirement on its own reads, so they do not add):
    /// - **threshold and contour**: the marker's dark component covers the reported corners' box
    ///   plus `EDGE_HALO_PX` (2: the anti-aliased edge pixel and blur); the labeller must see the
    ///   ring of 1 px around it, and the binary value of each of these pixels reads the box of
    ///   half the largest threshold window around it (`half`, of
    ///   [`largest_threshold_window_px`](Self::largest_threshold_window_px); the box is clipped
    ///   at the window's edge, so a pixel nearer the edge than that may flip): `half + 2 + 1`.
    /// - **corner moves**: the reported corners may lie away from the corners the stages below
    ///   start from: the final refinement moves them by at most `refine.max_move_px` (when
    ///   [`CornerRefinement::Edges`]), and the decode retry on refined corners (cells below 6 px)
    ///   moved the contour corners by at most `min(refine.max_move_px, 1 + 0.5 · 6)`; `moves`
    ///   is the sum of the two (refinement refuses larger moves).
    /// - **refinement reads** (retry and final): each profile starts on a side of the start
    ///   corners and reads up to `ceil(max(refine.search_px, 2.5) / 0.25) · 0.25 + 2.5` px out
    ///   (the step search across the edge, then the plateau and the crossing walk at ≤ 2.5 px
    ///   from the steepest point; the later passes search a shorter range), bilinear sampling
    ///   reads the next pixel up: `reach + moves + 0.5`, rounded up (the half pixel: a window
    ///   from `around_points` starts at the pixel holding its edge). The later passes start from
    ///   the earlier passes' corners, assumed within `moves` of the result too (a pass that
    ///   moves a corner further is not bounded here; the refinement refuses such a final move).
    /// - **border rule**: the contour corners must lie `min_distance_to_border` inside the
    ///   window: `min_distance_to_border + moves + 0.5`, rounded up.
    /// - decoding samples inside the quad (+ 1 px of bilinear), within the refinement's term;
    ///   the perimeter rules use the whole image's size, not the window's.
    pub fn roi_exact_margin_px(&self) -> usize {
        let threshold = self.largest_threshold_window_px().map_or(0, |w| w / 2 + EDGE_HALO_PX + 1);
        let r = &self.refine;
        let retry_move = r.max_move_px.min(1.0 + 0.5 * RETRY_MAX_CELL_PX);
        let final_move = if self.corner_refinement == CornerRefinement::Edges { r.max_move_px } else { 0.0 };
        let moves = retry_move + final_move;
        let range = r.search_px.max(REFINE_PLATEAU_MAX_PX);
        let reach = (range / REFINE_STEP_PX).ceil() * REFINE_STEP_PX + REFINE_PLATEAU_MAX_PX;
        let refine = reach + moves + 0.5;
        let border = self.min_distance_to_border as f64 + moves + 0.5;
        // the parameters are validated finite and positive; a huge or NaN value saturates (the
        // margin only grows the window, clipped to the image)
        let px = |v: f64| if v.is_finite() { v.ceil().min(usize::MAX as f64) as usize } else { usize::MAX };
        threshold.max(px(refine)).max(px(border))
    }

    /// Checks every field; the detector constructor calls it.
    pub fn validate(&self) -> Result<(), DetectError> {
        let bad = |name: &'static str, reason: &str| Err(DetectError::InvalidParam { name, reason: reason.into() });
        let finite_pos = |v: f64| v.is_finite() && v > 0.0;
        if self.adaptive_thresh_win_size_min < 3 {
            return bad("adaptive_thresh_win_size_min", "must be at least 3");
        }
        if self.adaptive_thresh_win_size_max > 255 {
            return bad("adaptive_thresh_win_size_max", "must be at most 255 (box sums are kept in 32 bits)");
        }
        if self.adaptive_thresh_win_size_max < self.adaptive_thresh_win_size_min {
            return bad("adaptive_thresh_win_size_max", "must be at least adaptive_thresh_win_size_min");
        }
        if self.adaptive_thresh_win_size_step == 0 {
            return bad("adaptive_thresh_win_size_step", "must be at least 1");
        }
        if !self.adaptive_thresh_constant.is_finite() || self.adaptive_thresh_constant.abs() > 255.0 {
            return bad("adaptive_thresh_constant", "must be finite, within ±255");
        }
        if !finite_pos(self.min_marker_perimeter_rate) || !finite_pos(self.max_marker_perimeter_rate) {
            return bad("min/max_marker_perimeter_rate", "must be finite and positive");
        }
        if self.max_marker_perimeter_rate < self.min_marker_perimeter_rate {
            return bad("max_marker_perimeter_rate", "must be at least min_marker_perimeter_rate");
        }
        if !finite_pos(self.polygonal_approx_accuracy_rate) || self.polygonal_approx_accuracy_rate > 1.0 {
            return bad("polygonal_approx_accuracy_rate", "must be in (0, 1]");
        }
        if !(self.min_corner_distance_rate.is_finite() && self.min_corner_distance_rate >= 0.0) {
            return bad("min_corner_distance_rate", "must be finite and ≥ 0");
        }
        if !(self.min_marker_distance_rate.is_finite() && self.min_marker_distance_rate >= 0.0) {
            return bad("min_marker_distance_rate", "must be finite and ≥ 0");
        }
        if self.marker_border_bits == 0 || self.marker_border_bits > 4 {
            return bad("marker_border_bits", "must be 1 to 4");
        }
        if self.perspective_remove_pixel_per_cell == 0 || self.perspective_remove_pixel_per_cell > 32 {
            return bad("perspective_remove_pixel_per_cell", "must be 1 to 32");
        }
        if !(0.0..0.5).contains(&self.perspective_remove_ignored_margin_per_cell) {
            return bad("perspective_remove_ignored_margin_per_cell", "must be in [0, 0.5)");
        }
        if !(0.0..=1.0).contains(&self.max_erroneous_bits_in_border_rate) {
            return bad("max_erroneous_bits_in_border_rate", "must be in [0, 1]");
        }
        if !(self.min_otsu_std_dev.is_finite() && self.min_otsu_std_dev >= 0.0) {
            return bad("min_otsu_std_dev", "must be finite and ≥ 0");
        }
        // NaN is invalid, +∞ is "accept every correction"
        if self.max_corrected_cell_margin.is_nan() || self.max_corrected_cell_margin < 0.0 {
            return bad("max_corrected_cell_margin", "must be ≥ 0");
        }
        if !(0.0..=1.0).contains(&self.error_correction_rate) {
            return bad("error_correction_rate", "must be in [0, 1]");
        }
        let r = &self.refine;
        if !(finite_pos(r.search_px) && finite_pos(r.max_move_px) && r.min_contrast.is_finite()) || r.passes == 0 {
            return bad("refine", "search_px and max_move_px must be positive, passes ≥ 1");
        }
        Ok(())
    }
}

/// One identified marker.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct DetectedMarker {
    /// Marker id in the dictionary.
    pub id: u32,
    /// Corners in pixels, OpenCV order TL, TR, BR, BL of the marker's own frame (clockwise in
    /// the image for a marker seen from the front), pixel-centre convention.
    pub corners_px: [[f64; 2]; 4],
    /// Bits corrected during identification.
    pub hamming: u32,
    /// Whether the corners were refined (false when refinement is off or failed for this marker).
    pub refined: bool,
}

/// Why a quadrilateral candidate was not identified as a marker.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub enum Rejection {
    /// The sampling grid left the image or the homography was degenerate.
    Sampling,
    /// Too many white cells in the black border.
    Border {
        /// White border cells found.
        errors: u32,
    },
    /// The inner code is not within the correction distance of any marker.
    UnknownCode,
}

/// A candidate quadrilateral that was not identified.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct RejectedCandidate {
    /// Its corners (clockwise in the image, integer contour positions).
    pub corners_px: [[f64; 2]; 4],
    /// The reason.
    pub reason: Rejection,
}

#[derive(Copy, Clone, Debug)]
struct Candidate {
    corners: [[f64; 2]; 4],
    perimeter_px: f64,
}

/// Default of [`DetectorParams::max_corrected_cell_margin`]. Measured on bench/aruco: 0.35
/// removes the scene false positive (a random-bit distractor within 1 bit of a 5X5_1000 code)
/// for 2 of 263 markers of 20–40 px (recall still above OpenCV's); 0.25 costs 6 + 7 markers.
const MARGIN_DEFAULT: f64 = 0.35;

/// A margin (px) around a marker inside a [`ArucoDetector::detect_in`] window that is enough for
/// its result to be exactly [`ArucoDetector::detect`]'s with the default parameters and with
/// OpenCV's default threshold windows (3, 13, 23 px): an upper bound of
/// [`DetectorParams::roi_exact_margin_px`] for those (14 px for both), kept for callers that do
/// not know the parameters. Prefer [`DetectorParams::roi_exact_margin_px`], the margin the
/// parameters actually need.
pub const ROI_EXACT_MARGIN_PX: usize = 32;

/// Pixels beyond the pixel holding the edge of the reported corners' bounding box that the
/// marker's dark component may cover (px): the anti-aliased edge pixel (1) and what blur spreads
/// of the black border across the edge (1; the simulator's motion blur of ≤ 2 px and the
/// σ ≤ 1.2 px Gaussian blur of the window tests). Used by [`DetectorParams::roi_exact_margin_px`].
const EDGE_HALO_PX: usize = 2;

/// Step (px) of the edge search along a refinement profile (refine.rs, `edge_offset`: `STEP`).
const REFINE_STEP_PX: f64 = 0.25;

/// Largest plateau distance of the refinement (px; refine.rs, `refine_corners`: `a` is
/// `0.5 · cell` clamped to [1, 2.5]; the crossing walk covers `ceil(a / 0.125) · 0.125 ≤ 2.5`).
const REFINE_PLATEAU_MAX_PX: f64 = 2.5;

/// Largest cell (px) for which an unknown code is decoded again on refined corners: integer
/// contour corners are off by up to a pixel, which only misplaces the bit samples of small
/// cells. Measured on bench/aruco: the same recall as retrying every size (cells up to 6 px,
/// sides up to ≈ 40 px, are where the retry finds markers), and clutter is not refined in vain.
const RETRY_MAX_CELL_PX: f64 = 6.0;

/// Longest outer border followed, as a multiple of `bw + bh + 2` px (a convex 8-connected outline
/// in a box `bw + 1` by `bh + 1` px has at most `2·(bw + bh)` points). Longer borders are ragged
/// texture, not a quadrilateral, and are neither followed further nor approximated. Measured on
/// bench/aruco (session 3): 2.0 and 3.0 find the same 868 markers with the same corners and 0 false
/// positives, and 2.0 cuts the CPU time of cluttered frames by about 12 % (1.70 -> 1.49 ms scenes).
const HAIRY_OUTLINE_FACTOR: f64 = 2.0;

/// Mean squared distance between the corners of two quads over the 4 cyclic pairings.
fn mean_corner_dist_sq(a: &[[f64; 2]; 4], b: &[[f64; 2]; 4]) -> f64 {
    (0..4)
        .map(|shift| {
            (0..4)
                .map(|i| {
                    let (p, q) = (a[i], b[(i + shift) % 4]);
                    (p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2)
                })
                .sum::<f64>()
                / 4.0
        })
        .fold(f64::INFINITY, f64::min)
}

fn perimeter(c: &[[f64; 2]; 4]) -> f64 {
    (0..4).map(|i| (c[(i + 1) % 4][0] - c[i][0]).hypot(c[(i + 1) % 4][1] - c[i][1])).sum()
}

/// A reusable ArUco detector for one dictionary; it owns its scratch buffers.
#[derive(Debug)]
pub struct ArucoDetector<'d> {
    dict: &'d Dictionary,
    params: DetectorParams,
    row_sums: threshold::RowSums,
    labels: Vec<u8>,
    components: runs::Components,
    points: Vec<[i32; 2]>,
    candidates: Vec<Candidate>,
    failed: Vec<[[f64; 2]; 4]>,
    samples: Vec<u8>,
    cells: Vec<u8>,
    margins: Vec<f32>,
    edge_pts: Vec<[f64; 2]>,
    markers: Vec<DetectedMarker>,
    rejected: Vec<RejectedCandidate>,
    roi_image: GrayImage,
}

impl<'d> ArucoDetector<'d> {
    /// A detector for `dict` with `params` (validated).
    pub fn new(dict: &'d Dictionary, params: DetectorParams) -> Result<Self, DetectError> {
        params.validate()?;
        Ok(Self {
            dict,
            params,
            row_sums: Default::default(),
            labels: Vec::new(),
            components: Default::default(),
            points: Vec::new(),
            candidates: Vec::new(),
            failed: Vec::new(),
            samples: Vec::new(),
            cells: Vec::new(),
            margins: Vec::new(),
            edge_pts: Vec::new(),
            markers: Vec::new(),
            rejected: Vec::new(),
            roi_image: GrayImage::default(),
        })
    }

    /// The parameters.
    pub fn params(&self) -> &DetectorParams {
        &self.params
    }

    /// The dictionary.
    pub fn dictionary(&self) -> &'d Dictionary {
        self.dict
    }

    /// Candidates of the last [`detect`](Self::detect) that were not identified (empty unless
    /// [`DetectorParams::report_rejected`]).
    pub fn rejected(&self) -> &[RejectedCandidate] {
        &self.rejected
    }

    /// Total capacity of the scratch buffers in bytes (to check that steady-state detection
    /// does not grow them).
    pub fn scratch_capacity_bytes(&self) -> usize {
        use std::mem::size_of;
        self.row_sums.capacity_bytes()
            + self.labels.capacity()
            + self.components.capacity_bytes()
            + self.points.capacity() * size_of::<[i32; 2]>()
            + self.candidates.capacity() * size_of::<Candidate>()
            + self.failed.capacity() * size_of::<[[f64; 2]; 4]>()
            + self.samples.capacity()
            + self.cells.capacity()
            + self.margins.capacity() * size_of::<f32>()
            + self.edge_pts.capacity() * size_of::<[f64; 2]>()
            + self.markers.capacity() * size_of::<DetectedMarker>()
            + self.rejected.capacity() * size_of::<RejectedCandidate>()
            + self.roi_image.data().len()
    }

    /// Decodes one candidate; on success pushes the marker (corners rotated to the marker's
    /// TL, TR, BR, BL) and returns `None`, else the reason.
    fn decode(
        &mut self,
        img: &GrayImage,
        corners: &[[f64; 2]; 4],
        bp: &bits::BitParams,
        grid: usize,
        max_border_errors: usize,
        max_hamming: u32,
    ) -> Option<Rejection> {
        if !bits::extract_cells(img, corners, bp, &mut self.samples, &mut self.cells, &mut self.margins) {
            return Some(Rejection::Sampling);
        }
        let errors = bits::border_errors(&self.cells, grid, bp.border_bits);
        if errors > max_border_errors {
            return Some(Rejection::Border { errors: errors as u32 });
        }
        let code = bits::inner_code(&self.cells, bp.marker_size, bp.border_bits);
        let Some(m) = self.dict.identify(code, max_hamming) else { return Some(Rejection::UnknownCode) };
        if m.hamming > 0 && self.params.max_corrected_cell_margin < 0.5 {
            // soft decision: a corrected cell must be genuinely ambiguous (blur, noise,
            // perspective leave it between black and white); a clear cell of the other colour
            // means the pattern is another one, not this marker with an error
            let stored = self.dict.rotated_code(m.id, m.rotation).unwrap_or(code);
            let (ms, bb) = (bp.marker_size, bp.border_bits);
            let nbits = ms * ms;
            let mut diff = stored ^ code;
            while diff != 0 {
                let bit = diff.trailing_zeros() as usize;
                diff &= diff - 1;
                let k = nbits - 1 - bit; // row-major cell index, MSB first
                let cell = (k / ms + bb) * grid + k % ms + bb;
                let margin = self.margins.get(cell).copied().unwrap_or(1.0).abs() as f64;
                if margin > self.params.max_corrected_cell_margin {
                    return Some(Rejection::UnknownCode);
                }
            }
        }
        let r = m.rotation as usize % 4;
        let corners_px = std::array::from_fn(|i| corners[(i + 4 - r) % 4]);
        self.markers.push(DetectedMarker { id: m.id, corners_px, hamming: m.hamming, refined: false });
        None
    }

    /// Detects the markers of the dictionary in `img`. The result borrows the detector's
    /// buffer; it is sorted by id, then by position (TL corner y, x) for equal ids.
    pub fn detect(&mut self, img: &GrayImage) -> Result<&[DetectedMarker], DetectError> {
        self.detect_in(img, PixelRect::full(img.width(), img.height()))
    }

    /// Detects the markers lying in the window `roi` of `img` (clipped to the image), in the
    /// image's pixel coordinates; sorted as [`detect`](Self::detect). Only pixels inside the
    /// window are read (the rest may be unexposed, see `touchdown_core::messages::Frame::roi`).
    ///
    /// The size-relative rules (`min/max_marker_perimeter_rate`) use the whole image's size and
    /// every stage works in the image's coordinates, so a marker that lies in the window with a
    /// margin of at least [`DetectorParams::roi_exact_margin_px`] px (and a quiet zone separating
    /// it from other dark shapes) gets the same corners, to the bit, as from
    /// [`detect`](Self::detect) on the whole image. Markers closer than `min_distance_to_border`
    /// to the window's edge are not reported (they may extend beyond it).
    pub fn detect_in(&mut self, img: &GrayImage, roi: PixelRect) -> Result<&[DetectedMarker], DetectError> {
        let (w, h) = (img.width(), img.height());
        if (w as u64).saturating_mul(h as u64) > self.params.max_image_pixels {
            return Err(DetectError::ImageTooLarge { width: w, height: h, max_pixels: self.params.max_image_pixels });
        }
        let r = roi.intersect(&PixelRect::full(w, h));
        if r == PixelRect::full(w, h) {
            self.run(img, img, [0, 0], w.max(h) as f64);
        } else {
            let mut crop = std::mem::take(&mut self.roi_image);
            img.crop_into(&r, &mut crop);
            self.run(img, &crop, [r.x0, r.y0], w.max(h) as f64);
            self.roi_image = crop;
        }
        Ok(&self.markers)
    }

    /// The detection pipeline: contours and quads on `window` (the pixels of `img` from
    /// `offset` on), decoding and refinement on `img` in its coordinates; the perimeter rules
    /// relative to `max_dim` px.
    fn run(&mut self, img: &GrayImage, window: &GrayImage, offset: [usize; 2], max_dim: f64) {
        let (w, h) = (window.width(), window.height());
        self.markers.clear();
        self.rejected.clear();
        self.candidates.clear();
        self.failed.clear();
        let p = &self.params;
        let border = p.min_distance_to_border as usize;
        if w <= 2 * border + 2 || h <= 2 * border + 2 {
            return;
        }
        let (dx, dy) = (offset[0] as f64, offset[1] as f64);
        let rules = quad::QuadRules {
            min_points: (p.min_marker_perimeter_rate * max_dim).max(4.0) as usize,
            max_points: (p.max_marker_perimeter_rate * max_dim) as usize,
            approx_rate: p.polygonal_approx_accuracy_rate,
            min_corner_distance_rate: p.min_corner_distance_rate,
            min_distance_to_border: p.min_distance_to_border.min(i32::MAX as u32) as i32,
            width: w,
            height: h,
        };
        let c = p.adaptive_thresh_constant.round() as i32;
        let mut win = p.adaptive_thresh_win_size_min | 1;
        while win <= p.adaptive_thresh_win_size_max {
            threshold::threshold_streaming(window, win, c, &mut self.row_sums, &mut self.labels);
            let pw = w + 2;
            self.components.label(&self.labels, pw, h + 2);
            for (start, st) in self.components.iter(pw) {
                // the 8-connected outline of a convex shape in a bw × bh box has at most
                // 2·(bw + bh) points: smaller components cannot give a candidate
                let (bw, bh) = ((st.x_max - st.x_min) as usize, (st.y_max - st.y_min) as usize);
                if 2 * (bw + bh) < rules.min_points {
                    continue;
                }
                // a marker's dark border encloses its white cells: a component without holes
                // is not one
                if st.holes() == 0 {
                    continue;
                }
                // a quadrilateral's 8-connected outline has at most 2·(bw + bh) points; one much
                // longer than that is too ragged to be approximated by four sides, so stop
                // following it (HAIRY_OUTLINE_FACTOR, measured on bench/aruco)
                let hairy_limit = (HAIRY_OUTLINE_FACTOR * (bw + bh + 2) as f64) as usize;
                let limit = rules.max_points.min(hairy_limit);
                let truncated = runs::follow_outer(&self.labels, pw, start, limit, &mut self.points);
                if truncated || self.points.len() < rules.min_points {
                    continue;
                }
                if let Ok(q) = quad::quad_from_border(&self.points, &rules) {
                    let corners = q.map(|c| [c[0] as f64 + dx, c[1] as f64 + dy]);
                    self.candidates.push(Candidate { corners, perimeter_px: perimeter(&corners) });
                }
            }
            win += p.adaptive_thresh_win_size_step;
        }
        // largest first; ties broken by position so the order never depends on the sort
        self.candidates.sort_by(|a, b| {
            b.perimeter_px
                .total_cmp(&a.perimeter_px)
                .then(a.corners[0][1].total_cmp(&b.corners[0][1]))
                .then(a.corners[0][0].total_cmp(&b.corners[0][0]))
        });
        let n_bits = self.dict.marker_size();
        let bp = bits::BitParams {
            marker_size: n_bits,
            border_bits: p.marker_border_bits,
            pixels_per_cell: p.perspective_remove_pixel_per_cell,
            ignored_margin_per_cell: p.perspective_remove_ignored_margin_per_cell,
            min_otsu_std_dev: p.min_otsu_std_dev,
        };
        let grid = n_bits + 2 * p.marker_border_bits;
        let max_border_errors = ((n_bits * n_bits) as f64 * p.max_erroneous_bits_in_border_rate) as usize;
        let max_hamming = (self.dict.max_correction_bits() as f64 * p.error_correction_rate).floor() as u32;
        let refine_on = p.corner_refinement == CornerRefinement::Edges;
        let refine_params = p.refine;
        let layout = refine::MarkerGrid { cells: grid, border_cells: p.marker_border_bits };
        let report_rejected = p.report_rejected;
        let min_marker_distance_rate = p.min_marker_distance_rate;
        for ci in 0..self.candidates.len() {
            let cand = self.candidates[ci];
            let too_close = self.markers.iter().any(|m| {
                let lim = min_marker_distance_rate * perimeter(&m.corners_px).min(cand.perimeter_px);
                mean_corner_dist_sq(&m.corners_px, &cand.corners) < lim * lim
            });
            if too_close {
                continue;
            }
            // the same quad from another threshold window: decoding it again gives the same answer
            if self.failed.iter().any(|f| mean_corner_dist_sq(f, &cand.corners) < 0.5) {
                continue;
            }
            let mut reason = self.decode(img, &cand.corners, &bp, grid, max_border_errors, max_hamming);
            // a quad whose border is right but whose code is unknown: the integer contour corners
            // may be too far off for the bits of a small or skewed marker; retry on refined corners
            let cell_px = cand.perimeter_px / 4.0 / grid as f64;
            // (also without corner refinement: the refined corners serve the decoding only)
            if reason == Some(Rejection::UnknownCode)
                && cell_px < RETRY_MAX_CELL_PX
                && let Some(c) = refine::refine_corners(img, &cand.corners, cell_px, &refine_params, &mut self.edge_pts)
            {
                reason = self.decode(img, &c, &bp, grid, max_border_errors, max_hamming);
            }
            if let Some(reason) = reason {
                self.failed.push(cand.corners);
                if report_rejected {
                    self.rejected.push(RejectedCandidate { corners_px: cand.corners, reason });
                }
            }
        }
        if refine_on {
            for m in &mut self.markers {
                let cell_px = perimeter(&m.corners_px) / 4.0 / grid as f64;
                if let Some(c) = refine::refine_corners_in_grid(
                    img,
                    &m.corners_px,
                    Some(layout),
                    cell_px,
                    &refine_params,
                    &mut self.edge_pts,
                ) {
                    m.corners_px = c;
                    m.refined = true;
                }
            }
        }
        self.markers.sort_by(|a, b| {
            a.id.cmp(&b.id)
                .then(a.corners_px[0][1].total_cmp(&b.corners_px[0][1]))
                .then(a.corners_px[0][0].total_cmp(&b.corners_px[0][0]))
        });
    }
}
