//! Minimal owned 8-bit greyscale image buffer shared by the vision stack and the renderer.
//! Decoding and encoding files happens at the edges (the `touchdown` binary), not here.

/// An 8-bit greyscale image, row-major, `data.len() == width * height`.
#[derive(Clone, PartialEq, Eq, Default)]
pub struct GrayImage {
    width: usize,
    height: usize,
    data: Vec<u8>,
}

/// A rectangle of pixels: columns `x0 .. x0 + width`, rows `y0 .. y0 + height` (pixel indices;
/// pixel `(x, y)` covers `[x − 0.5, x + 0.5] × [y − 0.5, y + 0.5]` in OpenCV's pixel-centre
/// convention). Used for sensor windowing ([`crate::seams::FrameSource::request_roi`]) and for
/// detection in a region of interest.
#[derive(Copy, Clone, Debug, Default, PartialEq, Eq, Hash)]
pub struct PixelRect {
    /// First column.
    pub x0: usize,
    /// First row.
    pub y0: usize,
    /// Columns.
    pub width: usize,
    /// Rows.
    pub height: usize,
}

impl PixelRect {
    /// The whole of a `width × height` image.
    pub fn full(width: usize, height: usize) -> Self {
        Self { x0: 0, y0: 0, width, height }
    }
    /// One past the last column.
    pub fn x1(&self) -> usize {
        self.x0.saturating_add(self.width)
    }
    /// One past the last row.
    pub fn y1(&self) -> usize {
        self.y0.saturating_add(self.height)
    }
    /// No pixels.
    pub fn is_empty(&self) -> bool {
        self.width == 0 || self.height == 0
    }
    /// Pixels in the rectangle.
    pub fn area(&self) -> usize {
        self.width.saturating_mul(self.height)
    }
    /// Whether pixel `(x, y)` lies inside.
    pub fn contains(&self, x: usize, y: usize) -> bool {
        x >= self.x0 && x < self.x1() && y >= self.y0 && y < self.y1()
    }
    /// Whether `other` lies entirely inside `self` (an empty `other` always does).
    pub fn contains_rect(&self, other: &PixelRect) -> bool {
        other.is_empty()
            || (other.x0 >= self.x0 && other.x1() <= self.x1() && other.y0 >= self.y0 && other.y1() <= self.y1())
    }
    /// The pixels in both (empty, at the origin, when they do not overlap).
    pub fn intersect(&self, other: &PixelRect) -> PixelRect {
        let (x0, y0) = (self.x0.max(other.x0), self.y0.max(other.y0));
        let (x1, y1) = (self.x1().min(other.x1()), self.y1().min(other.y1()));
        if x1 <= x0 || y1 <= y0 {
            return PixelRect::default();
        }
        PixelRect { x0, y0, width: x1 - x0, height: y1 - y0 }
    }
    /// The smallest rectangle of whole pixels holding every point of `points_px` (pixel-centre
    /// coordinates) grown by `margin_px` on every side, clipped to a `width × height` image;
    /// empty when there are no points, a point is not finite, or the result misses the image.
    pub fn around_points(points_px: &[[f64; 2]], margin_px: f64, width: usize, height: usize) -> PixelRect {
        if points_px.is_empty() || !margin_px.is_finite() || points_px.iter().flatten().any(|c| !c.is_finite()) {
            return PixelRect::default();
        }
        let lo = |k: usize| points_px.iter().map(|p| p[k]).fold(f64::INFINITY, f64::min) - margin_px;
        let hi = |k: usize| points_px.iter().map(|p| p[k]).fold(f64::NEG_INFINITY, f64::max) + margin_px;
        // pixel x covers [x − 0.5, x + 0.5]: the pixels touched by [lo, hi]
        let (x0, x1) = ((lo(0) + 0.5).floor(), (hi(0) + 0.5).floor() + 1.0);
        let (y0, y1) = ((lo(1) + 0.5).floor(), (hi(1) + 0.5).floor() + 1.0);
        let clip = |v: f64, n: usize| v.clamp(0.0, n as f64) as usize;
        let (x0, x1, y0, y1) = (clip(x0, width), clip(x1, width), clip(y0, height), clip(y1, height));
        if x1 <= x0 || y1 <= y0 {
            return PixelRect::default();
        }
        PixelRect { x0, y0, width: x1 - x0, height: y1 - y0 }
    }
}

/// A buffer whose length does not match its dimensions.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("image buffer of {len} bytes does not match {width}×{height}")]
pub struct ImageSizeError {
    /// Declared width.
    pub width: usize,
    /// Declared height.
    pub height: usize,
    /// Actual buffer length.
    pub len: usize,
}

impl GrayImage {
    /// A `width × height` image filled with `value`.
    pub fn new(width: usize, height: usize, value: u8) -> Self {
        Self { width, height, data: vec![value; width * height] }
    }
    /// Wraps a row-major buffer.
    pub fn from_vec(width: usize, height: usize, data: Vec<u8>) -> Result<Self, ImageSizeError> {
        if width.checked_mul(height) != Some(data.len()) {
            return Err(ImageSizeError { width, height, len: data.len() });
        }
        Ok(Self { width, height, data })
    }
    /// Width in pixels.
    pub fn width(&self) -> usize {
        self.width
    }
    /// Height in pixels.
    pub fn height(&self) -> usize {
        self.height
    }
    /// The pixels, row-major.
    pub fn data(&self) -> &[u8] {
        &self.data
    }
    /// The pixels, mutable.
    pub fn data_mut(&mut self) -> &mut [u8] {
        &mut self.data
    }
    /// Consumes the image into its buffer.
    pub fn into_vec(self) -> Vec<u8> {
        self.data
    }
    /// Pixel at (x, y), `None` outside the image.
    pub fn get(&self, x: usize, y: usize) -> Option<u8> {
        if x < self.width && y < self.height { self.data.get(y * self.width + x).copied() } else { None }
    }
    /// Sets pixel (x, y); ignored outside the image.
    pub fn set(&mut self, x: usize, y: usize, v: u8) {
        if x < self.width
            && y < self.height
            && let Some(p) = self.data.get_mut(y * self.width + x)
        {
            *p = v;
        }
    }
    /// Row `y`.
    pub fn row(&self, y: usize) -> &[u8] {
        let s = y * self.width;
        &self.data[s..s + self.width]
    }
    /// Copies the pixels of `rect` (clipped to the image) into `out`, resized to the clipped size.
    pub fn crop_into(&self, rect: &PixelRect, out: &mut GrayImage) {
        let r = rect.intersect(&PixelRect::full(self.width, self.height));
        out.resize(r.width, r.height);
        for (k, dst) in out.data.chunks_exact_mut(r.width.max(1)).enumerate().take(r.height) {
            let s = (r.y0 + k) * self.width + r.x0;
            dst.copy_from_slice(&self.data[s..s + r.width]);
        }
    }
    /// Resizes in place (contents unspecified afterwards), reusing the allocation when possible.
    pub fn resize(&mut self, width: usize, height: usize) {
        self.width = width;
        self.height = height;
        self.data.resize(width * height, 0);
    }
}

impl std::fmt::Debug for GrayImage {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "GrayImage({}×{})", self.width, self.height)
    }
}

#[cfg(test)]
mod rect_tests {
    use super::*;

    #[test]
    fn around_points_covers_the_pixels_touched_and_clips() {
        // a point at pixel centre 10.0 with margin 2 touches [8, 12] -> pixels 8..=12
        let r = PixelRect::around_points(&[[10.0, 20.0]], 2.0, 640, 480);
        assert_eq!(r, PixelRect { x0: 8, y0: 18, width: 5, height: 5 });
        // 7.6 − 0.5 = 7.1 lies in pixel 7 (covers [6.5, 7.5]); 9.4 + 0.5 = 9.9 in pixel 10
        let r = PixelRect::around_points(&[[7.6, 7.6], [9.4, 9.4]], 0.5, 640, 480);
        assert_eq!((r.x0, r.x1()), (7, 11));
        let r = PixelRect::around_points(&[[-5.0, -5.0], [700.0, 500.0]], 1.0, 640, 480);
        assert_eq!(r, PixelRect::full(640, 480));
        assert!(PixelRect::around_points(&[[-50.0, 10.0]], 2.0, 640, 480).is_empty());
        assert!(PixelRect::around_points(&[[f64::NAN, 10.0]], 2.0, 640, 480).is_empty());
        assert!(PixelRect::around_points(&[], 2.0, 640, 480).is_empty());
    }

    #[test]
    fn intersect_and_crop() {
        let a = PixelRect { x0: 2, y0: 1, width: 3, height: 2 };
        let full = PixelRect::full(4, 4);
        assert_eq!(a.intersect(&full), PixelRect { x0: 2, y0: 1, width: 2, height: 2 });
        assert!(a.intersect(&PixelRect { x0: 10, y0: 0, width: 1, height: 1 }).is_empty());
        assert!(full.contains_rect(&a.intersect(&full)) && !full.contains_rect(&a));
        let img = GrayImage::from_vec(4, 4, (0..16).collect()).unwrap_or_default();
        let mut out = GrayImage::default();
        img.crop_into(&a, &mut out);
        assert_eq!((out.width(), out.height(), out.data()), (2, 2, &[6u8, 7, 10, 11][..]));
    }
}
