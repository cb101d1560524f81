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

/// [`bilinear_inside`] for a sequence of nearby points (the samples of an edge profile, 0.25 px
/// apart, fall about four to a pixel quad): remembers the last quad's pixels and differences, so
/// a point in the same quad as the one before reads no pixel. The same values as
/// [`bilinear_inside`] (the same operations on the same inputs).
#[derive(Debug)]
pub struct QuadCache<'a> {
    img: &'a GrayImage,
    /// Index of the quad's top-left pixel (`usize::MAX`: none yet).
    key: usize,
    /// Top-left pixel, right minus top-left, bottom-left, bottom-right minus bottom-left.
    a: f64,
    ba: f64,
    c: f64,
    ec: f64,
}

impl<'a> QuadCache<'a> {
    /// An empty cache on `img`.
    pub fn new(img: &'a GrayImage) -> Self {
        Self { img, key: usize::MAX, a: 0.0, ba: 0.0, c: 0.0, ec: 0.0 }
    }

    /// [`bilinear_inside`] at (x, y), a point in [0, w − 1] × [0, h − 1].
    #[inline(always)]
    pub fn at(&mut self, x: f64, y: f64) -> f64 {
        let w = self.img.width();
        let ((x0, fx), (y0, fy)) = (floor_parts(x), floor_parts(y));
        let i00 = y0 * w + x0;
        if i00 != self.key {
            let d = self.img.data();
            // the index of the right/lower neighbour, clamped at the last column/row as in `bilinear`
            let dx = usize::from(x0 + 1 < w);
            let dy = if (y0 + 1) * w < d.len() { w } else { 0 };
            let p = |i: usize| d.get(i).copied().unwrap_or(0) as f64;
            let (a, b, c, e) = (p(i00), p(i00 + dx), p(i00 + dy), p(i00 + dy + dx));
            (self.key, self.a, self.ba, self.c, self.ec) = (i00, a, b - a, c, e - c);
        }
        let top = self.a + self.ba * fx;
        let bot = self.c + self.ec * fx;
        top + (bot - top) * fy
    }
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

    /// The quad cache gives `bilinear_inside`'s values to the bit along profiles that revisit
    /// quads, jump, and touch the last row and column.
    #[test]
    fn quad_cache_equals_bilinear_inside() {
        let mut rng = touchdown_core::rng::Rng::new(13);
        for &(w, h) in &[(1usize, 1usize), (1, 6), (6, 1), (9, 7), (40, 30)] {
            let data: Vec<u8> = (0..w * h).map(|_| rng.below(256) as u8).collect();
            let img = GrayImage::from_vec(w, h, data).unwrap();
            let mut cache = QuadCache::new(&img);
            let (xm, ym) = ((w - 1) as f64, (h - 1) as f64);
            for _ in 0..200 {
                // a profile: start, direction, 0.25-px steps, clamped inside
                let (mut x, mut y) = (rng.below(1000) as f64 / 999.0 * xm, rng.below(1000) as f64 / 999.0 * ym);
                let (dx, dy) = (rng.below(9) as f64 / 16.0 - 0.25, rng.below(9) as f64 / 16.0 - 0.25);
                for _ in 0..30 {
                    assert_eq!(cache.at(x, y).to_bits(), bilinear_inside(&img, x, y).to_bits(), "{w}x{h} at {x},{y}");
                    (x, y) = ((x + dx).clamp(0.0, xm), (y + dy).clamp(0.0, ym));
                }
            }
        }
    }
}
