//! `touchdown detect` on bad and unusual input files (generated here): every file gets a correct
//! result or an error naming the file and the problem, never a panic; plus a random-bytes /
//! mutated-image run through `decode_gray` + detection (the same path as the cargo-fuzz target
//! fuzz/fuzz_targets/decode_detect.rs, for machines without nightly).

// helpers outside #[test] functions: a failed expectation is the test failing
#![allow(clippy::expect_used)]

use std::path::{Path, PathBuf};
use std::process::Command;

use touchdown_core::image::GrayImage;
use touchdown_core::rng::Rng;
use touchdown_vision::detect::{ArucoDetector, DetectorParams};
use touchdown_vision::dictionary::Dictionary;

fn tmp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("touchdown-detect-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&d).expect("temp dir");
    d
}

fn crc32(bytes: &[u8]) -> u32 {
    let mut c = 0xFFFF_FFFFu32;
    for &b in bytes {
        c ^= b as u32;
        for _ in 0..8 {
            c = if c & 1 == 1 { 0xEDB8_8320 ^ (c >> 1) } else { c >> 1 };
        }
    }
    !c
}

fn chunk(out: &mut Vec<u8>, kind: &[u8; 4], data: &[u8]) {
    out.extend_from_slice(&(data.len() as u32).to_be_bytes());
    let mut body = kind.to_vec();
    body.extend_from_slice(data);
    out.extend_from_slice(&body);
    out.extend_from_slice(&crc32(&body).to_be_bytes());
}

/// A PNG written by hand (stored, uncompressed zlib blocks), for the formats the `image`
/// encoder does not produce (palette) or refuses (zero size).
fn raw_png(w: u32, h: u32, bit_depth: u8, color_type: u8, plte: Option<&[u8]>, rows: &[Vec<u8>]) -> Vec<u8> {
    let mut out = b"\x89PNG\r\n\x1a\n".to_vec();
    let mut ihdr = Vec::new();
    ihdr.extend_from_slice(&w.to_be_bytes());
    ihdr.extend_from_slice(&h.to_be_bytes());
    ihdr.extend_from_slice(&[bit_depth, color_type, 0, 0, 0]);
    chunk(&mut out, b"IHDR", &ihdr);
    if let Some(p) = plte {
        chunk(&mut out, b"PLTE", p);
    }
    let mut raw = Vec::new();
    for r in rows {
        raw.push(0); // filter: none
        raw.extend_from_slice(r);
    }
    let mut z = vec![0x78, 0x01];
    let blocks: Vec<&[u8]> = if raw.is_empty() { vec![&[][..]] } else { raw.chunks(65535).collect() };
    for (i, b) in blocks.iter().enumerate() {
        z.push((i + 1 == blocks.len()) as u8);
        z.extend_from_slice(&(b.len() as u16).to_le_bytes());
        z.extend_from_slice(&(!(b.len() as u16)).to_le_bytes());
        z.extend_from_slice(b);
    }
    let (mut a, mut b) = (1u32, 0u32);
    for &x in &raw {
        a = (a + x as u32) % 65521;
        b = (b + a) % 65521;
    }
    z.extend_from_slice(&((b << 16) | a).to_be_bytes());
    chunk(&mut out, b"IDAT", &z);
    chunk(&mut out, b"IEND", &[]);
    out
}

/// A frame with one 5X5_1000 marker (id 68), from `touchdown marker`'s renderer.
fn marker_frame() -> GrayImage {
    let d = Dictionary::predefined("5x5_1000").expect("dict");
    let m = touchdown_vision::marker::render_marker(d, 68, 140, 1).expect("render");
    let mut img = GrayImage::new(320, 240, 255);
    for y in 0..140 {
        for x in 0..140 {
            img.set(90 + x, 50 + y, m.get(x, y).unwrap_or(0));
        }
    }
    img
}

fn write(dir: &Path, name: &str, bytes: &[u8]) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, bytes).expect("write");
    p
}

fn encode(img: image::DynamicImage, fmt: image::ImageFormat) -> Vec<u8> {
    let mut out = Vec::new();
    img.write_to(&mut std::io::Cursor::new(&mut out), fmt).expect("encode");
    out
}

#[test]
fn every_bad_file_is_an_error_naming_it_and_good_ones_are_detected() {
    let dir = tmp_dir("bad");
    let frame = marker_frame();
    let (w, h) = (frame.width() as u32, frame.height() as u32);
    let luma = image::GrayImage::from_raw(w, h, frame.data().to_vec()).expect("luma");
    let png8 = encode(image::DynamicImage::ImageLuma8(luma.clone()), image::ImageFormat::Png);
    let luma16 = image::ImageBuffer::<image::Luma<u16>, Vec<u16>>::from_fn(w, h, |x, y| {
        image::Luma([luma.get_pixel(x, y).0[0] as u16 * 257])
    });
    let rgba = image::RgbaImage::from_fn(w, h, |x, y| {
        let v = luma.get_pixel(x, y).0[0];
        image::Rgba([v, v, v, 255])
    });
    let rgb = image::DynamicImage::ImageRgba8(rgba.clone()).to_rgb8();
    // palette PNG: 2 entries, black and white, 8-bit indices
    let palette_rows: Vec<Vec<u8>> =
        (0..h).map(|y| (0..w).map(|x| (luma.get_pixel(x, y).0[0] > 127) as u8).collect()).collect();
    let good: Vec<(&str, Vec<u8>)> = vec![
        ("grey8.png", png8.clone()),
        ("grey16.png", encode(image::DynamicImage::ImageLuma16(luma16), image::ImageFormat::Png)),
        ("rgba.png", encode(image::DynamicImage::ImageRgba8(rgba), image::ImageFormat::Png)),
        ("palette.png", raw_png(w, h, 8, 3, Some(&[0, 0, 0, 255, 255, 255]), &palette_rows)),
        ("rgb.jpg", encode(image::DynamicImage::ImageRgb8(rgb), image::ImageFormat::Jpeg)),
    ];
    let tiny: Vec<(&str, Vec<u8>)> = vec![
        ("one_by_one.png", raw_png(1, 1, 8, 0, None, &[vec![7]])),
        (
            "one_by_one.jpg",
            encode(image::DynamicImage::ImageLuma8(image::GrayImage::new(1, 1)), image::ImageFormat::Jpeg),
        ),
    ];
    let bad: Vec<(&str, Vec<u8>, &str)> = vec![
        ("empty.png", vec![], "empty"),
        ("truncated.png", png8[..png8.len() / 3].to_vec(), "end of file"),
        ("garbage.png", b"definitely not an image".to_vec(), "format could not be determined"),
        ("zero.png", raw_png(0, 0, 8, 0, None, &[]), "dimensions"),
        ("huge.png", raw_png(20000, 20000, 8, 0, None, &[]), "20000×20000, larger than"),
    ];
    let exe = env!("CARGO_BIN_EXE_touchdown");
    let mut paths = Vec::new();
    for (n, b) in good.iter().chain(tiny.iter()) {
        paths.push(write(&dir, n, b));
    }
    for (n, b, _) in &bad {
        paths.push(write(&dir, n, b));
    }
    paths.push(dir.join("does_not_exist.png"));
    let out = Command::new(exe).arg("detect").arg("--json").args(&paths).output().expect("run touchdown");
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!stderr.contains("panicked"), "{stderr}");
    assert!(!out.status.success(), "bad files must make the exit status non-zero");
    let lines: Vec<serde_json::Value> = stdout.lines().map(|l| serde_json::from_str(l).expect("json line")).collect();
    assert_eq!(lines.len(), good.len() + tiny.len(), "{stdout}\n{stderr}");
    for (rec, (name, _)) in lines.iter().zip(good.iter()) {
        assert!(rec["image"].as_str().is_some_and(|s| s.ends_with(name)));
        let ids: Vec<u64> =
            rec["markers"].as_array().expect("markers").iter().filter_map(|m| m["id"].as_u64()).collect();
        assert_eq!(ids, vec![68], "{name}: {rec}");
        assert_eq!((rec["width"].as_u64(), rec["height"].as_u64()), (Some(320), Some(240)));
    }
    for rec in &lines[good.len()..] {
        assert_eq!(rec["markers"].as_array().map(|m| m.len()), Some(0), "tiny images: no marker, no error");
    }
    for (name, _, what) in &bad {
        let line = stderr.lines().find(|l| l.contains(name)).unwrap_or_else(|| panic!("no error for {name}: {stderr}"));
        assert!(line.to_lowercase().contains(what), "{name}: {line}");
    }
    assert!(stderr.contains("does_not_exist.png") && stderr.contains("No such file"), "{stderr}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// `--timing`: one thread CPU time per `--repeat` run, as `thread_cpu_ms` in the JSON; without it
/// the JSON line is the contract of DESIGN.md (no extra key), and the detections do not depend
/// on the option.
#[test]
fn timing_reports_one_thread_cpu_time_per_run_and_only_when_asked() {
    if !std::path::Path::new("/proc/thread-self/schedstat").exists() {
        eprintln!("SKIPPED: /proc/thread-self/schedstat not found (--timing is Linux-only)");
        return;
    }
    let dir = tmp_dir("timing");
    let frame = marker_frame();
    let luma =
        image::GrayImage::from_raw(frame.width() as u32, frame.height() as u32, frame.data().to_vec()).expect("luma");
    let path = write(&dir, "marker.png", &encode(image::DynamicImage::ImageLuma8(luma), image::ImageFormat::Png));
    let exe = env!("CARGO_BIN_EXE_touchdown");
    let run = |extra: &[&str]| -> serde_json::Value {
        let out = Command::new(exe).args(["detect", "--json"]).args(extra).arg(&path).output().expect("run touchdown");
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        serde_json::from_slice(&out.stdout).expect("one json line")
    };
    let plain = run(&[]);
    let timed = run(&["--repeat", "4", "--timing"]);
    let keys =
        |v: &serde_json::Value| -> Vec<String> { v.as_object().expect("object").keys().cloned().collect::<Vec<_>>() };
    assert_eq!(keys(&plain), ["elapsed_ms", "height", "image", "markers", "width"], "{plain}");
    assert_eq!(plain["markers"], timed["markers"], "the option does not change the detections");
    let cpu = timed["thread_cpu_ms"].as_array().expect("thread_cpu_ms");
    assert_eq!(cpu.len(), 4, "{timed}");
    for v in cpu {
        // a detection runs on the CPU for some microseconds at least (the clock counts ns), and a
        // 320×240 frame takes well under a second of CPU even in a debug build
        let ms = v.as_f64().expect("number");
        assert!(ms > 0.0 && ms < 1000.0, "{timed}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// Arbitrary and mutated bytes through decode + detect: no panic, errors are errors.
/// Deterministic (seeded); the same path as the cargo-fuzz target.
#[test]
fn random_and_mutated_bytes_never_panic() {
    let d = Dictionary::predefined("5x5_1000").expect("dict");
    let mut det = ArucoDetector::new(d, DetectorParams::default()).expect("detector");
    let frame = marker_frame();
    let luma = image::GrayImage::from_raw(320, 240, frame.data().to_vec()).expect("luma");
    let seeds = [
        encode(image::DynamicImage::ImageLuma8(luma.clone()), image::ImageFormat::Png),
        encode(image::DynamicImage::ImageLuma8(luma), image::ImageFormat::Jpeg),
    ];
    let mut rng = Rng::new(2026);
    let mut decoded = 0;
    for i in 0..600 {
        let bytes: Vec<u8> = if i % 3 == 0 {
            (0..rng.below(200)).map(|_| rng.below(256) as u8).collect()
        } else {
            let mut b = seeds[i % 2].clone();
            for _ in 0..1 + rng.below(8) {
                let k = rng.below(b.len() as u64) as usize;
                b[k] = rng.below(256) as u8;
            }
            if rng.below(4) == 0 {
                b.truncate(rng.below(b.len() as u64) as usize);
            }
            b
        };
        if let Ok(img) = touchdown::io::decode_gray(&bytes) {
            decoded += 1;
            let _ = det.detect(&img);
        }
    }
    assert!(decoded > 50, "mutations should often still decode ({decoded})");
}
