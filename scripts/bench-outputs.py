#!/usr/bin/env python3
"""What the live outputs cost, and how fast a saved style shows.

Runs `npr-ar live --headless --source demo` (640x480, the default thesis
style) alternately without outputs, with the fake virtual camera (YUYV,
written to a file as a device write would), with a Y4M recording, and with
both, several rounds, and prints frame time p50 per variant with its ratio
to the run without outputs (measured in the same minute, so the VM's
swings cancel), and the GPU time of the YUV conversion pass.

Then the hot reload: a running loop whose style file is saved with (a) a
parameter change and (b) a filter new to the chain; prints the time from
the save to the first frame submitted with the new chain.

    python3 scripts/bench-outputs.py [--rounds 3] [--frames 90]
"""
import argparse
import json
import os
import subprocess
import tempfile
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
BIN = os.path.join(ROOT, "target", "release", "npr-ar")


def run(frames, extra, tmp):
    summary = os.path.join(tmp, "s.json")
    if os.path.exists(summary):
        os.remove(summary)
    cmd = [BIN, "live", "--headless", "--source", "demo", "--frames", str(frames),
           "--summary-json", summary] + extra
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    with open(summary) as f:
        s = json.load(f)
    yuv = sum(p["gpu_ms"] for p in s["passes"] if p["pass"] == "output yuv")
    return s["frame_ms"]["p50"], s["gpu_ms_per_frame"], yuv, s["outputs"]


def outputs(args):
    variants = {
        "no outputs": lambda t, i: [],
        "virtual camera (YUYV)": lambda t, i: ["--output", f"fake:{t}/cam{i}.raw"],
        "recording (Y4M)": lambda t, i: ["--record", f"{t}/rec{i}.y4m"],
        "camera + recording": lambda t, i: ["--output", f"fake:{t}/cb{i}.raw",
                                            "--record", f"{t}/rb{i}.y4m"],
    }
    res = {k: [] for k in variants}
    with tempfile.TemporaryDirectory() as t:
        for r in range(args.rounds):
            for name, extra in variants.items():
                res[name].append(run(args.frames, extra(t, r), t))
                for f in os.listdir(t):
                    if f.endswith((".raw", ".y4m")):
                        os.remove(os.path.join(t, f))
    base = sorted(x[0] for x in res["no outputs"])[len(res["no outputs"]) // 2]
    print(f"live loop, 640x480, thesis style, {args.frames} frames x {args.rounds} rounds")
    for name, xs in res.items():
        p50 = sorted(x[0] for x in xs)[len(xs) // 2]
        gpu = sorted(x[1] for x in xs)[len(xs) // 2]
        yuv = sorted(x[2] for x in xs)[len(xs) // 2]
        drops = sum(o["dropped"] for x in xs for o in x[3])
        print(f"  {name:24} frame p50 {p50:7.1f} ms ({p50 / base:5.2f}x)  GPU {gpu:6.1f} ms"
              f"  yuv pass {yuv:5.2f} ms ({100 * yuv / gpu:4.1f}% of GPU)  dropped {drops}")


def reload(args):
    with tempfile.TemporaryDirectory() as t:
        style = os.path.join(t, "s.toml")
        base = '[[pre]]\nfilter = "mean"\niterations = 2\n'
        with open(style, "w") as f:
            f.write(base)
        p = subprocess.Popen([BIN, "live", "--headless", "--source", "demo", "--frames", "400",
                              "--style", style], stderr=subprocess.PIPE, text=True)
        edits = [
            ("a parameter (iterations 2 -> 3)", base.replace("= 2", "= 3")),
            ("a filter new to the chain (+ toon)", base + '[[pre]]\nfilter = "toon"\n'),
            ("a parameter again (iterations 3 -> 1)", base.replace("= 2", "= 1") +
             '[[pre]]\nfilter = "toon"\n'),
        ]
        print("hot reload: save -> first frame submitted with the new chain")
        for line in p.stderr:
            if "watching" in line:
                break
        for name, text in edits:
            time.sleep(1.0)
            with open(style, "w") as f:
                f.write(text)
            for line in p.stderr:
                if "first frame was submitted" in line:
                    ms = line.split("submitted ")[1].split(" ")[0]
                    print(f"  {name:40} {ms} ms")
                    break
        p.kill()
        p.wait()


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--frames", type=int, default=90)
    args = ap.parse_args()
    canary = subprocess.run(["/usr/bin/python3", os.path.join(ROOT, "scripts", "canary.py")],
                            capture_output=True, text=True).stdout.strip()
    print(f"canary: {canary}")
    outputs(args)
    reload(args)


if __name__ == "__main__":
    main()
