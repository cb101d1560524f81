#!/usr/bin/env python3
"""Times our chessboard detection + calibration against OpenCV's in the same run, on the same images.

Ours: `touchdown calibrate --json` (release build), which reports detection time (decoded image in,
corners out, summed over the images) and calibration time, both excluding file reading/decoding.
OpenCV: cv2.findChessboardCorners (default flags) + cv2.cornerSubPix (winSize (5,5), 30 it / 0.001)
per image, timed around the calls only (imread excluded), and cv2.calibrateCamera on OpenCV's corners.
Both single-threaded (cv2.setNumThreads(1); ours has no threads). Each measurement is the median of
--repeat runs. Sets: OpenCV's left and right 9x6 sample photos, the rendered Table 2 (8x5) and barrel
(9x6) sets of tools/fixtures/calibration.py.

Run from the workspace root after `cargo build --release -p touchdown`:
  .peers-venv/bin/python bench/calibration/run_bench.py [--touchdown target/release/touchdown] [--repeat 5]
Prints a Markdown table (paste into bench/RESULTS.md, section "## Calibration").
"""
import argparse
import glob
import json
import os
import statistics
import subprocess
import tempfile
import time

import cv2
import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
DATA = os.path.join(ROOT, "crates", "vision", "tests", "data", "chessboard")
CRIT = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_COUNT, 30, 0.001)

SETS = [
    ("OpenCV left (13 photos)", sorted(glob.glob(os.path.join(DATA, "real", "left", "*.jpg"))), 9, 6, 0.025),
    ("OpenCV right (13 photos)", sorted(glob.glob(os.path.join(DATA, "real", "right", "*.jpg"))), 9, 6, 0.025),
    ("rendered Table 2 camera (16 views)", sorted(glob.glob(os.path.join(DATA, "synthetic", "table2", "*.png"))), 8, 5, 0.2),
    ("rendered barrel camera (14 views)", sorted(glob.glob(os.path.join(DATA, "synthetic", "barrel", "*.png"))), 9, 6, 0.025),
]


def opencv_run(paths, cols, rows, square):
    imgs = [cv2.imread(p, cv2.IMREAD_GRAYSCALE) for p in paths]
    t0 = time.perf_counter()
    corners = []
    for im in imgs:
        ok, c = cv2.findChessboardCorners(im, (cols, rows))
        if ok:
            corners.append(cv2.cornerSubPix(im, c, (5, 5), (-1, -1), CRIT))
    t_det = time.perf_counter() - t0
    obj = np.zeros((cols * rows, 3), np.float32)
    obj[:, :2] = np.mgrid[0:cols, 0:rows].T.reshape(-1, 2) * square
    size = (imgs[0].shape[1], imgs[0].shape[0])
    t0 = time.perf_counter()
    rms, K, d, _, _ = cv2.calibrateCamera([obj] * len(corners), corners, size, None, None)
    t_cal = time.perf_counter() - t0
    return t_det * 1e3, t_cal * 1e3, len(corners), rms, K, d.ravel()


def ours_run(exe, paths, cols, rows, square):
    with tempfile.TemporaryDirectory() as tmp:
        out = subprocess.run([exe, "calibrate", "--cols", str(cols), "--rows", str(rows), "--square", str(square),
                              "--json", "-o", os.path.join(tmp, "cam.yaml")] + paths,
                             capture_output=True, text=True, check=True)
    s = json.loads(out.stdout)
    return s["detection_ms"], s["calibration_ms"], len(s["views"]), s["rms_px"], s


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--touchdown", default=os.path.join(ROOT, "target", "release", "touchdown"))
    ap.add_argument("--repeat", type=int, default=5)
    a = ap.parse_args()
    cv2.setNumThreads(1)
    print(f"OpenCV {cv2.__version__}, 1 thread; median of {a.repeat} runs; times exclude image decoding\n")
    print("| set | views found (ours / OpenCV) | detection ms/image (ours / OpenCV) | calibration ms (ours / OpenCV) "
          "| fx (ours / OpenCV) | fy | cx | cy | RMS px (ours / OpenCV) |")
    print("|---|---|---|---|---|---|---|---|---|")
    for name, paths, cols, rows, square in SETS:
        cv = [opencv_run(paths, cols, rows, square) for _ in range(a.repeat)]
        us = [ours_run(a.touchdown, paths, cols, rows, square) for _ in range(a.repeat)]
        n = len(paths)
        cv_det = statistics.median(r[0] for r in cv) / n
        cv_cal = statistics.median(r[1] for r in cv)
        us_det = statistics.median(r[0] for r in us) / n
        us_cal = statistics.median(r[1] for r in us)
        _, _, cv_n, cv_rms, K, _ = cv[0]
        _, _, us_n, us_rms, s = us[0]
        print(f"| {name} | {us_n} / {cv_n} | {us_det:.2f} / {cv_det:.2f} | {us_cal:.1f} / {cv_cal:.1f} "
              f"| {s['fx']:.3f} / {K[0, 0]:.3f} | {s['fy']:.3f} / {K[1, 1]:.3f} | {s['cx']:.3f} / {K[0, 2]:.3f} "
              f"| {s['cy']:.3f} / {K[1, 2]:.3f} | {us_rms:.4f} / {cv_rms:.4f} |")


if __name__ == "__main__":
    main()
