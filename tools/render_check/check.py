#!/usr/bin/env python3
"""Independent verification of the simulated camera (`touchdown sim snapshot`) with OpenCV.

What it does
  Renders frames at 40+ vehicle poses (heights 2-30 m, horizontal offsets, any yaw, roll/pitch up
  to 30 deg) with the default camera (640x480, HFOV 95 deg, no distortion) and with the paper's
  Table 2 camera (distorted), through the `touchdown` binary, and checks:

  (a) geometry: the truth file's `marker_corners_px` equal cv2.projectPoints of the marker
      corners, with the frame chain built HERE from DESIGN.md's conventions (ZYX Euler body->NED,
      socket<-camera [[0,0,1],[1,0,0],[0,1,0]], body<-gimbal pitch -90 deg and (0,0,0.1) m, marker
      x East / y North), within 1e-6 px; and that the truth camera is the camera asked for.
  (b) appearance: OpenCV's ArucoDetector (CORNER_REFINE_SUBPIX) on our noise-free frames and on an
      independent reference rendering of the same marker pose: OpenCV's own generateImageMarker
      image (256 px per cell) on a white quiet zone over a plain background, mapped into the image
      by remapping every pixel of an 8x-supersampled grid through the true camera (distortion
      inverted with cv2.undistortPoints and tight criteria) onto the marker plane, box-averaged 8x8 in linear
      albedo, then through the same exposure and gamma as the truth file states. OpenCV must
      detect the marker in every frame where it is fully visible (all corners >= 5 px inside the
      image, as OpenCV drops candidates within 3 px of the border, and its white quiet zone inside
      the image by >= 3 px too: OpenCV misses a marker whose quiet zone is cut by the image border,
      on the reference as on ours) and >= 20 px on its shortest side, and wherever it detects the
      marker on the reference frame;
      for markers > 40 px its corner error against the truth on our frames must be within
      0.05 px (median) and 0.1 px (max) of its error on the reference frames.

Run (from the workspace root, after `cargo build`):
  .peers-venv/bin/python tools/render_check/check.py --touchdown target/debug/touchdown --out /tmp/render_check
Exit status 0 = all checks passed; the summary JSON is printed on stdout and written to OUT/summary.json.
"""

import argparse
import json
import math
import os
import subprocess
import sys

import cv2
import numpy as np

SUPERSAMPLE = 8
PX_PER_CELL = 256
TABLE2 = dict(fx=293.35, fy=293.31, cx=319.64, cy=239.64, dist=[16.44e-4, 35.89e-4, 6.35e-4, -6.35e-4, 100.7e-4])
W, H = 640, 480
MARKER_M = 1.0
QUIET_M = 0.25
BACKGROUND_ALBEDO = 0.2


def rot_x(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def rot_y(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def rot_z(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def camera_from_marker(pose):
    """(R, t) with p_camera = R p_marker + t, from DESIGN.md's conventions."""
    n, e, d, roll, pitch, yaw = pose
    r_nb = rot_z(math.radians(yaw)) @ rot_y(math.radians(pitch)) @ rot_x(math.radians(roll))
    t_nb = np.array([n, e, d])
    r_zc = np.array([[0, 0, 1], [1, 0, 0], [0, 1, 0]], dtype=float)  # socket <- camera
    r_bg = rot_y(-math.pi / 2)  # body <- gimbal (gimbal <- socket = identity)
    t_bg = np.array([0.0, 0.0, 0.1])
    r_nc = r_nb @ r_bg @ r_zc
    t_nc = t_nb + r_nb @ t_bg
    r_nt = np.array([[0, 1, 0], [1, 0, 0], [0, 0, -1]], dtype=float)  # marker x=E, y=N, z=up
    r_cn = r_nc.T
    return r_cn @ r_nt, -r_cn @ t_nc


def marker_object_points(s=MARKER_M):
    h = s / 2
    return np.array([[-h, h, 0], [h, h, 0], [h, -h, 0], [-h, -h, 0]], dtype=float)


def camera_matrix(cam):
    return np.array([[cam["fx"], 0, cam["cx"]], [0, cam["fy"], cam["cy"]], [0, 0, 1]], dtype=float)


def expected_camera(kind):
    if kind == "table2":
        return dict(TABLE2)
    f = W / 2 / math.tan(math.radians(95) / 2)
    return dict(fx=f, fy=f, cx=(W - 1) / 2, cy=(H - 1) / 2, dist=[0.0] * 5)


def project(pose, cam, side_m=MARKER_M):
    r, t = camera_from_marker(pose)
    obj = marker_object_points(side_m)
    depth = (obj @ r.T + t)[:, 2]
    rvec, _ = cv2.Rodrigues(r)
    px, _ = cv2.projectPoints(obj, rvec, t, camera_matrix(cam), np.array(cam["dist"], dtype=float))
    return px.reshape(4, 2), depth


def fully_visible(pose, cam):
    px, depth = project(pose, cam)
    qz, qdepth = project(pose, cam, MARKER_M + 2 * QUIET_M)
    return bool(np.all(depth > 0) and np.all(qdepth > 0)
                and np.all(px[:, 0] >= 5) and np.all(px[:, 0] <= W - 6) and np.all(px[:, 1] >= 5) and np.all(px[:, 1] <= H - 6)
                and np.all(qz[:, 0] >= 3) and np.all(qz[:, 0] <= W - 4) and np.all(qz[:, 1] >= 3) and np.all(qz[:, 1] <= H - 4))


def corners_inside(pose, cam):
    px, depth = project(pose, cam)
    return bool(np.all(depth > 0) and np.all(px[:, 0] >= 5) and np.all(px[:, 0] <= W - 6) and np.all(px[:, 1] >= 5)
                and np.all(px[:, 1] <= H - 6))


def poses(rng, count_visible, count_other, cam):
    """Random poses with the marker fully visible (and some that are not), deterministic."""
    out_vis, out_other = [], []
    heights = [2, 2.5, 3, 4, 5, 6, 8, 10, 12, 15, 20, 25, 30]
    while len(out_vis) < count_visible or len(out_other) < count_other:
        h = heights[(len(out_vis) + len(out_other)) % len(heights)] * rng.uniform(0.95, 1.05)
        roll, pitch = rng.uniform(-30, 30), rng.uniform(-30, 30)
        yaw = rng.uniform(-180, 180)
        # put the marker somewhere in the field of view: offset the vehicle against the tilt
        off = h * rng.uniform(-0.5, 0.5, size=2)
        pose = [float(off[0]), float(off[1]), -float(h), float(roll), float(pitch), float(yaw)]
        px, depth = project(pose, cam)
        inside = fully_visible(pose, cam)
        if inside and len(out_vis) < count_visible:
            out_vis.append(pose)
        elif not inside and np.all(depth > 0) and len(out_other) < count_other:
            out_other.append(pose)
    return out_vis + out_other


def write_config(path, kind, noise):
    lines = ["[camera]"]
    if not noise:
        lines += ["shot_noise = false", "read_noise_e = 0.0"]
    if kind == "table2":
        c = TABLE2
        lines += ["[camera.intrinsics]", f"fx = {c['fx']!r}", f"fy = {c['fy']!r}", f"cx = {c['cx']!r}", f"cy = {c['cy']!r}",
                  "dist = [" + ", ".join(repr(x) for x in c["dist"]) + "]"]
    with open(path, "w") as f:
        f.write("\n".join(lines) + "\n")


class Reference:
    """The independent reference renderer (module docstring, (b))."""

    def __init__(self, cam):
        d = cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_5X5_1000)
        cells = d.markerSize + 2
        side = cells * PX_PER_CELL
        marker = cv2.aruco.generateImageMarker(d, 68, side)
        q = int(round(QUIET_M / MARKER_M * cells * PX_PER_CELL))
        canvas = np.full((side + 2 * q, side + 2 * q), 255, np.uint8)
        canvas[q:q + side, q:q + side] = marker
        self.canvas_u8 = canvas
        self.m_per_px = MARKER_M / side
        self.canvas_m = canvas.shape[0] * self.m_per_px
        s = SUPERSAMPLE
        k = camera_matrix(cam)
        dist = np.array(cam["dist"], dtype=float)
        crit = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 100, 1e-14)
        # float32 is ample: 6e-8 in normalised units is 2e-5 px
        self.xn = np.empty((H * s, W * s), np.float32)
        self.yn = np.empty((H * s, W * s), np.float32)
        xs = np.arange(W * s, dtype=np.float64)
        for row in range(H * s):
            # hi-res pixel centre X is low-res coordinate (X + 0.5)/S - 0.5
            u = (xs + 0.5) / s - 0.5
            v = np.full_like(u, (row + 0.5) / s - 0.5)
            if np.any(dist != 0):
                pts = np.stack([u, v], axis=1).reshape(-1, 1, 2)
                norm = cv2.undistortPoints(pts, k, dist, R=np.eye(3), P=np.eye(3), criteria=crit).reshape(-1, 2)
                self.xn[row], self.yn[row] = norm[:, 0], norm[:, 1]
            else:
                self.xn[row], self.yn[row] = (u - cam["cx"]) / cam["fx"], (v - cam["cy"]) / cam["fy"]

    def render(self, pose, albedo_black, albedo_white, exposure, gamma):
        r, t = camera_from_marker(pose)
        m = np.column_stack([r[:, 0], r[:, 1], t])  # marker plane (x, y, 1) -> camera ray
        # canvas pixel (i, j) centre -> marker (x, y): x = -L/2 + (i + 0.5) m, y = L/2 - (j + 0.5) m
        mp = self.m_per_px
        a = np.array([[mp, 0, -self.canvas_m / 2 + mp / 2], [0, -mp, self.canvas_m / 2 - mp / 2], [0, 0, 1]])
        g = (np.linalg.inv(a) @ np.linalg.inv(m)).astype(np.float32)
        x, y = self.xn, self.yn
        den = g[2, 0] * x + g[2, 1] * y + g[2, 2]
        # the ray meets the plane in front of the camera where the plane point's depth is positive:
        # homogeneous scale of M^-1 ray has the sign of 1/depth
        mx = (g[0, 0] * x + g[0, 1] * y + g[0, 2]) / den
        my = (g[1, 0] * x + g[1, 1] * y + g[1, 2]) / den
        behind = den <= 0
        mx[behind] = -1e6
        my[behind] = -1e6
        del den, behind
        albedo = albedo_black + (albedo_white - albedo_black) * (self.canvas_u8.astype(np.float32) / 255.0)
        hi = cv2.remap(albedo, mx, my, cv2.INTER_LINEAR,
                       borderMode=cv2.BORDER_CONSTANT, borderValue=BACKGROUND_ALBEDO)
        s = SUPERSAMPLE
        lo = hi.reshape(H, s, W, s).mean(axis=(1, 3), dtype=np.float64)
        v = np.clip(exposure * lo, 0, 1)
        return np.round(255 * v ** (1 / gamma)).astype(np.uint8)


def detect(detector, img):
    corners, ids, _ = detector.detectMarkers(img)
    if ids is None:
        return None
    for c, i in zip(corners, ids.ravel()):
        if i == 68:
            return c.reshape(4, 2).astype(float)
    return None


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--touchdown", required=True, help="path of the touchdown binary")
    ap.add_argument("--out", required=True, help="working directory for frames and the summary")
    ap.add_argument("--per-camera", type=int, default=18, help="fully visible poses per camera (default 18)")
    args = ap.parse_args()
    os.makedirs(args.out, exist_ok=True)
    rng = np.random.default_rng(20220513)
    params = cv2.aruco.DetectorParameters()
    params.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_SUBPIX
    detector = cv2.aruco.ArucoDetector(cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_5X5_1000), params)

    failures = []
    geometry_worst = 0.0
    frames = 0
    rows = []
    for kind in ["default", "table2"]:
        cam = expected_camera(kind)
        cfg = os.path.join(args.out, f"{kind}.toml")
        write_config(cfg, kind, noise=False)
        ref = Reference(cam)
        for k, pose in enumerate(poses(rng, args.per_camera, 4, cam)):
            frames += 1
            stem = os.path.join(args.out, f"{kind}_{k:02d}")
            pose_arg = ",".join(repr(x) for x in pose)
            cmd = [args.touchdown, "sim", "snapshot", f"--pose={pose_arg}", "--config", cfg, "--seed", str(k),
                   "-o", stem + ".png", "--truth", stem + ".json"]
            run = subprocess.run(cmd, capture_output=True, text=True)
            if run.returncode != 0:
                failures.append(f"{stem}: snapshot failed: {run.stderr.strip()}")
                continue
            with open(stem + ".json") as f:
                truth = json.load(f)
            # (a) camera and geometry
            tc = truth["camera"]
            for key in ["fx", "fy", "cx", "cy"]:
                if abs(tc[key] - cam[key]) > 1e-9:
                    failures.append(f"{stem}: truth camera {key} = {tc[key]} but {cam[key]} was asked for")
            if tc["dist"] != cam["dist"] or (tc["width"], tc["height"]) != (W, H):
                failures.append(f"{stem}: truth camera dist/size {tc['dist']} {tc['width']}x{tc['height']} differ")
            px, depth = project(pose, cam)
            if truth["marker_corners_px"] is None:
                failures.append(f"{stem}: no truth corners although every corner is in front")
                continue
            err = float(np.max(np.abs(np.array(truth["marker_corners_px"]) - px)))
            geometry_worst = max(geometry_worst, err)
            if err > 1e-6:
                failures.append(f"{stem}: truth corners differ from cv2.projectPoints by {err:.3e} px")
            # (b) detection
            inside = fully_visible(pose, cam)
            side = float(min(np.linalg.norm(px[i] - px[(i + 1) % 4]) for i in range(4)))
            if not corners_inside(pose, cam):
                continue
            ours = cv2.imread(stem + ".png", cv2.IMREAD_GRAYSCALE)
            ph = truth["photometry"]
            reference = ref.render(pose, ph["black_albedo"], ph["white_albedo"], ph["exposure_scale"], ph["gamma"])
            cv2.imwrite(stem + "_ref.png", reference)
            d_ours, d_ref = detect(detector, ours), detect(detector, reference)
            row = dict(frame=os.path.basename(stem), camera=kind, pose=pose, side_px=side, fully_visible=inside,
                       detected=d_ours is not None, detected_ref=d_ref is not None)
            if d_ours is not None:
                row["err_px"] = np.linalg.norm(d_ours - px, axis=1).tolist()
            if d_ref is not None:
                row["err_ref_px"] = np.linalg.norm(d_ref - px, axis=1).tolist()
            rows.append(row)
            if inside and side >= 20 and d_ours is None:
                failures.append(f"{stem}: OpenCV did not detect the marker ({side:.1f} px, fully visible)")
            if d_ref is not None and d_ours is None:
                failures.append(f"{stem}: OpenCV detects the marker on the reference frame but not on ours")
            if inside and side >= 20 and d_ref is None:
                print(f"note: OpenCV missed the marker on the reference frame {stem}_ref.png", file=sys.stderr)

    big = [r for r in rows if r["side_px"] > 40 and "err_px" in r and "err_ref_px" in r]
    ours = np.array([e for r in big for e in r["err_px"]])
    refs = np.array([e for r in big for e in r["err_ref_px"]])
    stats = {}
    if len(big) < 10:
        failures.append(f"only {len(big)} frames with markers > 40 px detected in both renderings (need >= 10)")
    else:
        stats = dict(frames=len(big), median_ours=float(np.median(ours)), median_ref=float(np.median(refs)),
                     max_ours=float(ours.max()), max_ref=float(refs.max()), mean_ours=float(ours.mean()),
                     mean_ref=float(refs.mean()))
        if abs(stats["median_ours"] - stats["median_ref"]) > 0.05:
            failures.append(f"median corner error {stats['median_ours']:.3f} px vs reference {stats['median_ref']:.3f} px")
        if abs(stats["max_ours"] - stats["max_ref"]) > 0.1:
            failures.append(f"max corner error {stats['max_ours']:.3f} px vs reference {stats['max_ref']:.3f} px")
    summary = dict(frames=frames, geometry_max_error_px=geometry_worst, detection_frames=len(rows),
                   detected=sum(r["detected"] for r in rows), detected_ref=sum(r["detected_ref"] for r in rows),
                   corner_error=stats, failures=failures, rows=rows)
    with open(os.path.join(args.out, "summary.json"), "w") as f:
        json.dump(summary, f, indent=1)
    brief = {k: v for k, v in summary.items() if k != "rows"}
    print(json.dumps(brief, indent=1))
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
