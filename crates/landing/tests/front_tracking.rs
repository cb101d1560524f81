//! The tracking window of `ArucoFront` (module docs of `touchdown_landing::front`, "Tracking
//! window"): the window follows the tracked marker (around its last position on the first frame
//! of a track, around its constant-velocity prediction on consecutive frames), a lost marker
//! is looked for where its last fix and the camera pose put it (the whole image without a camera
//! pose, and every 10th lost frame), the front end reads no pixel outside
//! the window a frame holds or the window it asked for, and `mission::fly` passes the front end's
//! request to the frame source.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use nalgebra::Vector3;
use touchdown_core::euler::EulerZyx;
use touchdown_core::geodesy::Geodetic;
use touchdown_core::image::{GrayImage, PixelRect};
use touchdown_core::messages::{FlightMode, Frame, GotoSetpoint, LandedState, MarkerObservation, NavState};
use touchdown_core::mount::MountChain;
use touchdown_core::seams::{Autopilot, AutopilotError, FrameSource, FrameSourceError};
use touchdown_landing::estimator::{Estimator, EstimatorConfig};
use touchdown_landing::front::{ArucoFront, motion_allowance_px, prediction_allowance_px, tracking_window};
use touchdown_landing::mission::{Controller, FrontError, MarkerFront, Mission, MissionOutcome, ViewPrior, fly};
use touchdown_landing::strategy::{Strategy, StrategyConfig};
use touchdown_vision::camera::CameraModel;
use touchdown_vision::detect::DetectorParams;
use touchdown_vision::dictionary::Dictionary;
use touchdown_vision::marker::render_marker;

const W: usize = 640;
const H: usize = 480;
const TARGET: u32 = 68;

fn front(track: Option<u32>) -> ArucoFront {
    let camera = CameraModel::from_hfov(W as u32, H as u32, 95f64.to_radians());
    ArucoFront::new("5x5_1000", DetectorParams::default(), camera, 1.0).unwrap().with_roi_tracking(track)
}

/// Pastes marker `id` (`side` px, one border cell) with its top-left pixel at `(x0, y0)` and a
/// white quiet zone of `side / 7` px around it.
fn paste(img: &mut GrayImage, id: u32, x0: usize, y0: usize, side: usize) {
    let dict = Dictionary::predefined("5x5_1000").unwrap();
    let m = render_marker(dict, id, side, 1).unwrap();
    let q = side / 7;
    for y in y0.saturating_sub(q)..(y0 + side + q).min(img.height()) {
        for x in x0.saturating_sub(q)..(x0 + side + q).min(img.width()) {
            let inside = x >= x0 && y >= y0 && x < x0 + side && y < y0 + side;
            img.set(x, y, if inside { m.get(x - x0, y - y0).unwrap() } else { 255 });
        }
    }
}

/// A mid-grey scene with the target marker at `(x0, y0)`.
fn scene(x0: usize, y0: usize, side: usize) -> GrayImage {
    let mut img = GrayImage::new(W, H, 120);
    paste(&mut img, TARGET, x0, y0, side);
    img
}

/// `img` with every pixel outside `window` replaced: by 0 (an unexposed sensor) or by `poison`.
fn outside(img: &GrayImage, window: PixelRect, poison: Option<&GrayImage>) -> GrayImage {
    let mut out = img.clone();
    for y in 0..H {
        for x in 0..W {
            if !window.contains(x, y) {
                out.set(x, y, poison.map_or(0, |p| p.get(x, y).unwrap()));
            }
        }
    }
    out
}

/// A scene full of other markers of the dictionary (ids 1..), a false detection wherever the front
/// end would read it.
fn poison() -> GrayImage {
    let mut img = GrayImage::new(W, H, 120);
    let mut id = 1;
    for y in (10..H - 70).step_by(75) {
        for x in (10..W - 70).step_by(75) {
            paste(&mut img, id, x, y, 56);
            id += 1;
        }
    }
    img
}

fn frame(seq: u64, image: GrayImage, roi: Option<PixelRect>) -> Frame {
    Frame { t_s: seq as f64 * 0.05, seq, image, roi }
}

fn ids(obs: &[MarkerObservation]) -> Vec<u32> {
    obs.iter().map(|o| o.id).collect()
}

fn side_of(c: &[[f64; 2]; 4]) -> f64 {
    (0..4).map(|k| (c[k][0] - c[(k + 1) % 4][0]).hypot(c[k][1] - c[(k + 1) % 4][1])).fold(0.0, f64::max)
}

#[test]
fn without_tracking_every_frame_is_searched_whole() {
    let mut f = front(None);
    let mut img = poison();
    paste(&mut img, TARGET, 300, 330, 80);
    let n_markers = ids(&f.observe_frame(&frame(0, img.clone(), None), &ViewPrior::none()).unwrap()).len();
    assert!(n_markers > 10, "the poison scene holds many markers: {n_markers}");
    assert_eq!(f.next_roi(), None);
    let again = f.observe_frame(&frame(1, img, None), &ViewPrior::none()).unwrap();
    assert_eq!(again.len(), n_markers, "the second frame is searched whole too");
    assert_eq!(f.next_roi(), None);
}

#[test]
fn the_window_surrounds_the_tracked_marker_with_the_exact_margin_and_the_allowance() {
    let mut f = front(Some(TARGET));
    assert_eq!(f.next_roi(), None, "no track yet: the whole image");
    let obs = f.observe_frame(&frame(0, scene(200, 150, 80), None), &ViewPrior::none()).unwrap();
    assert_eq!(ids(&obs), vec![TARGET]);
    let c = obs[0].corners_px;
    let win = f.next_roi().expect("a window once the marker is seen");
    let exact = f.exact_margin_px();
    assert_eq!(exact, DetectorParams::default().roi_exact_margin_px(), "the detector's own margin");
    // the first frame of a track: no prediction, the motion allowance around the corners
    let margin = exact as f64 + motion_allowance_px(side_of(&c));
    assert_eq!(win, PixelRect::around_points(&c, margin, W, H));
    assert_eq!(win, tracking_window(&c, None, exact, W, H));
    // the exact margin is there whatever the motion: the marker lies that far inside
    assert!(win.contains_rect(&PixelRect::around_points(&c, exact as f64, W, H)));
    assert!(win.area() < W * H / 4, "{win:?}");
    // a marker of another id does not hold a window
    let mut g = front(Some(TARGET));
    let mut other = GrayImage::new(W, H, 120);
    paste(&mut other, 5, 200, 150, 80);
    assert_eq!(ids(&g.observe_frame(&frame(0, other, None), &ViewPrior::none()).unwrap()), vec![5]);
    assert_eq!(g.next_roi(), None);
}

#[test]
fn on_consecutive_frames_the_window_follows_the_predicted_motion() {
    let mut f = front(Some(TARGET));
    let c0 = f.observe_frame(&frame(0, scene(200, 150, 80), None), &ViewPrior::none()).unwrap()[0].corners_px;
    let c1 = f.observe_frame(&frame(1, scene(212, 157, 80), None), &ViewPrior::none()).unwrap()[0].corners_px;
    let win = f.next_roi().unwrap();
    let exact = f.exact_margin_px();
    assert_eq!(win, tracking_window(&c1, Some(&c0), exact, W, H));
    // it holds the marker the exact margin + the prediction allowance around where it is and
    // around where it goes at this speed (12 px right, 7 down per frame)
    let predicted: [[f64; 2]; 4] = std::array::from_fn(|k| [2.0 * c1[k][0] - c0[k][0], 2.0 * c1[k][1] - c0[k][1]]);
    let grown = exact as f64 + prediction_allowance_px(side_of(&c1));
    assert!(win.contains_rect(&PixelRect::around_points(&c1, grown, W, H)));
    assert!(win.contains_rect(&PixelRect::around_points(&predicted, grown, W, H)));
    // narrower than the first frame's window in the direction the marker does not move
    let first = tracking_window(&c1, None, exact, W, H);
    assert!(win.height < first.height && win.area() < first.area(), "{win:?} vs {first:?}");
    // not consecutive (a frame in between was not looked at): no prediction
    let mut g = front(Some(TARGET));
    g.observe_frame(&frame(0, scene(200, 150, 80), None), &ViewPrior::none()).unwrap();
    g.observe_frame(&frame(2, scene(212, 157, 80), None), &ViewPrior::none()).unwrap();
    assert_eq!(g.next_roi(), Some(first));
    // nor through `observe`, which has no frame number
    let mut h = front(Some(TARGET));
    h.observe(&scene(200, 150, 80), &ViewPrior::none()).unwrap();
    h.observe(&scene(212, 157, 80), &ViewPrior::none()).unwrap();
    assert_eq!(h.next_roi(), Some(first));
}

#[test]
fn detection_in_the_window_equals_the_whole_image_to_the_bit() {
    // tracking on and off see the same marker, corners and pose, as long as the marker lands
    // within the allowance: 10 px right, 6 px down (first window: the motion allowance), the same
    // again (predicted exactly), then 16 px right and 4 down (6 px right and 2 up of the
    // prediction: within its 8-px allowance)
    let (mut on, mut off) = (front(Some(TARGET)), front(None));
    for (k, (x, y)) in [(200usize, 150usize), (210, 156), (220, 162), (236, 166)].into_iter().enumerate() {
        let img = scene(x, y, 80);
        let asked = on.next_roi();
        let exposed = asked.map_or(img.clone(), |w| outside(&img, w, None));
        let a = on.observe_frame(&frame(k as u64, exposed, asked), &ViewPrior::none()).unwrap();
        let b = off.observe_frame(&frame(k as u64, img, None), &ViewPrior::none()).unwrap();
        assert_eq!(a, b, "frame {k}, window {asked:?}");
        assert_eq!(k > 0, asked.is_some(), "windowed from the second frame on");
    }
}

#[test]
fn a_marker_leaving_the_window_is_found_again_on_the_next_whole_frame() {
    let mut f = front(Some(TARGET));
    f.observe_frame(&frame(0, scene(100, 100, 60), None), &ViewPrior::none()).unwrap();
    let win = f.next_roi().unwrap();
    // the marker jumps far (a sharp manoeuvre): outside the window, the exposed pixels miss it
    let far = scene(450, 330, 60);
    assert!(!win.contains(450, 330));
    let lost = f.observe_frame(&frame(1, outside(&far, win, None), Some(win)), &ViewPrior::none()).unwrap();
    assert!(lost.is_empty(), "{lost:?}");
    assert_eq!(f.next_roi(), None, "a frame without the marker: the whole image next (re-acquisition)");
    let found = f.observe_frame(&frame(2, far, None), &ViewPrior::none()).unwrap();
    assert_eq!(ids(&found), vec![TARGET]);
    let again = f.next_roi().unwrap();
    let exact = f.exact_margin_px() as f64;
    assert!(again.contains_rect(&PixelRect::around_points(&found[0].corners_px, exact, W, H)));
}

#[test]
fn no_pixel_outside_the_exposed_or_asked_window_is_read() {
    let clean = {
        let mut f = front(None);
        f.observe_frame(&frame(0, scene(300, 200, 70), None), &ViewPrior::none()).unwrap()
    };
    assert_eq!(ids(&clean), vec![TARGET]);
    let exact = front(None).exact_margin_px() as f64;
    let win = PixelRect::around_points(&clean[0].corners_px, exact + 20.0, W, H);
    // the scene inside the window, false markers everywhere outside it
    let poisoned = {
        let mut p = poison();
        for y in win.y0..win.y1() {
            for x in win.x0..win.x1() {
                p.set(x, y, scene(300, 200, 70).get(x, y).unwrap());
            }
        }
        p
    };
    assert!(front(None).observe(&poisoned, &ViewPrior::none()).unwrap().len() > 5, "the poison is detectable");
    // (a) the frame says only the window was exposed: nothing outside is read, tracking or not
    for track in [None, Some(TARGET)] {
        let mut f = front(track);
        let obs = f.observe_frame(&frame(0, poisoned.clone(), Some(win)), &ViewPrior::none()).unwrap();
        assert_eq!(obs, clean, "tracking {track:?}");
    }
    // (b) a whole frame (a camera without windowing) while tracking: only the asked window is read
    let mut f = front(Some(TARGET));
    f.observe_frame(&frame(0, scene(300, 200, 70), None), &ViewPrior::none()).unwrap();
    let asked = f.next_roi().unwrap();
    let mut p = poison();
    for y in asked.y0..asked.y1() {
        for x in asked.x0..asked.x1() {
            p.set(x, y, scene(300, 200, 70).get(x, y).unwrap());
        }
    }
    let obs = f.observe_frame(&frame(1, p, None), &ViewPrior::none()).unwrap();
    assert_eq!(obs, clean);
    // (c) a window asked for frames of another size is not applied to this one
    let mut f = front(Some(TARGET));
    f.observe_frame(&frame(0, scene(300, 200, 70), None), &ViewPrior::none()).unwrap();
    let mut small = GrayImage::new(320, 240, 120);
    paste(&mut small, TARGET, 20, 20, 60);
    assert_eq!(ids(&f.observe_frame(&frame(1, small, None), &ViewPrior::none()).unwrap()), vec![TARGET]);
}

/// A frame source of blank frames recording what it is asked to expose.
struct Recorder {
    seq: u64,
    frames: u64,
    requests: Vec<Option<PixelRect>>,
}

impl FrameSource for Recorder {
    fn next_frame(&mut self) -> Result<Option<Frame>, FrameSourceError> {
        if self.seq == self.frames {
            return Ok(None);
        }
        self.seq += 1;
        Ok(Some(frame(self.seq, GrayImage::new(8, 8, 0), None)))
    }
    fn request_roi(&mut self, roi: Option<PixelRect>) {
        self.requests.push(roi);
    }
}

/// A front end that sees nothing and asks for a window that changes every frame.
struct Asking(usize);

impl MarkerFront for Asking {
    fn observe(&mut self, _: &GrayImage, _: &ViewPrior) -> Result<Vec<MarkerObservation>, FrontError> {
        self.0 += 1;
        Ok(Vec::new())
    }
    fn next_roi(&self) -> Option<PixelRect> {
        Some(PixelRect { x0: self.0, y0: 1, width: 2, height: 2 })
    }
}

/// A vehicle hovering 20 m above the pad.
struct Hover(f64);

impl Autopilot for Hover {
    fn nav(&mut self) -> Result<NavState, AutopilotError> {
        self.0 += 0.05;
        let home = Geodetic::from_degrees(40.33, -3.77, 650.0);
        Ok(NavState {
            t_s: self.0,
            position: Geodetic { alt_m: 670.0, ..home },
            home,
            p_ned_m: Vector3::new(0.0, 0.0, -20.0),
            v_ned_mps: Vector3::zeros(),
            attitude: EulerZyx::new(0.0, 0.0, 0.0),
            armed: true,
            landed_state: LandedState::InAir,
            mode: FlightMode::Loiter,
        })
    }
    fn arm(&mut self) -> Result<(), AutopilotError> {
        Ok(())
    }
    fn takeoff(&mut self, _: f64) -> Result<(), AutopilotError> {
        Ok(())
    }
    fn goto(&mut self, _: &GotoSetpoint) -> Result<(), AutopilotError> {
        Ok(())
    }
    fn hold(&mut self) -> Result<(), AutopilotError> {
        Ok(())
    }
    fn land(&mut self) -> Result<(), AutopilotError> {
        Ok(())
    }
}

#[test]
fn fly_passes_the_front_ends_window_to_the_frame_source() {
    let estimator = Estimator::new(EstimatorConfig::default(), MountChain::default(), None).unwrap();
    let strategy = Strategy::new(StrategyConfig::default()).unwrap();
    let mut mission = Mission::new(estimator, Controller::Vision(Box::new(strategy)));
    let mut frames = Recorder { seq: 0, frames: 5, requests: Vec::new() };
    let mut asking = Asking(0);
    let outcome = fly(&mut Hover(0.0), &mut frames, &mut asking, &mut mission, 300.0, &mut |_| {}).unwrap();
    assert_eq!(outcome, MissionOutcome::FramesEnded);
    // one request after each frame, the window the front end asked for after looking at it
    let expected: Vec<_> = (1..=5).map(|k| Some(PixelRect { x0: k, y0: 1, width: 2, height: 2 })).collect();
    assert_eq!(frames.requests, expected);
}

#[test]
fn fly_asks_for_the_whole_image_once_no_image_is_looked_at() {
    // the marker is never seen: the strategy gives up after its search timeout, and from then on
    // no image is looked at, so no window is asked for
    let estimator = Estimator::new(EstimatorConfig::default(), MountChain::default(), None).unwrap();
    let strategy = Strategy::new(StrategyConfig { search_timeout_s: 0.2, ..StrategyConfig::default() }).unwrap();
    let mut mission = Mission::new(estimator, Controller::Vision(Box::new(strategy)));
    let mut frames = Recorder { seq: 0, frames: 100, requests: Vec::new() };
    let outcome = fly(&mut Hover(0.0), &mut frames, &mut Asking(0), &mut mission, 300.0, &mut |_| {}).unwrap();
    assert!(matches!(outcome, MissionOutcome::Aborted(_)), "{outcome:?}");
    let (last, before) = frames.requests.split_last().unwrap();
    assert_eq!(*last, None, "{:?}", frames.requests);
    assert!(!before.is_empty() && before.iter().all(|r| r.is_some()), "{:?}", frames.requests);
}

/// A camera looking straight down from `height_m` above the NED origin, image x along east and
/// image y along south: a ground point (n, e) is at camera (e, −n, height).
fn nadir_camera(
    height_m: f64,
    north_m: f64,
) -> touchdown_core::pose::Pose<touchdown_core::Ned, touchdown_core::Camera> {
    use touchdown_core::pose::{Pose, Rotation};
    let m = nalgebra::Matrix3::new(0.0, -1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0);
    Pose::from_parts(Rotation::from_matrix(&m), Vector3::new(north_m, 0.0, -height_m))
}

fn nadir_prior(height_m: f64, north_m: f64) -> ViewPrior {
    ViewPrior {
        ground_normal_camera: Some(touchdown_core::pose::Vector::new(0.0, 0.0, -1.0)),
        ned_from_camera: Some(nadir_camera(height_m, north_m)),
    }
}

#[test]
fn a_lost_marker_is_looked_for_where_its_last_fix_puts_it() {
    use touchdown_landing::front::{TRACK_LOST_PREDICT_FRAMES, TRACK_LOST_WHOLE_EVERY_FRAMES, lost_allowance_px};
    let mut f = front(Some(TARGET));
    // an 80 px marker of 1 m: about 3.7 m below a 95° camera (f ≈ 293 px)
    let h = 3.7;
    let img = scene(200, 150, 80);
    let c = f.observe_frame(&frame(0, img.clone(), None), &nadir_prior(h, 0.0)).unwrap()[0].corners_px;
    // lost (the marker is gone from the window): the camera has not moved, so the prediction is
    // the marker's corners again (reprojected from its pose: within a pixel) grown by the allowance
    let grey = GrayImage::new(W, H, 120);
    let win = f.next_roi().unwrap();
    assert!(f.observe_frame(&frame(1, outside(&grey, win, None), Some(win)), &nadir_prior(h, 0.0)).unwrap().is_empty());
    let predicted = f.next_roi().expect("a predicted window, not the whole image");
    let a = lost_allowance_px(side_of(&c));
    assert!(predicted.contains_rect(&PixelRect::around_points(&c, a - 1.0, W, H)), "{predicted:?}");
    assert!(PixelRect::around_points(&c, a + 1.0, W, H).contains_rect(&predicted), "{predicted:?}");
    // found again in that window, the track goes on
    let back =
        f.observe_frame(&frame(2, outside(&img, predicted, None), Some(predicted)), &nadir_prior(h, 0.0)).unwrap();
    assert_eq!(ids(&back), vec![TARGET]);
    assert!(f.next_roi().unwrap().area() < predicted.area(), "tracking again: the tight window");
    // lost with the camera 50 m away: nothing to expose (an empty window), except every
    // TRACK_LOST_WHOLE_EVERY_FRAMES-th lost frame and once the fix is too old: the whole image
    let mut asked = Vec::new();
    for k in 0..TRACK_LOST_PREDICT_FRAMES + 5 {
        let roi = f.next_roi();
        let exposed = roi.map_or(grey.clone(), |w| outside(&grey, w, None));
        assert!(f.observe_frame(&frame(3 + k, exposed, roi), &nadir_prior(h, 50.0)).unwrap().is_empty());
        asked.push(f.next_roi());
    }
    for (k, roi) in asked.iter().enumerate() {
        let lost = k as u64 + 1;
        if lost > TRACK_LOST_PREDICT_FRAMES || lost.is_multiple_of(TRACK_LOST_WHOLE_EVERY_FRAMES) {
            assert_eq!(*roi, None, "lost frame {lost}: the whole image");
        } else {
            assert!(roi.is_some_and(|r| r.is_empty()), "lost frame {lost}: {roi:?}");
        }
    }
    // without a camera pose there is no prediction: the whole image, as before
    let mut g = front(Some(TARGET));
    g.observe_frame(&frame(0, img.clone(), None), &nadir_prior(h, 0.0)).unwrap();
    g.observe_frame(&frame(1, grey.clone(), None), &ViewPrior::none()).unwrap();
    assert_eq!(g.next_roi(), None);
}

#[test]
fn the_lost_marker_prediction_refuses_what_it_cannot_project() {
    use touchdown_core::pose::Point;
    use touchdown_landing::front::lost_marker_window;
    let camera = CameraModel::from_hfov(W as u32, H as u32, 95f64.to_radians());
    let square = |n: f64, e: f64| {
        [[-0.5, -0.5], [-0.5, 0.5], [0.5, 0.5], [0.5, -0.5]].map(|[dn, de]| Point::new(n + dn, e + de, 0.0))
    };
    // under the camera: a window around the image centre
    let w = lost_marker_window(&square(0.0, 0.0), &nadir_camera(20.0, 0.0), &camera, W, H).unwrap();
    assert!(w.contains(320, 240) && !w.is_empty() && w.area() < W * H / 8, "{w:?}");
    // far outside the field of view: empty
    let far = lost_marker_window(&square(0.0, 60.0), &nadir_camera(20.0, 0.0), &camera, W, H);
    assert_eq!(far.map(|r| r.is_empty()), Some(true));
    // at the camera's height (a corner not in front of it): no prediction
    assert_eq!(lost_marker_window(&square(0.0, 0.0), &nadir_camera(0.05, 0.0), &camera, W, H), None);
    // a lens whose distortion folds just beyond the image border: k2 = −0.022, the radial map
    // r(1 + k2 r⁴) stops increasing at r* = (1/(5·0.022))^¼ ≈ 1.736, while the border's corner
    // (distorted radius 1.364) still undistorts, to r ≈ 1.58. A marker whose corners lie between
    // r* and the allowance beyond the border is not projected through the fold.
    let folding = CameraModel { dist: [0.0, -0.022, 0.0, 0.0, 0.0], ..camera };
    assert!(folding.undistort_pixel([639.0, 479.0]).is_ok(), "the border itself undistorts");
    let (n0, e0) = (-1.08 * 20.0, 1.40 * 20.0); // camera (x, y) = (e, −n) / h ≈ (1.40, 1.08)
    let beyond = square(n0, e0);
    let (_, jac) = folding.distort_normalized_with_jacobian(1.425, 1.105);
    assert!(jac.determinant() < 0.0, "the fold is there: {}", jac.determinant());
    assert_eq!(lost_marker_window(&beyond, &nadir_camera(20.0, 0.0), &folding, W, H), None);
    // the same marker through the undistorted lens is projected (just outside: an empty window
    // or a sliver at the edge, but a prediction)
    assert!(lost_marker_window(&beyond, &nadir_camera(20.0, 0.0), &camera, W, H).is_some());
}
