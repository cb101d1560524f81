//! From a traced border to a marker candidate: Douglas–Peucker polygon approximation of the
//! closed border, then OpenCV's quadrilateral rules (4 vertices, convex, shortest side, distance
//! to the image border) and clockwise corner order.

/// Why a border is not a marker candidate (the early, purely geometric rejections).
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub enum QuadRejection {
    /// Border pixel count outside [min_marker_perimeter_rate, max_marker_perimeter_rate] × max(w, h).
    Perimeter,
    /// The approximated polygon does not have exactly four vertices.
    NotQuad,
    /// The quadrilateral is not convex.
    NotConvex,
    /// A side is shorter than `min_corner_distance_rate` × perimeter.
    SideTooShort,
    /// A corner is closer than `min_distance_to_border` pixels to the image edge.
    NearBorder,
}

/// Squared distance of `p` to the line through `a` and `b`, times |b − a|² (exact in i64).
#[inline]
fn cross_sq(a: [i32; 2], b: [i32; 2], p: [i32; 2]) -> i64 {
    let (dx, dy) = ((b[0] - a[0]) as i64, (b[1] - a[1]) as i64);
    let c = dx * (p[1] - a[1]) as i64 - dy * (p[0] - a[0]) as i64;
    c * c
}

#[inline]
fn dist_sq(a: [i32; 2], b: [i32; 2]) -> i64 {
    let (dx, dy) = ((b[0] - a[0]) as i64, (b[1] - a[1]) as i64);
    dx * dx + dy * dy
}

/// Douglas–Peucker approximation of the closed curve `pts` with tolerance `eps_px`, stopping
/// as soon as more than four vertices are needed. Returns the vertices (indices into `pts`, in
/// curve order) when the result has exactly four.
pub fn approx_quad(pts: &[[i32; 2]], eps_px: f64) -> Option<[usize; 4]> {
    let n = pts.len();
    if n < 4 {
        return None;
    }
    // two far-apart anchor points: the farthest from the first point, then the farthest from it
    let far_from = |a: usize| (0..n).max_by_key(|&i| (dist_sq(pts[a], pts[i]), std::cmp::Reverse(i))).unwrap_or(0);
    let a = far_from(0);
    let b = far_from(a);
    if a == b {
        return None;
    }
    let eps2 = eps_px * eps_px;
    let mut verts = [0usize; 8];
    let mut nv = 0usize;
    // explicit stack of open chains (from, to), walked cyclically from `from` to `to`
    let mut stack = [(0usize, 0usize); 8];
    let mut sp = 0usize;
    stack[sp] = (b, a);
    sp += 1;
    stack[sp] = (a, b);
    sp += 1;
    while sp > 0 {
        sp -= 1;
        let (s, e) = stack[sp];
        let len = (e + n - s) % n;
        let base = dist_sq(pts[s], pts[e]) as f64;
        let mut best = (0i64, 0usize);
        // the points after s, cyclically (an index that wraps instead of a division per point)
        let mut i = s;
        for _ in 1..len {
            i = if i + 1 == n { 0 } else { i + 1 };
            let d = if base > 0.0 { cross_sq(pts[s], pts[e], pts[i]) } else { dist_sq(pts[s], pts[i]) };
            if d > best.0 {
                best = (d, i);
            }
        }
        let norm = if base > 0.0 { base } else { 1.0 };
        if best.0 as f64 > eps2 * norm {
            if sp + 2 > stack.len() {
                return None;
            }
            // process the first half first: push the second half below it
            stack[sp] = (best.1, e);
            stack[sp + 1] = (s, best.1);
            sp += 2;
        } else {
            if nv >= 4 {
                return None;
            }
            verts[nv] = s;
            nv += 1;
        }
    }
    if nv != 4 {
        return None;
    }
    let mut out = [verts[0], verts[1], verts[2], verts[3]];
    // vertices were emitted in curve order starting at `a`; keep that order
    let rot = out.iter().position(|&v| v == a).unwrap_or(0);
    out.rotate_left(rot);
    Some(out)
}

/// Geometric limits for a candidate (OpenCV's DetectorParameters meaning).
#[derive(Copy, Clone, Debug)]
pub struct QuadRules {
    /// Minimum border pixel count.
    pub min_points: usize,
    /// Maximum border pixel count.
    pub max_points: usize,
    /// Douglas–Peucker tolerance as a fraction of the border pixel count.
    pub approx_rate: f64,
    /// Shortest side as a fraction of the border pixel count.
    pub min_corner_distance_rate: f64,
    /// Minimum distance of a corner to the image edge (px).
    pub min_distance_to_border: i32,
    /// Image width (px).
    pub width: usize,
    /// Image height (px).
    pub height: usize,
}

/// A border accepted as a quadrilateral: corners clockwise on screen (y down).
pub fn quad_from_border(pts: &[[i32; 2]], rules: &QuadRules) -> Result<[[i32; 2]; 4], QuadRejection> {
    let n = pts.len();
    if n < rules.min_points || n > rules.max_points {
        return Err(QuadRejection::Perimeter);
    }
    let idx = approx_quad(pts, rules.approx_rate * n as f64).ok_or(QuadRejection::NotQuad)?;
    let mut q = [pts[idx[0]], pts[idx[1]], pts[idx[2]], pts[idx[3]]];
    // convex: all turns the same way, none degenerate
    let mut sign = 0i64;
    for i in 0..4 {
        let (a, b, c) = (q[i], q[(i + 1) % 4], q[(i + 2) % 4]);
        let cr = (b[0] - a[0]) as i64 * (c[1] - b[1]) as i64 - (b[1] - a[1]) as i64 * (c[0] - b[0]) as i64;
        if cr == 0 || (sign != 0 && (cr > 0) != (sign > 0)) {
            return Err(QuadRejection::NotConvex);
        }
        sign = cr;
    }
    let min_side_sq = (0..4).map(|i| dist_sq(q[i], q[(i + 1) % 4])).min().unwrap_or(0) as f64;
    let min_side = rules.min_corner_distance_rate * n as f64;
    if min_side_sq < min_side * min_side {
        return Err(QuadRejection::SideTooShort);
    }
    let d = rules.min_distance_to_border;
    let (w, h) = (rules.width as i32, rules.height as i32);
    if q.iter().any(|p| p[0] < d || p[1] < d || p[0] > w - 1 - d || p[1] > h - 1 - d) {
        return Err(QuadRejection::NearBorder);
    }
    // clockwise on screen: cross(c1 − c0, c2 − c0) > 0 with y pointing down
    let (a, b, c) = (q[0], q[1], q[2]);
    let cr = (b[0] - a[0]) as i64 * (c[1] - a[1]) as i64 - (b[1] - a[1]) as i64 * (c[0] - a[0]) as i64;
    if cr < 0 {
        q.swap(1, 3);
    }
    Ok(q)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Border pixels of an axis-aligned filled rectangle, clockwise from its top-left.
    fn rect_border(x0: i32, y0: i32, x1: i32, y1: i32) -> Vec<[i32; 2]> {
        let mut v = Vec::new();
        for x in x0..x1 {
            v.push([x, y0]);
        }
        for y in y0..y1 {
            v.push([x1, y]);
        }
        for x in (x0 + 1..=x1).rev() {
            v.push([x, y1]);
        }
        for y in (y0 + 1..=y1).rev() {
            v.push([x0, y]);
        }
        v
    }

    fn rules() -> QuadRules {
        QuadRules {
            min_points: 10,
            max_points: 10_000,
            approx_rate: 0.03,
            min_corner_distance_rate: 0.05,
            min_distance_to_border: 3,
            width: 100,
            height: 100,
        }
    }

    #[test]
    fn rectangle_gives_its_corners_clockwise() {
        let b = rect_border(10, 20, 50, 40);
        let q = quad_from_border(&b, &rules()).unwrap();
        let mut s = q.to_vec();
        s.sort();
        assert_eq!(s, vec![[10, 20], [10, 40], [50, 20], [50, 40]]);
        // clockwise on screen
        let cr = (q[1][0] - q[0][0]) * (q[2][1] - q[0][1]) - (q[1][1] - q[0][1]) * (q[2][0] - q[0][0]);
        assert!(cr > 0);
        // reversed traversal gives the same clockwise quad
        let mut r = b.clone();
        r.reverse();
        let q2 = quad_from_border(&r, &rules()).unwrap();
        let cr = (q2[1][0] - q2[0][0]) * (q2[2][1] - q2[0][1]) - (q2[1][1] - q2[0][1]) * (q2[2][0] - q2[0][0]);
        assert!(cr > 0);
    }

    #[test]
    fn rejections() {
        let r = rules();
        assert_eq!(quad_from_border(&rect_border(1, 20, 50, 40), &r), Err(QuadRejection::NearBorder));
        assert_eq!(quad_from_border(&rect_border(10, 20, 12, 21), &r), Err(QuadRejection::Perimeter));
        // a triangle-ish border: a right isoceles staircase
        let mut tri = Vec::new();
        for i in 0..30 {
            tri.push([20 + i, 20]);
        }
        for i in 0..30 {
            tri.push([50 - i, 20 + i]);
        }
        for i in 0..30 {
            tri.push([20, 50 - i]);
        }
        assert_eq!(quad_from_border(&tri, &r), Err(QuadRejection::NotQuad));
        // long thin rectangle: a short side below 5 % of the perimeter
        assert_eq!(quad_from_border(&rect_border(10, 20, 90, 26), &r), Err(QuadRejection::SideTooShort));
    }
}
