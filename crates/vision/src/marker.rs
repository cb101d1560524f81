//! Marker images: the PNG-ready raster of `cv2.aruco.generateImageMarker`, pixel for pixel, and a
//! printable SVG helipad at physical size.
//!
//! # OpenCV's raster rule
//! OpenCV builds a "tiny" marker of `cells = marker_size + 2·border_bits` pixels per side (black
//! border, inner bits white = 255), then enlarges it with `cv::resize(..., INTER_NEAREST)`. Its
//! nearest-neighbour rule maps output pixel `x` to source cell
//! `min(floor(x · (1 / (side_px / cells))), cells − 1)`, evaluated in `f64` exactly in that
//! order. The floating-point order matters: the integer rule `x · cells / side_px` differs
//! for some sizes (61 of the 3579 sizes 7..1200 × border 1..3 checked against OpenCV 5.1), where
//! `x · ifx` lands just below an integer. When `side_px` is not a multiple of `cells` the cells
//! are therefore unequal, and the pattern is OpenCV's, not a centred or rounded one.

use touchdown_core::image::GrayImage;

use crate::dictionary::Dictionary;

/// Largest raster side accepted by [`render_marker`] (px): 16384² bytes = 256 MiB.
pub const MAX_MARKER_SIDE_PX: usize = 16384;

/// Errors of marker rendering.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MarkerError {
    /// The id is not in the dictionary.
    #[error("marker id {id} is not in {dictionary} (ids 0 to {})", .len.saturating_sub(1))]
    IdOutOfRange {
        /// The id asked for.
        id: u32,
        /// The dictionary.
        dictionary: &'static str,
        /// Its number of markers.
        len: usize,
    },
    /// The border must be at least one cell (as OpenCV requires).
    #[error("border of {0} bits: at least 1 is needed")]
    ZeroBorder(usize),
    /// Fewer pixels than cells.
    #[error("{side_px} px is too small for a marker of {cells} cells per side (border included)")]
    TooSmall {
        /// The requested side (px).
        side_px: usize,
        /// Cells per side, border included.
        cells: usize,
    },
    /// More pixels than [`MAX_MARKER_SIDE_PX`].
    #[error("{side_px} px per side is larger than the {max} px limit")]
    TooLarge {
        /// The requested side (px).
        side_px: usize,
        /// The limit.
        max: usize,
    },
    /// A physical size that is not a finite positive number (or a negative quiet zone).
    #[error("{what} must be a finite {}number, got {value}", if *.allow_zero { "non-negative " } else { "positive " })]
    BadLength {
        /// Which length.
        what: &'static str,
        /// The value given (m).
        value: f64,
        /// Whether zero is allowed.
        allow_zero: bool,
    },
}

/// Cell `(row, col)` of the bordered marker (`cells = n + 2·border` per side): `true` = white.
/// The border is black; inner cells are the dictionary's bits.
fn bordered_cell(dict: &Dictionary, id: u32, border_bits: usize, row: usize, col: usize) -> bool {
    let n = dict.marker_size();
    if row < border_bits || col < border_bits || row >= border_bits + n || col >= border_bits + n {
        return false;
    }
    dict.bit(id, row - border_bits, col - border_bits).unwrap_or(false)
}

fn check_id(dict: &Dictionary, id: u32) -> Result<(), MarkerError> {
    if (id as usize) < dict.len() {
        Ok(())
    } else {
        Err(MarkerError::IdOutOfRange { id, dictionary: dict.name(), len: dict.len() })
    }
}

/// The marker image of `cv2.aruco.generateImageMarker(dict, id, side_px, borderBits=border_bits)`,
/// pixel for pixel: `side_px × side_px`, black (0) border of `border_bits` cells, white (255)
/// cells for set bits (raster rule in the module docs).
pub fn render_marker(dict: &Dictionary, id: u32, side_px: usize, border_bits: usize) -> Result<GrayImage, MarkerError> {
    check_id(dict, id)?;
    if border_bits == 0 {
        return Err(MarkerError::ZeroBorder(border_bits));
    }
    let cells = dict.marker_size() + 2 * border_bits;
    if side_px < cells {
        return Err(MarkerError::TooSmall { side_px, cells });
    }
    if side_px > MAX_MARKER_SIDE_PX {
        return Err(MarkerError::TooLarge { side_px, max: MAX_MARKER_SIDE_PX });
    }
    // OpenCV resizeNN: inv_scale = dst/src, ifx = 1/inv_scale, sx = floor(x·ifx), clamped.
    let ifx = 1.0 / (side_px as f64 / cells as f64);
    let cell_of: Vec<usize> = (0..side_px).map(|x| ((x as f64 * ifx).floor() as usize).min(cells - 1)).collect();
    let mut img = GrayImage::new(side_px, side_px, 0);
    let mut row_px = vec![0u8; side_px];
    let mut last_cell_row = usize::MAX;
    for (y, &cy) in cell_of.iter().enumerate() {
        if cy != last_cell_row {
            for (p, &cx) in row_px.iter_mut().zip(&cell_of) {
                *p = if bordered_cell(dict, id, border_bits, cy, cx) { 255 } else { 0 };
            }
            last_cell_row = cy;
        }
        img.data_mut()[y * side_px..(y + 1) * side_px].copy_from_slice(&row_px);
    }
    Ok(img)
}

fn check_length(what: &'static str, value: f64, allow_zero: bool) -> Result<(), MarkerError> {
    let ok = value.is_finite() && (value > 0.0 || (allow_zero && value == 0.0));
    if ok { Ok(()) } else { Err(MarkerError::BadLength { what, value, allow_zero }) }
}

/// A length in millimetres for SVG: at most 4 decimals (0.1 µm), trailing zeros trimmed.
fn mm(v: f64) -> String {
    let s = format!("{v:.4}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    if s == "-0" { "0".to_string() } else { s.to_string() }
}

fn xml_escape(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&apos;"),
            c if c.is_control() => {}
            c => out.push(c),
        }
    }
    out
}

/// A printable helipad as SVG, to scale (all lengths in millimetres, `width`/`height` in `mm`):
/// the marker (`marker_size_m` is the outer side of its black border — the side length OpenCV's
/// pose estimation expects — with a 1-cell border), a white quiet zone of `quiet_zone_m` on every
/// side, crop marks at the corners of the quiet zone, and a size label below it (dictionary, id,
/// sizes, then `label` if not empty). The cell pattern is drawn as merged runs of white cells on
/// a black square, with `shape-rendering="crispEdges"`.
pub fn helipad_svg(
    dict: &Dictionary,
    id: u32,
    marker_size_m: f64,
    quiet_zone_m: f64,
    label: &str,
) -> Result<String, MarkerError> {
    check_id(dict, id)?;
    check_length("marker size", marker_size_m, false)?;
    check_length("quiet zone", quiet_zone_m, true)?;
    let border_bits = 1;
    let cells = dict.marker_size() + 2 * border_bits;
    let marker_mm = marker_size_m * 1000.0;
    let quiet_mm = quiet_zone_m * 1000.0;
    let cell_mm = marker_mm / cells as f64;
    // Crop marks: outside the quiet zone, 10 mm long (at least 3 % of the pad), 3 mm away.
    let pad_mm = marker_mm + 2.0 * quiet_mm;
    let mark_len = (pad_mm * 0.03).max(10.0);
    let mark_gap = 3.0;
    let margin = mark_gap + mark_len + 2.0;
    let font = (pad_mm * 0.02).clamp(3.0, 40.0);
    let label_h = 3.0 * font;
    let width = pad_mm + 2.0 * margin;
    let height = pad_mm + 2.0 * margin + label_h;
    let x0 = margin; // top-left of the quiet zone
    let y0 = margin;
    let mx = x0 + quiet_mm; // top-left of the marker
    let my = y0 + quiet_mm;

    let mut s = String::new();
    s.push_str(&format!(
        "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<svg xmlns=\"http://www.w3.org/2000/svg\" version=\"1.1\" \
         width=\"{w}mm\" height=\"{h}mm\" viewBox=\"0 0 {w} {h}\">\n",
        w = mm(width),
        h = mm(height)
    ));
    s.push_str(&format!(
        "  <title>{} id {} — marker {} mm, quiet zone {} mm</title>\n",
        dict.name(),
        id,
        mm(marker_mm),
        mm(quiet_mm)
    ));
    s.push_str(&format!(
        "  <rect x=\"0\" y=\"0\" width=\"{}\" height=\"{}\" fill=\"#ffffff\"/>\n",
        mm(width),
        mm(height)
    ));
    s.push_str(&format!(
        "  <rect id=\"quiet-zone\" x=\"{}\" y=\"{}\" width=\"{p}\" height=\"{p}\" fill=\"#ffffff\"/>\n",
        mm(x0),
        mm(y0),
        p = mm(pad_mm)
    ));
    s.push_str("  <g id=\"marker\" shape-rendering=\"crispEdges\">\n");
    s.push_str(&format!(
        "    <rect x=\"{}\" y=\"{}\" width=\"{m}\" height=\"{m}\" fill=\"#000000\"/>\n",
        mm(mx),
        mm(my),
        m = mm(marker_mm)
    ));
    for row in 0..cells {
        let mut col = 0;
        while col < cells {
            if !bordered_cell(dict, id, border_bits, row, col) {
                col += 1;
                continue;
            }
            let start = col;
            while col < cells && bordered_cell(dict, id, border_bits, row, col) {
                col += 1;
            }
            // Edges computed from the cell index (not accumulated) so runs meet exactly.
            let xa = mx + start as f64 * cell_mm;
            let xb = mx + col as f64 * cell_mm;
            let ya = my + row as f64 * cell_mm;
            let yb = my + (row + 1) as f64 * cell_mm;
            s.push_str(&format!(
                "    <rect x=\"{}\" y=\"{}\" width=\"{}\" height=\"{}\" fill=\"#ffffff\"/>\n",
                mm(xa),
                mm(ya),
                mm(xb - xa),
                mm(yb - ya)
            ));
        }
    }
    s.push_str("  </g>\n  <g id=\"crop-marks\" stroke=\"#000000\" stroke-width=\"0.25\" fill=\"none\">\n");
    for (cx, cy, sx, sy) in [
        (x0, y0, -1.0, -1.0),
        (x0 + pad_mm, y0, 1.0, -1.0),
        (x0 + pad_mm, y0 + pad_mm, 1.0, 1.0),
        (x0, y0 + pad_mm, -1.0, 1.0),
    ] {
        // one horizontal and one vertical stroke per corner, pointing away from the pad
        s.push_str(&format!(
            "    <line x1=\"{}\" y1=\"{}\" x2=\"{}\" y2=\"{}\"/>\n",
            mm(cx + sx * mark_gap),
            mm(cy),
            mm(cx + sx * (mark_gap + mark_len)),
            mm(cy)
        ));
        s.push_str(&format!(
            "    <line x1=\"{}\" y1=\"{}\" x2=\"{}\" y2=\"{}\"/>\n",
            mm(cx),
            mm(cy + sy * mark_gap),
            mm(cx),
            mm(cy + sy * (mark_gap + mark_len))
        ));
    }
    s.push_str("  </g>\n");
    let mut text = format!(
        "{} id {} · marker {} mm (outer black edge) · quiet zone {} mm · cut at the crop marks",
        dict.name(),
        id,
        mm(marker_mm),
        mm(quiet_mm)
    );
    if !label.trim().is_empty() {
        text.push_str(" · ");
        text.push_str(label.trim());
    }
    s.push_str(&format!(
        "  <text id=\"label\" x=\"{}\" y=\"{}\" font-family=\"sans-serif\" font-size=\"{}\" fill=\"#000000\">{}</text>\n",
        mm(x0),
        mm(y0 + pad_mm + margin + font * 1.2),
        mm(font),
        xml_escape(&text)
    ));
    s.push_str("</svg>\n");
    Ok(s)
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)] // tests: a failed unwrap is a failed test
mod tests {
    use super::*;

    fn dict() -> &'static Dictionary {
        Dictionary::predefined("5x5_1000").expect("compiled-in dictionary")
    }

    #[test]
    fn bad_input_is_a_typed_error() {
        let d = dict();
        assert!(matches!(render_marker(d, 1000, 100, 1), Err(MarkerError::IdOutOfRange { len: 1000, .. })));
        assert_eq!(render_marker(d, 0, 6, 1), Err(MarkerError::TooSmall { side_px: 6, cells: 7 }));
        assert_eq!(render_marker(d, 0, 100, 0), Err(MarkerError::ZeroBorder(0)));
        assert!(matches!(render_marker(d, 0, MAX_MARKER_SIDE_PX + 1, 1), Err(MarkerError::TooLarge { .. })));
        assert!(render_marker(d, 0, 7, 1).is_ok());
        for bad in [0.0, -1.0, f64::NAN, f64::INFINITY] {
            assert!(matches!(helipad_svg(d, 68, bad, 0.1, ""), Err(MarkerError::BadLength { .. })), "{bad}");
        }
        assert!(matches!(helipad_svg(d, 68, 1.0, -0.1, ""), Err(MarkerError::BadLength { .. })));
        assert!(helipad_svg(d, 68, 1.0, 0.0, "").is_ok());
        assert!(matches!(helipad_svg(d, 5000, 1.0, 0.1, ""), Err(MarkerError::IdOutOfRange { .. })));
    }

    #[test]
    fn svg_is_to_scale_and_escapes_the_label() {
        let svg = helipad_svg(dict(), 68, 1.0, 0.2, "pad <A> & \"B\"").expect("valid input");
        // 1000 mm marker + 2 × 200 mm quiet zone; crop marks 42 mm long (3 %), gap 3 mm, 2 mm slack
        assert!(svg.contains("width=\"1494mm\""), "{}", &svg[..300]);
        assert!(svg.contains("<rect x=\"247\" y=\"247\" width=\"1000\" height=\"1000\" fill=\"#000000\"/>"));
        assert!(svg.contains("pad &lt;A&gt; &amp; &quot;B&quot;"));
        assert!(!svg.contains("<A>"));
        assert_eq!(svg.matches("<line").count(), 8);
    }

    #[test]
    fn mm_formatting() {
        assert_eq!(mm(1000.0), "1000");
        assert_eq!(mm(142.857142857), "142.8571");
        assert_eq!(mm(-0.00001), "0");
        assert_eq!(mm(0.5), "0.5");
    }
}
