#!/usr/bin/env python3
"""npr-ar's edge-aware filters vs OpenCV's on the same frame and machine.

Times, in one run: OpenCV's 3x3 blur (the machine-speed canary),
cv2.bilateralFilter (13 taps across, as our sigma_d = 3),
cv2.stylization (its edge-preserving abstraction) and cv2.xphoto.oilPainting
(the nearest OpenCV has to a Kuwahara filter) on a demo frame, next to the
GPU time of npr-ar's bilateral and kuwahara iterations and of the
abstraction and comic styles' steps from `npr-ar bench --json` (GPU
timestamps, filters only). cv2.ximgproc's edge-aware smoothers sit beside
bilateral: jointBilateralFilter guided by the image itself (the
bilateral filter again; OpenCV's weigh RGB distances, npr-ar's Lab ones)
and the domain transform (dtFilter, the algorithm cv2.stylization
smooths with; different and faster). dog, xdog and quantize have no
single OpenCV call but are the same arithmetic built from OpenCV's float
Lab conversion and GaussianBlur with numpy: those are timed too, and both
outputs for the same frame (npr-ar's from `npr-ar stylize`) are compared
with the same formulas in float64 (exact CIE Lab): PSNR and the share of
pixels more than 2 levels off. (OpenCV's float Lab is table-interpolated,
a few tenths of L off, which quantize's steep tanh step amplifies.)
halftone and hatching have no counterpart and are listed alone (xdog and hatching also
flow-guided, `flow = "tensor"`). OpenCV runs with its default threads, as
lavapipe uses every core.
Needs python3-opencv (apt) and a release build. Usage:
scripts/compare-opencv-filters.py [WxH]
"""
import json, math, os, subprocess, sys, tempfile, time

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


def lab_of(img):
    """OpenCV's float Lab (sRGB companding, D65), as npr-ar's."""
    return cv2.cvtColor(img.astype(np.float32) * (1.0 / 255.0), cv2.COLOR_BGR2Lab)


# CIE Lab in float64 from the sRGB definitions, for checking both outputs.
M_XYZ = np.array([[0.4124564, 0.3575761, 0.1804375], [0.2126729, 0.7151522, 0.0721750],
                  [0.0193339, 0.1191920, 0.9503041]])
WHITE = np.array([0.95047, 1.0, 1.08883])


def exact_lab(img):
    c = img[:, :, ::-1].astype(np.float64) / 255.0
    lin = np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)
    t = lin @ M_XYZ.T / WHITE
    f = np.where(t > (6 / 29) ** 3, np.cbrt(t), t / (3 * (6 / 29) ** 2) + 4 / 29)
    return np.stack([116 * f[..., 1] - 16, 500 * (f[..., 0] - f[..., 1]), 200 * (f[..., 1] - f[..., 2])], -1)


def exact_bgr(lab):
    fy = (lab[..., 0] + 16) / 116
    f = np.stack([fy + lab[..., 1] / 500, fy, fy - lab[..., 2] / 200], -1)
    t = np.where(f > 6 / 29, f ** 3, 3 * (6 / 29) ** 2 * (f - 4 / 29)) * WHITE
    lin = np.clip(t @ np.linalg.inv(M_XYZ).T, 0, 1)
    c = np.where(lin <= 0.0031308, 12.92 * lin, 1.055 * lin ** (1 / 2.4) - 0.055)
    return np.clip(np.floor(c * 255 + 0.5), 0, 255)[:, :, ::-1]


def gauss(x, sigma, r):
    return cv2.GaussianBlur(x, (2 * r + 1, 2 * r + 1), sigma, borderType=cv2.BORDER_REPLICATE)


def cv_dog(img, xdog, exact=False, sigma=1.0, k=1.6, tau=None, eps=None, phi=None):
    """npr-ar's dog / xdog (defaults from its registry), ink over the image."""
    tau = tau if tau is not None else (20.0 if xdog else 0.98)
    eps = eps if eps is not None else (0.4 if xdog else 0.0)
    phi = phi if phi is not None else (6.0 if xdog else 100.0)
    lum = (exact_lab(img) if exact else lab_of(img))[:, :, 0] * 0.01
    r = min(math.ceil(3.0 * k * sigma), 16)
    g1, g2 = gauss(lum, sigma, r), gauss(lum, k * sigma, r)
    s = (1.0 + tau) * g1 - tau * g2 if xdog else g1 - tau * g2
    ink = np.where(s >= eps, 1.0, 1.0 + np.tanh(phi * (s - eps))).astype(np.float32)
    return np.clip(img.astype(np.float32) * ink[:, :, None] + 0.5, 0, 255).astype(np.uint8)


def cv_quantize(img, exact=False, bins=8.0, phi_q=3.0):
    lab = exact_lab(img) if exact else lab_of(img)
    lum = lab[:, :, 0].copy()
    dq = 100.0 / bins
    nearest = np.floor(lum / dq + 0.5) * dq
    lab[:, :, 0] = nearest + 0.5 * dq * np.tanh(phi_q * (lum - nearest))
    if exact:
        return exact_bgr(lab).astype(np.uint8)
    rgb = cv2.cvtColor(lab, cv2.COLOR_Lab2BGR)
    return np.clip(rgb * 255.0 + 0.5, 0, 255).astype(np.uint8)


def agreement(a, b):
    d = np.abs(a.astype(np.int32) - b.astype(np.int32))
    mse = float(np.mean(d.astype(np.float64) ** 2))
    psnr = 10 * math.log10(255.0 ** 2 / max(mse, 1e-12))
    return psnr, float(np.mean(d.max(axis=2) > 2)) * 100


with tempfile.TemporaryDirectory() as tmp:
    style = os.path.join(tmp, "none.toml")
    open(style, "w").write('name = "none"\n')
    subprocess.run([exe, "stylize", "demo", "--style", style, "-o", os.path.join(tmp, "%04d.png"), "--quiet"],
                   check=True)
    img = cv2.resize(cv2.imread(os.path.join(tmp, "0010.png")), (w, h))
    # npr-ar's own output of each same-arithmetic filter on this frame.
    frame = os.path.join(tmp, "frame.png")
    cv2.imwrite(frame, img)
    ours_out = {}
    for f in ["dog", "xdog", "quantize"]:
        st = os.path.join(tmp, f + ".toml")
        open(st, "w").write(f'name = "{f}"\n[[pre]]\nfilter = "{f}"\n')
        out_png = os.path.join(tmp, f + ".png")
        subprocess.run([exe, "stylize", frame, "--style", st, "-o", out_png, "--quiet"], check=True)
        ours_out[f] = cv2.imread(out_png)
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
cv_joint = median_ms(lambda: cv2.ximgproc.jointBilateralFilter(img, img, 13, 25, 3), 20)
cv_dt = median_ms(lambda: cv2.ximgproc.dtFilter(img, img, 3, 25, mode=cv2.ximgproc.DTF_NC, numIters=3), 20)
cv_same = {
    "dog": (median_ms(lambda: cv_dog(img, False), 10), cv_dog(img, False), cv_dog(img, False, True)),
    "xdog": (median_ms(lambda: cv_dog(img, True), 10), cv_dog(img, True), cv_dog(img, True, True)),
    "quantize": (median_ms(lambda: cv_quantize(img), 10), cv_quantize(img), cv_quantize(img, True)),
}
ours = {(f, i): ms for f, i, ms in rows}
abstraction = ours[("bilateral", 3)] + ours[("dog", 1)] + ours[("quantize", 1)]
comic = ours[("bilateral", 2)] + ours[("quantize", 1)] + ours[("dog", 1)] + ours[("halftone", 1)]
print(f"frame {size}; canary cv2.blur 3x3: {canary:.2f} ms (OpenCV {cv2.__version__}, {cv2.getNumThreads()} threads)")
print(f"bilateral, one iteration:  npr-ar {ours[('bilateral', 1)]:8.2f} ms   cv2.bilateralFilter {cv_bilateral:8.2f} ms"
      f"   ratio {ours[('bilateral', 1)] / cv_bilateral:.2f}")
print(f"  cv2.ximgproc.jointBilateralFilter guided by the image itself {cv_joint:8.2f} ms   ratio {ours[('bilateral', 1)] / cv_joint:.2f}")
print(f"  cv2.ximgproc.dtFilter (domain transform, 3 iterations; another algorithm) {cv_dt:8.2f} ms")
for f in ["dog", "xdog", "quantize"]:
    ms, out, exact = cv_same[f]
    print(f"{f + ', one iteration:':27}npr-ar {ours[(f, 1)]:8.2f} ms   OpenCV Lab + GaussianBlur + numpy {ms:8.2f} ms"
          f"   ratio {ours[(f, 1)] / ms:.2f}")
    for who, o in [("npr-ar", ours_out[f]), ("OpenCV", out)]:
        psnr, off = agreement(o, exact)
        print(f"  {who} against the float64 formulas: {psnr:.1f} dB, {off:.2f}% of pixels > 2 levels off")
print(f"abstraction, full res:     npr-ar {abstraction:8.2f} ms   cv2.stylization     {cv_stylization:8.2f} ms"
      f"   ratio {abstraction / cv_stylization:.2f}")
print(f"abstraction as shipped:    npr-ar {shipped:8.2f} ms   cv2.stylization     {cv_stylization:8.2f} ms"
      f"   ratio {shipped / cv_stylization:.2f}   (bilateral x3 at scale 0.5)")
print(f"kuwahara, one iteration:   npr-ar {ours[('kuwahara', 1)]:8.2f} ms   cv2.xphoto.oilPainting {cv_oil:8.2f} ms"
      f"   ratio {ours[('kuwahara', 1)] / cv_oil:.2f}")
print(f"comic style (no temporal): npr-ar {comic:8.2f} ms")
for f in ["halftone", "hatching", "hatching:flow=tensor", "xdog:flow=tensor"]:
    print(f"{f + ', one iteration:':37}npr-ar {ours[(f, 1)]:8.2f} ms")
print("(npr-ar: GPU timestamps of the filter passes on this machine's Vulkan device; ratio < 1: npr-ar faster)")
