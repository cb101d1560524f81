#!/usr/bin/env python3
"""Side-by-side ArUco benchmark: touchdown vs OpenCV ArucoDetector on the same files, one run.

Reads the dataset written by make_dataset.py (index.json with exact corners), runs
  - touchdown:  `touchdown detect --json --dict D [--refine subpix|none] FILES...` (per dictionary group;
                 elapsed_ms is measured inside the process on the decoded image: detection only);
  - OpenCV 5.x: cv2.aruco.ArucoDetector.detectMarkers with cv2.setNumThreads(1), CORNER_REFINE_NONE
                 (default) and CORNER_REFINE_SUBPIX; timed with perf_counter around detectMarkers only,
on every frame. Both get the same timing protocol per frame: one warm-up call, then --cpu-repeat
timed calls; the frame's thread CPU time is the median of those calls (OpenCV: time.thread_time_ns
around each detectMarkers; touchdown: `touchdown detect --repeat N --timing`, the thread CPU time of
each detection from /proc/thread-self/schedstat), its wall time the fastest; over the alternating
rounds each frame keeps its lowest figures. CPU time is the fair measure on a loaded machine.
Then it writes the "## ArUco detection" section of bench/RESULTS.md (other sections are
kept) and the raw figures to bench/aruco/results.json.

A ground-truth marker is found when a detection with its id has all four corners within
max(2 px, 10 % of the side) of the truth; any other detection is a false positive.

Rerun:  .peers-venv/bin/python bench/aruco/run_bench.py [--data out/aruco_bench] [--touchdown target/release/touchdown]
(build first: cargo build --release -p touchdown)
"""
import argparse
import collections
import json
import os
import platform
import re
import subprocess
import sys
import time

import cv2
import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from common import BUCKETS, DICTS, H, W  # noqa: E402



def run_opencv(frames, data, refine, cpu_repeat):
    cv2.setNumThreads(1)
    out = {}
    dets = {}
    for name, code in DICTS.items():
        p = cv2.aruco.DetectorParameters()
        p.cornerRefinementMethod = refine
        dets[name] = cv2.aruco.ArucoDetector(cv2.aruco.getPredefinedDictionary(code), p)
    for fr in frames:
        img = cv2.imread(os.path.join(data, fr["file"]), cv2.IMREAD_GRAYSCALE)
        det = dets[fr["dict"]]
        det.detectMarkers(img)  # warm-up of this frame's allocations, as touchdown's detector reuses buffers
        walls, cpus = [], []
        for _ in range(cpu_repeat):
            c0 = time.thread_time_ns()
            t0 = time.perf_counter()
            corners, ids, _ = det.detectMarkers(img)
            walls.append((time.perf_counter() - t0) * 1e3)
            cpus.append((time.thread_time_ns() - c0) * 1e-6)
        ms = [] if ids is None else [{"id": int(i), "corners": c[0].astype(float).tolist()} for c, i in zip(corners, ids.ravel())]
        out[fr["file"]] = {"markers": ms, "elapsed_ms": min(walls), "cpu_ms": float(np.median(cpus))}
    return out


def run_touchdown(frames, data, exe, refine, cpu_repeat):
    """Detections, wall time (fastest run) and thread CPU time (median of the timed runs) per frame
    from `touchdown detect --json --repeat 1+cpu_repeat --timing`: the first detection of each frame
    is the warm-up, as OpenCV's."""
    out = {}
    groups = collections.defaultdict(list)
    for fr in frames:
        groups[(fr["kind"], fr["dict"])].append(fr["file"])
    for (kind, d), files in groups.items():
        paths = [os.path.join(data, f) for f in files]
        for chunk in range(0, len(paths), 200):
            res = subprocess.run([exe, "detect", "--json", "--dict", d, "--refine", refine, "--repeat",
                                  str(1 + cpu_repeat), "--timing"] + paths[chunk:chunk + 200],
                                 capture_output=True, text=True)
            if res.returncode != 0:
                sys.exit(f"touchdown failed: {res.stderr}")
            for line in res.stdout.splitlines():
                rec = json.loads(line)
                f = os.path.basename(rec["image"])
                out[f] = {"markers": rec["markers"], "elapsed_ms": rec["elapsed_ms"],
                          "cpu_ms": float(np.median(rec["thread_cpu_ms"][1:]))}
    return out


def bucket_of(side):
    for lo, hi in BUCKETS:
        if lo <= side < hi:
            return f"{lo}-{hi}"
    return f"{BUCKETS[0][0]}-{BUCKETS[0][1]}" if side < BUCKETS[0][0] else f"{BUCKETS[-1][0]}-{BUCKETS[-1][1]}"


def evaluate(frames, res):
    found = collections.Counter()
    total = collections.Counter()
    fp_scene = fp_empty = 0
    err_all, err_sharp, err_blur = [], [], []
    err_bucket = collections.defaultdict(list)
    times = collections.defaultdict(list)
    cpus = collections.defaultdict(list)
    for fr in frames:
        r = res[fr["file"]]
        times[fr["kind"]].append(r["elapsed_ms"])
        cpus[fr["kind"]].append(r["cpu_ms"])
        used = set()
        for m in fr["markers"]:
            b = bucket_of(m["side_px"])
            total[b] += 1
            g = np.array(m["corners"])
            tol = max(2.0, 0.1 * m["side_px"])
            for k, d in enumerate(r["markers"]):
                if k in used or d["id"] != m["id"]:
                    continue
                e = np.linalg.norm(np.array(d["corners"]) - g, axis=1)
                if e.max() <= tol:
                    used.add(k)
                    found[b] += 1
                    err_all.extend(e.tolist())
                    err_bucket[b].extend(e.tolist())
                    (err_sharp if fr["blur_px"] == 0 else err_blur).extend(e.tolist())
                    break
        fps = len(r["markers"]) - len(used)
        if fr["kind"] == "empty":
            fp_empty += fps
        else:
            fp_scene += fps
    q = lambda v, p: float(np.percentile(v, p)) if len(v) else float("nan")
    return {
        "recall": {b: (found[b], total[b]) for b in sorted(total, key=lambda s: int(s.split("-")[0]))},
        "recall_all": (sum(found.values()), sum(total.values())),
        "fp_scene": fp_scene,
        "fp_empty": fp_empty,
        "err": {k: (q(v, 50), q(v, 95), len(v)) for k, v in [("all", err_all), ("unblurred", err_sharp), ("blurred", err_blur)]},
        "err_bucket": {b: (q(v, 50), q(v, 95)) for b, v in err_bucket.items()},
        "time": {k: (q(v, 50), q(v, 95), len(v)) for k, v in times.items()},
        # thread CPU time per frame (each frame's median over its timed calls): mean, median, p95
        "cpu_mean": {k: float(np.mean(v)) for k, v in cpus.items()},
        "cpu_median": {k: q(v, 50) for k, v in cpus.items()},
        "cpu_p95": {k: q(v, 95) for k, v in cpus.items()},
    }


def fmt_recall(ev, b):
    f, t = ev["recall"].get(b, (0, 0))
    return f"{f / t:.3f} ({f}/{t})" if t else "–"


def write_results(path, text):
    old = open(path).read() if os.path.exists(path) else "# Benchmark results\n\nMeasured on this project's machine; each section is written by the script it names.\n"
    pat = re.compile(r"^## ArUco detection\n.*?(?=^## |\Z)", re.S | re.M)
    if pat.search(old):
        new = pat.sub(lambda _: text, old)
    else:
        new = old.rstrip("\n") + "\n\n" + text
    with open(path, "w") as f:
        f.write(new)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--data", default="out/aruco_bench")
    ap.add_argument("--touchdown", default="target/release/touchdown")
    ap.add_argument("--results", default="bench/RESULTS.md")
    ap.add_argument("--json-out", default="bench/aruco/results.json")
    ap.add_argument("--rounds", type=int, default=2, help="alternating timing rounds; per-frame minimum is kept")
    ap.add_argument("--cpu-repeat", type=int, default=3, help="timed calls per frame after the warm-up (median kept)")
    ap.add_argument("--only", default="", help="comma-separated substrings of detector names to run (development runs; "
                    "with it nothing is written unless --results/--json-out are given explicitly)")
    args = ap.parse_args()
    idx = json.load(open(os.path.join(args.data, "index.json")))
    frames = idx["frames"]
    makers = {
        "touchdown (edge refinement)": lambda: run_touchdown(frames, args.data, args.touchdown, "subpix", args.cpu_repeat),
        "touchdown (no refinement)": lambda: run_touchdown(frames, args.data, args.touchdown, "none", args.cpu_repeat),
        "OpenCV default (NONE)": lambda: run_opencv(frames, args.data, cv2.aruco.CORNER_REFINE_NONE, args.cpu_repeat),
        "OpenCV SUBPIX": lambda: run_opencv(frames, args.data, cv2.aruco.CORNER_REFINE_SUBPIX, args.cpu_repeat),
    }
    if args.only:
        keep = [k for k in makers if any(s.strip() and s.strip() in k for s in args.only.split(","))]
        makers = {k: makers[k] for k in keep}
    # The machine is shared: the detectors run in alternating rounds and each frame keeps its
    # fastest time over the rounds (detections are identical between rounds: both are deterministic).
    runs = {}
    for _ in range(args.rounds):
        for k, make in makers.items():
            r = make()
            if k not in runs:
                runs[k] = r
            else:
                for f, v in r.items():
                    runs[k][f]["elapsed_ms"] = min(runs[k][f]["elapsed_ms"], v["elapsed_ms"])
                    runs[k][f]["cpu_ms"] = min(runs[k][f]["cpu_ms"], v["cpu_ms"])
    evs = {k: evaluate(frames, v) for k, v in runs.items()}
    if args.only:
        for k, ev in evs.items():
            print(k, json.dumps({x: ev[x] for x in ("recall", "recall_all", "fp_scene", "fp_empty", "err", "time", "cpu_mean",
                                                     "cpu_median")}))
        return
    n_scene = sum(f["kind"] == "scene" for f in frames)
    n_empty = sum(f["kind"] == "empty" for f in frames)
    n_clean = sum(f["kind"] == "clean" for f in frames)
    lines = ["## ArUco detection", "",
             f"Written by `bench/aruco/run_bench.py` on {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}, dataset "
             f"`bench/aruco/make_dataset.py --seed {idx['seed']}`: {n_scene} cluttered 640×480 scenes with 1–3 markers "
             f"(5X5_1000 mostly, also 4X4_50, 6X6_250, 7X7_100, APRILTAG_36h11; 12–400 px, tilt ≤ 60°, blur σ ≤ 2 px on two "
             f"thirds, noise σ ≤ 10, illumination gradients, marker-like distractors), {n_empty} marker-free cluttered "
             f"frames, {n_clean} clean single-marker frames. OpenCV {cv2.__version__}, `cv2.setNumThreads(1)`; touchdown "
             f"single-threaded release build. Machine: {platform.machine()}, {os.cpu_count()} cores shared with other "
             f"jobs during the run (load average {os.getloadavg()[0]:.1f} at the end): each detector ran {args.rounds} times in "
             "alternating rounds and each frame keeps its fastest time. A marker is found when a "
             "detection with its id has every corner within max(2 px, 10 % of the side) of the truth.", "",
             "### Recall per marker side (px)", "",
             "| detector | " + " | ".join(f"{lo}–{hi}" for lo, hi in BUCKETS) + " | all |",
             "|---|" + "---|" * (len(BUCKETS) + 1)]
    for k, ev in evs.items():
        fa, ta = ev["recall_all"]
        lines.append(f"| {k} | " + " | ".join(fmt_recall(ev, f"{lo}-{hi}") for lo, hi in BUCKETS) + f" | {fa / ta:.3f} ({fa}/{ta}) |")
    lines += ["", "### False positives, corner error against ground truth (px), time per frame (ms)", "",
              "| detector | false pos. (scenes / marker-free) | corner err. median / p95, unblurred | blurred | all | time median / p95, scenes | marker-free | clean single marker |",
              "|---|---|---|---|---|---|---|---|"]
    for k, ev in evs.items():
        e, t = ev["err"], ev["time"]
        f2 = lambda x: f"{x[0]:.3f} / {x[1]:.3f}"
        g2 = lambda x: f"{x[0]:.2f} / {x[1]:.2f}"
        lines.append(f"| {k} | {ev['fp_scene']} / {ev['fp_empty']} | {f2(e['unblurred'])} | {f2(e['blurred'])} | {f2(e['all'])} | "
                     f"{g2(t['scene'])} | {g2(t['empty'])} | {g2(t['clean'])} |")
    lines += ["", "Corner error median / p95 per side bucket (px):", "",
              "| detector | " + " | ".join(f"{lo}–{hi}" for lo, hi in BUCKETS) + " |", "|---|" + "---|" * len(BUCKETS)]
    for k, ev in evs.items():
        lines.append(f"| {k} | " + " | ".join(
            (lambda v: f"{v[0]:.3f} / {v[1]:.3f}" if v else "–")(ev["err_bucket"].get(f"{lo}-{hi}")) for lo, hi in BUCKETS) + " |")
    lines += ["", "### CPU time per frame (ms, thread CPU time: what the detector costs, whatever the load)", "",
              "Wall time on a shared, loaded machine penalises the longer calls (a 7 ms call is preempted far more "
              f"often than a 2 ms one), so the ratio below is taken on CPU time. Each frame: a warm-up call, then "
              f"{args.cpu_repeat} timed calls, the frame's figure is their median (lowest over the rounds). OpenCV: "
              "`time.thread_time_ns()` around each `detectMarkers`; touchdown: `touchdown detect --repeat "
              f"{1 + args.cpu_repeat} --timing`, the thread CPU time of each detection (/proc/thread-self/schedstat "
              "after a yield, ≈ 1–2 µs of the clock's own cost included, as Python's calls are in OpenCV's).", "",
              "| detector | scenes median / p95 | marker-free median / p95 | clean median / p95 | scenes mean | marker-free mean | clean mean |",
              "|---|---|---|---|---|---|---|"]
    for k, ev in evs.items():
        cm, cd, cp = ev["cpu_mean"], ev["cpu_median"], ev["cpu_p95"]
        g = lambda d, kind: f"{d[kind]:.3f}" if kind in d else "–"
        lines.append(f"| {k} | {g(cd, 'scene')} / {g(cp, 'scene')} | {g(cd, 'empty')} / {g(cp, 'empty')} | "
                     f"{g(cd, 'clean')} / {g(cp, 'clean')} | {g(cm, 'scene')} | {g(cm, 'empty')} | {g(cm, 'clean')} |")
    ours, cvt = evs["touchdown (edge refinement)"], evs["OpenCV default (NONE)"]
    ratio = lambda key: ", ".join(f"{kind} {ours[key][kind] / cvt[key][kind]:.3f}×" for kind in ("scene", "empty", "clean")
                                  if kind in ours[key])
    lines += ["", "CPU-time ratio touchdown (edge refinement) / OpenCV default, per-frame medians: " + ratio("cpu_median") +
              "; means: " + ratio("cpu_mean") + ". Wall-time ratio (medians, load-biased): " + ", ".join(
        f"{kind} {ours['time'][kind][0] / cvt['time'][kind][0]:.2f}×" for kind in ("scene", "empty", "clean")
        if kind in ours["time"]) + ".", ""]
    text = "\n".join(lines) + "\n"
    write_results(args.results, text)
    with open(args.json_out, "w") as f:
        json.dump({"evaluations": evs}, f, indent=1)
    print(text)


if __name__ == "__main__":
    main()
