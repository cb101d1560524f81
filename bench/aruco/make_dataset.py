#!/usr/bin/env python3
"""ArUco detection benchmark dataset: synthetic 640x480 frames with exact ground-truth corners.

Makes (in OUT, default out/aruco_bench/, gitignored):
  - 500 "scene" frames: textured, cluttered backgrounds (multi-scale noise, rectangles, lines,
    discs, fake marker-like squares with random bits), 1-3 markers of one dictionary per frame
    (5X5_1000 mostly, also 4X4_50, 6X6_250, 7X7_100, APRILTAG_36h11), sides 12-400 px,
    tilt up to 60 deg, any in-plane rotation, white quiet zone of one cell, then an illumination
    gradient, Gaussian blur sigma 0-2 px (0 for a third of the frames) and noise sigma 0-10 grey levels;
  - 200 marker-free cluttered frames (same clutter, including the fake marker-like squares);
  - 20 "clean" frames: one 5X5_1000 marker of 80-200 px on a plain light background, no blur, no noise
    (the 0.85 ms OpenCV figure of the issue is for this kind of frame);
  - index.json: per frame the file, dictionary, blur, noise and each marker's id and corners
    (TL, TR, BR, BL of the marker's outer black border, OpenCV pixel-centre convention).

Exactness: each marker is cv2.aruco.generateImageMarker output (32 px per cell) with a white
quiet zone, warped by the homography that sends its outer corners to the chosen positions onto a
4x supersampled canvas (value and coverage), box-averaged down to 640x480 (INTER_AREA) and
composited over the background. The corner of a pixel-edge point at 4x maps to 1x by
p = (p4 + 0.5) / 4 - 0.5, so the ground truth is exact up to the 1/4-px supersampling of
the edge coverage (a sub-0.01 px effect on the edge's centroid).

Rerun:  .peers-venv/bin/python bench/aruco/make_dataset.py [--out out/aruco_bench] [--seed 1]
Needs: the peers venv (cv2 with aruco, numpy).
"""
import argparse
import json
import math
import os
import sys

import cv2
import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from common import BUCKETS, DICTS, H, W  # noqa: E402

SS = 4
DICT_WEIGHTS = [0.6, 0.1, 0.1, 0.1, 0.1]
CELL_HI = 32  # px per cell of the high-resolution marker image


def background(rng, fake_markers=True):
    """Cluttered texture in [0, 255] float32."""
    img = np.zeros((H, W), np.float32)
    base = rng.uniform(60, 190)
    img += base
    for scale, amp in [(4, 40), (16, 25), (64, 15), (160, 10)]:
        small = rng.normal(0, 1, (H // scale + 2, W // scale + 2)).astype(np.float32)
        img += amp * cv2.resize(small, (W + 2 * scale, H + 2 * scale), interpolation=cv2.INTER_CUBIC)[scale:scale + H, scale:scale + W]
    for _ in range(rng.integers(5, 25)):  # rectangles, some rotated
        c = (float(rng.uniform(0, W)), float(rng.uniform(0, H)))
        s = (float(rng.uniform(5, 120)), float(rng.uniform(5, 120)))
        box = cv2.boxPoints((c, s, float(rng.uniform(0, 90)))).astype(np.int32)
        cv2.fillConvexPoly(img, box, float(rng.uniform(0, 255)), lineType=cv2.LINE_AA)
    for _ in range(rng.integers(3, 15)):  # lines
        p = tuple(int(v) for v in rng.uniform(0, [W, H]))
        q = tuple(int(v) for v in rng.uniform(0, [W, H]))
        cv2.line(img, p, q, float(rng.uniform(0, 255)), int(rng.integers(1, 6)), lineType=cv2.LINE_AA)
    for _ in range(rng.integers(2, 10)):  # discs
        p = tuple(int(v) for v in rng.uniform(0, [W, H]))
        cv2.circle(img, p, int(rng.integers(3, 40)), float(rng.uniform(0, 255)), -1, lineType=cv2.LINE_AA)
    if fake_markers:  # black squares with random white cells in a white frame: marker-like, no valid code
        for _ in range(rng.integers(1, 6)):
            n = int(rng.integers(4, 8))
            cells = np.zeros((n + 2, n + 2), np.float32)
            cells[1:-1, 1:-1] = rng.integers(0, 2, (n, n)) * 255
            pad = np.pad(cells, 1, constant_values=255)
            side = float(rng.uniform(15, 120))
            hi = cv2.resize(pad, None, fx=16, fy=16, interpolation=cv2.INTER_NEAREST)
            ang = rng.uniform(0, 2 * math.pi)
            cx, cy = rng.uniform(side, W - side), rng.uniform(side, H - side)
            k = side / (n + 2) * (n + 4) / hi.shape[0]
            ca, sa = math.cos(ang) * k, math.sin(ang) * k
            m = np.array([[ca, -sa, 0], [sa, ca, 0]], np.float32)
            m[:, 2] = [cx, cy] - m[:, :2] @ np.array([hi.shape[1] / 2, hi.shape[0] / 2], np.float32)
            warped = cv2.warpAffine(hi, m, (W, H), flags=cv2.INTER_AREA, borderValue=-1)
            mask = warped >= 0
            img[mask] = warped[mask]
    return img


def marker_quad(rng, side, tilt, margin=6):
    """Outer corners of a square of roughly `side` px seen tilted by `tilt` rad, random rotation and
    position, all inside the frame with `margin` px to spare (None if it does not fit)."""
    f = 600.0
    z = 10.0
    half = side / f * z / 2
    rot = rng.uniform(0, 2 * math.pi)
    axis = rng.uniform(0, math.pi)
    pts3 = np.array([[-half, -half, 0], [half, -half, 0], [half, half, 0], [-half, half, 0]])
    cr, sr = math.cos(rot), math.sin(rot)
    rz = np.array([[cr, -sr, 0], [sr, cr, 0], [0, 0, 1]])
    ca, sa = math.cos(axis), math.sin(axis)
    u = np.array([ca, sa, 0.0])
    kx = np.array([[0, -u[2], u[1]], [u[2], 0, -u[0]], [-u[1], u[0], 0]])
    rt = np.eye(3) + math.sin(tilt) * kx + (1 - math.cos(tilt)) * kx @ kx
    p = (rt @ rz @ pts3.T).T + [0, 0, z]
    uv = f * p[:, :2] / p[:, 2:3]
    uv -= uv.mean(axis=0)
    span = uv.max(axis=0) - uv.min(axis=0)
    if span[0] + 2 * margin > W or span[1] + 2 * margin > H:
        return None
    lo = -uv.min(axis=0) + margin
    hi = np.array([W, H]) - uv.max(axis=0) - margin
    c = rng.uniform(lo, hi)
    quad = uv + c
    # clockwise on screen (TL, TR, BR, BL of the marker seen from the front)
    d1, d2 = quad[1] - quad[0], quad[2] - quad[0]
    if d1[0] * d2[1] - d1[1] * d2[0] < 0:
        return None
    return quad


def composite_marker(img, dictionary, n_bits, mid, quad):
    """Draws marker `mid` with outer corners `quad` (1x px, pixel-centre convention) onto img."""
    side_hi = (n_bits + 2) * CELL_HI
    mk = cv2.aruco.generateImageMarker(dictionary, mid, side_hi, borderBits=1).astype(np.float32)
    q = CELL_HI  # one cell of quiet zone
    src = np.pad(mk, q, constant_values=255.0)
    # source: outer edge of the black border at pixel edges q-0.5 and q+side-0.5
    a, b = q - 0.5, q + side_hi - 0.5
    src_pts = np.array([[a, a], [b, a], [b, b], [a, b]], np.float32)
    dst_hi = ((quad + 0.5) * SS - 0.5).astype(np.float32)
    hmat = cv2.getPerspectiveTransform(src_pts, dst_hi)
    val = cv2.warpPerspective(src, hmat, (W * SS, H * SS), flags=cv2.INTER_LINEAR, borderValue=0)
    cov = cv2.warpPerspective(np.ones_like(src), hmat, (W * SS, H * SS), flags=cv2.INTER_LINEAR, borderValue=0)
    val = cv2.resize(val, (W, H), interpolation=cv2.INTER_AREA)
    cov = cv2.resize(cov, (W, H), interpolation=cv2.INTER_AREA)
    img[:] = img * (1 - cov) + val


def finish(rng, img, blur, noise, gradient=True):
    if gradient:
        gx, gy = rng.uniform(-1, 1, 2)
        yy, xx = np.mgrid[0:H, 0:W].astype(np.float32)
        ramp = 1.0 + rng.uniform(0.1, 0.45) * (gx * (xx / W - 0.5) + gy * (yy / H - 0.5)) * 2
        img = img * ramp + rng.uniform(-25, 25)
    if blur > 0:
        img = cv2.GaussianBlur(img, (0, 0), blur)
    if noise > 0:
        img = img + rng.normal(0, noise, img.shape)
    return np.clip(np.round(img), 0, 255).astype(np.uint8)


def log_uniform(rng, lo, hi):
    return float(math.exp(rng.uniform(math.log(lo), math.log(hi))))


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", default="out/aruco_bench")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--scenes", type=int, default=500)
    ap.add_argument("--empty", type=int, default=200)
    ap.add_argument("--clean", type=int, default=20)
    args = ap.parse_args()
    rng = np.random.default_rng(args.seed)
    os.makedirs(args.out, exist_ok=True)
    frames = []
    names = list(DICTS)
    # side buckets are sampled evenly so each holds enough markers
    buckets = BUCKETS
    for i in range(args.scenes):
        dname = names[rng.choice(len(names), p=DICT_WEIGHTS)]
        d = cv2.aruco.getPredefinedDictionary(DICTS[dname])
        n_bits = d.markerSize
        img = background(rng)
        count = int(rng.integers(1, 4))
        placed = []
        for _ in range(count):
            for _attempt in range(30):
                lo, hi = buckets[int(rng.integers(0, len(buckets)))]
                side = log_uniform(rng, lo, hi)
                tilt = float(rng.uniform(0, math.radians(60)))
                quad = marker_quad(rng, side, tilt)
                if quad is None:
                    continue
                # keep quiet zones apart: centre distance > sum of radii
                c, r = quad.mean(axis=0), np.linalg.norm(quad - quad.mean(axis=0), axis=1).max() * 1.5
                if all(np.linalg.norm(c - pc) > r + pr for pc, pr in [(p["c"], p["r"]) for p in placed]):
                    mid = int(rng.integers(0, d.bytesList.shape[0]))
                    if any(p["id"] == mid for p in placed):
                        continue
                    composite_marker(img, d, n_bits, mid, quad)
                    sides = [float(np.linalg.norm(quad[(k + 1) % 4] - quad[k])) for k in range(4)]
                    placed.append({"id": mid, "corners": quad.tolist(), "side_px": float(np.mean(sides)),
                                   "tilt_deg": math.degrees(tilt), "c": c, "r": r})
                    break
        blur = 0.0 if rng.uniform() < 1 / 3 else float(rng.uniform(0.3, 2.0))
        noise = float(rng.uniform(0, 10))
        out = finish(rng, img, blur, noise)
        fn = f"scene_{i:04d}.png"
        cv2.imwrite(os.path.join(args.out, fn), out)
        frames.append({"file": fn, "kind": "scene", "dict": dname, "blur_px": blur, "noise": noise,
                       "markers": [{k: v for k, v in p.items() if k not in ("c", "r")} for p in placed]})
    for i in range(args.empty):
        img = background(rng)
        blur = 0.0 if rng.uniform() < 1 / 3 else float(rng.uniform(0.3, 2.0))
        noise = float(rng.uniform(0, 10))
        out = finish(rng, img, blur, noise)
        fn = f"empty_{i:04d}.png"
        cv2.imwrite(os.path.join(args.out, fn), out)
        frames.append({"file": fn, "kind": "empty", "dict": "5x5_1000", "blur_px": blur, "noise": noise, "markers": []})
    d = cv2.aruco.getPredefinedDictionary(DICTS["5x5_1000"])
    for i in range(args.clean):
        img = np.full((H, W), float(rng.uniform(150, 230)), np.float32)
        quad = None
        while quad is None:
            quad = marker_quad(rng, log_uniform(rng, 80, 200), 0.0)
        mid = int(rng.integers(0, 1000))
        composite_marker(img, d, 5, mid, quad)
        out = finish(rng, img, 0.0, 0.0, gradient=False)
        fn = f"clean_{i:04d}.png"
        cv2.imwrite(os.path.join(args.out, fn), out)
        sides = [float(np.linalg.norm(quad[(k + 1) % 4] - quad[k])) for k in range(4)]
        frames.append({"file": fn, "kind": "clean", "dict": "5x5_1000", "blur_px": 0.0, "noise": 0.0,
                       "markers": [{"id": mid, "corners": quad.tolist(), "side_px": float(np.mean(sides)), "tilt_deg": 0.0}]})
    with open(os.path.join(args.out, "index.json"), "w") as f:
        json.dump({"generator": "bench/aruco/make_dataset.py", "seed": args.seed, "frames": frames}, f)
    print(f"wrote {len(frames)} frames to {args.out}")


if __name__ == "__main__":
    main()
