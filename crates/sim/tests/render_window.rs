//! Sensor windowing (`Renderer::set_window`): inside the window a frame is the whole-frame
//! render of the same pose and noise seed byte for byte, outside it is 0, and the renderer only
//! does the window's work (counted: pixels shaded, tiles baked — not timed).
#![allow(clippy::unwrap_used)]

mod common;

use common::{busy_scene, vehicle};
use touchdown_core::image::{GrayImage, PixelRect};
use touchdown_core::rng::Rng;
use touchdown_core::{Body, Camera, Ned, Pose};
use touchdown_sim::camera::{SimCamera, SimCameraConfig};
use touchdown_sim::render::{BLUR_CELL_PX, Renderer, ned_from_camera};
use touchdown_sim::scene::{Scene, SceneConfig};

/// The busy scene of `common` on the textured ground, so that windows cut through every kind of
/// pixel: plain texture, decal edges, the prism's silhouette and its chessboard.
fn busy_textured_scene() -> Scene {
    let mut s = busy_scene();
    s.ground.textured = true;
    Scene::new(&s, 11).unwrap()
}

/// `whole` with every pixel outside `win` (clipped to the image) set to 0.
fn masked(whole: &GrayImage, win: &PixelRect) -> GrayImage {
    let (w, h) = (whole.width(), whole.height());
    let win = win.intersect(&PixelRect::full(w, h));
    let data = (0..w * h).map(|k| if win.contains(k % w, k / w) { whole.data()[k] } else { 0 }).collect();
    GrayImage::from_vec(w, h, data).unwrap()
}

/// Windows at the corners and edges of a 640 × 480 image, strips, a centre window, one pixel,
/// an empty one and one that sticks out of the image (clipped).
fn windows() -> Vec<PixelRect> {
    let r = |x0, y0, width, height| PixelRect { x0, y0, width, height };
    vec![
        r(0, 0, 50, 37),       // top-left corner
        r(590, 443, 50, 37),   // bottom-right corner
        r(613, 0, 27, 61),     // top-right corner, odd sizes
        r(0, 201, 640, 19),    // a full-width strip crossing band boundaries (rows 201..220)
        r(317, 0, 7, 480),     // a full-height strip
        r(240, 160, 160, 160), // the tracking window of a 10 m view
        r(321, 17, 1, 1),      // one pixel
        r(100, 100, 0, 5),     // empty
        r(600, 400, 200, 200), // partly outside: clipped to 40 × 80
    ]
}

struct Case {
    name: &'static str,
    scene: Scene,
    camera: SimCamera,
    start: Pose<Ned, Camera>,
    /// End of the exposure for a motion-blurred frame (`None`: a still frame).
    end: Option<Pose<Ned, Camera>>,
}

fn cases() -> Vec<Case> {
    let default_scene = Scene::new(&SceneConfig::default(), 1).unwrap();
    let cam = SimCamera::new(&SimCameraConfig::default()).unwrap();
    let table2 = SimCamera::new(&SimCameraConfig::paper_table2()).unwrap();
    let pc = |cam: &SimCamera, v: Pose<Ned, Body>| ned_from_camera(cam, &v);
    vec![
        Case {
            name: "hover 10 m",
            scene: default_scene.clone(),
            camera: cam.clone(),
            start: pc(&cam, vehicle(0.5, 0.3, -10.0, 1.0, -2.0, 20.0)),
            end: None,
        },
        Case {
            name: "low 2 m",
            scene: default_scene.clone(),
            camera: cam.clone(),
            start: pc(&cam, vehicle(0.1, -0.2, -2.0, 3.0, -4.0, 75.0)),
            end: None,
        },
        Case {
            name: "oblique 20 m with the horizon, distorted camera",
            scene: default_scene.clone(),
            camera: table2.clone(),
            start: pc(&table2, vehicle(-6.0, 4.0, -20.0, 10.0, 40.0, -30.0)),
            end: None,
        },
        Case {
            name: "fast motion, blurred",
            scene: default_scene.clone(),
            camera: cam.clone(),
            start: pc(&cam, vehicle(0.0, 0.0, -6.0, 0.0, -5.0, 10.0)),
            end: Some(pc(&cam, vehicle(0.12, 0.05, -6.02, 2.0, -3.0, 12.0))),
        },
        Case {
            name: "prism and chessboard, blurred",
            scene: busy_textured_scene(),
            camera: cam.clone(),
            start: pc(&cam, vehicle(0.5, 2.0, -6.0, 5.0, -10.0, 30.0)),
            end: Some(pc(&cam, vehicle(0.55, 2.03, -6.0, 5.5, -10.0, 30.5))),
        },
        Case {
            // a landing's descent (1.5 m/s, 20 °/s of yaw over 5 ms): sub-pixel blur at the
            // image centre, several sub-frames at its edges, so cells of different counts meet
            // inside the windows
            name: "descent, cells of different sub-frame counts",
            scene: default_scene.clone(),
            camera: cam.clone(),
            start: pc(&cam, vehicle(0.2, 0.1, -5.0, 1.0, -1.0, 40.0)),
            end: Some(pc(&cam, vehicle(0.2, 0.1, -4.9925, 1.0, -1.0, 40.1))),
        },
    ]
}

fn render(r: &mut Renderer, c: &Case, seed: u64, out: &mut GrayImage) -> Rng {
    let mut rng = Rng::new(seed);
    match &c.end {
        Some(end) => r.render_motion(&c.start, end, &mut rng, out).unwrap(),
        None => r.render(&c.start, &mut rng, out).unwrap(),
    }
    rng
}

/// The pixels a motion-blurred render of `rect` shades over all its sub-frames (each pixel as
/// many times as its cell's sub-frame count; one for a still frame), and the largest count.
fn sub_frame_work(r: &Renderer, c: &Case, rect: &PixelRect) -> (usize, usize) {
    let Some(end) = c.end else { return (rect.area(), 1) };
    if rect.is_empty() {
        return (0, 0);
    }
    let cell = BLUR_CELL_PX;
    let (mut shaded, mut most) = (0, 0);
    for cy in rect.y0 / cell..rect.y1().div_ceil(cell) {
        for cx in rect.x0 / cell..rect.x1().div_ceil(cell) {
            let n = r.cell_motion_blur_samples(&c.start, &end, cx, cy);
            let px = PixelRect { x0: cx * cell, y0: cy * cell, width: cell, height: cell }.intersect(rect).area();
            shaded += n * px;
            most = most.max(n);
        }
    }
    (shaded, most)
}

/// For every case and window: the windowed frame is the whole frame masked, byte for byte, with
/// the same noise seed, on a renderer that has rendered other windows before (history) and on a
/// fresh one; the caller's generator advances exactly as for a whole frame; `None` after a window
/// gives the whole frame back.
#[test]
fn window_render_is_the_whole_render_masked() {
    for c in cases() {
        let mut whole_r = Renderer::new(&c.scene, &c.camera).unwrap();
        let mut whole = GrayImage::default();
        let mut rng_whole = render(&mut whole_r, &c, 7, &mut whole);
        let blur = c.end.map_or(1, |e| whole_r.motion_blur_samples(&c.start, &e));
        if c.end.is_some() {
            assert!(blur > 1, "{}: the blurred case must use several sub-frames ({blur})", c.name);
        }
        let mut win_r = Renderer::new(&c.scene, &c.camera).unwrap();
        let mut img = GrayImage::default();
        for win in windows() {
            win_r.set_window(Some(win));
            let mut rng = render(&mut win_r, &c, 7, &mut img);
            assert_eq!((img.width(), img.height()), (640, 480));
            let expect = masked(&whole, &win);
            let differ = img.data().iter().zip(expect.data()).filter(|(a, b)| a != b).count();
            assert_eq!(differ, 0, "{}: window {win:?}: {differ} pixels differ from the whole frame", c.name);
            assert_eq!(rng.next_u64(), rng_whole.clone().next_u64(), "{}: the generator advanced differently", c.name);
            // the work is the window's: every shaded pixel is one of its pixels, in each of its
            // cell's sub-frames
            let clipped = win.intersect(&PixelRect::full(640, 480));
            let stats = win_r.last_stats();
            let (shaded, most) = sub_frame_work(&whole_r, &c, &clipped);
            assert_eq!(stats.pixels_shaded, shaded, "{}: {win:?}", c.name);
            assert!(most <= blur && (clipped.is_empty() || stats.passes >= most), "{}: {win:?} {stats:?}", c.name);
            if clipped.area() == 1 {
                assert_eq!(stats.passes, most, "{}: one pixel, one cell", c.name);
            }
        }
        // a fresh renderer (no tiles baked) gives the same window
        let win = PixelRect { x0: 240, y0: 160, width: 160, height: 160 };
        let mut fresh = Renderer::new(&c.scene, &c.camera).unwrap();
        fresh.set_window(Some(win));
        render(&mut fresh, &c, 7, &mut img);
        assert_eq!(img, masked(&whole, &win), "{}: fresh renderer", c.name);
        // back to the whole image
        win_r.set_window(None);
        render(&mut win_r, &c, 7, &mut img);
        assert_eq!(img, whole, "{}: None after windows", c.name);
        let (shaded, most) = sub_frame_work(&whole_r, &c, &PixelRect::full(640, 480));
        assert_eq!(win_r.last_stats().pixels_shaded, shaded);
        assert_eq!(most, blur, "{}: the whole image's count is its most blurred cell's", c.name);
        if c.name.starts_with("descent") {
            assert!(shaded < 640 * 480 * blur, "{}: the counts differ from cell to cell", c.name);
        }
        if c.end.is_some() {
            eprintln!("{}: {} sub-frames of {} pixels, at most {blur}", c.name, shaded, 640 * 480);
        }
        rng_whole.next_u64();
    }
}

/// The linear radiance is the whole frame's inside the window and exactly 0 outside, also after
/// a larger window left values behind; a buried camera is dark in the window.
#[test]
fn window_radiance_is_exact_and_zero_outside() {
    let scene = busy_textured_scene();
    let cam = SimCamera::new(&SimCameraConfig::default()).unwrap();
    let pose = ned_from_camera(&cam, &vehicle(0.5, 2.0, -6.0, 5.0, -10.0, 30.0));
    let mut whole_r = Renderer::new(&scene, &cam).unwrap();
    let whole: Vec<u32> = whole_r.render_radiance(&pose).unwrap().iter().map(|v| v.to_bits()).collect();
    let mut r = Renderer::new(&scene, &cam).unwrap();
    let seq = [
        Some(PixelRect { x0: 0, y0: 0, width: 640, height: 300 }),
        Some(PixelRect { x0: 100, y0: 250, width: 300, height: 200 }),
        Some(PixelRect { x0: 5, y0: 5, width: 3, height: 3 }),
        None,
        Some(PixelRect { x0: 639, y0: 479, width: 1, height: 1 }),
        Some(PixelRect::default()),
    ];
    for win in seq {
        r.set_window(win);
        let rect = win.unwrap_or(PixelRect::full(640, 480));
        let rad = r.render_radiance(&pose).unwrap();
        for (k, v) in rad.iter().enumerate() {
            let inside = rect.contains(k % 640, k / 640);
            let expect = if inside { whole[k] } else { 0 };
            assert_eq!(v.to_bits(), expect, "window {win:?}, pixel ({}, {})", k % 640, k / 640);
        }
    }
    let buried = ned_from_camera(&cam, &vehicle(0.0, 0.0, 0.5, 0.0, 0.0, 0.0));
    r.set_window(Some(PixelRect { x0: 10, y0: 10, width: 20, height: 20 }));
    assert!(r.render_radiance(&buried).unwrap().iter().all(|&v| v == 0.0));
}

/// Windowed frames are the same on 1 and 2 threads (fast motion; cells of different sub-frame
/// counts).
#[test]
fn window_render_is_thread_count_independent() {
    let all = cases();
    for c in [&all[3], &all[5]] {
        thread_count_independent(c);
    }
}

fn thread_count_independent(c: &Case) {
    let win = PixelRect { x0: 200, y0: 150, width: 190, height: 170 };
    let run = |threads: usize| -> GrayImage {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| {
            let mut r = Renderer::new(&c.scene, &c.camera).unwrap();
            r.set_window(Some(win));
            let mut img = GrayImage::default();
            render(&mut r, c, 3, &mut img);
            img
        })
    };
    assert_eq!(run(1), run(2));
}

/// A window does less work, counted: a fresh renderer bakes the texture tiles of the window's
/// ground footprint only, and shades only the window's pixels.
#[test]
fn window_bakes_and_shades_less() {
    let scene = Scene::new(&SceneConfig::default(), 1).unwrap();
    let cam = SimCamera::new(&SimCameraConfig::default()).unwrap();
    for (v, win) in [
        (vehicle(0.5, 0.3, -10.0, 1.0, -2.0, 20.0), PixelRect { x0: 240, y0: 160, width: 160, height: 160 }),
        (vehicle(3.0, -2.0, -20.0, 4.0, 8.0, -50.0), PixelRect { x0: 290, y0: 210, width: 60, height: 60 }),
    ] {
        let pose = ned_from_camera(&cam, &v);
        let mut img = GrayImage::default();
        let mut full = Renderer::new(&scene, &cam).unwrap();
        full.render(&pose, &mut Rng::new(1), &mut img).unwrap();
        let mut windowed = Renderer::new(&scene, &cam).unwrap();
        windowed.set_window(Some(win));
        windowed.render(&pose, &mut Rng::new(1), &mut img).unwrap();
        let (f, w) = (full.last_stats(), windowed.last_stats());
        println!("{v:?} window {win:?}: full {f:?}, window {w:?}");
        assert_eq!(f.pixels_shaded, 640 * 480);
        assert_eq!(w.pixels_shaded, win.area());
        // the window is 8 % (1.2 %) of the image; its footprint needs its 8-px cells' tiles and
        // their neighbours within a tile (64 texels): a quarter of the whole frame's is a loose
        // bound that still fails if the pre-pass baked for the whole image
        assert!(f.tiles_baked > 0 && w.tiles_baked * 4 < f.tiles_baked, "tiles: full {f:?}, window {w:?}");
    }
}
