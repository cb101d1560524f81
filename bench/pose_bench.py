#!/usr/bin/env python3
"""Pose (and dictionary) speed, touchdown against OpenCV, measured in one run on the same inputs.

Times, on the 260 committed parity cases of crates/vision/tests/data/pose/ippe_cases.json:
  OpenCV (one thread): cv2.solvePnP(SOLVEPNP_IPPE_SQUARE), cv2.solvePnPGeneric(IPPE_SQUARE),
  cv2.solvePnPRefineLM (default criteria, from the IPPE pose), cv2.aruco Dictionary.identify
  (DICT_5X5_1000, one flipped bit) and generateImageMarker(600 px); plus a trivial cv2 call on
  the same arrays as an estimate of the Python-binding overhead included in every OpenCV figure.
  touchdown: `cargo bench -p touchdown-vision --bench pose` (criterion, release profile), read
  from the criterion estimates (median).
Writes the "## Pose" section of bench/RESULTS.md (other sections are left untouched).

Run from the workspace root:
  .peers-venv/bin/python bench/pose_bench.py            # ~1 minute on 2 cores
  CARGO_TARGET_DIR=/work/target-x .peers-venv/bin/python bench/pose_bench.py
"""
import json
import os
import platform
import re
import statistics
import subprocess
import sys
import time

import cv2
import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
CASES = os.path.join(ROOT, "crates", "vision", "tests", "data", "pose", "ippe_cases.json")
RESULTS = os.path.join(ROOT, "bench", "RESULTS.md")


def per_call_us(fn, items, repeats=15):
    """Median over `repeats` passes of the mean time per item (µs)."""
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        for it in items:
            fn(it)
        times.append((time.perf_counter() - t0) / len(items) * 1e6)
    return statistics.median(times)


def opencv_figures():
    cv2.setNumThreads(1)
    data = json.load(open(CASES))
    cams = data["cameras"]
    items = []
    for c in data["cases"]:
        cam = cams[c["camera"]]
        k = np.array([[cam["fx"], 0, cam["cx"]], [0, cam["fy"], cam["cy"]], [0, 0, 1]], dtype=np.float64)
        d = np.array(cam["dist"], dtype=np.float64)
        h = c["side_m"] / 2
        obj = np.array([[-h, h, 0], [h, h, 0], [h, -h, 0], [-h, -h, 0]], dtype=np.float64)
        img = np.array(c["corners"], dtype=np.float64).reshape(-1, 1, 2)
        r0 = np.array(c["cv_rvecs"][0]).reshape(3, 1)
        t0 = np.array(c["cv_tvecs"][0]).reshape(3, 1)
        items.append((obj, img, k, d, r0, t0))
    out = {"cases": len(items)}
    out["solvePnP_ippe_square"] = per_call_us(
        lambda a: cv2.solvePnP(a[0], a[1], a[2], a[3], flags=cv2.SOLVEPNP_IPPE_SQUARE), items)
    out["solvePnPGeneric_ippe_square"] = per_call_us(
        lambda a: cv2.solvePnPGeneric(a[0], a[1], a[2], a[3], flags=cv2.SOLVEPNP_IPPE_SQUARE), items)
    out["solvePnPRefineLM"] = per_call_us(
        lambda a: cv2.solvePnPRefineLM(a[0], a[1], a[2], a[3], a[4].copy(), a[5].copy()), items)
    out["binding_overhead"] = per_call_us(lambda a: cv2.norm(a[1]), items)
    dct = cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_5X5_1000)
    rng = np.random.default_rng(1)
    bits = []
    for i in range(1000):
        b = np.rot90(np.asarray(dct.getMarkerBits(i), dtype=np.uint8), i % 4).copy()
        r, cidx = divmod(int(rng.integers(25)), 5)
        b[r, cidx] = 1 - b[r, cidx]
        bits.append(b)
    # maxCorrectionRate 0.6 → floor(2 × 0.6) = 1 bit, as the detector uses it
    out["identify_5x5_1000"] = per_call_us(lambda b: dct.identify(b, 0.6), bits, repeats=5)
    out["generateImageMarker_600"] = per_call_us(lambda _: cv2.aruco.generateImageMarker(dct, 68, 600), range(200))
    return out


def touchdown_figures(target_dir):
    env = dict(os.environ)
    env["CARGO_TARGET_DIR"] = target_dir
    cmd = ["cargo", "bench", "-p", "touchdown-vision", "--bench", "pose", "--",
           "--warm-up-time", "1", "--measurement-time", "4"]
    print("running:", " ".join(cmd), file=sys.stderr)
    subprocess.run(cmd, cwd=ROOT, env=env, check=True, stdout=sys.stderr)
    def median_ns(name):
        path = os.path.join(target_dir, "criterion", name.replace("/", "_"), "new", "estimates.json")
        return json.load(open(path))["median"]["point_estimate"]
    return {
        "solve_square": median_ns("pose/solve_square"),
        "refine_20": median_ns("pose/refine_20"),
        "identify_marker": median_ns("dictionary/identify_5x5_1000_marker_1bit"),
        "identify_noise": median_ns("dictionary/identify_5x5_1000_not_a_marker"),
        "render_600": median_ns("marker/render_5x5_1000_600px"),
    }


def write_section(text):
    old = open(RESULTS).read() if os.path.exists(RESULTS) else "# Benchmark results\n"
    pattern = re.compile(r"^## Pose\n.*?(?=^## |\Z)", re.S | re.M)
    if pattern.search(old):
        new = pattern.sub(lambda _: text, old)
    else:
        new = old.rstrip("\n") + "\n\n" + text
    with open(RESULTS, "w") as f:
        f.write(new)


def main():
    target = os.environ.get("CARGO_TARGET_DIR", os.path.join(ROOT, "target"))
    load_before = os.getloadavg()[0]
    cv = opencv_figures()
    td = touchdown_figures(target)
    load_after = os.getloadavg()[0]
    n = cv["cases"]
    ours_solve = td["solve_square"] / n / 1000.0
    ours_refine = td["refine_20"] / n / 1000.0
    ours_id = td["identify_marker"] / 1000 / 1000.0
    ours_noise = td["identify_noise"] / 1000 / 1000.0
    ours_render = td["render_600"] / 1000.0
    cpu = platform.processor() or platform.machine()
    text = f"""## Pose

Measured by `bench/pose_bench.py` ({time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}, {cpu}, {os.cpu_count()} cores,
OpenCV {cv2.__version__} with `cv2.setNumThreads(1)`, touchdown criterion bench `crates/vision/benches/pose.rs`,
release profile; medians; 1-minute load average {load_before:.1f} before and {load_after:.1f} after — the machine
is shared, so absolute times are inflated by other work and only the same-run ratios are meaningful). Inputs: the {n} committed parity cases (four cameras, with and without distortion).
OpenCV figures are Python calls and include the binding overhead (a trivial `cv2.norm` on the same array:
{cv['binding_overhead']:.2f} µs per call); touchdown figures are direct Rust calls.

| operation | touchdown | OpenCV | OpenCV − overhead | ratio (OpenCV−overhead / touchdown) |
|---|---|---|---|---|
| IPPE square pose, both solutions (`solve_square` / `solvePnPGeneric`) | {ours_solve:.2f} µs | {cv['solvePnPGeneric_ippe_square']:.2f} µs | {cv['solvePnPGeneric_ippe_square'] - cv['binding_overhead']:.2f} µs | {(cv['solvePnPGeneric_ippe_square'] - cv['binding_overhead']) / ours_solve:.1f}× |
| `cv2.solvePnP(IPPE_SQUARE)` (first solution only) | — | {cv['solvePnP_ippe_square']:.2f} µs | {cv['solvePnP_ippe_square'] - cv['binding_overhead']:.2f} µs | {(cv['solvePnP_ippe_square'] - cv['binding_overhead']) / ours_solve:.1f}× |
| LM refinement ≤ 20 iterations (`refine` / `solvePnPRefineLM`) | {ours_refine:.2f} µs | {cv['solvePnPRefineLM']:.2f} µs | {cv['solvePnPRefineLM'] - cv['binding_overhead']:.2f} µs | {(cv['solvePnPRefineLM'] - cv['binding_overhead']) / ours_refine:.1f}× |
| identify, DICT_5X5_1000, 1 bit flipped | {ours_id * 1000:.0f} ns | {cv['identify_5x5_1000']:.2f} µs | {cv['identify_5x5_1000'] - cv['binding_overhead']:.2f} µs | {(cv['identify_5x5_1000'] - cv['binding_overhead']) / ours_id:.0f}× |
| identify, DICT_5X5_1000, random 25-bit word (no marker) | {ours_noise * 1000:.0f} ns | — | — | — |
| marker image 600 px (`render_marker` / `generateImageMarker`) | {ours_render:.1f} µs | {cv['generateImageMarker_600']:.1f} µs | {cv['generateImageMarker_600'] - cv['binding_overhead']:.1f} µs | {(cv['generateImageMarker_600'] - cv['binding_overhead']) / ours_render:.1f}× |

Notes: `solve_square` undistorts the corners to convergence (Newton), OpenCV stops after 5 fixed-point
iterations, so ours does more work per corner and is more accurate (see `crates/vision/tests/pose_opencv.rs`).
`refine` runs up to 20 LM steps from the IPPE pose and stops at convergence; OpenCV's default criteria
(20 iterations, FLT_EPSILON) stop earlier in the cost. The binding overhead is only an estimate (argument
conversion differs between calls). OpenCV's `Dictionary.identify` is timed through its Python wrapper (a Mat per
call, so the overhead is larger than the estimate) and scans all 1000 ids × 4 rotations, as `detectMarkers` does for
every candidate; ours uses a multi-index (pigeonhole over code chunks) and an exact-match binary search.

"""
    write_section(text)
    print(text)


if __name__ == "__main__":
    main()
