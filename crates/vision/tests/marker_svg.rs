//! The SVG helipad carries the right cells at the right physical place: its rectangles are
//! rasterised here at 0.5 mm per pixel and every cell centre is sampled (black border, then the
//! dictionary bits), for several dictionaries, sizes and quiet zones. Independent of the
//! renderer's code path: it reads only the SVG text.
#![allow(clippy::unwrap_used, clippy::expect_used)] // tests: a failed unwrap is a failed test

use touchdown_vision::dictionary::Dictionary;
use touchdown_vision::marker::helipad_svg;

/// `(x, y, w, h, white)` of every `<rect>` (mm).
fn rects(svg: &str) -> Vec<(f64, f64, f64, f64, bool)> {
    let attr = |tag: &str, name: &str| -> Option<String> {
        let key = format!(" {name}=\"");
        let start = tag.find(&key)? + key.len();
        Some(tag[start..].split('"').next()?.to_string())
    };
    svg.split("<rect")
        .skip(1)
        .map(|t| {
            let t = t.split("/>").next().unwrap();
            let num = |n: &str| attr(t, n).unwrap().parse::<f64>().unwrap();
            (num("x"), num("y"), num("width"), num("height"), attr(t, "fill").unwrap() == "#ffffff")
        })
        .collect()
}

#[test]
fn svg_cells_match_the_dictionary_at_physical_size() {
    for (name, id, size_m, quiet_m) in [
        ("5x5_1000", 68, 1.0, 0.2),
        ("4x4_50", 7, 0.3, 0.0),
        ("apriltag_36h11", 586, 0.75, 0.1),
        ("7x7_1000", 999, 0.5, 0.05),
    ] {
        let d = Dictionary::predefined(name).unwrap();
        let svg = helipad_svg(d, id, size_m, quiet_m, "test").unwrap();
        let rs = rects(&svg);
        // the black marker square is the one black rect; its side is the marker size in mm
        let black: Vec<_> = rs.iter().filter(|r| !r.4).collect();
        assert_eq!(black.len(), 1, "{name}");
        let (mx, my, mw, mh, _) = *black[0];
        assert!((mw - size_m * 1000.0).abs() < 1e-3 && (mh - mw).abs() < 1e-3, "{name}: {mw} × {mh} mm");
        // rasterise at 0.5 mm per pixel, painter's order (later rects on top)
        let scale = 2.0;
        let (w, h) = (rs[0].2 * scale, rs[0].3 * scale);
        let (wi, hi) = (w.ceil() as usize, h.ceil() as usize);
        let mut img = vec![false; wi * hi];
        for &(x, y, rw, rh, white) in &rs {
            let (x0, y0) = ((x * scale).round() as usize, (y * scale).round() as usize);
            let (x1, y1) = (((x + rw) * scale).round() as usize, ((y + rh) * scale).round() as usize);
            for py in y0..y1.min(hi) {
                for px in x0..x1.min(wi) {
                    img[py * wi + px] = white;
                }
            }
        }
        let n = d.marker_size();
        let cells = n + 2;
        let cell_mm = mw / cells as f64;
        // the quiet zone around the marker is white, at half its width outside each edge
        if quiet_m > 0.0 {
            let q = quiet_m * 1000.0 / 2.0;
            for (x, y) in [
                (mx - q, my + mw / 2.0),
                (mx + mw + q, my + mw / 2.0),
                (mx + mw / 2.0, my - q),
                (mx + mw / 2.0, my + mw + q),
            ] {
                assert!(img[(y * scale) as usize * wi + (x * scale) as usize], "{name}: quiet zone not white");
            }
        }
        for row in 0..cells {
            for col in 0..cells {
                let cx = ((mx + (col as f64 + 0.5) * cell_mm) * scale) as usize;
                let cy = ((my + (row as f64 + 0.5) * cell_mm) * scale) as usize;
                let want = if row == 0 || col == 0 || row == cells - 1 || col == cells - 1 {
                    false
                } else {
                    d.bit(id, row - 1, col - 1).unwrap()
                };
                assert_eq!(img[cy * wi + cx], want, "{name} id {id}: cell ({row}, {col})");
            }
        }
        assert!(svg.contains(&format!("width=\"{}mm\"", rs[0].2)), "{name}: the page is sized in mm");
    }
}
