//! Adaptive mean threshold (OpenCV `adaptiveThreshold(ADAPTIVE_THRESH_MEAN_C, THRESH_BINARY_INV)`)
//! computed from one integral image shared by all window sizes.
//!
//! A pixel is foreground (dark, value 1) when `src ≤ round(mean) − C`, where `mean` is the mean
//! of the `window × window` box around it. Near the image edges the box is clipped to the image
//! (OpenCV replicates the border instead; the difference only affects pixels closer than
//! `window / 2` to the edge, where candidates are dropped by `min_distance_to_border` anyway).

use touchdown_core::image::GrayImage;

/// Integral image of a grey image: `sum[(y) * (w + 1) + x]` is the sum of the pixels above
/// and to the left of (x, y), exclusive. Stored as wrapping `u32`: box sums are exact modulo
/// 2³² and every box we use holds at most 23² · 255 < 2³², so they are exact even when the
/// whole-image sum overflows (images above ≈ 16.8 Mpx).
#[derive(Default, Debug, Clone)]
pub struct Integral {
    width: usize,
    height: usize,
    sum: Vec<u32>,
}

impl Integral {
    /// Recomputes the integral of `img`, reusing the buffer.
    pub fn compute(&mut self, img: &GrayImage) {
        let (w, h) = (img.width(), img.height());
        self.width = w;
        self.height = h;
        let stride = w + 1;
        self.sum.clear();
        self.sum.resize(stride * (h + 1), 0);
        let data = img.data();
        for y in 0..h {
            let src = &data[y * w..(y + 1) * w];
            let (prev, cur) = self.sum.split_at_mut((y + 1) * stride);
            let prev = &prev[y * stride..];
            let cur = &mut cur[..stride];
            let mut row_sum = 0u32;
            cur[0] = 0;
            for ((c, &p), &v) in cur[1..].iter_mut().zip(&prev[1..]).zip(src) {
                row_sum = row_sum.wrapping_add(v as u32);
                *c = p.wrapping_add(row_sum);
            }
        }
    }

    /// Capacity of the buffer in bytes.
    pub fn capacity_bytes(&self) -> usize {
        self.sum.capacity() * std::mem::size_of::<u32>()
    }

    /// Width of the image the integral was computed from.
    pub fn width(&self) -> usize {
        self.width
    }

    /// Height of the image the integral was computed from.
    pub fn height(&self) -> usize {
        self.height
    }

    /// Sum of the pixels in the half-open box [x0, x1) × [y0, y1) (clipped by the caller).
    #[inline]
    pub fn box_sum(&self, x0: usize, y0: usize, x1: usize, y1: usize) -> u32 {
        let s = self.width + 1;
        self.sum[y1 * s + x1]
            .wrapping_sub(self.sum[y0 * s + x1])
            .wrapping_sub(self.sum[y1 * s + x0])
            .wrapping_add(self.sum[y0 * s + x0])
    }
}

/// Writes the binary image of `img` thresholded with a `window`-pixel mean window and constant
/// `c` into `out`, a buffer of `(w + 2) × (h + 2)` bytes with a zero frame one pixel wide
/// (the layout the contour tracer wants): 1 = foreground (dark), 0 = background.
///
/// `window` must be odd and ≥ 3; `integral` must have been computed from `img`.
pub fn threshold_padded(img: &GrayImage, integral: &Integral, window: usize, c: i32, out: &mut Vec<u8>) {
    let (w, h) = (img.width(), img.height());
    let pw = w + 2;
    out.clear();
    out.resize(pw * (h + 2), 0);
    if w == 0 || h == 0 {
        return;
    }
    let r = window / 2;
    let data = img.data();
    let stride = w + 1;
    for y in 0..h {
        let y0 = y.saturating_sub(r);
        let y1 = (y + r + 1).min(h);
        let rows = (y1 - y0) as u32;
        let src = &data[y * w..(y + 1) * w];
        let dst = &mut out[(y + 1) * pw + 1..(y + 1) * pw + 1 + w];
        let top = &integral.sum[y0 * stride..(y0 + 1) * stride];
        let bot = &integral.sum[y1 * stride..(y1 + 1) * stride];
        // foreground iff round(sum / area) >= src + c, i.e. 2·sum + area >= 2·(src + c)·area
        // (round half up, as OpenCV's saturate_cast for positive means).
        // a pixel whose box is clipped by the image edge
        let px = |dst: &mut [u8], x: usize, x0: usize, x1: usize| {
            let s = bot[x1].wrapping_sub(top[x1]).wrapping_sub(bot[x0]).wrapping_add(top[x0]);
            let area = rows * (x1 - x0) as u32;
            let lhs = 2 * s as i64 + area as i64;
            let rhs = 2 * (src[x] as i64 + c as i64) * area as i64;
            dst[x] = (lhs >= rhs) as u8;
        };
        let left_end = r.min(w);
        let right_start = w.saturating_sub(r + 1).max(left_end);
        for x in 0..left_end {
            px(dst, x, 0, (x + r + 1).min(w));
        }
        // interior: full-width box, constant area; integer arithmetic in i32 is exact here
        // (2·23²·255 + 23² < 2³¹).
        if right_start > left_end {
            let area = (rows as usize * window) as i32;
            let (bot_lo, bot_hi) = (&bot[left_end - r..right_start - r], &bot[left_end + r + 1..right_start + r + 1]);
            let (top_lo, top_hi) = (&top[left_end - r..right_start - r], &top[left_end + r + 1..right_start + r + 1]);
            let src_i = &src[left_end..right_start];
            let dst_i = &mut dst[left_end..right_start];
            let lhs_off = area - 2 * c * area;
            let area2 = 2 * area;
            for (((((d, &v), &bh), &th), &bl), &tl) in
                dst_i.iter_mut().zip(src_i).zip(bot_hi).zip(top_hi).zip(bot_lo).zip(top_lo)
            {
                let s = bh.wrapping_sub(th).wrapping_sub(bl).wrapping_add(tl) as i32;
                // 2·s + area >= 2·(v + c)·area  ⇔  2·s + area − 2·c·area >= 2·area·v
                *d = (2 * s + lhs_off >= area2 * v as i32) as u8;
            }
        }
        for x in right_start..w {
            px(dst, x, x.saturating_sub(r), (x + r + 1).min(w));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Direct evaluation of the same rule, box clipped to the image.
    fn naive(img: &GrayImage, window: usize, c: i32) -> Vec<u8> {
        let (w, h) = (img.width(), img.height());
        let r = window as i64 / 2;
        let mut out = vec![0u8; (w + 2) * (h + 2)];
        for y in 0..h as i64 {
            for x in 0..w as i64 {
                let (mut s, mut n) = (0i64, 0i64);
                for yy in (y - r).max(0)..=(y + r).min(h as i64 - 1) {
                    for xx in (x - r).max(0)..=(x + r).min(w as i64 - 1) {
                        s += img.get(xx as usize, yy as usize).unwrap_or(0) as i64;
                        n += 1;
                    }
                }
                let v = img.get(x as usize, y as usize).unwrap_or(0) as i64;
                out[(y as usize + 1) * (w + 2) + x as usize + 1] = (2 * s + n >= 2 * (v + c as i64) * n) as u8;
            }
        }
        out
    }

    #[test]
    fn matches_naive_box_mean_on_random_images() {
        let mut rng = touchdown_core::rng::Rng::new(3);
        for &(w, h) in &[(1usize, 1usize), (2, 7), (13, 5), (40, 31), (64, 64)] {
            let data: Vec<u8> = (0..w * h).map(|_| rng.below(256) as u8).collect();
            let img = GrayImage::from_vec(w, h, data).unwrap();
            let mut integral = Integral::default();
            integral.compute(&img);
            for window in [3usize, 13, 23] {
                let mut out = Vec::new();
                threshold_padded(&img, &integral, window, 7, &mut out);
                assert_eq!(out, naive(&img, window, 7), "{w}×{h} window {window}");
            }
        }
    }
}
