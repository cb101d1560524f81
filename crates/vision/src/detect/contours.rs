//! Border following (Suzuki & Abe 1985, "Topological structural analysis of digitized binary
//! images by border following") on a zero-framed binary image, 8-connected foreground.
//!
//! Every outer border and every hole border is traced once, as OpenCV's
//! `findContours(RETR_LIST, CHAIN_APPROX_NONE)` does; the hierarchy is not needed, so all
//! borders share one label ("NBD") and the label image needs four values only:
//! 0 background, 1 unvisited foreground, [`VISITED`] and [`VISITED_EAST`] (a border pixel whose
//! east neighbour is background, Suzuki's −NBD).

/// A traced border pixel whose east neighbour is not background (Suzuki's +NBD).
const VISITED: u8 = 2;
/// A traced border pixel whose east neighbour is background (Suzuki's −NBD).
const VISITED_EAST: u8 = 3;

/// Neighbour offsets in the padded buffer, counter-clockwise on screen starting east:
/// E, NE, N, NW, W, SW, S, SE.
#[inline]
fn offsets(pw: usize) -> [isize; 8] {
    let p = pw as isize;
    [1, 1 - p, -p, -1 - p, -1, p - 1, p, p + 1]
}

/// Traces every border of the binary image in `labels` (`pw × ph` bytes, values 0/1, zero
/// frame of one pixel), calling `on_contour` with the border's pixels in image coordinates
/// (the frame removed). `labels` is modified (border pixels get labels 2 or 3).
/// `points` is scratch space; a border longer than `max_points` is traced (its pixels must be
/// labelled) but reported truncated, flagged by the `bool` argument.
pub fn trace_borders(
    labels: &mut [u8],
    pw: usize,
    ph: usize,
    max_points: usize,
    points: &mut Vec<[i32; 2]>,
    mut on_contour: impl FnMut(&[[i32; 2]], bool),
) {
    if pw < 3 || ph < 3 || labels.len() < pw * ph {
        return;
    }
    const ONES: u64 = 0x0101_0101_0101_0101;
    for y in 1..ph - 1 {
        let row = y * pw;
        let mut x = 1;
        while x < pw - 1 {
            let i = row + x;
            // Skip 8 pixels at once when no border can start among them: all background, or all
            // unvisited foreground with foreground on both sides.
            if x + 9 < pw {
                let mut chunk = [0u8; 8];
                chunk.copy_from_slice(&labels[i..i + 8]);
                let v = u64::from_ne_bytes(chunk);
                if v == 0 || (v == ONES && labels[i - 1] != 0 && labels[i + 8] != 0) {
                    x += 8;
                    continue;
                }
            }
            let f = labels[i];
            if f != 0 {
                if f == 1 && labels[i - 1] == 0 {
                    follow(labels, pw, i, 4, max_points, points);
                    on_contour(points, points.len() >= max_points);
                } else if f != VISITED_EAST && labels[i + 1] == 0 {
                    follow(labels, pw, i, 0, max_points, points);
                    on_contour(points, points.len() >= max_points);
                }
            }
            x += 1;
        }
    }
}

/// Follows one border from pixel `start`, whose background neighbour is in direction `from`
/// (4 = west for an outer border, 0 = east for a hole border).
fn follow(labels: &mut [u8], pw: usize, start: usize, from: usize, max_points: usize, points: &mut Vec<[i32; 2]>) {
    points.clear();
    let off = offsets(pw);
    let push = |points: &mut Vec<[i32; 2]>, idx: usize| {
        if points.len() < max_points {
            points.push([(idx % pw) as i32 - 1, (idx / pw) as i32 - 1]);
        }
    };
    let nb = |idx: usize, k: usize| (idx as isize + off[k & 7]) as usize;
    // 3.1: clockwise from `from` for a non-zero neighbour
    let mut first = None;
    for s in 0..8 {
        let k = (from + 8 - s) & 7;
        if labels[nb(start, k)] != 0 {
            first = Some(k);
            break;
        }
    }
    let Some(k1) = first else {
        labels[start] = VISITED_EAST;
        push(points, start);
        return;
    };
    let p1 = nb(start, k1);
    let mut prev_dir = k1; // direction from the current pixel to the previous one
    let mut cur = start;
    loop {
        push(points, cur);
        // 3.3: counter-clockwise from the element after `prev_dir`
        let mut east_zero = false;
        let mut next = cur;
        let mut next_dir = 0;
        for s in 1..=8 {
            let k = (prev_dir + s) & 7;
            let n = nb(cur, k);
            if labels[n] != 0 {
                next = n;
                next_dir = k;
                break;
            }
            if k == 0 {
                east_zero = true;
            }
        }
        // 3.4
        if east_zero {
            labels[cur] = VISITED_EAST;
        } else if labels[cur] == 1 {
            labels[cur] = VISITED;
        }
        // 3.5
        if next == start && cur == p1 {
            break;
        }
        prev_dir = (next_dir + 4) & 7;
        cur = next;
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// A zero-framed binary image of `w × h` pixels, foreground where `fg` says.
    pub(crate) fn padded(w: usize, h: usize, mut fg: impl FnMut(usize, usize) -> bool) -> Vec<u8> {
        let mut v = vec![0u8; (w + 2) * (h + 2)];
        for y in 0..h {
            for x in 0..w {
                v[(y + 1) * (w + 2) + x + 1] = fg(x, y) as u8;
            }
        }
        v
    }

    #[test]
    fn square_ring_gives_outer_and_hole_border() {
        // 10×10 filled square at (5..15, 5..15) with a 4×4 hole at (8..12, 8..12)
        let (w, h) = (20, 20);
        let mut l = padded(w, h, |x, y| {
            (5..15).contains(&x) && (5..15).contains(&y) && !((8..12).contains(&x) && (8..12).contains(&y))
        });
        let mut pts = Vec::new();
        let mut found = Vec::new();
        trace_borders(&mut l, w + 2, h + 2, 10_000, &mut pts, |c, _| found.push(c.to_vec()));
        assert_eq!(found.len(), 2);
        // outer border: the 36 pixels on the square's boundary, starting top-left
        assert_eq!(found[0].len(), 36);
        assert_eq!(found[0][0], [5, 5]);
        assert!(found[0].iter().all(|p| p[0] == 5 || p[0] == 14 || p[1] == 5 || p[1] == 14));
        // hole border: the 8-connected ring of foreground pixels around the hole, corners
        // excluded (they are not 4-adjacent to the hole): 4·4 = 16 pixels
        assert_eq!(found[1].len(), 16);
        assert!(found[1].iter().all(|p| (7..=12).contains(&p[0]) && (7..=12).contains(&p[1])));
    }

    #[test]
    fn single_pixel_and_touching_frame() {
        let (w, h) = (3, 3);
        let mut l = padded(w, h, |x, y| x == 1 && y == 1);
        let mut pts = Vec::new();
        let mut n = Vec::new();
        trace_borders(&mut l, w + 2, h + 2, 100, &mut pts, |c, _| n.push(c.len()));
        assert_eq!(n, vec![1]);
        let mut l = padded(w, h, |_, _| true);
        let mut n = Vec::new();
        trace_borders(&mut l, w + 2, h + 2, 100, &mut pts, |c, _| n.push(c.len()));
        assert_eq!(n, vec![8]);
    }

    #[test]
    fn random_images_never_panic_and_every_border_pixel_is_labelled() {
        let mut rng = touchdown_core::rng::Rng::new(11);
        for _ in 0..50 {
            let (w, h) = (1 + rng.below(40) as usize, 1 + rng.below(40) as usize);
            let mut l = padded(w, h, |_, _| rng.below(2) == 1);
            let mut pts = Vec::new();
            trace_borders(&mut l, w + 2, h + 2, 50, &mut pts, |c, trunc| {
                assert!(c.len() <= 50 && (!trunc || c.len() == 50))
            });
            // a foreground pixel with a background 4-neighbour lies on some border
            for y in 1..=h {
                for x in 1..=w {
                    let i = y * (w + 2) + x;
                    if l[i] != 0 && (l[i - 1] == 0 || l[i + 1] == 0 || l[i - w - 2] == 0 || l[i + w + 2] == 0) {
                        assert!(l[i] >= VISITED, "unlabelled border pixel at {x},{y}");
                    }
                }
            }
        }
    }
}
