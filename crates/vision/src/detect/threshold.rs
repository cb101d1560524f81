//! Adaptive mean threshold (OpenCV `adaptiveThreshold(ADAPTIVE_THRESH_MEAN_C, THRESH_BINARY_INV)`)
//! computed row by row from running 16-bit column sums (the buffers stay in cache; a whole-image
//! integral, the first version, cost as much again as the threshold). Windows up to 11 px add
//! the column sums directly in 16-bit lanes; larger ones take a per-row prefix sum.
//!
//! A pixel is foreground (dark, value 1) when `src ≤ round(mean) − C`, where `mean` is the mean
//! of the `window × window` box around it. Near the image edges the box is clipped to the image
//! (OpenCV replicates the border instead; the difference only affects pixels closer than
//! `window / 2` to the edge, where candidates are dropped by `min_distance_to_border` anyway).

use touchdown_core::image::GrayImage;

/// Row buffers of [`threshold_streaming`].
#[derive(Default, Debug, Clone)]
pub struct RowSums {
    /// Vertical sums of the rows in the current window, per column (≤ 255 rows × 255 < 2¹⁶: the
    /// window is validated ≤ 255).
    col: Vec<u16>,
    /// Prefix sums of `col` along the row: `prefix[x]` is the sum of `col[..x]`.
    prefix: Vec<u32>,
    /// Horizontal box sums, for the small-window path.
    box16: Vec<u16>,
}

impl RowSums {
    /// Capacity of the buffers in bytes.
    pub fn capacity_bytes(&self) -> usize {
        self.prefix.capacity() * std::mem::size_of::<u32>()
            + (self.col.capacity() + self.box16.capacity()) * std::mem::size_of::<u16>()
    }
}

/// Writes the binary image of `img` thresholded with a `window`-pixel mean window and constant
/// `c` into `out`, a buffer of `(w + 2) × (h + 2)` bytes with a zero frame one pixel wide
/// (the layout the contour tracers want): 1 = foreground (dark), 0 = background. Every byte of
/// `out` is written (no clearing pass), so a reused buffer needs no reset. `window` must be odd
/// and ≥ 3.
pub fn threshold_streaming(img: &GrayImage, window: usize, c: i32, sums: &mut RowSums, out: &mut Vec<u8>) {
    let (w, h) = (img.width(), img.height());
    let pw = w + 2;
    let len = pw * (h + 2);
    if out.len() != len {
        out.clear();
        out.resize(len, 0);
    }
    // the zero frame: first and last rows, first and last column
    out[..pw].fill(0);
    out[(h + 1) * pw..].fill(0);
    if w == 0 || h == 0 {
        return;
    }
    let r = window / 2;
    let data = img.data();
    sums.col.clear();
    sums.col.resize(w, 0);
    sums.prefix.clear();
    sums.prefix.resize(w + 1, 0);
    // column sums over rows [0, min(r, h)) before the first row's update adds row r
    for y in 0..r.min(h) {
        for (c, &v) in sums.col.iter_mut().zip(&data[y * w..(y + 1) * w]) {
            *c += v as u16;
        }
    }
    for y in 0..h {
        // window rows [y − r, y + r] ∩ [0, h): add row y + r, drop row y − r − 1 (one pass over
        // the column sums when both apply, the steady state)
        let add = (y + r < h).then(|| &data[(y + r) * w..(y + r + 1) * w]);
        let drop = (y > r).then(|| &data[(y - r - 1) * w..(y - r) * w]);
        // a row whose window gains the same pixels it loses keeps its column sums; if its own
        // pixels also equal the previous row's, its output is the previous row's (exact: every
        // input of the rule is the same). Uniform stretches of an image (a plain background, a
        // letterbox) then cost two row comparisons instead of the box sums.
        if let (Some(a), Some(d)) = (add, drop)
            && y > r + 1
            && a == d
            && data[y * w..(y + 1) * w] == data[(y - 1) * w..y * w]
        {
            out.copy_within(y * pw..(y + 1) * pw, (y + 1) * pw);
            continue;
        }
        match (add, drop) {
            (Some(a), Some(d)) => {
                for ((c, &va), &vd) in sums.col.iter_mut().zip(a).zip(d) {
                    // the sum stays ≥ 0 after the add, so wrapping is exact
                    *c = c.wrapping_add(va as u16).wrapping_sub(vd as u16);
                }
            }
            (Some(a), None) => {
                for (c, &v) in sums.col.iter_mut().zip(a) {
                    *c += v as u16;
                }
            }
            (None, Some(d)) => {
                for (c, &v) in sums.col.iter_mut().zip(d) {
                    *c -= v as u16;
                }
            }
            (None, None) => {}
        }
        let rows = ((y + r + 1).min(h) - y.saturating_sub(r)) as u32;
        let row = &mut out[(y + 1) * pw..(y + 2) * pw];
        row[0] = 0;
        row[pw - 1] = 0;
        let src = &data[y * w..(y + 1) * w];
        // small windows: the interior in 16-bit lanes (8 per SSE2 register). Exact when
        // 2·sum + area ≤ 511·area and 2·area·(v + c) ≤ 2·area·(255 + c) stay below 2¹⁶.
        let area_row = rows * window as u32;
        if window <= 11 && (0..=255).contains(&c) && area_row * 511.max(2 * (255 + c as u32)) < 1 << 16 {
            small_window_row(src, &sums.col, window, c as u16, rows, &mut sums.box16, &mut row[1..=w]);
            continue;
        }
        let mut acc = 0u32;
        // wrapping: a difference of two prefixes is a box sum ≤ 255² · 255 < 2³², exact mod 2³²
        // even when a very wide row's total overflows
        for (p, &c) in sums.prefix[1..].iter_mut().zip(&sums.col) {
            acc = acc.wrapping_add(c as u32);
            *p = acc;
        }
        let prefix = &sums.prefix;
        let dst = &mut row[1..=w];
        // foreground iff round(sum / area) >= src + c, i.e. 2·sum + area >= 2·(src + c)·area
        let px = |dst: &mut [u8], x: usize, x0: usize, x1: usize| {
            let s = prefix[x1].wrapping_sub(prefix[x0]);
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
        if right_start > left_end {
            // interior: full-width box, constant area ≤ 255² (the validated window limit) and
            // |c| ≤ 255, so |2·s + area − 2·c·area| and 2·area·v stay below 2·255·255²·2 + 255²
            // < 2³¹: exact in i32
            let area = (rows as usize * window) as i32;
            let lhs_off = area - 2 * c * area;
            let area2 = 2 * area;
            let hi = &prefix[left_end + r + 1..right_start + r + 1];
            let lo = &prefix[left_end - r..right_start - r];
            let src_i = &src[left_end..right_start];
            for (((d, &v), &ph), &pl) in dst[left_end..right_start].iter_mut().zip(src_i).zip(hi).zip(lo) {
                let s = ph.wrapping_sub(pl) as i32;
                *d = (2 * s + lhs_off >= area2 * v as i32) as u8;
            }
        }
        for x in right_start..w {
            px(dst, x, x.saturating_sub(r), (x + r + 1).min(w));
        }
    }
}

/// Interior pixels of one row for a window of `N` columns, one fused loop (the `N` column sums
/// of each output are added in registers; LLVM vectorises it over 8 u16 lanes).
#[inline]
fn interior_fixed<const N: usize>(cols: &[u16], src: &[u8], c: u16, area: u16, dst: &mut [u8]) {
    let area2 = 2 * area;
    for (i, (d, &v)) in dst.iter_mut().zip(src).enumerate() {
        let win = &cols[i..i + N];
        let mut s = 0u16;
        for &x in win {
            s += x;
        }
        *d = (2 * s + area >= area2 * (v as u16 + c)) as u8;
    }
}

/// One row of the threshold for a small window (see the caller for the 16-bit bound): box
/// sums by adding `window` shifted copies of the column sums, then the comparison, all in u16;
/// the `window / 2` pixels at each end (clipped box) directly from the column sums.
fn small_window_row(src: &[u8], col16: &[u16], window: usize, c: u16, rows: u32, box16: &mut Vec<u16>, dst: &mut [u8]) {
    let w = src.len();
    let r = window / 2;
    let n_int = w.saturating_sub(2 * r);
    if n_int > 0 {
        let area = (rows as usize * window) as u16;
        let (cols, src_i, dst_i) = (&col16[..n_int + 2 * r], &src[r..r + n_int], &mut dst[r..r + n_int]);
        match window {
            3 => interior_fixed::<3>(cols, src_i, c, area, dst_i),
            5 => interior_fixed::<5>(cols, src_i, c, area, dst_i),
            7 => interior_fixed::<7>(cols, src_i, c, area, dst_i),
            9 => interior_fixed::<9>(cols, src_i, c, area, dst_i),
            _ => {
                box16.clear();
                box16.extend_from_slice(&col16[..n_int]);
                for k in 1..window {
                    for (b, &v) in box16.iter_mut().zip(&col16[k..k + n_int]) {
                        *b += v;
                    }
                }
                let area2 = 2 * area;
                for ((d, &v), &s) in dst_i.iter_mut().zip(src_i).zip(box16.iter()) {
                    *d = (2 * s + area >= area2 * (v as u16 + c)) as u8;
                }
            }
        }
    }
    // foreground iff 2·sum + area >= 2·(src + c)·area, the box clipped to the row
    let edge = |x: usize| {
        let (x0, x1) = (x.saturating_sub(r), (x + r + 1).min(w));
        let s: u32 = col16[x0..x1].iter().map(|&v| v as u32).sum();
        let a = rows * (x1 - x0) as u32;
        (2 * s as i64 + a as i64 >= 2 * (src[x] as i64 + c as i64) * a as i64) as u8
    };
    for x in (0..r.min(w)).chain((r + n_int).max(r.min(w))..w) {
        dst[x] = edge(x);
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

    /// Images made of runs of identical rows (the shortcut that copies the previous output row)
    /// threshold as the direct rule does.
    #[test]
    fn matches_naive_on_repeated_rows() {
        let mut rng = touchdown_core::rng::Rng::new(4);
        let mut sums = RowSums::default();
        for trial in 0..40 {
            let (w, h) = (1 + rng.below(70) as usize, 1 + rng.below(70) as usize);
            let mut data = vec![0u8; w * h];
            let mut row: Vec<u8> = (0..w).map(|_| rng.below(256) as u8).collect();
            for y in 0..h {
                // new rows now and then, sometimes a flat one; otherwise the row above again
                if rng.below(6) == 0 {
                    let flat = rng.below(2) == 0;
                    let v = rng.below(256) as u8;
                    row = (0..w).map(|_| if flat { v } else { rng.below(256) as u8 }).collect();
                }
                data[y * w..(y + 1) * w].copy_from_slice(&row);
            }
            let img = GrayImage::from_vec(w, h, data).unwrap();
            for window in [3usize, 7, 13] {
                let mut out = vec![9u8; (w + 2) * (h + 2)];
                threshold_streaming(&img, window, 7, &mut sums, &mut out);
                assert_eq!(out, naive(&img, window, 7), "trial {trial}: {w}×{h} window {window}");
            }
        }
    }

    #[test]
    fn matches_naive_box_mean_on_random_images() {
        let mut rng = touchdown_core::rng::Rng::new(3);
        let mut sums = RowSums::default();
        for &(w, h) in &[(1usize, 1usize), (2, 7), (13, 5), (40, 31), (64, 64), (300, 20)] {
            let data: Vec<u8> = (0..w * h).map(|_| rng.below(256) as u8).collect();
            let img = GrayImage::from_vec(w, h, data).unwrap();
            for window in [3usize, 5, 7, 9, 11, 13, 23, 255] {
                // a reused, dirty output buffer: every byte is rewritten
                let mut out = vec![9u8; (w + 2) * (h + 2)];
                threshold_streaming(&img, window, 7, &mut sums, &mut out);
                assert_eq!(out, naive(&img, window, 7), "{w}×{h} window {window}");
            }
        }
    }
}
