#!/usr/bin/env python3
"""Camera calibration of npr-ar vs OpenCV's calibrateCamera.

Makes synthetic views of a 6x4 tag36h11 board through a known lens
(`npr-ar bench --calibration --export DIR`: fx 612, fy 608, cx 327.5,
cy 233, k1 -0.21, k2 0.09, p1 0.0012, p2 -0.0008; sensor noise), runs
`npr-ar calibrate` on them, then OpenCV twice: `cv2.calibrateCamera`
(default flags: k1 k2 p1 p2 k3) on the very corners npr-ar detected, and
end to end with OpenCV's own AprilTag detector (cv2.aruco,
DICT_APRILTAG_36h11, AprilTag corner refinement). Also reads npr-ar's YAML
back with cv2.FileStorage. Prints intrinsics, errors against the truth,
RMS and solve time side by side.
Needs: python3 with opencv (4.6+) and numpy (not needed by the tests).
Usage: scripts/compare-opencv-calibration.py [VIEWS] [DIR]
"""
import json, os, subprocess, sys, time

import cv2
import numpy as np

views = int(sys.argv[1]) if len(sys.argv) > 1 else 20
out = sys.argv[2] if len(sys.argv) > 2 else "target/calibration-views"
root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
exe = os.path.join(root, "target", "release", "npr-ar")
bench = subprocess.run([exe, "bench", "--calibration", "--frames", str(views), "--export", out, "--force"],
                       check=True, capture_output=True, text=True).stdout
print(bench.strip())
yaml, points = os.path.join(out, "npr-ar.yaml"), os.path.join(out, "points.json")
t0 = time.time()
run = subprocess.run([exe, "calibrate", "--board", os.path.join(out, "board.toml"), os.path.join(out, "views"),
                      "-o", yaml, "--points", points, "--force"], check=True, capture_output=True, text=True)
wall = time.time() - t0
truth = json.load(open(os.path.join(out, "truth.json")))
data = json.load(open(points))
W, H = data["image_width"], data["image_height"]

fs = cv2.FileStorage(yaml, cv2.FILE_STORAGE_READ)
K_ours = fs.getNode("camera_matrix").mat()
d_ours = fs.getNode("distortion_coefficients").mat().ravel()
rms_ours = fs.getNode("avg_reprojection_error").real()
assert int(fs.getNode("image_width").real()) == W and int(fs.getNode("image_height").real()) == H
assert np.allclose(K_ours.ravel(), data["npr_ar"]["camera_matrix"], rtol=1e-9), "YAML and JSON disagree"
print(f"cv2.FileStorage reads {yaml}: camera_matrix, distortion_coefficients, image size, RMS")

obj = [np.array(v["object"], np.float32) for v in data["views"]]
img = [np.array(v["image"], np.float32).reshape(-1, 1, 2) for v in data["views"]]
t0 = time.time()
rms_cv, K_cv, d_cv, _, _ = cv2.calibrateCamera(obj, img, (W, H), None, None)
ms_cv = (time.time() - t0) * 1e3
d_cv = d_cv.ravel()

# OpenCV end to end: its own AprilTag detection on the same pictures.
board = {}
for line in open(os.path.join(out, "board.toml")):
    line = line.split("#")[0].strip()
    if "=" in line:
        k, v = [s.strip() for s in line.split("=", 1)]
        board[k] = v.strip('"')
cols, rows, first = int(board["columns"]), int(board["rows"]), int(board.get("first_id", 0))
size, gap = float(board["tag_size_mm"]) / 1e3, float(board["spacing_mm"]) / 1e3
pitch = size + gap
def tag_corners(i):
    c, r = i % cols, i // cols
    cx, cy = (c - (cols - 1) / 2) * pitch, ((rows - 1) / 2 - r) * pitch
    h = size / 2
    return [[cx - h, cy + h, 0], [cx + h, cy + h, 0], [cx + h, cy - h, 0], [cx - h, cy - h, 0]]
# OpenCV 4.6 (Debian 12): the legacy API; its DetectorParameters() without
# _create() is uninitialised and crashes.
params = cv2.aruco.DetectorParameters_create()
params.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_APRILTAG
dictionary = cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_APRILTAG_36h11)
obj2, img2, found = [], [], 0
for v in truth["views"]:
    g = cv2.imread(os.path.join(out, "views", v["frame"]), cv2.IMREAD_GRAYSCALE)
    corners, ids, _ = cv2.aruco.detectMarkers(g, dictionary, parameters=params)
    o, p = [], []
    if ids is not None:
        for c, i in zip(corners, ids.ravel()):
            if first <= i < first + cols * rows:
                o += tag_corners(i - first)
                # aruco's AprilTag dictionaries start a tag's corners at the
                # AprilTag library's bottom-right (measured: a turn of 180
                # degrees against it, and against npr-ar).
                p += np.roll(c.reshape(4, 2), 2, axis=0).tolist()
    found += len(o) // 4
    if len(o) >= 8:
        obj2.append(np.array(o, np.float32))
        img2.append(np.array(p, np.float32).reshape(-1, 1, 2))
rms_cv2, K_cv2, d_cv2, _, _ = cv2.calibrateCamera(obj2, img2, (W, H), None, None)
d_cv2 = d_cv2.ravel()

# Corner offsets between the two detectors on the tags both found.
offsets = []
for v, o2, p2 in zip(data["views"], obj2, img2):
    ours = {tuple(np.round(np.array(v["object"][i:i + 4]).mean(0), 6)): np.array(v["image"][i:i + 4])
            for i in range(0, len(v["object"]), 4)}
    for i in range(0, len(o2), 4):
        key = tuple(np.round(o2[i:i + 4].astype(np.float64).mean(0), 6))
        if key in ours:
            offsets.append(p2[i:i + 4].reshape(4, 2) - ours[key])
off = np.concatenate(offsets) if offsets else np.zeros((1, 2))

Kt = np.array(truth["camera_matrix"]).reshape(3, 3)
dt = np.array(truth["distortion_coefficients"])
ours_tags = sum(len(v["object"]) for v in data["views"]) // 4
def row(name, K, d, rms, extra):
    e = [100 * (K[0, 0] - Kt[0, 0]) / Kt[0, 0], 100 * (K[1, 1] - Kt[1, 1]) / Kt[1, 1],
         100 * (K[0, 2] - Kt[0, 2]) / Kt[0, 2], 100 * (K[1, 2] - Kt[1, 2]) / Kt[1, 2]]
    print(f"{name:34} fx {K[0,0]:8.2f} ({e[0]:+.3f}%) fy {K[1,1]:8.2f} ({e[1]:+.3f}%) "
          f"cx {K[0,2]:7.2f} ({e[2]:+.3f}%) cy {K[1,2]:7.2f} ({e[3]:+.3f}%) "
          f"k1 {d[0]:+.4f} k2 {d[1]:+.4f}  RMS {rms:.3f} px  {extra}")
print(f"\n{len(data['views'])} views, {W}x{H}; truth fx {Kt[0,0]} fy {Kt[1,1]} cx {Kt[0,2]} cy {Kt[1,2]} k1 {dt[0]} k2 {dt[1]}")
row("npr-ar (detect + calibrate)", K_ours, d_ours, rms_ours,
    f"{ours_tags} tags; solve {data['npr_ar']['solve_ms']:.0f} ms, whole command {wall:.2f} s")
row("cv2.calibrateCamera, same corners", K_cv, d_cv, rms_cv, f"solve {ms_cv:.0f} ms")
row("OpenCV end to end (aruco AprilTag)", K_cv2, d_cv2, rms_cv2, f"{found} tags")
print(f"aruco corners minus npr-ar's: median ({np.median(off[:, 0]):+.3f}, {np.median(off[:, 1]):+.3f}) px, "
      f"median distance {np.median(np.linalg.norm(off, axis=1)):.3f} px")
diff = np.abs(np.array([K_ours[0, 0], K_ours[1, 1], K_ours[0, 2], K_ours[1, 2]]) -
              np.array([K_cv[0, 0], K_cv[1, 1], K_cv[0, 2], K_cv[1, 2]]))
print(f"npr-ar vs cv2 on the same corners: |fx, fy, cx, cy| differ by {', '.join(f'{x:.4f}' for x in diff)} px; "
      f"RMS {rms_ours:.4f} vs {rms_cv:.4f} px")
