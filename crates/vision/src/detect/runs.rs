//! Connected components of a binary image by run-length encoding, so that only the components
//! that can hold a marker outline have their outer border followed.
//!
//! The 3-px threshold window on a noisy or textured frame turns a quarter of the pixels into
//! speckle of a few pixels each; following the border of every speckle (Suzuki's raster scan)
//! was most of the detector's time. Here each row is cut into runs of foreground pixels, runs
//! of adjacent rows that touch (8-connectivity) are merged with union–find, and each component
//! gets its bounding box and pixel count. A component's first run in raster order holds its
//! topmost-leftmost pixel, which is where Suzuki's scan starts the component's outer border; the
//! border is then followed from there exactly as [`super::contours::trace_borders`] would,
//! without modifying the image. Hole borders are not followed: a marker's candidate is the outer
//! border of its dark border (OpenCV also finds holes, e.g. of the quiet zone, whose quads fail
//! the border check).

use std::ops::Range;

/// One run of foreground pixels `[x0, x1)` on row `y` of the padded image.
#[derive(Copy, Clone, Debug, Default)]
struct Run {
    y: u32,
    x0: u32,
    x1: u32,
}

/// Bounding box (inclusive, padded coordinates) and pixel count of a component.
#[derive(Copy, Clone, Debug)]
pub struct ComponentStats {
    /// Smallest x.
    pub x_min: u32,
    /// Largest x.
    pub x_max: u32,
    /// Smallest y.
    pub y_min: u32,
    /// Largest y.
    pub y_max: u32,
    /// Foreground pixels.
    pub pixels: u32,
    /// Runs of the component.
    pub runs: u32,
    /// Pairs of touching runs on adjacent rows.
    pub links: u32,
}

impl ComponentStats {
    /// Number of holes (background regions the component encloses): the cycle rank
    /// `links − runs + 1` of the graph of touching runs.
    pub fn holes(&self) -> u32 {
        (self.links + 1).saturating_sub(self.runs)
    }
}

/// Reusable run-length component labeller.
#[derive(Debug, Default, Clone)]
pub struct Components {
    runs: Vec<Run>,
    parent: Vec<u32>,
    links: Vec<u32>,
    stats: Vec<ComponentStats>,
}

impl Components {
    /// Capacity of the buffers in bytes.
    pub fn capacity_bytes(&self) -> usize {
        use std::mem::size_of;
        self.runs.capacity() * size_of::<Run>()
            + self.parent.capacity() * size_of::<u32>()
            + self.links.capacity() * size_of::<u32>()
            + self.stats.capacity() * size_of::<ComponentStats>()
    }

    /// Labels the components of `bin` (`pw × ph` bytes, 0 background, non-zero foreground,
    /// zero frame of one pixel; the layout of [`super::threshold::threshold_streaming`]).
    pub fn label(&mut self, bin: &[u8], pw: usize, ph: usize) {
        self.runs.clear();
        self.parent.clear();
        self.links.clear();
        self.stats.clear();
        if pw < 3 || ph < 3 || bin.len() < pw * ph {
            return;
        }
        let mut prev_row = 0..0usize; // runs of the previous row
        for y in 1..ph - 1 {
            let row = &bin[y * pw..(y + 1) * pw];
            if !any_foreground(row) {
                // no runs: nothing to merge, and nothing for the next row to merge with
                prev_row = 0..0;
                continue;
            }
            let first = self.runs.len();
            scan_row(row, y as u32, &mut self.runs);
            let cur_row = first..self.runs.len();
            for i in cur_row.clone() {
                self.parent.push(i as u32);
                self.links.push(0);
            }
            merge_rows(&self.runs, &mut self.parent, &mut self.links, prev_row.clone(), cur_row.clone());
            prev_row = cur_row;
        }
        let none =
            ComponentStats { x_min: u32::MAX, x_max: 0, y_min: u32::MAX, y_max: 0, pixels: 0, runs: 0, links: 0 };
        self.stats.resize(self.runs.len(), none);
        for i in 0..self.runs.len() {
            // roots precede their members, so parent[parent[i]] is already final
            let r = self.parent[self.parent[i] as usize] as usize;
            self.parent[i] = r as u32;
            let run = self.runs[i];
            let s = &mut self.stats[r];
            s.x_min = s.x_min.min(run.x0);
            s.x_max = s.x_max.max(run.x1 - 1);
            s.y_min = s.y_min.min(run.y);
            s.y_max = s.y_max.max(run.y);
            s.pixels += run.x1 - run.x0;
            s.runs += 1;
            s.links += self.links[i];
        }
    }

    /// The components in raster order of their first pixel: (index of that pixel in the padded
    /// buffer, stats).
    pub fn iter(&self, pw: usize) -> impl Iterator<Item = (usize, ComponentStats)> + '_ {
        self.parent.iter().enumerate().filter(|&(i, &p)| p as usize == i).map(move |(i, _)| {
            let r = self.runs[i];
            (r.y as usize * pw + r.x0 as usize, self.stats[i])
        })
    }
}

/// Root of `i`, halving the path on the way.
#[inline]
fn find_root(parent: &mut [u32], mut i: u32) -> u32 {
    loop {
        let p = parent[i as usize];
        if p == i {
            return i;
        }
        let gp = parent[p as usize];
        parent[i as usize] = gp;
        if gp == p {
            return p;
        }
        i = gp;
    }
}

/// Unites the runs of row `cur` with the touching runs of the row above, `prev` (8-connectivity:
/// pixel ranges [a0, a1) and [b0, b1) touch when a0 ≤ b1 and b0 ≤ a1), counting the touching
/// pairs in `links`. The smaller index (earlier in raster order) stays the root.
///
/// Each run of `cur` is still its own root when it is reached (nothing refers to it yet), so it
/// is attached to the root of the first run it touches without a union; only its further
/// touches unite components. Runs are sorted and disjoint in each row, so the runs above that a
/// run touches are consecutive, and the last of them is the only one the next run can share.
fn merge_rows(runs: &[Run], parent: &mut [u32], links: &mut [u32], prev: Range<usize>, cur: Range<usize>) {
    let (above, here) = (&runs[prev.clone()], &runs[cur.clone()]);
    let mut j = 0usize;
    for (i, b) in here.iter().enumerate() {
        // skip the runs above that end before b starts (they cannot touch b or a later run)
        while above.get(j).is_some_and(|a| a.x1 < b.x0) {
            j += 1;
        }
        let ib = cur.start + i;
        let mut root = ib as u32;
        let mut k = j;
        while let Some(a) = above.get(k) {
            if a.x0 > b.x1 {
                break;
            }
            let ra = find_root(parent, (prev.start + k) as u32);
            // root is b itself (index above every run of the row above) or a root already
            if ra < root {
                parent[root as usize] = ra;
                root = ra;
            } else if ra > root {
                parent[ra as usize] = root;
            }
            k += 1;
        }
        links[ib] += (k - j) as u32;
        // the last run above that b touched may reach the next run of this row too
        if k > j {
            j = k - 1;
        }
    }
}

/// Whether any byte of `row` has its low bit set (what [`scan_row`] takes as foreground): the
/// bytes ORed 8 at a time (the compiler folds 16 or more per instruction), so a row without
/// foreground, most rows of a plain frame, costs a fraction of a scan.
fn any_foreground(row: &[u8]) -> bool {
    let mut words = row.chunks_exact(8);
    let mut acc = 0u64;
    for c in &mut words {
        acc |= u64::from_le_bytes(c.try_into().unwrap_or([0; 8]));
    }
    for &b in words.remainder() {
        acc |= b as u64;
    }
    acc & 0x0101_0101_0101_0101 != 0
}

/// Appends the foreground runs of one padded row (first and last byte are background, bytes
/// are 0 or 1). The row is packed 8 pixels at a time into 64-bit words (a multiply gathers the
/// low bit of each byte), and the runs come from the set bits of `bits ^ (bits << 1)`, the
/// transitions, so the cost is per transition rather than per pixel.
fn scan_row(row: &[u8], y: u32, runs: &mut Vec<Run>) {
    // bit i of the product's top byte is the low bit of byte i (all partial products land on
    // distinct bit positions, so there are no carries)
    const GATHER: u64 = 0x0102_0408_1020_4080;
    let n = row.len();
    let mut carry = 0u64;
    let mut open: Option<u32> = None;
    for (k, block) in row.chunks(64).enumerate() {
        // a whole block equal to the pixel before it (all background after background, all
        // foreground after foreground) has no transition: skip it without packing (the common
        // case away from edges)
        if block.len() == 64 {
            let (mut any, mut all) = (0u64, u64::MAX);
            for c in block.chunks_exact(8) {
                let mut b = [0u8; 8];
                b.copy_from_slice(c);
                let v = u64::from_le_bytes(b) & 0x0101_0101_0101_0101;
                any |= v;
                all &= v;
            }
            if (carry == 0 && any == 0) || (carry == 1 && all == 0x0101_0101_0101_0101) {
                continue;
            }
        }
        let mut word = 0u64;
        let mut bytes = block.chunks_exact(8);
        for (j, c) in bytes.by_ref().enumerate() {
            let mut b = [0u8; 8];
            b.copy_from_slice(c);
            let v = u64::from_le_bytes(b) & 0x0101_0101_0101_0101;
            word |= (v.wrapping_mul(GATHER) >> 56) << (8 * j);
        }
        let done = block.len() / 8 * 8;
        for (j, &b) in bytes.remainder().iter().enumerate() {
            word |= ((b & 1) as u64) << (done + j);
        }
        let mut t = word ^ ((word << 1) | carry);
        carry = word >> 63;
        while t != 0 {
            let x = (k * 64) as u32 + t.trailing_zeros();
            t &= t - 1;
            match open.take() {
                None => open = Some(x),
                Some(x0) => runs.push(Run { y, x0, x1: x }),
            }
        }
    }
    if let Some(x0) = open {
        // cannot happen with a zero frame; close the run at the row end to stay consistent
        runs.push(Run { y, x0, x1: n as u32 });
    }
}

/// Neighbour offsets in the padded buffer, counter-clockwise on screen starting east:
/// E, NE, N, NW, W, SW, S, SE.
#[inline]
fn offsets(pw: usize) -> [isize; 8] {
    let p = pw as isize;
    [1, 1 - p, -p, -1 - p, -1, p - 1, p, p + 1]
}

/// Follows the outer border of the component whose topmost-leftmost pixel is `start` (index
/// into the padded `bin`, `pw` wide), the same pixel sequence as Suzuki's algorithm gives, into
/// `points` (image coordinates, the frame removed). Stops after `max_points` points and returns
/// whether the border was truncated. `bin` is only read.
pub fn follow_outer(bin: &[u8], pw: usize, start: usize, max_points: usize, points: &mut Vec<[i32; 2]>) -> bool {
    points.clear();
    let off = offsets(pw);
    let nb = |idx: usize, k: usize| (idx as isize + off[k & 7]) as usize;
    let fg = |idx: usize| bin.get(idx).is_some_and(|&v| v != 0);
    // image coordinates of `cur`, from one division at the start and then the steps of the
    // neighbour offsets (no division per point)
    const STEP_XY: [[i32; 2]; 8] = [[1, 0], [1, -1], [0, -1], [-1, -1], [-1, 0], [-1, 1], [0, 1], [1, 1]];
    let mut xy = [(start % pw) as i32 - 1, (start / pw) as i32 - 1];
    // clockwise from west for the first foreground neighbour
    let Some(k1) = (0..8).map(|s| (4 + 8 - s) & 7).find(|&k| fg(nb(start, k))) else {
        points.push(xy);
        return false;
    };
    let p1 = nb(start, k1);
    let mut prev_dir = k1;
    let mut cur = start;
    loop {
        if points.len() >= max_points {
            return true;
        }
        points.push(xy);
        // counter-clockwise from the element after `prev_dir`
        let mut next = cur;
        let mut next_dir = 0;
        for s in 1..=8 {
            let k = (prev_dir + s) & 7;
            let n = nb(cur, k);
            if fg(n) {
                next = n;
                next_dir = k;
                break;
            }
        }
        if next == start && cur == p1 {
            return false;
        }
        prev_dir = (next_dir + 4) & 7;
        if next != cur {
            let d = STEP_XY[next_dir];
            xy = [xy[0] + d[0], xy[1] + d[1]];
        }
        cur = next;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::detect::contours::tests::padded;
    use crate::detect::contours::trace_borders;

    /// Outer borders and component stats agree with Suzuki's tracer and a flood fill on random
    /// images of every density.
    #[test]
    fn outer_borders_equal_suzuki_and_stats_equal_flood_fill() {
        let mut rng = touchdown_core::rng::Rng::new(5);
        for trial in 0..200 {
            let (w, h) = (1 + rng.below(50) as usize, 1 + rng.below(50) as usize);
            let density = [2u64, 4, 6, 8][trial % 4];
            let bin = padded(w, h, |_, _| rng.below(10) < density);
            let (pw, ph) = (w + 2, h + 2);
            // Suzuki: outer borders are the ones starting at a pixel whose west neighbour is 0
            let mut labels = bin.clone();
            let mut pts = Vec::new();
            let mut suzuki = Vec::new();
            trace_borders(&mut labels, pw, ph, 100_000, &mut pts, |c, _| {
                let [x, y] = c[0];
                let i = (y as usize + 1) * pw + x as usize + 1;
                if bin[i - 1] == 0 && (c.len() == 1 || bin[i] != 0) {
                    suzuki.push(c.to_vec());
                }
            });
            let mut comp = Components::default();
            comp.label(&bin, pw, ph);
            let mut ours = Vec::new();
            let mut seen = vec![u32::MAX; bin.len()];
            for (k, (start, st)) in comp.iter(pw).enumerate() {
                let mut p = Vec::new();
                assert!(!follow_outer(&bin, pw, start, 100_000, &mut p));
                ours.push(p);
                // flood fill from start (8-connectivity)
                let mut stack = vec![start];
                seen[start] = k as u32;
                let (mut n, mut bb) = (0u32, [u32::MAX, 0, u32::MAX, 0]);
                while let Some(i) = stack.pop() {
                    n += 1;
                    let (x, y) = ((i % pw) as u32, (i / pw) as u32);
                    bb = [bb[0].min(x), bb[1].max(x), bb[2].min(y), bb[3].max(y)];
                    for o in offsets(pw) {
                        let j = (i as isize + o) as usize;
                        if bin[j] != 0 && seen[j] == u32::MAX {
                            seen[j] = k as u32;
                            stack.push(j);
                        }
                    }
                }
                assert_eq!((st.pixels, [st.x_min, st.x_max, st.y_min, st.y_max]), (n, bb), "trial {trial}");
            }
            // a hole border can start at a pixel with a background west neighbour too; keep the
            // Suzuki borders that start at a component's first pixel
            let firsts: Vec<[i32; 2]> = ours.iter().map(|p| p[0]).collect();
            suzuki.retain(|c| firsts.contains(&c[0]));
            assert_eq!(ours, suzuki, "trial {trial} ({w}×{h}, density {density})");
            assert!(bin.iter().zip(&seen).all(|(&b, &s)| (b != 0) == (s != u32::MAX)), "every pixel labelled");
        }
    }

    /// Runs of wide rows with long constant stretches (the 64-pixel blocks skipped without
    /// packing, runs that start or end on a block boundary or span several blocks) equal a
    /// byte-by-byte scan.
    #[test]
    fn scan_row_equals_naive_on_long_runs() {
        let mut rng = touchdown_core::rng::Rng::new(8);
        for trial in 0..400 {
            let n = 2 + rng.below(400) as usize;
            let mut row = vec![0u8; n];
            let mut x = 1;
            let mut v = 0u8;
            while x < n - 1 {
                // stretches of 1 to ~200 px, often exact multiples of 64
                let len = match rng.below(4) {
                    0 => 64 * (1 + rng.below(3) as usize),
                    1 => 1 + rng.below(4) as usize,
                    _ => 1 + rng.below(200) as usize,
                };
                for b in row.iter_mut().take((x + len).min(n - 1)).skip(x) {
                    *b = v;
                }
                x += len;
                v ^= 1;
            }
            let mut runs = Vec::new();
            scan_row(&row, 3, &mut runs);
            let mut naive = Vec::new();
            let mut open = None;
            for (i, &b) in row.iter().enumerate() {
                match (b != 0, open) {
                    (true, None) => open = Some(i as u32),
                    (false, Some(x0)) => {
                        naive.push((x0, i as u32));
                        open = None;
                    }
                    _ => {}
                }
            }
            let got: Vec<(u32, u32)> = runs.iter().map(|r| (r.x0, r.x1)).collect();
            assert_eq!(got, naive, "trial {trial}, {n} px");
        }
    }

    #[test]
    fn truncation() {
        let (w, h) = (30, 30);
        let bin = padded(w, h, |x, y| (5..25).contains(&x) && (5..25).contains(&y));
        let mut comp = Components::default();
        comp.label(&bin, w + 2, h + 2);
        let (start, st) = comp.iter(w + 2).next().expect("one component");
        assert_eq!(st.pixels, 400);
        let mut p = Vec::new();
        assert!(!follow_outer(&bin, w + 2, start, 76, &mut p));
        assert_eq!(p.len(), 76);
        assert!(follow_outer(&bin, w + 2, start, 75, &mut p));
        assert_eq!(p.len(), 75);
    }
}
