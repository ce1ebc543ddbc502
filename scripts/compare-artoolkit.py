#!/usr/bin/env python3
"""Template-marker detection of npr-ar vs ARToolKit 5 on the same frames.

Writes synthetic frames with exact ground truth through
`npr-ar bench --templates --export DIR` (a hiro-style letters pattern made
by the project, 20-200 px, tilt up to 65 degrees, blur, noise, lighting
gradients, JPEG 60-95; marker-free frames with distractors), then runs
ARToolKit 5 itself on them: npm @ar-js-org/artoolkit5-js (its emscripten
build) under node, installed into target/artoolkit on first use, with its
default fixed threshold (100) and with its Otsu auto-threshold. A marker
counts as found when the pattern is reported with its corners in the right
order within 3 px (mean; ARToolKit's corners shifted by its half-pixel
convention, measured as the median offset). Detection rate by marker side,
false positives, median corner error and ms per frame, side by side.
Needs: node, npm, python3 with opencv and numpy (not needed by the tests).
Usage: scripts/compare-artoolkit.py [FRAMES] [DIR]
"""
import json, os, subprocess, sys

import cv2
import numpy as np

frames = int(sys.argv[1]) if len(sys.argv) > 1 else 200
out = sys.argv[2] if len(sys.argv) > 2 else "target/template-frames"
root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
exe = os.path.join(root, "target", "release", "npr-ar")
atk = os.path.join(root, "target", "artoolkit")
if not os.path.exists(os.path.join(atk, "node_modules", "@ar-js-org", "artoolkit5-js")):
    os.makedirs(atk, exist_ok=True)
    subprocess.run(["npm", "install", "--prefix", atk, "@ar-js-org/artoolkit5-js@0.3.2"], check=True)
ours_text = subprocess.run([exe, "bench", "--templates", "--frames", str(frames), "--export", out, "--force"],
                           check=True, capture_output=True, text=True).stdout
truth = json.load(open(os.path.join(out, "truth.json")))
free = sorted(os.listdir(os.path.join(out, "free")))
names = [t["frame"] for t in truth] + [os.path.join("free", f) for f in free]
W, H = 640, 480
with open(os.path.join(out, "all.rgba"), "wb") as f:
    for n in names:
        img = cv2.cvtColor(cv2.imread(os.path.join(out, n)), cv2.COLOR_BGR2RGBA)
        f.write(img.tobytes())

js = r"""
const fs = require('fs');
const lib = require(process.argv[2] + '/node_modules/@ar-js-org/artoolkit5-js');
const ARController = lib.ARController || lib.default.ARController;
const [W, H] = [640, 480];
function cameraParam() {
  // Version 1 ARParam, big-endian: size, 3x4 matrix (60 degree horizontal
  // field of view, as the frames were made), no distortion.
  const b = Buffer.alloc(136);
  b.writeInt32BE(W, 0); b.writeInt32BE(H, 4);
  const f = 0.5 * W / Math.tan(30 * Math.PI / 180);
  [f, 0, (W - 1) / 2, 0, 0, f, (H - 1) / 2, 0, 0, 0, 1, 0].forEach((v, i) => b.writeDoubleBE(v, 8 + 8 * i));
  [(W - 1) / 2, (H - 1) / 2, 0, 1].forEach((v, i) => b.writeDoubleBE(v, 104 + 8 * i));
  return new Uint8Array(b);
}
(async () => {
  // Frame by frame: a 1000-frame run's file is past node's 2 GiB read limit.
  const fd = fs.openSync(process.argv[3] + '/all.rgba', 'r');
  const count = fs.fstatSync(fd).size / (W * H * 4);
  const frame = Buffer.alloc(W * H * 4);
  const patt = fs.readFileSync(process.argv[3] + '/letters.patt', 'utf8');
  const result = {};
  for (const [label, mode] of [['fixed', 0], ['otsu', 2]]) {
    const ctl = await ARController.initWithDimensions(W, H, cameraParam());
    const id = await ctl.artoolkit.addMarker(ctl.id, patt);
    ctl.setThresholdMode(mode);
    const rows = [];
    for (let i = 0; i < count; i++) {
      fs.readSync(fd, frame, 0, W * H * 4, i * W * H * 4);
      const data = new Uint8ClampedArray(frame.buffer, frame.byteOffset, W * H * 4);
      const t0 = process.hrtime.bigint();
      ctl.detectMarker({ data });
      let best = null;
      for (let j = 0; j < ctl.getMarkerNum(); j++) {
        const m = ctl.getMarker(j);
        if (m.idPatt === id && (!best || m.cfPatt > best.cf)) {
          best = { dir: m.dirPatt, cf: m.cfPatt, vertex: m.vertex.map(v => [v[0], v[1]]) };
        }
      }
      rows.push({ ms: Number(process.hrtime.bigint() - t0) / 1e6, best });
    }
    result[label] = rows;
  }
  fs.writeFileSync(process.argv[3] + '/artoolkit.json', JSON.stringify(result));
})().catch(e => { console.error(e); process.exit(1); });
"""
open(os.path.join(out, "run.js"), "w").write(js)
subprocess.run(["node", os.path.join(out, "run.js"), atk, out], check=True)
res = json.load(open(os.path.join(out, "artoolkit.json")))

buckets = [(20, 40), (40, 75), (75, 120), (120, 201)]
print(ours_text.rstrip())
for label, rows in res.items():
    # Canonical corner i is vertex[(4 - dir + i) % 4] (arGetTransMatSquare).
    def corners(b):
        return np.array([b["vertex"][(4 - b["dir"] + i) % 4] for i in range(4)])
    offsets = [corners(r["best"]) - np.array(t["corners"]) for r, t in zip(rows, truth) if r["best"]]
    offsets = [o for o in offsets if np.abs(o).max() < 3]
    shift = np.median(np.concatenate(offsets), axis=0) if offsets else np.zeros(2)
    found = [0] * len(buckets)
    total = [0] * len(buckets)
    errors = []
    for r, t in zip(rows, truth):
        # As bench --templates buckets them: below 20 px with the first.
        b = next((i for i, (lo, hi) in enumerate(buckets) if lo <= t["side_px"] < hi), 0)
        total[b] += 1
        if r["best"]:
            e = np.linalg.norm(corners(r["best"]) - shift - np.array(t["corners"]), axis=1).mean()
            if e < 3:
                found[b] += 1
                errors.append(e)
    fp = sum(1 for r in rows[len(truth):] if r["best"])
    ms = sorted(r["ms"] for r in rows)
    print(f"ARToolKit 5 ({label} threshold): found {sum(found)}/{len(truth)}; "
          + ", ".join(f"{lo}-{min(hi, 200)} px {f}/{n}" for (lo, hi), f, n in zip(buckets, found, total))
          + f"; false positives {fp} on {len(rows) - len(truth)}; corner error median {np.median(errors):.3f} px"
          f" (its corners shifted by {shift.round(2).tolist()}); ms per frame median {ms[len(ms) // 2]:.2f}")
