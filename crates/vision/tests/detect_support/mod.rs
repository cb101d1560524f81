//! Synthetic marker images with exact corners for the detector tests: a marker (black border +
//! inner bits from the dictionary) and a white quiet zone, mapped into the image by the
//! homography that sends the marker's outer corners to chosen pixel positions, rendered by
//! supersampling each pixel's square (pixel-centre convention: pixel (x, y) covers
//! [x − ½, x + ½] × [y − ½, y + ½]).
#![allow(dead_code)]
// test and bench helpers: a failed expectation is the test failing (clippy.toml allows it inside
// #[test] functions only)
#![allow(clippy::expect_used)]

use touchdown_core::image::GrayImage;
use touchdown_core::rng::Rng;
use touchdown_vision::detect::homography::Homography;
use touchdown_vision::dictionary::Dictionary;
use touchdown_vision::marker::render_marker;

/// What lies outside the quiet zone.
#[derive(Copy, Clone)]
pub enum Background {
    /// A uniform grey level.
    Flat(u8),
    /// A deterministic texture (sum of sinusoids plus random blobs) from a seed.
    Texture(u64),
}

fn texture(seed: u64, x: f64, y: f64) -> f64 {
    let mut r = Rng::new(seed);
    let mut v = 0.0;
    for _ in 0..6 {
        let (fx, fy, ph) = (r.uniform_range(0.02, 0.4), r.uniform_range(0.02, 0.4), r.uniform_range(0.0, 6.3));
        v += (fx * x + fy * y + ph).sin();
    }
    (128.0 + 18.0 * v).clamp(0.0, 255.0)
}

/// Renders marker `id` of `dict` with its outer (black border) corners at `corners_px`
/// (TL, TR, BR, BL), a quiet zone of `quiet_cells` cells, `ss × ss` samples per pixel.
pub fn render(
    dict: &Dictionary,
    id: u32,
    corners_px: [[f64; 2]; 4],
    (w, h): (usize, usize),
    quiet_cells: f64,
    bg: Background,
    ss: usize,
) -> GrayImage {
    let n = dict.marker_size() + 2;
    let unit = [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]];
    let to_img = Homography::from_pairs(&unit, &corners_px).expect("homography");
    let inv = Homography(to_img.0.try_inverse().expect("invertible"));
    let q = quiet_cells / n as f64;
    let tex = match bg {
        Background::Texture(s) => Some(s),
        Background::Flat(_) => None,
    };
    let flat = match bg {
        Background::Flat(v) => v as f64,
        Background::Texture(_) => 0.0,
    };
    // the marker raster from marker.rs (identical to cv2.aruco.generateImageMarker), 16 px per cell
    let side = 16 * n;
    let mk = render_marker(dict, id, side, 1).expect("render_marker");
    let mut img = GrayImage::new(w, h, 0);
    for y in 0..h {
        for x in 0..w {
            let mut acc = 0.0;
            for sy in 0..ss {
                for sx in 0..ss {
                    let px = x as f64 - 0.5 + (sx as f64 + 0.5) / ss as f64;
                    let py = y as f64 - 0.5 + (sy as f64 + 0.5) / ss as f64;
                    let [u, v] = inv.apply([px, py]).unwrap_or([-10.0, -10.0]);
                    acc += if (0.0..1.0).contains(&u) && (0.0..1.0).contains(&v) {
                        let (c, r) = ((u * side as f64) as usize, (v * side as f64) as usize);
                        mk.get(c.min(side - 1), r.min(side - 1)).unwrap_or(0) as f64
                    } else if u >= -q && u < 1.0 + q && v >= -q && v < 1.0 + q {
                        255.0
                    } else if let Some(s) = tex {
                        texture(s, px, py)
                    } else {
                        flat
                    };
                }
            }
            img.set(x, y, (acc / (ss * ss) as f64).round() as u8);
        }
    }
    img
}

/// Separable Gaussian blur with standard deviation `sigma_px` (kernel ±3σ, edges clamped).
pub fn blur(img: &GrayImage, sigma_px: f64) -> GrayImage {
    if sigma_px <= 0.0 {
        return img.clone();
    }
    let r = (3.0 * sigma_px).ceil() as i64;
    let k: Vec<f64> = (-r..=r).map(|i| (-(i * i) as f64 / (2.0 * sigma_px * sigma_px)).exp()).collect();
    let ks: f64 = k.iter().sum();
    let (w, h) = (img.width() as i64, img.height() as i64);
    let get = |d: &[f64], x: i64, y: i64| d[(y.clamp(0, h - 1) * w + x.clamp(0, w - 1)) as usize];
    let src: Vec<f64> = img.data().iter().map(|&v| v as f64).collect();
    let mut tmp = vec![0.0; src.len()];
    for y in 0..h {
        for x in 0..w {
            tmp[(y * w + x) as usize] = (-r..=r).map(|i| k[(i + r) as usize] * get(&src, x + i, y)).sum::<f64>() / ks;
        }
    }
    let mut out = img.clone();
    for y in 0..h {
        for x in 0..w {
            let v = (-r..=r).map(|i| k[(i + r) as usize] * get(&tmp, x, y + i)).sum::<f64>() / ks;
            out.set(x as usize, y as usize, v.round().clamp(0.0, 255.0) as u8);
        }
    }
    out
}

/// Adds Gaussian noise of `sigma` grey levels (deterministic from `seed`).
pub fn add_noise(img: &mut GrayImage, sigma: f64, seed: u64) {
    let mut r = Rng::new(seed);
    for v in img.data_mut() {
        *v = (*v as f64 + r.gaussian(0.0, sigma)).round().clamp(0.0, 255.0) as u8;
    }
}

/// The corners of a square of side `side_px` centred at `(cx, cy)`, rotated by `angle_rad`
/// in the image, then tilted: the square is a plane turned by `tilt_rad` about the image x axis
/// and seen by a pinhole camera of focal length `f_px` at distance giving that side.
pub fn square_corners(cx: f64, cy: f64, side_px: f64, angle_rad: f64, tilt_rad: f64, f_px: f64) -> [[f64; 2]; 4] {
    let half = 0.5;
    let base = [[-half, -half], [half, -half], [half, half], [-half, half]];
    let z0 = f_px / side_px; // distance for which a unit square spans side_px when fronto-parallel
    let (s, c) = angle_rad.sin_cos();
    let (st, ct) = tilt_rad.sin_cos();
    base.map(|[x, y]| {
        let (xr, yr) = (c * x - s * y, s * x + c * y);
        // tilt about the x axis: y → y cos, z → y sin
        let (y3, z3) = (yr * ct, z0 + yr * st);
        [cx + f_px * xr / z3, cy + f_px * y3 / z3]
    })
}

/// Largest distance between detected and true corners (px).
pub fn max_corner_error(a: &[[f64; 2]; 4], b: &[[f64; 2]; 4]) -> f64 {
    (0..4).map(|i| (a[i][0] - b[i][0]).hypot(a[i][1] - b[i][1])).fold(0.0, f64::max)
}
