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
    // x, y ≥ 0 here, so truncation is floor (and avoids a libm call on baseline x86-64)
    let (x0, y0) = (x as usize, y as usize);
    let (fx, fy) = (x - x0 as f64, y - y0 as f64);
    let x1 = (x0 + 1).min(w - 1);
    let y1 = (y0 + 1).min(h - 1);
    let d = img.data();
    let p = |xx: usize, yy: usize| d[yy * w + xx] as f64;
    let top = p(x0, y0) + (p(x1, y0) - p(x0, y0)) * fx;
    let bot = p(x0, y1) + (p(x1, y1) - p(x0, y1)) * fx;
    Some(top + (bot - top) * fy)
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
}
