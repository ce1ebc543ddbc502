#!/usr/bin/env python3
"""Does ARToolKit 5 read our .patt files in the same orientation as we do?

Draws an asymmetric template marker (an "F" with a dot, made here), trains
a .patt from the upright marker with `npr-ar markers train`, then finds it
turned 0, 90, 180 and 270 degrees both with `npr-ar track --patt` and with
ARToolKit 5 itself (npm @ar-js-org/artoolkit5-js, its emscripten build,
run under node; installed into target/artoolkit on first use). Both must
put the marker's top-left corner (ARToolKit: vertex[(4 - dir) % 4], the
corner its pose puts at (-w/2, w/2)) where the turned picture has it.
A second pattern file is written in AR.js's trainer block order by this
script (block k = the sample turned k quarter turns counter-clockwise, as
THREEx.ArPatternFile.encodeImage draws it) and read by npr-ar the same way.
Needs: node, npm, python3 with opencv and numpy (not needed by the tests).
Usage: scripts/compare-artoolkit-patt.py [DIR]
"""
import json, os, subprocess, sys

import cv2
import numpy as np

root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
exe = os.path.join(root, "target", "release", "npr-ar")
out = sys.argv[1] if len(sys.argv) > 1 else os.path.join(root, "target", "artoolkit-patt")
atk = os.path.join(root, "target", "artoolkit")
os.makedirs(out, exist_ok=True)
if not os.path.exists(os.path.join(atk, "node_modules", "@ar-js-org", "artoolkit5-js")):
    os.makedirs(atk, exist_ok=True)
    subprocess.run(["npm", "install", "--prefix", atk, "@ar-js-org/artoolkit5-js@0.3.2"], check=True)

# The picture: 16x16 cells, an "F" in blue with a red dot, on white.
cells = np.full((16, 16, 3), 255, np.uint8)
cells[2:14, 3:5] = (20, 40, 160)
cells[2:4, 3:13] = (20, 40, 160)
cells[7:9, 3:10] = (20, 40, 160)
cells[11:13, 11:13] = (200, 30, 30)
side, quiet = 160, 40
marker = np.full((side + 2 * quiet, side + 2 * quiet, 3), 255, np.uint8)
marker[quiet:quiet + side, quiet:quiet + side] = 0
inner = cv2.resize(cells, (side // 2, side // 2), interpolation=cv2.INTER_NEAREST)
marker[quiet + side // 4:quiet + 3 * side // 4, quiet + side // 4:quiet + 3 * side // 4] = inner
cv2.imwrite(os.path.join(out, "marker.png"), cv2.cvtColor(marker, cv2.COLOR_RGB2BGR))

patt = os.path.join(out, "ours.patt")
subprocess.run([exe, "markers", "train", os.path.join(out, "marker.png"), "-o", patt, "--force"],
               check=True, capture_output=True)

# AR.js's block order, from the 16x16 cells: block k turned k quarter
# turns counter-clockwise (np.rot90 turns counter-clockwise), B, G, R.
blocks = []
for k in range(4):
    o = np.rot90(cells, k)
    blocks.append("\n".join(" ".join(f"{v:3d}" for v in o[:, :, c][y]) for c in (2, 1, 0) for y in range(16)))
arjs = os.path.join(out, "arjs.patt")
open(arjs, "w").write("\n\n".join(blocks) + "\n")

# Frames: the marker turned by k quarter turns clockwise in a 640x480 frame.
W, H = 640, 480
truth = []
for k in range(4):
    m = np.rot90(marker, -k)  # clockwise
    f = np.full((H, W, 3), 255, np.uint8)
    y0, x0 = (H - m.shape[0]) // 2, (W - m.shape[1]) // 2
    f[y0:y0 + m.shape[0], x0:x0 + m.shape[1]] = m
    cv2.imwrite(os.path.join(out, f"frame{k}.png"), cv2.cvtColor(f, cv2.COLOR_RGB2BGR))
    rgba = np.dstack([f, np.full((H, W), 255, np.uint8)])
    rgba.tofile(os.path.join(out, f"frame{k}.rgba"))
    # The black square's top-left corner (pixel edge) turned k times
    # clockwise about the frame's centre, in pixel-centre coordinates.
    cx, cy = (W - 1) / 2, (H - 1) / 2
    px, py = (W - side - 2 * quiet) // 2 + quiet - 0.5, (H - side - 2 * quiet) // 2 + quiet - 0.5
    dx, dy = px - cx, py - cy
    for _ in range(k):
        dx, dy = -dy, dx
    truth.append([cx + dx, cy + dy])

js = r"""
const fs = require('fs');
const ARToolkitLib = require(process.argv[2] + '/node_modules/@ar-js-org/artoolkit5-js');
const ARController = ARToolkitLib.ARController || ARToolkitLib.default.ARController;
const [W, H] = [640, 480];
// ARToolKit camera parameters (version 1, big-endian): size, 3x4 matrix,
// distortion (x0, y0, f = 0: none, s = 1).
function cameraParam() {
  const b = Buffer.alloc(136);
  b.writeInt32BE(W, 0); b.writeInt32BE(H, 4);
  const f = 0.5 * W / Math.tan(30 * Math.PI / 180);
  const m = [f, 0, (W - 1) / 2, 0, 0, f, (H - 1) / 2, 0, 0, 0, 1, 0];
  m.forEach((v, i) => b.writeDoubleBE(v, 8 + 8 * i));
  [(W - 1) / 2, (H - 1) / 2, 0, 1].forEach((v, i) => b.writeDoubleBE(v, 104 + 8 * i));
  return new Uint8Array(b);
}
(async () => {
  const out = {};
  // One controller per pattern: with both loaded, ARToolKit would give
  // the marker to the better-matching file only.
  for (const name of process.argv.slice(4)) {
    const ctl = await ARController.initWithDimensions(W, H, cameraParam());
    const id = await ctl.artoolkit.addMarker(ctl.id, fs.readFileSync(process.argv[3] + '/' + name, 'utf8'));
    out[name] = [];
    for (let k = 0; k < 4; k++) {
      const data = new Uint8ClampedArray(fs.readFileSync(process.argv[3] + `/frame${k}.rgba`));
      ctl.detectMarker({ data });
      let best = null;
      for (let i = 0; i < ctl.getMarkerNum(); i++) {
        const m = ctl.getMarker(i);
        if (m.idPatt === id && (!best || m.cfPatt > best.cf)) {
          best = { dir: m.dirPatt, cf: m.cfPatt, vertex: m.vertex.map(v => [v[0], v[1]]) };
        }
      }
      out[name].push(best);
    }
  }
  console.log(JSON.stringify(out));
})().catch(e => { console.error(e); process.exit(1); });
"""
open(os.path.join(out, "run.js"), "w").write(js)
res = subprocess.run(["node", os.path.join(out, "run.js"), atk, out, "ours.patt", "arjs.patt"],
                     check=True, capture_output=True, text=True)
atk_res = json.loads(res.stdout.strip().splitlines()[-1])

ok = True
for name, path in [("ours.patt", patt), ("arjs.patt", arjs)]:
    track = subprocess.run([exe, "track", os.path.join(out, "frame%d.png"), "--patt", path, "--json", "-"],
                           check=True, capture_output=True, text=True).stdout
    frames = json.loads(track)
    for k in range(4):
        t = np.array(truth[k])
        a = atk_res[name][k]
        a_tl = np.array(a["vertex"][(4 - a["dir"]) % 4]) if a else None
        dets = [d for d in frames[k]["markers"] if d["family"].startswith("patt")]
        o_tl = np.array(dets[0]["corners"][0]) if dets else None
        ea = np.linalg.norm(a_tl - t) if a_tl is not None else float("inf")
        eo = np.linalg.norm(o_tl - t) if o_tl is not None else float("inf")
        good = ea < 3 and eo < 3
        ok &= good
        print(f"{name} turned {90 * k:3d} deg: top-left corner off the truth by "
              f"ARToolKit 5 {ea:6.2f} px (dir {a['dir'] if a else '-'}, cf {a['cf'] if a else 0:.2f}), "
              f"npr-ar {eo:6.2f} px {'ok' if good else 'MISMATCH'}")
print("all orientations agree" if ok else "orientations disagree")
sys.exit(0 if ok else 1)
