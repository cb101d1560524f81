//! Bilinear sampling in OpenCV's pixel-centre convention (pixel (x, y) covers
//! [x − ½, x + ½] × [y − ½, y + ½], its value sits at the integer point).

use touchdown_core::image::GrayImage;

/// Intensity at (x, y) by bilinear interpolation, `None` outside [0, w − 1] × [0, h − 1]
/// (or for non-finite coordinates).
#[inline]
pub fn bilinear(img: &GrayImage, x: f64, y: f64) -> Option<f64> {
    let (w, h) = (img.width(), img.height());
    if w == 0 || h == 0 || !(x >= 0.0 && y >= 0.0 && x <= (w - 1) as f64 && y <= (h - 1) as f64) {
        return None;
    }
    // x, y ≥ 0 here, so truncation is floor (and avoids a libm call on baseline x86-64); see
    // `floor_parts`
    let ((x0, fx), (y0, fy)) = (floor_parts(x), floor_parts(y));
    let x1 = (x0 + 1).min(w - 1);
    let y1 = (y0 + 1).min(h - 1);
    let d = img.data();
    let p = |xx: usize, yy: usize| d[yy * w + xx] as f64;
    let top = p(x0, y0) + (p(x1, y0) - p(x0, y0)) * fx;
    let bot = p(x0, y1) + (p(x1, y1) - p(x0, y1)) * fx;
    Some(top + (bot - top) * fy)
}

/// Integer and fractional part of a coordinate `v` in [0, 2⁶³): the truncation goes through
/// `i64`, whose conversion back to `f64` is one instruction on x86-64 (a `usize`'s is a sequence
/// of five); the same values as truncating to `usize`.
#[inline(always)]
fn floor_parts(v: f64) -> (usize, f64) {
    let i = v as i64;
    (i as usize, v - i as f64)
}

/// Whether the segment from `a` to `b` lies in [0, w − 1] × [0, h − 1], where [`bilinear`] is
/// defined (the region is convex: both ends inside means every point between them is).
#[inline]
pub fn segment_inside(img: &GrayImage, a: [f64; 2], b: [f64; 2]) -> bool {
    let (w, h) = (img.width(), img.height());
    if w == 0 || h == 0 {
        return false;
    }
    let (xm, ym) = ((w - 1) as f64, (h - 1) as f64);
    let inside = |p: [f64; 2]| p[0] >= 0.0 && p[1] >= 0.0 && p[0] <= xm && p[1] <= ym;
    inside(a) && inside(b)
}

/// [`bilinear`] for a point known to lie in [0, w − 1] × [0, h − 1] (e.g. on a segment checked
/// by [`segment_inside`]): the same value, without the range check and the `Option`.
#[inline]
pub fn bilinear_inside(img: &GrayImage, x: f64, y: f64) -> f64 {
    let w = img.width();
    let ((x0, fx), (y0, fy)) = (floor_parts(x), floor_parts(y));
    let d = img.data();
    // the index of the right/lower neighbour, clamped at the last column/row as in `bilinear`
    let i00 = y0 * w + x0;
    let dx = usize::from(x0 + 1 < w);
    let dy = if (y0 + 1) * w < d.len() { w } else { 0 };
    let p = |i: usize| d.get(i).copied().unwrap_or(0) as f64;
    let (a, b, c, e) = (p(i00), p(i00 + dx), p(i00 + dy), p(i00 + dy + dx));
    let top = a + (b - a) * fx;
    let bot = c + (e - c) * fx;
    top + (bot - top) * fy
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn interpolates_and_refuses_outside() {
        let img = GrayImage::from_vec(2, 2, vec![0, 100, 50, 150]).unwrap();
        assert_eq!(bilinear(&img, 0.0, 0.0), Some(0.0));
        assert_eq!(bilinear(&img, 1.0, 1.0), Some(150.0));
        assert_eq!(bilinear(&img, 0.5, 0.5), Some(75.0));
        assert_eq!(bilinear(&img, 0.25, 0.0), Some(25.0));
        assert_eq!(bilinear(&img, -0.01, 0.0), None);
        assert_eq!(bilinear(&img, 1.01, 0.0), None);
        assert_eq!(bilinear(&img, f64::NAN, 0.0), None);
        assert_eq!(bilinear(&GrayImage::new(0, 0, 0), 0.0, 0.0), None);
    }

    /// The unchecked variant gives the same values everywhere inside, edges included.
    #[test]
    fn inside_variant_equals_bilinear() {
        let mut rng = touchdown_core::rng::Rng::new(11);
        for &(w, h) in &[(1usize, 1usize), (1, 5), (5, 1), (7, 4)] {
            let data: Vec<u8> = (0..w * h).map(|_| rng.below(256) as u8).collect();
            let img = GrayImage::from_vec(w, h, data).unwrap();
            for i in 0..=4 * (w - 1) {
                for j in 0..=4 * (h - 1) {
                    let (x, y) = (i as f64 * 0.25, j as f64 * 0.25);
                    assert!(segment_inside(&img, [x, y], [x, y]));
                    assert_eq!(bilinear(&img, x, y), Some(bilinear_inside(&img, x, y)), "{w}x{h} at {x},{y}");
                }
            }
        }
        let img = GrayImage::from_vec(2, 2, vec![0; 4]).unwrap();
        assert!(!segment_inside(&img, [0.0, 0.0], [1.01, 0.5]));
    }
}
