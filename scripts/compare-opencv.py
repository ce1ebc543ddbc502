#!/usr/bin/env python3
"""Marker detection of npr-ar vs OpenCV's ArUco detector on the same frames.

Writes synthetic frames with exact ground truth through
`npr-ar bench --tracking --export DIR`, then runs OpenCV's detector
(DICT_APRILTAG_36h11, sub-pixel corner refinement, one thread) on them.
Needs: pip install opencv-python-headless numpy (not needed by the tests).
Usage: scripts/compare-opencv.py [FRAMES] [DIR]
"""
import json, os, subprocess, sys, time

import cv2
import numpy as np

frames = int(sys.argv[1]) if len(sys.argv) > 1 else 400
out = sys.argv[2] if len(sys.argv) > 2 else "target/tracking-frames"
root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
exe = os.path.join(root, "target", "release", "npr-ar")
print(subprocess.run([exe, "bench", "--tracking", "--frames", str(frames), "--export", out, "--force"],
                     check=True, capture_output=True, text=True).stdout)

cv2.setNumThreads(1)
params = cv2.aruco.DetectorParameters()
params.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_SUBPIX
detector = cv2.aruco.ArucoDetector(cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_APRILTAG_36h11), params)
truth = json.load(open(os.path.join(out, "truth.json")))
found, errors, times, shifts = 0, [], [], {}
for t in truth:
    img = cv2.imread(os.path.join(out, t["frame"]), cv2.IMREAD_GRAYSCALE)
    t0 = time.perf_counter()
    corners, ids, _ = detector.detectMarkers(img)
    times.append((time.perf_counter() - t0) * 1e3)
    if ids is None:
        continue
    for c, i in zip(corners, ids.flatten()):
        if int(i) == t["id"]:
            found += 1
            # Pixel centres at integers in both. OpenCV's first corner for
            # the AprilTag dictionaries is not the tag's top-left, so compare
            # at the best cyclic shift and report which shift that was.
            truth_c = np.array(t["corners"])
            errs = [float(np.mean(np.linalg.norm(np.roll(c[0], -k, axis=0) - truth_c, axis=1))) for k in range(4)]
            k = int(np.argmin(errs))
            shifts[k] = shifts.get(k, 0) + 1
            errors.append(errs[k])
            break
false_pos = 0
free = sorted(os.listdir(os.path.join(out, "free")))
for f in free:
    _, ids, _ = detector.detectMarkers(cv2.imread(os.path.join(out, "free", f), cv2.IMREAD_GRAYSCALE))
    false_pos += 0 if ids is None else len(ids)
print(f"OpenCV {cv2.__version__} ArUco (DICT_APRILTAG_36h11, subpixel), same frames, one thread")
print(f"  detected:              {found}/{len(truth)} ({100.0 * found / len(truth):.1f}%)")
print(f"  false positives:       {false_pos} on {len(free)} marker-free frames")
print(f"  ms per frame:          median {np.median(times):.2f}")
print(f"  corner error px:       median {np.median(errors):.3f} (at the best corner shift; shifts seen: {shifts})")
