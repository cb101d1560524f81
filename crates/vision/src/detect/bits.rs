//! Bit extraction of a candidate (Sec. 2.1 "pattern library matching check", OpenCV's
//! `_extractBits`): remove the perspective with the homography of Eq. 3, sample every cell on a
//! `pixels_per_cell²` grid, binarise with Otsu's threshold (or call the cells uniform when the
//! contrast is below `min_otsu_std_dev`) and vote per cell.

use touchdown_core::image::GrayImage;

use super::homography::Homography;
use super::sample::bilinear;

/// Sampling parameters (OpenCV DetectorParameters meaning).
#[derive(Copy, Clone, Debug)]
pub struct BitParams {
    /// Inner bits per side (5 for 5×5 dictionaries).
    pub marker_size: usize,
    /// Border width in cells (1).
    pub border_bits: usize,
    /// Samples per cell side (OpenCV `perspectiveRemovePixelPerCell`, 4).
    pub pixels_per_cell: usize,
    /// Fraction of a cell ignored at each side (OpenCV `perspectiveRemoveIgnoredMarginPerCell`).
    pub ignored_margin_per_cell: f64,
    /// Minimum grey-level standard deviation for Otsu (OpenCV `minOtsuStdDev`).
    pub min_otsu_std_dev: f64,
}

/// Otsu's threshold of a 256-bin histogram: the level t maximising the between-class variance
/// of {≤ t} and {> t}.
pub fn otsu(hist: &[u32; 256]) -> u8 {
    let total: u64 = hist.iter().map(|&h| h as u64).sum();
    if total == 0 {
        return 0;
    }
    let sum_all: f64 = hist.iter().enumerate().map(|(i, &h)| i as f64 * h as f64).sum();
    let (mut w0, mut sum0) = (0.0f64, 0.0f64);
    let (mut best, mut best_t) = (-1.0f64, 0u8);
    for (t, &count) in hist.iter().enumerate() {
        // an empty bin leaves both classes as they were at t − 1: the same between-class
        // variance, which cannot be strictly greater than the best (exact skip)
        if count == 0 {
            continue;
        }
        w0 += count as f64;
        sum0 += t as f64 * count as f64;
        let w1 = total as f64 - w0;
        if w0 == 0.0 || w1 == 0.0 {
            continue;
        }
        let (m0, m1) = (sum0 / w0, (sum_all - sum0) / w1);
        let between = w0 * w1 * (m0 - m1) * (m0 - m1);
        if between > best {
            best = between;
            best_t = t as u8;
        }
    }
    best_t
}

/// Cells of a candidate: `cells[r * n + c]` is 1 for white, for the full `n × n` grid with
/// `n = marker_size + 2·border_bits`; `margins[r * n + c]` is how clearly: the cell's mean
/// sample minus the midpoint of the two Otsu class means, over their difference (±0.5 for a
/// cell at its class's level, near 0 for a cell between black and white; 0 for a uniform
/// candidate). `samples` is scratch. Returns `false` when a sample falls outside the image or
/// the homography is degenerate.
pub fn extract_cells(
    img: &GrayImage,
    corners: &[[f64; 2]; 4],
    p: &BitParams,
    samples: &mut Vec<u8>,
    cells: &mut Vec<u8>,
    margins: &mut Vec<f32>,
) -> bool {
    let n = p.marker_size + 2 * p.border_bits;
    let ppc = p.pixels_per_cell.max(1);
    let s = n * ppc;
    // the canonical square [0, 1]² (TL, TR, BR, BL) onto the candidate (Eq. 3)
    let unit = [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]];
    let Some(h) = Homography::from_pairs(&unit, corners) else { return false };
    samples.clear();
    samples.resize(s * s, 0);
    let inv = 1.0 / s as f64;
    let m = &h.0;
    // `h.apply([u, v])` with the products of v taken once per row (the same operations in the
    // same order, so the same values); the sample centres x + ½ counted in f64 (exact)
    let mut yc = 0.5f64;
    for row in samples.chunks_exact_mut(s) {
        let v = yc * inv;
        let (xv, yv, wv) = (m[(0, 1)] * v, m[(1, 1)] * v, m[(2, 1)] * v);
        let mut xc = 0.5f64;
        for out in row.iter_mut() {
            let u = xc * inv;
            xc += 1.0;
            let w = m[(2, 0)] * u + wv + m[(2, 2)];
            if w.abs() < 1e-12 {
                return false;
            }
            let (px, py) = ((m[(0, 0)] * u + xv + m[(0, 2)]) / w, (m[(1, 0)] * u + yv + m[(1, 2)]) / w);
            let Some(val) = bilinear(img, px, py) else { return false };
            // bilinear values lie in [0, 255]: adding ½ and truncating rounds half up without libm
            *out = (val + 0.5).clamp(0.0, 255.0) as u8;
        }
        yc += 1.0;
    }
    cells.clear();
    cells.resize(n * n, 0);
    margins.clear();
    margins.resize(n * n, 0.0);
    // contrast of the inner region (half a cell removed at each side, as OpenCV)
    let m = ppc / 2;
    let (mut sum, mut sum2, mut cnt) = (0.0f64, 0.0f64, 0.0f64);
    for y in m..s - m {
        for x in m..s - m {
            let v = samples[y * s + x] as f64;
            sum += v;
            sum2 += v * v;
            cnt += 1.0;
        }
    }
    let mean = sum / cnt.max(1.0);
    let std = (sum2 / cnt.max(1.0) - mean * mean).max(0.0).sqrt();
    if std < p.min_otsu_std_dev {
        let v = (mean > 127.0) as u8;
        cells.iter_mut().for_each(|c| *c = v);
        return true;
    }
    let mut hist = [0u32; 256];
    for &v in samples.iter() {
        hist[v as usize] += 1;
    }
    let t = otsu(&hist);
    // class means below/above the threshold, for the cells' margins
    let (mut n_lo, mut s_lo, mut n_hi, mut s_hi) = (0u64, 0u64, 0u64, 0u64);
    for (v, &count) in hist.iter().enumerate() {
        if v <= t as usize {
            n_lo += count as u64;
            s_lo += v as u64 * count as u64;
        } else {
            n_hi += count as u64;
            s_hi += v as u64 * count as u64;
        }
    }
    let (mean_lo, mean_hi) = (s_lo as f64 / n_lo.max(1) as f64, s_hi as f64 / n_hi.max(1) as f64);
    let contrast = if n_lo > 0 && n_hi > 0 { mean_hi - mean_lo } else { 0.0 };
    let mid = 0.5 * (mean_lo + mean_hi);
    let margin = ((ppc as f64) * p.ignored_margin_per_cell) as usize;
    let per_side = ppc.saturating_sub(2 * margin).max(1);
    let lo = margin.min(ppc - 1);
    for r in 0..n {
        for c in 0..n {
            let (mut white, mut sum) = (0usize, 0u32);
            for yy in 0..per_side {
                let row = (r * ppc + lo + yy) * s;
                for xx in 0..per_side {
                    let v = samples[row + c * ppc + lo + xx];
                    white += (v > t) as usize;
                    sum += v as u32;
                }
            }
            cells[r * n + c] = (white * 2 > per_side * per_side) as u8;
            if contrast > 0.0 {
                let mean = sum as f64 / (per_side * per_side) as f64;
                margins[r * n + c] = ((mean - mid) / contrast) as f32;
            }
        }
    }
    true
}

/// Number of border cells that are white (should be black), over the `border_bits` outer rings.
pub fn border_errors(cells: &[u8], n: usize, border_bits: usize) -> usize {
    let mut e = 0;
    for r in 0..n {
        for c in 0..n {
            let on_border = r < border_bits || c < border_bits || r >= n - border_bits || c >= n - border_bits;
            if on_border {
                e += cells.get(r * n + c).copied().unwrap_or(0) as usize;
            }
        }
    }
    e
}

/// The inner bits as a code: row-major, most significant bit first, white = 1.
pub fn inner_code(cells: &[u8], marker_size: usize, border_bits: usize) -> u64 {
    let n = marker_size + 2 * border_bits;
    let mut code = 0u64;
    for r in 0..marker_size {
        for c in 0..marker_size {
            code = (code << 1) | cells.get((r + border_bits) * n + c + border_bits).copied().unwrap_or(0) as u64;
        }
    }
    code
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Skipping empty bins gives the threshold of the plain scan over every bin.
    #[test]
    fn otsu_equals_the_scan_over_every_bin() {
        let plain = |hist: &[u32; 256]| -> u8 {
            let total: f64 = hist.iter().map(|&h| h as f64).sum();
            let sum_all: f64 = hist.iter().enumerate().map(|(i, &h)| i as f64 * h as f64).sum();
            let (mut w0, mut sum0, mut best, mut best_t) = (0.0f64, 0.0f64, -1.0f64, 0u8);
            for (t, &count) in hist.iter().enumerate() {
                w0 += count as f64;
                sum0 += t as f64 * count as f64;
                let w1 = total - w0;
                if w0 == 0.0 || w1 == 0.0 {
                    continue;
                }
                let (m0, m1) = (sum0 / w0, (sum_all - sum0) / w1);
                let between = w0 * w1 * (m0 - m1) * (m0 - m1);
                if between > best {
                    best = between;
                    best_t = t as u8;
                }
            }
            best_t
        };
        let mut rng = touchdown_core::rng::Rng::new(9);
        for trial in 0..2000u32 {
            let mut h = [0u32; 256];
            for _ in 0..1 + rng.below(12) {
                h[rng.below(256) as usize] += 1 + rng.below(if trial.is_multiple_of(2) { 5 } else { 400 }) as u32;
            }
            assert_eq!(otsu(&h), plain(&h), "trial {trial}");
        }
    }

    #[test]
    fn otsu_splits_two_modes() {
        let mut h = [0u32; 256];
        h[20] = 100;
        h[30] = 50;
        h[200] = 80;
        h[220] = 40;
        let t = otsu(&h);
        assert!((30..200).contains(&t), "{t}");
        assert_eq!(otsu(&[0u32; 256]), 0);
    }

    #[test]
    fn reads_an_axis_aligned_grid() {
        // 7×7 cells of 6 px, border black, inner checkerboard
        let (n, cell) = (7usize, 6usize);
        let mut img = GrayImage::new(n * cell + 20, n * cell + 20, 255);
        let truth = |r: usize, c: usize| r >= 1 && c >= 1 && r < 6 && c < 6 && (r + c).is_multiple_of(2);
        for y in 0..n * cell {
            for x in 0..n * cell {
                let v = if truth(y / cell, x / cell) { 255 } else { 0 };
                img.set(x + 10, y + 10, v);
            }
        }
        // corners at the outer pixel edges, pixel-centre convention
        let (a, b) = (9.5, 9.5 + (n * cell) as f64);
        let corners = [[a, a], [b, a], [b, b], [a, b]];
        let p = BitParams {
            marker_size: 5,
            border_bits: 1,
            pixels_per_cell: 4,
            ignored_margin_per_cell: 0.13,
            min_otsu_std_dev: 5.0,
        };
        let (mut s, mut cells, mut margins) = (Vec::new(), Vec::new(), Vec::new());
        assert!(extract_cells(&img, &corners, &p, &mut s, &mut cells, &mut margins));
        for r in 0..n {
            for c in 0..n {
                assert_eq!(cells[r * n + c], truth(r, c) as u8, "cell {r},{c}");
                // clean two-level image: every cell sits at its class mean, ±½ of the contrast
                // from the midpoint (f32 rounding only)
                let want = if truth(r, c) { 0.5 } else { -0.5 };
                assert!((margins[r * n + c] - want).abs() < 1e-6, "margin {r},{c}: {}", margins[r * n + c]);
            }
        }
        assert_eq!(border_errors(&cells, n, 1), 0);
        // rows 10101 / 01010 / 10101 / 01010 / 10101
        assert_eq!(inner_code(&cells, 5, 1), 0b10101_01010_10101_01010_10101);
    }
}
