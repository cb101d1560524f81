//! Annotation drawing on an RGB canvas: anti-aliasing-free lines, crosses, polygons, a small
//! 3×5 pixel font (digits, the Latin letters A–Z in capitals, and common signs) and pose axes. Used by `touchdown detect
//! --annotate` and reusable by any command that writes a diagnostic image.
//!
//! Coordinates are pixels in OpenCV's pixel-centre convention (pixel (0, 0) is centred at
//! (0.0, 0.0)); anything outside the canvas is clipped, never an error.

use anyhow::{Context, Result};
use touchdown_core::image::GrayImage;

/// An RGB colour.
pub type Rgb = [u8; 3];

/// Red.
pub const RED: Rgb = [255, 40, 40];
/// Green.
pub const GREEN: Rgb = [40, 220, 40];
/// Blue.
pub const BLUE: Rgb = [60, 90, 255];
/// Yellow.
pub const YELLOW: Rgb = [255, 220, 0];
/// Magenta.
pub const MAGENTA: Rgb = [255, 0, 255];
/// Cyan.
pub const CYAN: Rgb = [0, 230, 230];

/// An 8-bit RGB image, row-major, 3 bytes per pixel.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Canvas {
    width: usize,
    height: usize,
    data: Vec<u8>,
}

/// 3×5 glyphs, one row per byte (3 low bits, MSB = left column).
fn glyph(c: char) -> Option<[u8; 5]> {
    Some(match c.to_ascii_uppercase() {
        '0' => [0b111, 0b101, 0b101, 0b101, 0b111],
        '1' => [0b010, 0b110, 0b010, 0b010, 0b111],
        '2' => [0b111, 0b001, 0b111, 0b100, 0b111],
        '3' => [0b111, 0b001, 0b111, 0b001, 0b111],
        '4' => [0b101, 0b101, 0b111, 0b001, 0b001],
        '5' => [0b111, 0b100, 0b111, 0b001, 0b111],
        '6' => [0b111, 0b100, 0b111, 0b101, 0b111],
        '7' => [0b111, 0b001, 0b010, 0b010, 0b010],
        '8' => [0b111, 0b101, 0b111, 0b101, 0b111],
        '9' => [0b111, 0b101, 0b111, 0b001, 0b111],
        '-' => [0b000, 0b000, 0b111, 0b000, 0b000],
        '.' => [0b000, 0b000, 0b000, 0b000, 0b010],
        ':' => [0b000, 0b010, 0b000, 0b010, 0b000],
        '=' => [0b000, 0b111, 0b000, 0b111, 0b000],
        '#' => [0b101, 0b111, 0b101, 0b111, 0b101],
        'A' => [0b010, 0b101, 0b111, 0b101, 0b101],
        'B' => [0b110, 0b101, 0b110, 0b101, 0b110],
        'C' => [0b011, 0b100, 0b100, 0b100, 0b011],
        'D' => [0b110, 0b101, 0b101, 0b101, 0b110],
        'E' => [0b111, 0b100, 0b110, 0b100, 0b111],
        'F' => [0b111, 0b100, 0b110, 0b100, 0b100],
        'G' => [0b011, 0b100, 0b101, 0b101, 0b011],
        'H' => [0b101, 0b101, 0b111, 0b101, 0b101],
        'I' => [0b111, 0b010, 0b010, 0b010, 0b111],
        'J' => [0b001, 0b001, 0b001, 0b101, 0b010],
        'K' => [0b101, 0b101, 0b110, 0b101, 0b101],
        'L' => [0b100, 0b100, 0b100, 0b100, 0b111],
        'M' => [0b101, 0b111, 0b111, 0b101, 0b101],
        'N' => [0b110, 0b101, 0b101, 0b101, 0b101],
        'O' => [0b010, 0b101, 0b101, 0b101, 0b010],
        'P' => [0b110, 0b101, 0b110, 0b100, 0b100],
        'Q' => [0b010, 0b101, 0b101, 0b110, 0b011],
        'R' => [0b110, 0b101, 0b110, 0b101, 0b101],
        'S' => [0b011, 0b100, 0b010, 0b001, 0b110],
        'T' => [0b111, 0b010, 0b010, 0b010, 0b010],
        'U' => [0b101, 0b101, 0b101, 0b101, 0b111],
        'V' => [0b101, 0b101, 0b101, 0b101, 0b010],
        'W' => [0b101, 0b101, 0b111, 0b111, 0b101],
        'X' => [0b101, 0b101, 0b010, 0b101, 0b101],
        'Y' => [0b101, 0b101, 0b010, 0b010, 0b010],
        'Z' => [0b111, 0b001, 0b010, 0b100, 0b111],
        '+' => [0b000, 0b010, 0b111, 0b010, 0b000],
        '/' => [0b001, 0b001, 0b010, 0b100, 0b100],
        '(' => [0b010, 0b100, 0b100, 0b100, 0b010],
        ')' => [0b010, 0b001, 0b001, 0b001, 0b010],
        '%' => [0b101, 0b001, 0b010, 0b100, 0b101],
        ' ' => [0; 5],
        _ => return None,
    })
}

impl Canvas {
    /// A canvas showing a grey image (each grey level copied to R, G and B).
    pub fn from_gray(img: &GrayImage) -> Self {
        let data = img.data().iter().flat_map(|&v| [v, v, v]).collect();
        Self { width: img.width(), height: img.height(), data }
    }

    /// Width (px).
    pub fn width(&self) -> usize {
        self.width
    }

    /// Height (px).
    pub fn height(&self) -> usize {
        self.height
    }

    /// The pixel at (x, y), `None` outside.
    pub fn get(&self, x: usize, y: usize) -> Option<Rgb> {
        if x < self.width && y < self.height {
            let i = 3 * (y * self.width + x);
            Some([self.data[i], self.data[i + 1], self.data[i + 2]])
        } else {
            None
        }
    }

    /// Sets pixel (x, y) (integers, may be outside: clipped).
    pub fn put(&mut self, x: i64, y: i64, c: Rgb) {
        if x >= 0 && y >= 0 && (x as usize) < self.width && (y as usize) < self.height {
            let i = 3 * (y as usize * self.width + x as usize);
            self.data[i..i + 3].copy_from_slice(&c);
        }
    }

    /// A line from `a` to `b` (px), `thickness` pixels wide (1 = a Bresenham-like line).
    /// Non-finite endpoints draw nothing.
    pub fn line(&mut self, a: [f64; 2], b: [f64; 2], c: Rgb, thickness: u32) {
        if !a.iter().chain(b.iter()).all(|v| v.is_finite()) {
            return;
        }
        // clip the segment to the canvas (grown by the line's half-width), Liang–Barsky, so the
        // loop below only walks visible pixels whatever the endpoints
        let pad = thickness as f64 + 1.0;
        let (lo, hi) = ([-pad, -pad], [self.width as f64 + pad, self.height as f64 + pad]);
        let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
        let (mut t0, mut t1) = (0.0f64, 1.0f64);
        for (p, q) in [(-dx, a[0] - lo[0]), (dx, hi[0] - a[0]), (-dy, a[1] - lo[1]), (dy, hi[1] - a[1])] {
            if p == 0.0 {
                if q < 0.0 {
                    return;
                }
            } else {
                let t = q / p;
                if p < 0.0 {
                    t0 = t0.max(t);
                } else {
                    t1 = t1.min(t);
                }
            }
        }
        if t0 > t1 {
            return;
        }
        let (a, b) = ([a[0] + t0 * dx, a[1] + t0 * dy], [a[0] + t1 * dx, a[1] + t1 * dy]);
        let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
        let steps = dx.abs().max(dy.abs()).ceil() as usize;
        let r = thickness.saturating_sub(1) as i64 / 2;
        let extra = (thickness.saturating_sub(1) as i64) - r;
        for k in 0..=steps {
            let t = if steps == 0 { 0.0 } else { k as f64 / steps as f64 };
            let (x, y) = ((a[0] + t * dx).round(), (a[1] + t * dy).round());
            for oy in -r..=extra {
                for ox in -r..=extra {
                    self.put(x as i64 + ox, y as i64 + oy, c);
                }
            }
        }
    }

    /// A closed polygon.
    pub fn polygon(&mut self, pts: &[[f64; 2]], c: Rgb, thickness: u32) {
        for i in 0..pts.len() {
            self.line(pts[i], pts[(i + 1) % pts.len()], c, thickness);
        }
    }

    /// An upright cross of half-size `r` px centred at `p`.
    pub fn cross(&mut self, p: [f64; 2], r: f64, c: Rgb) {
        self.line([p[0] - r, p[1]], [p[0] + r, p[1]], c, 1);
        self.line([p[0], p[1] - r], [p[0], p[1] + r], c, 1);
    }

    /// Text in the 3×5 font, top-left at `p`, each font pixel `scale × scale` px.
    /// Characters without a glyph are drawn as a gap.
    pub fn text(&mut self, p: [f64; 2], s: &str, c: Rgb, scale: u32) {
        let scale = scale.max(1) as i64;
        let (x0, y0) = (p[0].round() as i64, p[1].round() as i64);
        for (k, ch) in s.chars().enumerate() {
            let Some(g) = glyph(ch) else { continue };
            let cx = x0 + k as i64 * 4 * scale;
            for (row, bits) in g.iter().enumerate() {
                for col in 0..3 {
                    if bits >> (2 - col) & 1 == 1 {
                        for sy in 0..scale {
                            for sx in 0..scale {
                                self.put(cx + col * scale + sx, y0 + row as i64 * scale + sy, c);
                            }
                        }
                    }
                }
            }
        }
    }

    /// Pose axes from projected points: `origin` and the ends of the x (red), y (green) and
    /// z (blue) axes, all in pixels.
    pub fn axes(&mut self, origin: [f64; 2], x_end: [f64; 2], y_end: [f64; 2], z_end: [f64; 2], thickness: u32) {
        self.line(origin, x_end, RED, thickness);
        self.line(origin, y_end, GREEN, thickness);
        self.line(origin, z_end, BLUE, thickness);
    }

    /// PNG bytes of the canvas.
    pub fn encode_png(&self) -> Result<Vec<u8>> {
        let buf = image::RgbImage::from_raw(self.width as u32, self.height as u32, self.data.clone())
            .context("canvas buffer size mismatch")?;
        let mut out = Vec::new();
        buf.write_to(&mut std::io::Cursor::new(&mut out), image::ImageFormat::Png).context("PNG encoding failed")?;
        Ok(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lines_text_and_clipping() {
        let mut c = Canvas::from_gray(&GrayImage::new(20, 10, 0));
        c.line([0.0, 0.0], [19.0, 0.0], RED, 1);
        assert!((0..20).all(|x| c.get(x, 0) == Some(RED)));
        assert_eq!(c.get(0, 1), Some([0, 0, 0]));
        c.line([-100.0, 5.0], [1e12, 5.0], GREEN, 1); // clipped, terminates
        assert_eq!(c.get(10, 5), Some(GREEN));
        c.line([f64::NAN, 0.0], [3.0, 3.0], BLUE, 3); // ignored
        c.text([1.0, 2.0], "1", YELLOW, 1);
        // '1' row 0 = 010: only the middle column lit
        assert_eq!(c.get(2, 2), Some(YELLOW));
        assert_ne!(c.get(1, 2), Some(YELLOW));
        c.cross([30.0, 30.0], 2.0, CYAN); // entirely outside
        let png = c.encode_png().unwrap();
        let back = image::load_from_memory(&png).unwrap().to_rgb8();
        assert_eq!(back.get_pixel(10, 5).0, GREEN);
    }

    #[test]
    fn font_covers_letters_digits_and_glyphs_are_distinct() {
        let chars: Vec<char> = ('A'..='Z').chain('0'..='9').chain("-.:=#+/()%".chars()).collect();
        let mut seen = std::collections::HashMap::new();
        for &c in &chars {
            let g = glyph(c).unwrap_or_else(|| panic!("no glyph for {c:?}"));
            assert!(g.iter().all(|row| row >> 3 == 0), "{c:?} is wider than 3 columns");
            if let Some(other) = seen.insert(g, c) {
                panic!("{c:?} and {other:?} share a glyph");
            }
        }
        // lower case draws as upper case; unknown characters are gaps, not panics
        assert_eq!(glyph('h'), glyph('H'));
        assert_eq!(glyph('\u{e9}'), None);
    }
}
