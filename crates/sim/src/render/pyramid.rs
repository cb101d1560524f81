//! The ground texture baked into a mip-mapped pyramid of tiles, lazily, once per scene.
//!
//! The texture of [`crate::scene`] is a function `T(n, e, fp)` of the ground point and the sample
//! footprint `fp`: a smooth part `B(n, e, fp)` (material blend and five noise octaves, each
//! octave weighted by a smooth step `w_k(fp)` that fades it out where it would alias), then sparse
//! sharp terms over it (blobs, cracks, clutter, their edges widened to the footprint). Evaluating
//! `T` costs ≈ 110 ns, most of it in `B`'s six value-noise lookups; a frame needs it at ≈ 300 000
//! points. `B` is affine in the octave weights, `B(p, fp) = α(p) + Σ_k w_k(fp)·g_k(p)`, and the
//! pyramid stores its parts on grids:
//!
//! - level `L` (0 ≤ L < [`LEVELS`]) serves the footprints `fp_L ≤ fp < 2·fp_L` with
//!   `fp_L = 2^L · 2⁻¹⁴ m` (61 µm … 128 m; level 0 also serves smaller, the top level larger
//!   footprints). Over that range each octave is either fully on (`w_k = 1`), off (`w_k = 0`)
//!   or fading (at most two octaves, since the fade spans a factor 2 of footprint and the
//!   octaves are a factor 2.7 apart). A texel holds `α + Σ_{fully on} g_k`, the `g_k` of the
//!   fading octaves, and the crack noise, exactly, at the ground point `(i·s_L, j·s_L)` of a grid
//!   of spacing `s_L = fp_L / 2` anchored at the NED origin.
//! - a sample `(p, fp)` takes its level's four texels around `p`, weights the fading octaves with
//!   their exact `w_k(fp)` and interpolates bilinearly: `B` is exact in its footprint dependence
//!   and off only by the bilinear interpolation of octaves that span at least 4 texels per
//!   wavelength where they carry any weight.
//! - the sharp terms are *not* interpolated: each tile keeps, per block of 8 × 8 texels, whether
//!   a blob, a piece of clutter or a crack can reach into the block for any footprint of its
//!   level; a sample in such a block gets the exact sharp terms of the scene over the
//!   interpolated `B` (with the crack noise interpolated: it is smooth at a 4 m scale), a sample
//!   anywhere else is `B` itself, which is exactly what `T` is where those terms are 0.
//! - levels are cut into tiles of 64 × 64 texels (plus a one-texel apron shared with the next
//!   tile, so a bilinear lookup never straddles tiles), baked on first use and kept in a
//!   [`TileCache`] bounded to a number of tiles (least recently used tiles are dropped;
//!   [`DEFAULT_TILE_CAPACITY`] for a renderer's own cache). A cache can be shared by renderers
//!   of scenes with the same texture (and by renderers of other textures: tiles are keyed by
//!   the texture's identity), on any threads.
//!
//! Every texel and flag is a pure function of the texture, its level and index, so the cache's
//! contents never change the image: a lookup whose tile is missing evaluates the texels it needs exactly (the
//! same values the tile would hold), takes the sharp-term path (which gives the same value as the
//! plain path wherever the flags are clear) and records the tile for baking. Images are
//! therefore bit-identical whatever was rendered before and whatever the thread count.
//!
//! The approximation error against evaluating `T` at the sample itself is measured in
//! `crates/sim/tests/render_texture.rs` (and reported in bench/RESULTS.md): it is a small
//! fraction of the sensor noise.

use std::collections::HashMap;
use std::ops::ControlFlow;
use std::sync::{Arc, Mutex, MutexGuard};

use rayon::prelude::*;

use crate::scene::{GroundBox, NoiseMemo, OCTAVES, Scene, octave_wavelength_m};

/// Number of pyramid levels.
pub(crate) const LEVELS: usize = 22;
/// Texels along a tile side (without the apron).
const TILE: i64 = 64;
/// Row stride of a tile's texel array (with the apron).
const STRIDE: usize = TILE as usize + 1;
/// Footprint of level 0 (m): 2⁻¹⁴ m.
const FP0_M: f64 = 1.0 / 16384.0;
/// Texel spacing over the level's footprint.
const TEXEL_PER_FP: f64 = 0.5;
/// Default bound of a renderer's own tile cache (tiles of 65 × 65 texels of 4 f32, ≈ 68 kB each,
/// [`TileCache::TILE_BYTES`]: ≈ 140 MB; a frame at 20 m needs ≈ 500–600, a tilted one up to
/// ≈ 1100).
pub const DEFAULT_TILE_CAPACITY: usize = 2048;
/// Smallest accepted cache bound (tiles).
const MIN_TILE_CAPACITY: usize = 64;
/// Texels along a side of a flag block.
const BLOCK: i64 = 8;
/// Table entry of a tile that is not baked.
const MISSING: u32 = u32::MAX;
/// Blocks at least this large (m) find their sparse-feature flags by a per-block query that
/// stops at the first feature (levels ≥ 16: 16 m blocks of 256 clutter cells); finer levels
/// visit the few feature cells of the whole tile.
const BLOCK_QUERY_MIN_M: f64 = 16.0;
/// How far beyond a block (m, besides the flag margin) a feature's cell may start and still
/// reach into it: a feature lies within its cell (3 m for blobs, 1 m for clutter), so 2 · 3 m
/// plus 1 m of rounding to spare.
const BLOCK_QUERY_SLACK_M: f64 = 7.0;

/// Footprint (m) of level `l`.
fn level_fp_m(l: usize) -> f64 {
    FP0_M * (1u64 << l) as f64
}
/// Texel spacing (m) of level `l`.
fn level_spacing_m(l: usize) -> f64 {
    level_fp_m(l) * TEXEL_PER_FP
}

/// A tile of one level: texels `(ti·64 + a, tj·64 + b)` for `a, b ∈ 0..=64` (north index first).
#[derive(Copy, Clone, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub(crate) struct TileKey {
    level: u8,
    ti: i64,
    tj: i64,
}

/// A texel: `α + Σ_{fully on} g_k`, the two fading octaves' `g_k` (0 when absent), the crack
/// noise.
type Texel = [f32; 4];

/// A baked tile.
#[derive(Clone)]
struct Tile {
    /// `STRIDE × STRIDE` texels, north index first: `(fixed, g_a)`, what every sample reads
    /// (kept apart so that the hot data is 8 bytes a texel).
    main: Box<[[f32; 2]; STRIDE * STRIDE]>,
    /// The same texels' `(g_b, crack)`, read by levels with two fading octaves and by samples
    /// that need the sharp terms.
    extra: Box<[[f32; 2]; STRIDE * STRIDE]>,
    /// Bit `8·bi + bj`: a blob or a piece of clutter may reach block `(bi, bj)`.
    sharp: u64,
    /// Bit `8·bi + bj`: a crack may reach block `(bi, bj)` (decided per sample from the
    /// interpolated crack noise).
    crack: u64,
}

/// How the octaves behave over a level's footprints.
#[derive(Copy, Clone, Debug)]
struct LevelOctaves {
    /// Octaves evaluated (not off over the whole range).
    need: [bool; OCTAVES],
    /// Fully on over the whole range.
    on: [bool; OCTAVES],
    /// The fading octaves (at most two).
    fading: [Option<usize>; 2],
}

fn level_octaves(l: usize) -> LevelOctaves {
    let fp_lo = if l == 0 { 0.0 } else { level_fp_m(l) };
    let fp_hi = if l == LEVELS - 1 { f64::INFINITY } else { 2.0 * level_fp_m(l) };
    let mut o = LevelOctaves { need: [false; OCTAVES], on: [false; OCTAVES], fading: [None; 2] };
    let mut nf = 0;
    for k in 0..OCTAVES {
        // w_k = 1 for fp ≤ λ/4, 0 for fp ≥ λ/2, a smooth step between (`scene::detail_weight`)
        let lambda = octave_wavelength_m(k);
        if fp_hi <= lambda / 4.0 {
            o.on[k] = true;
            o.need[k] = true;
        } else if fp_lo < lambda / 2.0 {
            o.need[k] = true;
            if let Some(f) = o.fading.get_mut(nf) {
                *f = Some(k);
            }
            nf += 1;
        }
    }
    debug_assert!(nf <= 2, "a level's footprint range spans at most two fading octaves");
    o
}

/// The identity of a ground texture ([`Scene`]'s texture parameters and seed, bit for bit).
type TextureKey = [u64; 7];

/// A cached tile and when it was last used (the store's clock).
struct Entry {
    tile: Arc<Tile>,
    last_used: u64,
}

/// What a [`TileCache`] holds.
struct Store {
    map: HashMap<(TextureKey, TileKey), Entry>,
    capacity: usize,
    /// Advanced by every frame preparation of every renderer using the store.
    clock: u64,
}

impl Store {
    /// The tile of `key`, marked used now.
    fn get(&mut self, texture: &TextureKey, key: &TileKey) -> Option<Arc<Tile>> {
        let clock = self.clock;
        self.map.get_mut(&(*texture, *key)).map(|e| {
            e.last_used = clock;
            Arc::clone(&e.tile)
        })
    }

    /// Stores a baked tile (keeping one another renderer stored meanwhile: the same values) and
    /// returns the stored one.
    fn insert(&mut self, texture: &TextureKey, key: TileKey, tile: Tile) -> Arc<Tile> {
        let clock = self.clock;
        let e = self.map.entry((*texture, key)).or_insert_with(|| Entry { tile: Arc::new(tile), last_used: clock });
        e.last_used = clock;
        Arc::clone(&e.tile)
    }

    /// Drops the least recently used tiles (ties by key) down to 7/8 of the capacity when the
    /// store holds more than the capacity, so that evictions come in batches.
    fn evict(&mut self) {
        if self.map.len() <= self.capacity {
            return;
        }
        let target = self.capacity - self.capacity / 8;
        let mut ages: Vec<(u64, TextureKey, TileKey)> =
            self.map.iter().map(|((t, k), e)| (e.last_used, *t, *k)).collect();
        let drop = ages.len() - target;
        ages.select_nth_unstable(drop - 1);
        for (_, t, k) in &ages[..drop] {
            self.map.remove(&(*t, *k));
        }
    }
}

/// A bounded store of baked texture tiles that renderers can share: cloning the handle shares
/// the store, and it is safe to use from renderers on several threads at once (one lock taken
/// twice per frame, never while baking).
///
/// Tiles are keyed by the texture's identity (every texture parameter and the seed) and the
/// tile's level and index; a tile's values are a pure function of that key, so images never
/// depend on what the cache holds, which renderer baked a tile, or in which order renderers ran
/// (same seed → bit-identical images, whatever the thread count and whatever else shares the
/// cache).
///
/// Memory: the store keeps at most `capacity` tiles of [`TileCache::TILE_BYTES`] each (the least
/// recently used are dropped beyond it, in batches down to 7/8 of it). A renderer also holds
/// the tiles of its current frame (at most `capacity`); those are the store's own unless the
/// store dropped them meanwhile because other renderers needed more than `capacity` tiles
/// between two of its frames, so the total stays `capacity` tiles plus, in that over-subscribed
/// case only, up to one frame's tiles per renderer.
#[derive(Clone)]
pub struct TileCache {
    store: Arc<Mutex<Store>>,
}

impl std::fmt::Debug for TileCache {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("TileCache").field("tiles", &self.len()).field("capacity", &self.capacity()).finish()
    }
}

impl Default for TileCache {
    /// A cache of [`DEFAULT_TILE_CAPACITY`] tiles.
    fn default() -> Self {
        Self::new(DEFAULT_TILE_CAPACITY)
    }
}

impl TileCache {
    /// Bytes of one baked tile (its texels; the map entry adds ≈ 100 bytes).
    pub const TILE_BYTES: usize = 2 * STRIDE * STRIDE * std::mem::size_of::<[f32; 2]>();

    /// An empty cache bounded to `capacity_tiles` tiles (at least 64).
    pub fn new(capacity_tiles: usize) -> Self {
        let capacity = capacity_tiles.max(MIN_TILE_CAPACITY);
        Self { store: Arc::new(Mutex::new(Store { map: HashMap::new(), capacity, clock: 0 })) }
    }

    /// The store, locked (a panic elsewhere while it was held leaves consistent data: every
    /// update is a single map operation).
    fn lock(&self) -> MutexGuard<'_, Store> {
        self.store.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// Tiles held now.
    pub fn len(&self) -> usize {
        self.lock().map.len()
    }
    /// True when no tile is held.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
    /// The bound (tiles).
    pub fn capacity(&self) -> usize {
        self.lock().capacity
    }
    /// Bytes of the tiles held now (≈ `len() · TILE_BYTES`).
    pub fn memory_bytes(&self) -> usize {
        self.len() * Self::TILE_BYTES
    }
    /// True when `self` and `other` are handles to the same store.
    pub fn same_store(&self, other: &TileCache) -> bool {
        Arc::ptr_eq(&self.store, &other.store)
    }
}

/// Per-frame view of one level: the anchor that keeps f32 coordinates small, and the window of
/// the tile table.
#[derive(Copy, Clone, Debug, Default)]
struct LevelView {
    /// Texel coordinate of the camera's ground point relative to the anchor tile's first texel.
    off_n: f32,
    off_e: f32,
    /// 1 / texel spacing (1/m).
    inv_s: f32,
    /// Anchor tile (absolute tile index).
    anchor_i: i64,
    anchor_j: i64,
    /// Window of the table, in tiles relative to the anchor: `[t0i, t0i + tw) × [t0j, t0j + th)`.
    t0i: i64,
    t0j: i64,
    tw: i64,
    th: i64,
    /// Offset of the window in the table.
    base: usize,
    /// Wavelengths (m) of the fading octaves (0: none).
    fading_lambda: [f32; 2],
    /// The level has a second fading octave.
    two_fading: bool,
    /// The level's flags hold for footprints below this (m): `2·fp_L`.
    fp_limit: f32,
}

/// The texture pyramid: the (maybe shared) tile cache plus the current frame's tiles and lookup
/// table.
#[derive(Clone)]
pub(crate) struct TexturePyramid {
    cache: TileCache,
    texture: TextureKey,
    /// The tiles of the current frame; `table` entries index it.
    frame_tiles: Vec<Arc<Tile>>,
    /// The crack's reach in noise units is `w + max(per_fp·fp, w/2)` (`Scene`'s crack
    /// parameters `(w, per_fp)`), when the texture has cracks.
    crack: Option<(f32, f32)>,
    frame: u64,
    /// Camera ground point of the current frame (m): ground coordinates are relative to it.
    origin_ne: [f64; 2],
    levels: [LevelView; LEVELS],
    table: Vec<u32>,
}

impl std::fmt::Debug for TexturePyramid {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("TexturePyramid")
            .field("frame_tiles", &self.frame_tiles.len())
            .field("cache", &self.cache)
            .field("frame", &self.frame)
            .finish()
    }
}

/// `x.floor()` as an integer for finite `x` of moderate size (saturating otherwise).
#[inline]
fn floor_i64(x: f32) -> i64 {
    let i = x as i64;
    if (i as f32) > x { i - 1 } else { i }
}

/// The level serving a footprint (m): `fp_L ≤ fp < 2·fp_L`, clamped to the pyramid.
#[inline]
pub(crate) fn level_of(fp_m: f32) -> usize {
    let x = fp_m * (1.0 / FP0_M as f32);
    // (NaN lands here too)
    if x.is_nan() || x < 2.0 {
        return 0;
    }
    let e = ((x.to_bits() >> 23) as i32 - 127) as usize;
    e.min(LEVELS - 1)
}

/// `w_k(fp)` in f32 for an octave of wavelength `lambda` (0: no octave, weight 0).
#[inline]
fn weight_f32(lambda: f32, inv_2fp: f32) -> f32 {
    let t = (lambda * inv_2fp - 1.0).clamp(0.0, 1.0);
    t * t * (3.0 - 2.0 * t)
}

/// A rectangle of tiles of one level, relative to that level's anchor (inclusive bounds).
#[derive(Copy, Clone, Debug)]
pub(crate) struct TileRect {
    pub(crate) level: usize,
    pub(crate) i0: i64,
    pub(crate) i1: i64,
    pub(crate) j0: i64,
    pub(crate) j1: i64,
}

impl TexturePyramid {
    /// A pyramid of the texture of `scene` whose tiles live in `cache`.
    pub(crate) fn new(scene: &Scene, cache: TileCache) -> Self {
        Self {
            cache,
            texture: scene.texture_key(),
            frame_tiles: Vec::new(),
            crack: scene.texture_crack_params().map(|(w, k)| (w as f32, k as f32)),
            frame: 0,
            origin_ne: [0.0; 2],
            levels: [LevelView::default(); LEVELS],
            table: Vec::new(),
        }
    }

    /// Tiles currently cached.
    #[cfg(test)]
    pub(crate) fn tiles(&self) -> usize {
        self.cache.len()
    }

    /// The tile cache.
    pub(crate) fn cache(&self) -> &TileCache {
        &self.cache
    }

    /// Starts a frame whose ground coordinates are given relative to the ground point
    /// `origin_ne` (m): sets the per-level anchors. Call [`TexturePyramid::tile_rect`] for the
    /// frame's regions, then [`TexturePyramid::prepare`].
    pub(crate) fn begin_frame(&mut self, origin_ne: [f64; 2]) {
        self.frame += 1;
        self.origin_ne = origin_ne;
        for (l, lv) in self.levels.iter_mut().enumerate() {
            let s = level_spacing_m(l);
            let tile_m = s * TILE as f64;
            let ai = (origin_ne[0] / tile_m).floor();
            let aj = (origin_ne[1] / tile_m).floor();
            *lv = LevelView {
                off_n: ((origin_ne[0] - ai * tile_m) / s) as f32,
                off_e: ((origin_ne[1] - aj * tile_m) / s) as f32,
                inv_s: (1.0 / s) as f32,
                anchor_i: ai as i64,
                anchor_j: aj as i64,
                t0i: 0,
                t0j: 0,
                tw: 0,
                th: 0,
                base: 0,
                fading_lambda: level_octaves(l).fading.map(|k| k.map_or(0.0, |k| octave_wavelength_m(k) as f32)),
                two_fading: level_octaves(l).fading[1].is_some(),
                // f32 rounding of 2·fp_L (a power of two) is exact
                fp_limit: (2.0 * level_fp_m(l)) as f32,
            };
        }
        self.table.clear();
    }

    /// The rectangle of tiles of level `level` that a ground box (relative coordinates, m) needs.
    #[inline]
    pub(crate) fn tile_rect(&self, level: usize, n0: f32, n1: f32, e0: f32, e1: f32) -> TileRect {
        let lv = &self.levels[level];
        let u0 = floor_i64(lv.off_n + n0 * lv.inv_s);
        let u1 = floor_i64(lv.off_n + n1 * lv.inv_s);
        let v0 = floor_i64(lv.off_e + e0 * lv.inv_s);
        let v1 = floor_i64(lv.off_e + e1 * lv.inv_s);
        TileRect { level, i0: u0 >> 6, i1: u1 >> 6, j0: v0 >> 6, j1: v1 >> 6 }
    }

    /// Bakes the tiles of `rects` that are not cached (in parallel) and builds the frame's table.
    /// At most `max_table` table entries are used; regions beyond it are left to the exact
    /// fallback of the lookups. Returns the number of tiles baked.
    pub(crate) fn prepare(&mut self, scene: &Scene, rects: &[TileRect], max_table: usize) -> usize {
        // window per level
        let mut win = [(i64::MAX, i64::MIN, i64::MAX, i64::MIN); LEVELS];
        for r in rects {
            let w = &mut win[r.level];
            *w = (w.0.min(r.i0), w.1.max(r.i1), w.2.min(r.j0), w.3.max(r.j1));
        }
        let mut base = 0usize;
        for (l, w) in win.iter().enumerate() {
            let lv = &mut self.levels[l];
            if w.0 > w.1 || w.2 > w.3 {
                continue;
            }
            let (tw, th) = (w.1 - w.0 + 1, w.3 - w.2 + 1);
            let n = (tw * th) as usize;
            if base + n > max_table {
                continue;
            }
            (lv.t0i, lv.t0j, lv.tw, lv.th, lv.base) = (w.0, w.2, tw, th, base);
            base += n;
        }
        self.table.clear();
        self.table.resize(base, MISSING);
        self.frame_tiles.clear();
        // mark what is needed: cached tiles get their place in the frame, others are collected
        // for baking (at most `capacity` tiles in a frame; the rest fall back to exact texels)
        let mut wanted: Vec<(usize, TileKey)> = Vec::new();
        let capacity = {
            let mut store = self.cache.lock();
            store.clock += 1;
            let capacity = store.capacity;
            for r in rects {
                let lv = self.levels[r.level];
                if lv.tw == 0 {
                    continue;
                }
                for i in r.i0..=r.i1 {
                    for j in r.j0..=r.j1 {
                        let k = lv.base + ((i - lv.t0i) * lv.th + (j - lv.t0j)) as usize;
                        if self.table.get(k) != Some(&MISSING) || self.frame_tiles.len() + wanted.len() >= capacity {
                            continue;
                        }
                        let key = TileKey { level: r.level as u8, ti: lv.anchor_i + i, tj: lv.anchor_j + j };
                        match store.get(&self.texture, &key) {
                            Some(tile) => {
                                self.table[k] = self.frame_tiles.len() as u32;
                                self.frame_tiles.push(tile);
                            }
                            None => {
                                // placeholder so that the tile is collected once
                                self.table[k] = MISSING - 1;
                                wanted.push((k, key));
                            }
                        }
                    }
                }
            }
            capacity
        };
        // baked without the lock: other renderers go on meanwhile
        let baked: Vec<Tile> = wanted.par_iter().map(|(_, key)| bake_tile(scene, key)).collect();
        let n_baked = baked.len();
        if n_baked > 0 {
            let mut store = self.cache.lock();
            for ((k, key), tile) in wanted.into_iter().zip(baked) {
                let tile = store.insert(&self.texture, key, tile);
                self.table[k] = self.frame_tiles.len() as u32;
                self.frame_tiles.push(tile);
            }
            store.evict();
        }
        debug_assert!(self.frame_tiles.len() <= capacity);
        // anything not collected stays missing
        for t in self.table.iter_mut() {
            if *t == MISSING - 1 {
                *t = MISSING;
            }
        }
        n_baked
    }

    /// Bakes tiles that lookups of the last frame missed, for the next frames; returns how many.
    pub(crate) fn bake_missed(&mut self, scene: &Scene, mut missed: Vec<TileKey>) -> usize {
        missed.sort_unstable();
        missed.dedup();
        {
            let store = self.cache.lock();
            missed.retain(|k| !store.map.contains_key(&(self.texture, *k)));
        }
        let baked: Vec<Tile> = missed.par_iter().map(|key| bake_tile(scene, key)).collect();
        let n = baked.len();
        if n > 0 {
            let mut store = self.cache.lock();
            for (key, tile) in missed.into_iter().zip(baked) {
                store.insert(&self.texture, key, tile);
            }
            store.evict();
        }
        n
    }

    /// The texture at the ground point `(rel_n, rel_e)` (relative to the frame's origin, m) for a
    /// footprint `fp_m` (m). Tiles not in the frame's table are evaluated exactly and pushed to
    /// `missed`; `cursor` remembers the last tile (consecutive samples mostly share it).
    #[inline]
    pub(crate) fn sample<'a>(
        &'a self,
        scene: &Scene,
        rel_n: f32,
        rel_e: f32,
        fp_m: f32,
        cursor: &mut TileCursor<'a>,
        missed: &mut Vec<TileKey>,
    ) -> f32 {
        let f = self.fetch(scene, rel_n, rel_e, fp_m, cursor, missed);
        self.resolve(scene, &f, rel_n, rel_e, fp_m)
    }

    /// First half of [`TexturePyramid::sample`]: the four texels and the weights. Kept apart
    /// from [`TexturePyramid::resolve`] so that a row's texel loads can be issued back to back
    /// (they miss the cache; in a short loop the processor overlaps them). Always inlined, with
    /// the rare tile change and exact fallback out of line, so that the texels go straight to
    /// the caller's array instead of through a returned copy.
    #[inline(always)]
    pub(crate) fn fetch<'a>(
        &'a self,
        scene: &Scene,
        rel_n: f32,
        rel_e: f32,
        fp_m: f32,
        cursor: &mut TileCursor<'a>,
        missed: &mut Vec<TileKey>,
    ) -> Fetched {
        let l = level_of(fp_m);
        let lv = &self.levels[l];
        let u = lv.off_n + rel_n * lv.inv_s;
        let v = lv.off_e + rel_e * lv.inv_s;
        let (iu, iv) = (floor_i64(u), floor_i64(v));
        let (fu, fv) = (u - iu as f32, v - iv as f32);
        let (ti, tj) = (iu >> 6, iv >> 6);
        if cursor.level != l || cursor.ti != ti || cursor.tj != tj {
            *cursor = self.cursor_at(l, ti, tj);
        }
        let (li, lj) = ((iu & (TILE - 1)) as usize, (iv & (TILE - 1)) as usize);
        let Some(t) = cursor.tile else {
            return self.fetch_exact(scene, l, iu, iv, fu, fv, missed);
        };
        let k = li * STRIDE + lj;
        let bit = (li / BLOCK as usize) * (TILE / BLOCK) as usize + lj / BLOCK as usize;
        let sharp = (t.sharp >> bit) & 1 == 1;
        let crack = (t.crack >> bit) & 1 == 1;
        // the four texels lie in `k ..= k + STRIDE + 1` (li, lj < 64: within the tile with its
        // apron); one bounds check for the quad
        let quad = |texels: &[[f32; 2]; STRIDE * STRIDE]| -> [[f32; 2]; 4] {
            match texels.get(k..k + STRIDE + 2) {
                Some(q) => [q[0], q[1], q[STRIDE], q[STRIDE + 1]],
                None => [[0.0; 2]; 4],
            }
        };
        let mut f = Fetched { c: quad(&t.main), x: [[0.0; 2]; 4], fu, fv, level: l, sharp, crack };
        if sharp || crack || lv.two_fading {
            f.x = quad(&t.extra);
        }
        f
    }

    /// The cursor on tile `(ti, tj)` (relative to the anchor) of level `l`: its baked tile if
    /// the frame's table has it.
    #[inline(never)]
    fn cursor_at(&self, l: usize, ti: i64, tj: i64) -> TileCursor<'_> {
        let lv = &self.levels[l];
        let (di, dj) = (ti - lv.t0i, tj - lv.t0j);
        let mut tile = None;
        if di >= 0 && di < lv.tw && dj >= 0 && dj < lv.th {
            let s = self.table.get(lv.base + (di * lv.th + dj) as usize).copied().unwrap_or(MISSING);
            if s != MISSING {
                tile = self.frame_tiles.get(s as usize).map(|t| &**t);
            }
        }
        TileCursor { level: l, ti, tj, tile }
    }

    /// [`TexturePyramid::fetch`] of a sample whose tile is not in the frame: the four texels
    /// evaluated exactly (the values the tile would hold), the tile recorded in `missed`.
    #[cold]
    #[inline(never)]
    #[allow(clippy::too_many_arguments)]
    fn fetch_exact(
        &self,
        scene: &Scene,
        l: usize,
        iu: i64,
        iv: i64,
        fu: f32,
        fv: f32,
        missed: &mut Vec<TileKey>,
    ) -> Fetched {
        let lv = &self.levels[l];
        let (gi, gj) = (lv.anchor_i * TILE + iu, lv.anchor_j * TILE + iv);
        missed.push(TileKey { level: l as u8, ti: gi.div_euclid(TILE), tj: gj.div_euclid(TILE) });
        let oct = level_octaves(l);
        let mut memo = NoiseMemo::default();
        let t = [(0, 0), (0, 1), (1, 0), (1, 1)].map(|(a, b)| texel(scene, l, &oct, gi + a, gj + b, &mut memo));
        Fetched { c: t.map(|t| [t[0], t[1]]), x: t.map(|t| [t[2], t[3]]), fu, fv, level: l, sharp: true, crack: true }
    }

    /// Second half of [`TexturePyramid::sample`].
    #[inline]
    pub(crate) fn resolve(&self, scene: &Scene, f: &Fetched, rel_n: f32, rel_e: f32, fp_m: f32) -> f32 {
        let lv = &self.levels[f.level];
        let inv_2fp = 0.5 / fp_m.max(1e-4);
        let (wa, wb) = (weight_f32(lv.fading_lambda[0], inv_2fp), weight_f32(lv.fading_lambda[1], inv_2fp));
        let b = |k: usize| f.c[k][0] + wa * f.c[k][1] + wb * f.x[k][0];
        let base = bilerp4(b(0), b(1), b(2), b(3), f.fu, f.fv);
        // the flags hold for footprints below 2·fp_L (not above the top level)
        if !(f.sharp || f.crack || fp_m >= lv.fp_limit) {
            return base.clamp(0.0, 1.0);
        }
        if !f.sharp && fp_m < lv.fp_limit {
            // only a crack may be near: none is where the interpolated crack noise is beyond the
            // crack's reach for this footprint (there the crack term is exactly 0); the f32 test
            // is widened by 1e-5 relative for its rounding against the f64 one
            let x = &f.x;
            let c = bilerp4(x[0][1], x[1][1], x[2][1], x[3][1], f.fu, f.fv);
            if let Some((w, per_fp)) = self.crack
                && c.abs() >= (w + (per_fp * fp_m).max(0.5 * w)) * (1.0 + 1e-5) + 1e-7
            {
                return base.clamp(0.0, 1.0);
            }
        }
        self.sharp(scene, base, f, rel_n, rel_e, fp_m)
    }

    /// The sharp terms of the texture over the interpolated smooth part.
    #[inline(never)]
    #[allow(clippy::too_many_arguments)]
    fn sharp(&self, scene: &Scene, base: f32, f: &Fetched, rel_n: f32, rel_e: f32, fp_m: f32) -> f32 {
        let x = &f.x;
        let crack = scene
            .texture_crack_reach(fp_m as f64)
            .map(|_| bilerp4(x[0][1], x[1][1], x[2][1], x[3][1], f.fu, f.fv) as f64);
        let (n, e) = (self.origin_ne[0] + rel_n as f64, self.origin_ne[1] + rel_e as f64);
        scene.texture_finish(base as f64, n, e, fp_m as f64, crack)
    }
}

/// The texels and position of a sample (see [`TexturePyramid::fetch`]).
#[derive(Copy, Clone, Default)]
pub(crate) struct Fetched {
    /// `(fixed, g_a)` of the four texels.
    c: [[f32; 2]; 4],
    /// `(g_b, crack)` of the four texels, when needed.
    x: [[f32; 2]; 4],
    fu: f32,
    fv: f32,
    level: usize,
    sharp: bool,
    crack: bool,
}

/// The last tile a sequence of samples used.
#[derive(Copy, Clone, Default)]
pub(crate) struct TileCursor<'a> {
    level: usize,
    ti: i64,
    tj: i64,
    tile: Option<&'a Tile>,
}

impl TileCursor<'_> {
    /// A cursor on no tile.
    pub(crate) fn new() -> Self {
        Self { level: usize::MAX, ti: 0, tj: 0, tile: None }
    }
}

/// Bilinear interpolation in a cell: `a → b` along east (`fv`), `a → c` along north (`fu`).
#[inline]
fn bilerp4(a: f32, b: f32, c: f32, d: f32, fu: f32, fv: f32) -> f32 {
    let top = a + (b - a) * fv;
    let bot = c + (d - c) * fv;
    top + (bot - top) * fu
}

/// Ground point (m) of texel `(gi, gj)` of level `l`.
#[inline]
fn texel_point(l: usize, gi: i64, gj: i64) -> (f64, f64) {
    let s = level_spacing_m(l);
    (gi as f64 * s, gj as f64 * s)
}

/// Texel `(gi, gj)` of level `l`, exact at its point.
fn texel(scene: &Scene, l: usize, oct: &LevelOctaves, gi: i64, gj: i64, memo: &mut NoiseMemo) -> Texel {
    let (n, e) = texel_point(l, gi, gj);
    let (alpha, g) = scene.texture_base_parts(n, e, oct.need, memo);
    let mut fixed = alpha;
    for (gk, on) in g.iter().zip(oct.on) {
        if on {
            fixed += gk;
        }
    }
    let fading = |f: Option<usize>| f.and_then(|k| g.get(k).copied()).unwrap_or(0.0) as f32;
    let crack =
        if scene.texture_crack_reach(1.0).is_some() { scene.texture_crack_noise(n, e, memo) as f32 } else { 0.0 };
    [fixed as f32, fading(oct.fading[0]), fading(oct.fading[1]), crack]
}

fn bake_tile(scene: &Scene, key: &TileKey) -> Tile {
    let l = key.level as usize;
    let (gi0, gj0) = (key.ti * TILE, key.tj * TILE);
    let oct = level_octaves(l);
    let mut main = Box::new([[0.0f32; 2]; STRIDE * STRIDE]);
    let mut extra = Box::new([[0.0f32; 2]; STRIDE * STRIDE]);
    // texels in row order: consecutive texels mostly share the lattice cells of the coarser
    // noises, which the memo then does not hash again
    let mut memo = NoiseMemo::default();
    for (k, (m, x)) in main.iter_mut().zip(extra.iter_mut()).enumerate() {
        let (a, b) = ((k / STRIDE) as i64, (k % STRIDE) as i64);
        let t = texel(scene, l, &oct, gi0 + a, gj0 + b, &mut memo);
        (*m, *x) = ([t[0], t[1]], [t[2], t[3]]);
    }
    // the flags hold for every footprint of this level: below 2·fp_l
    let fp_max = 2.0 * level_fp_m(l);
    let s = level_spacing_m(l);
    let blocks = TILE / BLOCK;
    let mut sharp = 0u64;
    let mut crack = 0u64;
    let (n0, e0) = texel_point(l, gi0, gj0);
    let tile_m = TILE as f64 * s;
    let b = GroundBox { n0, n1: n0 + tile_m, e0, e1: e0 + tile_m };
    let block_m = BLOCK as f64 * s;
    // a sample's block comes from its f32 texel coordinate, its sharp terms from its f64 point:
    // the two agree to far better than 1 % of a texel
    let margin = 0.01 * s + 1e-6;
    // sets the bits of the blocks whose closed extent meets a feature's box (widened by margin)
    let mark = |sharp: &mut u64, fn0: f64, fn1: f64, fe0: f64, fe1: f64| {
        let (fn0, fn1, fe0, fe1) = (fn0 - margin, fn1 + margin, fe0 - margin, fe1 + margin);
        let bi0 = (((fn0 - n0) / block_m).floor() as i64).clamp(0, blocks - 1);
        let bi1 = (((fn1 - n0) / block_m).floor() as i64).clamp(0, blocks - 1);
        let bj0 = (((fe0 - e0) / block_m).floor() as i64).clamp(0, blocks - 1);
        let bj1 = (((fe1 - e0) / block_m).floor() as i64).clamp(0, blocks - 1);
        if fn1 < n0 || fn0 > n0 + tile_m || fe1 < e0 || fe0 > e0 + tile_m {
            return;
        }
        for bi in bi0..=bi1 {
            for bj in bj0..=bj1 {
                *sharp |= 1 << (bi * blocks + bj);
            }
        }
    };
    if block_m < BLOCK_QUERY_MIN_M {
        // fine levels: a tile meets a few feature cells, visit them all
        let _ = scene.texture_sparse_features(&b, fp_max, |fn0, fn1, fe0, fe1| {
            mark(&mut sharp, fn0, fn1, fe0, fe1);
            ControlFlow::Continue(())
        });
    } else {
        // coarse levels (a horizon tile of level 21 spans 4 km, 16.8 M clutter cells): per block,
        // stop at the first feature that sets its bit. Bits are only ever set, by the same
        // `mark` of the same features, so the flags are those of visiting every cell as long as
        // every cell whose feature can set a block's bit is visited while that bit is clear:
        // a feature box lies within its cell (≤ 3 m) widened by `margin`, so the cells meeting the
        // block widened by `margin + 2 · 3 m + 1 m` (rounding of the block bounds included, with
        // metres to spare) are all of them. The block's own extent comes first: almost every
        // block holds a feature there (one chance per 1 m cell).
        let slack = margin + BLOCK_QUERY_SLACK_M;
        for bi in 0..blocks {
            for bj in 0..blocks {
                let bit = 1u64 << (bi * blocks + bj);
                if sharp & bit != 0 {
                    continue;
                }
                let (bn0, be0) = (n0 + bi as f64 * block_m, e0 + bj as f64 * block_m);
                // clipped to the tile's box: no cell beyond the whole-tile scan's is visited
                let clip = |q: GroundBox| GroundBox {
                    n0: q.n0.max(b.n0),
                    n1: q.n1.min(b.n1),
                    e0: q.e0.max(b.e0),
                    e1: q.e1.min(b.e1),
                };
                let own = clip(GroundBox { n0: bn0, n1: bn0 + block_m, e0: be0, e1: be0 + block_m });
                let reach = clip(GroundBox {
                    n0: bn0 - slack,
                    n1: bn0 + block_m + slack,
                    e0: be0 - slack,
                    e1: be0 + block_m + slack,
                });
                for q in [own, reach] {
                    let found = scene.texture_sparse_features(&q, fp_max, |fn0, fn1, fe0, fe1| {
                        mark(&mut sharp, fn0, fn1, fe0, fe1);
                        if sharp & bit != 0 { ControlFlow::Break(()) } else { ControlFlow::Continue(()) }
                    });
                    if found.is_break() {
                        break;
                    }
                }
            }
        }
    }
    if let Some(reach) = scene.texture_crack_reach(fp_max) {
        // a bilinear value in a cell is at least the smallest |corner| when the corners share
        // a sign; the threshold is widened for f32 rounding of the interpolation
        let reach = (reach * (1.0 + 1e-5) + 1e-7) as f32;
        for bi in 0..blocks {
            for bj in 0..blocks {
                let mut near = false;
                let (mut pos, mut neg) = (false, false);
                for a in bi * BLOCK..=(bi + 1) * BLOCK {
                    for c in bj * BLOCK..=(bj + 1) * BLOCK {
                        let v = extra.get(a as usize * STRIDE + c as usize).map_or(0.0, |t| t[1]);
                        near |= v.abs() < reach;
                        pos |= v >= 0.0;
                        neg |= v <= 0.0;
                    }
                }
                if near || (pos && neg) {
                    crack |= 1 << (bi * blocks + bj);
                }
            }
        }
    }
    Tile { main, extra, sharp, crack }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use crate::scene::SceneConfig;

    #[test]
    fn level_of_splits_octaves() {
        assert_eq!(level_of(0.0), 0);
        assert_eq!(level_of(f32::NAN), 0);
        assert_eq!(level_of((FP0_M * 1.9) as f32), 0);
        assert_eq!(level_of((FP0_M * 8.0 * 1.5) as f32), 3);
        assert_eq!(level_of((FP0_M * 8.0) as f32), 3);
        assert_eq!(level_of(1e9), LEVELS - 1);
        assert_eq!(level_of(f32::INFINITY), LEVELS - 1);
    }

    /// The octave split reproduces the smooth part for every footprint of a level, and a
    /// sample at a texel's point is the exact texture there (up to f32 rounding).
    #[test]
    fn texels_split_the_texture_exactly() {
        use crate::scene::octave_weight;
        let scene = Scene::new(&SceneConfig::default(), 3).unwrap();
        for l in 0..LEVELS {
            let oct = level_octaves(l);
            for k in 0..40 {
                let fp = level_fp_m(l) * (1.0 + k as f64 / 40.0);
                let (n, e) = (3.7 + k as f64 * 0.137, -8.1 + k as f64 * 0.291);
                let (alpha, g) = scene.texture_base_parts(n, e, oct.need, &mut Default::default());
                let b: f64 = alpha
                    + (0..OCTAVES).map(|k| if oct.need[k] { octave_weight(k, fp) * g[k] } else { 0.0 }).sum::<f64>();
                let exact = scene.texture_base(n, e, fp);
                assert!((b - exact).abs() < 1e-12, "level {l}, fp {fp}: {b} vs {exact}");
            }
        }
        let l = 9;
        let s = level_spacing_m(l);
        let mut missed = Vec::new();
        for (gi, gj) in [(-7 * 64 * 64 + 5, 123), (17, -4), (400, 401)] {
            let (n, e) = (gi as f64 * s, gj as f64 * s);
            for fp in [1.0, 1.3, 1.77, 1.99] {
                let fp = (level_fp_m(l) * fp) as f32;
                let mut p = TexturePyramid::new(&scene, TileCache::new(64));
                p.begin_frame([n, e]);
                p.prepare(&scene, &[], 0);
                let v = p.sample(&scene, 0.0, 0.0, fp, &mut TileCursor::new(), &mut missed);
                // f32 texels and weights: a few ulp of the albedo
                assert!((v - scene.texture_albedo(n, e, fp as f64)).abs() < 1e-6, "{gi} {gj} {fp}");
            }
        }
    }

    /// Baked lookups and the exact fallback give the same values (the cache never changes the
    /// image), and a texel lookup reproduces the texture at the texel.
    #[test]
    fn baked_and_fallback_lookups_agree() {
        let scene = Scene::new(&SceneConfig::default(), 3).unwrap();
        let origin = [12.3, -45.6];
        let mut cold = TexturePyramid::new(&scene, TileCache::new(256));
        cold.begin_frame(origin);
        cold.prepare(&scene, &[], 1 << 20);
        let mut warm = TexturePyramid::new(&scene, TileCache::new(256));
        warm.begin_frame(origin);
        let rects: Vec<TileRect> = (8..11).map(|l| warm.tile_rect(l, -3.0, 3.0, -2.0, 2.0)).collect();
        // footprints 0.02–0.05 m: levels 8 and 9
        warm.prepare(&scene, &rects, 1 << 20);
        assert!(warm.tiles() > 0);
        let mut missed = Vec::new();
        let mut missed_warm = Vec::new();
        for k in 0..500 {
            let (n, e) = ((k as f32 * 0.0123).sin() * 2.5, (k as f32 * 0.0371).cos() * 1.5);
            let fp = 0.02 + 0.03 * ((k % 7) as f32 / 7.0);
            let a = cold.sample(&scene, n, e, fp, &mut TileCursor::new(), &mut missed);
            let b = warm.sample(&scene, n, e, fp, &mut TileCursor::new(), &mut missed_warm);
            assert_eq!(a.to_bits(), b.to_bits(), "sample {k}");
        }
        assert!(!missed.is_empty());
        assert!(missed_warm.is_empty(), "the prepared tiles cover the region");
    }

    #[test]
    fn the_cache_is_bounded() {
        let scene = Scene::new(&SceneConfig::default(), 3).unwrap();
        let mut p = TexturePyramid::new(&scene, TileCache::new(64));
        for f in 0..4 {
            p.begin_frame([f as f64 * 100.0, 0.0]);
            let r = p.tile_rect(6, -1.0, 1.0, -1.0, 1.0);
            p.prepare(&scene, &[r], 1 << 20);
            assert!(p.tiles() <= 64);
        }
    }
}
