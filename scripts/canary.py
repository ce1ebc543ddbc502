#!/usr/bin/python3
"""Machine-speed canary to quote beside absolute timings: OpenCV's 3x3 box
blur on a 640x480 RGBA frame, one thread, median of 200 runs. These VMs
swing 3-10x in speed; a time is only comparable with another measured
beside the same canary value.

Needs: apt-get install python3-opencv (not needed by the tests).
Usage: scripts/canary.py
"""
import time

import cv2
import numpy as np

cv2.setNumThreads(1)
img = np.random.default_rng(1).integers(0, 256, (480, 640, 4), dtype=np.uint8)
for _ in range(20):
    cv2.blur(img, (3, 3))
times = []
for _ in range(200):
    t = time.perf_counter()
    cv2.blur(img, (3, 3))
    times.append(time.perf_counter() - t)
times.sort()
print(f"canary: OpenCV {cv2.__version__} 3x3 blur, 640x480 RGBA, one thread: "
      f"{times[len(times) // 2] * 1e3:.3f} ms (median of 200)")
