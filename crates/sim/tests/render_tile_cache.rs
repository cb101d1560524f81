//! Baked texture tiles shared between renderers (`TileCache`): images are those of renderers
//! with caches of their own, byte for byte, whatever shares the cache, in which order and on how
//! many threads; a renderer of a texture seen before bakes nothing; the cache stays bounded.
#![allow(clippy::unwrap_used)]

mod common;

use common::vehicle;
use rayon::prelude::*;
use touchdown_core::image::{GrayImage, PixelRect};
use touchdown_core::rng::Rng;
use touchdown_core::{Camera, Ned, Pose};
use touchdown_sim::camera::{SimCamera, SimCameraConfig};
use touchdown_sim::render::{RenderOptions, Renderer, TileCache, ned_from_camera};
use touchdown_sim::scene::{Scene, SceneConfig};

fn poses(cam: &SimCamera) -> Vec<Pose<Ned, Camera>> {
    [
        vehicle(0.5, 0.3, -10.0, 1.0, -2.0, 20.0),
        vehicle(-1.0, 2.0, -20.0, 5.0, 25.0, -40.0),
        vehicle(0.1, -0.1, -3.0, 2.0, -3.0, 80.0),
    ]
    .iter()
    .map(|v| ned_from_camera(cam, v))
    .collect()
}

/// A frame from a renderer with a cache of its own, fresh.
fn reference(scene: &Scene, cam: &SimCamera, pose: &Pose<Ned, Camera>, seed: u64) -> GrayImage {
    let mut r = Renderer::new(scene, cam).unwrap();
    let mut img = GrayImage::default();
    r.render(pose, &mut Rng::new(seed), &mut img).unwrap();
    img
}

/// Two renderers of separately built scenes with the same texture share the tiles (the second
/// bakes nothing for a view the first has rendered), a scene of another texture in the same cache
/// keeps its own tiles, and every frame is the fresh renderer's.
#[test]
fn shared_tiles_give_the_same_bytes_and_are_not_rebaked() {
    let cam = SimCamera::new(&SimCameraConfig::default()).unwrap();
    let cfg = SceneConfig::default();
    let (scene_a, scene_b, other) =
        (Scene::new(&cfg, 4).unwrap(), Scene::new(&cfg, 4).unwrap(), Scene::new(&cfg, 5).unwrap());
    let cache = TileCache::new(4096);
    let opts = RenderOptions::default();
    let mut a = Renderer::with_tile_cache(&scene_a, &cam, opts, &cache).unwrap();
    let mut b = Renderer::with_tile_cache(&scene_b, &cam, opts, &cache).unwrap();
    let mut c = Renderer::with_tile_cache(&other, &cam, opts, &cache).unwrap();
    assert!(a.tile_cache().same_store(&cache) && b.tile_cache().same_store(a.tile_cache()));
    let mut img = GrayImage::default();
    for (k, p) in poses(&cam).iter().enumerate() {
        let seed = 10 + k as u64;
        let expect = reference(&scene_a, &cam, p, seed);
        a.render(p, &mut Rng::new(seed), &mut img).unwrap();
        assert_eq!(img, expect, "pose {k}: first renderer");
        assert!(a.last_stats().tiles_baked > 0, "pose {k}: a new view bakes");
        b.render(p, &mut Rng::new(seed), &mut img).unwrap();
        assert_eq!(img, expect, "pose {k}: second renderer");
        assert_eq!(b.last_stats().tiles_baked, 0, "pose {k}: the second renderer finds every tile baked");
        // the other texture bakes its own tiles and is the other texture's image
        c.render(p, &mut Rng::new(seed), &mut img).unwrap();
        assert!(c.last_stats().tiles_baked > 0, "pose {k}: another texture shares no tiles");
        assert_eq!(img, reference(&other, &cam, p, seed), "pose {k}: other texture");
        assert_ne!(img, expect);
    }
}

/// Renderers of one scene rendering different views at the same time on a rayon pool, all on
/// one shared cache, give the fresh renderers' frames on 1, 2 and 3 threads (the tiles each
/// finds baked depend on the interleaving; the images must not).
#[test]
fn shared_cache_under_rayon_is_thread_count_independent() {
    let cam = SimCamera::new(&SimCameraConfig::default()).unwrap();
    let scene = Scene::new(&SceneConfig::default(), 8).unwrap();
    let views: Vec<(Pose<Ned, Camera>, Option<PixelRect>)> = (0..6)
        .map(|k| {
            let f = k as f64;
            let p = ned_from_camera(&cam, &vehicle(0.3 * f, -0.2 * f, -4.0 - 3.0 * f, f, 2.0 * f - 5.0, 15.0 * f));
            // a window on every other view: windows and whole frames share tiles too
            (p, (k % 2 == 1).then_some(PixelRect { x0: 200, y0: 120, width: 240, height: 240 }))
        })
        .collect();
    let expect: Vec<GrayImage> = views
        .iter()
        .enumerate()
        .map(|(k, (p, w))| {
            let mut r = Renderer::new(&scene, &cam).unwrap();
            r.set_window(*w);
            let mut img = GrayImage::default();
            r.render(p, &mut Rng::new(k as u64), &mut img).unwrap();
            img
        })
        .collect();
    for threads in [1, 2, 3] {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        let cache = TileCache::new(2048);
        let got: Vec<GrayImage> = pool.install(|| {
            views
                .par_iter()
                .enumerate()
                .map(|(k, (p, w))| {
                    let mut r = Renderer::with_tile_cache(&scene, &cam, RenderOptions::default(), &cache).unwrap();
                    r.set_window(*w);
                    let mut img = GrayImage::default();
                    r.render(p, &mut Rng::new(k as u64), &mut img).unwrap();
                    img
                })
                .collect()
        });
        for (k, (g, e)) in got.iter().zip(&expect).enumerate() {
            assert!(g == e, "{threads} threads: view {k} differs from a renderer with its own cache");
        }
    }
}

/// The cache never holds more than its bound, even when one frame alone needs more tiles than
/// that (the rest of the frame takes the exact fallback: same image).
#[test]
fn cache_memory_is_bounded() {
    let cam = SimCamera::new(&SimCameraConfig::default()).unwrap();
    let scene = Scene::new(&SceneConfig::default(), 2).unwrap();
    let cache = TileCache::new(100);
    assert_eq!(cache.capacity(), 100);
    assert_eq!(TileCache::new(3).capacity(), 64, "the smallest bound");
    let mut r = Renderer::with_tile_cache(&scene, &cam, RenderOptions::default(), &cache).unwrap();
    let mut img = GrayImage::default();
    for (k, p) in poses(&cam).iter().enumerate() {
        r.render(p, &mut Rng::new(k as u64), &mut img).unwrap();
        // a whole 10 m frame needs ≈ 400 tiles: the bound binds
        assert!(r.last_stats().tiles_baked > 0);
        assert!(cache.len() <= 100, "pose {k}: {} tiles", cache.len());
        assert!(cache.memory_bytes() <= 100 * TileCache::TILE_BYTES);
        assert_eq!(img, reference(&scene, &cam, p, k as u64), "pose {k}: an overfull cache changes nothing");
    }
    // (tile bytes: 2 arrays of 65 × 65 texels of 2 f32)
    assert_eq!(TileCache::TILE_BYTES, 2 * 65 * 65 * 8);
}
