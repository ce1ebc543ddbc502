#!/usr/bin/env python3
"""npr-ar's edge-aware filters vs OpenCV's on the same frame and machine.

Times, in one run: OpenCV's 3x3 blur (the machine-speed canary),
cv2.bilateralFilter (13 taps across, as our sigma_d = 3),
cv2.stylization (its edge-preserving abstraction) and cv2.xphoto.oilPainting
(the nearest OpenCV has to a Kuwahara filter) on a demo frame, next to the
GPU time of npr-ar's bilateral and kuwahara iterations and of the
abstraction and comic styles' steps from `npr-ar bench --json` (GPU
timestamps, filters only); halftone, hatching and xdog have no OpenCV
counterpart and are listed alone (xdog and hatching also flow-guided,
`flow = "tensor"`). OpenCV runs with its
default threads, as lavapipe uses every core.
Needs python3-opencv (apt) and a release build. Usage:
scripts/compare-opencv-filters.py [WxH]
"""
import json, os, subprocess, sys, tempfile, time

import cv2
import numpy as np

size = sys.argv[1] if len(sys.argv) > 1 else "640x480"
w, h = map(int, size.split("x"))
root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
exe = os.path.join(root, "target", "release", "npr-ar")


def median_ms(f, n):
    t = []
    for _ in range(n):
        t0 = time.perf_counter()
        f()
        t.append((time.perf_counter() - t0) * 1e3)
    return sorted(t)[len(t) // 2]


with tempfile.TemporaryDirectory() as tmp:
    style = os.path.join(tmp, "none.toml")
    open(style, "w").write('name = "none"\n')
    subprocess.run([exe, "stylize", "demo", "--style", style, "-o", os.path.join(tmp, "%04d.png"), "--quiet"],
                   check=True)
    img = cv2.resize(cv2.imread(os.path.join(tmp, "0010.png")), (w, h))
    rows = []
    runs = [("bilateral", "1"), ("bilateral", "2"), ("bilateral", "3"), ("dog", "1"), ("quantize", "1"),
            ("kuwahara", "1"), ("halftone", "1"), ("hatching", "1"), ("xdog", "1"),
            ("xdog:flow=tensor", "1"), ("hatching:flow=tensor", "1")]
    for filters, iterations in runs:
        out = os.path.join(tmp, "b.json")
        subprocess.run([exe, "bench", "--sizes", size, "--filters", filters, "--iterations", iterations,
                        "--path", "compute", "--frames", "10", "--json", out, "--force"],
                       check=True, capture_output=True)
        r = [x for x in json.load(open(out))["results"] if x["filter"] == filters][0]
        rows.append((filters, int(iterations), r["gpu_ms_filters"]))
    # The abstraction style as shipped: its bilateral block at half resolution.
    out = os.path.join(tmp, "p.json")
    subprocess.run([exe, "bench", "--pyramid", "--sizes", size, "--frames", "5", "--json", out, "--force"],
                   check=True, capture_output=True)
    shipped = [x for x in json.load(open(out))["pyramid"] if x["case"] == "abstraction"][0]["scaled_ms"]

canary = median_ms(lambda: cv2.blur(img, (3, 3)), 200)
cv_bilateral = median_ms(lambda: cv2.bilateralFilter(img, 13, 25, 3), 20)
cv_stylization = median_ms(lambda: cv2.stylization(img), 5)
cv_oil = median_ms(lambda: cv2.xphoto.oilPainting(img, 7, 1), 3)
ours = {(f, i): ms for f, i, ms in rows}
abstraction = ours[("bilateral", 3)] + ours[("dog", 1)] + ours[("quantize", 1)]
comic = ours[("bilateral", 2)] + ours[("quantize", 1)] + ours[("dog", 1)] + ours[("halftone", 1)]
print(f"frame {size}; canary cv2.blur 3x3: {canary:.2f} ms (OpenCV {cv2.__version__}, {cv2.getNumThreads()} threads)")
print(f"bilateral, one iteration:  npr-ar {ours[('bilateral', 1)]:8.2f} ms   cv2.bilateralFilter {cv_bilateral:8.2f} ms"
      f"   ratio {ours[('bilateral', 1)] / cv_bilateral:.2f}")
print(f"abstraction, full res:     npr-ar {abstraction:8.2f} ms   cv2.stylization     {cv_stylization:8.2f} ms"
      f"   ratio {abstraction / cv_stylization:.2f}")
print(f"abstraction as shipped:    npr-ar {shipped:8.2f} ms   cv2.stylization     {cv_stylization:8.2f} ms"
      f"   ratio {shipped / cv_stylization:.2f}   (bilateral x3 at scale 0.5)")
print(f"kuwahara, one iteration:   npr-ar {ours[('kuwahara', 1)]:8.2f} ms   cv2.xphoto.oilPainting {cv_oil:8.2f} ms"
      f"   ratio {ours[('kuwahara', 1)] / cv_oil:.2f}")
print(f"comic style (no temporal): npr-ar {comic:8.2f} ms")
for f in ["halftone", "hatching", "hatching:flow=tensor", "xdog", "xdog:flow=tensor"]:
    print(f"{f + ', one iteration:':27}npr-ar {ours[(f, 1)]:8.2f} ms")
print("(npr-ar: GPU timestamps of the filter passes on this machine's Vulkan device; ratio < 1: npr-ar faster)")
