#!/usr/bin/env python3
"""Runs npr-ar on hostile inputs and prints one table row per case: exit
code, peak RSS (GNU time's, else wait4's), wall time and the first line of
the message.

Every case is one of the findings of the hostile-inputs review (a model
that reads other files, a node graph that explodes, decompression bombs,
unbounded reads, silent wrong results, late failures, unclear messages).
A case fails the run when npr-ar panics (exit 101), is killed, takes more
than 10 s or 1 GB, exits 0 where it must refuse, or prints bytes of a file
it must not have read. Needs only Python's standard library and a built
release binary (cargo build --release).
Usage: scripts/hostile-inputs.py [--markdown]
"""
import json, os, shutil, struct, subprocess, sys, tempfile, time, zlib

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
EXE = os.path.join(ROOT, "target", "release", "npr-ar")
MARKDOWN = "--markdown" in sys.argv
SECRET = b"SECRET-FILE-CONTENTS-root:x:0:0"


# GNU time reports the child's own peak RSS; wait4's would include the pages
# this (large) Python process had when it forked.
TIME = "/usr/bin/time" if os.path.exists("/usr/bin/time") else None


def run_measured(args, stdin=None, timeout=20):
    """(exit code, peak RSS MiB, seconds, stderr, killed) of one run."""
    t0 = time.monotonic()
    prefix = [TIME, "-f", "NPR-RSS-KB %M"] if TIME else []
    p = subprocess.Popen(prefix + [EXE] + args, stdin=subprocess.PIPE if stdin is not None else subprocess.DEVNULL,
                         stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    if stdin is not None:
        try:
            p.stdin.write(stdin)
        except BrokenPipeError:
            pass
        p.stdin.close()
    killed = False
    deadline = t0 + timeout
    while True:
        pid, status, usage = os.wait4(p.pid, os.WNOHANG)
        if pid:
            break
        if time.monotonic() > deadline:
            p.kill()
            killed = True
        time.sleep(0.01)
    err = p.stderr.read()
    code = os.waitstatus_to_exitcode(status)
    rss = usage.ru_maxrss / 1024.0
    if TIME:
        lines = err.rstrip(b"\n").split(b"\n")
        marks = [l for l in lines if l.startswith(b"NPR-RSS-KB ")]
        if marks:
            rss = int(marks[-1].split()[1]) / 1024.0
        err = b"\n".join(l for l in lines if not l.startswith(b"NPR-RSS-KB ")
                         and not l.startswith(b"Command exited with non-zero status"))
    return code, rss, time.monotonic() - t0, err, killed


# --- inputs ------------------------------------------------------------------

def quad_bin():
    pos = [(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0)]
    b = b"".join(struct.pack("<3f", *p) for p in pos)
    b += struct.pack("<6I", 0, 1, 2, 0, 2, 3)
    return b


def quad_json(uri=None, stride=None, index_type=5125, nodes=None, images=None):
    buf = {"byteLength": 72}
    if uri is not None:
        buf["uri"] = uri
    view0 = {"buffer": 0, "byteOffset": 0, "byteLength": 48}
    if stride is not None:
        view0["byteStride"] = stride
    doc = {
        "asset": {"version": "2.0"},
        "scene": 0,
        "scenes": [{"nodes": [0]}],
        "nodes": nodes or [{"mesh": 0}],
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0}, "indices": 1}]}],
        "buffers": [buf],
        "bufferViews": [view0, {"buffer": 0, "byteOffset": 48, "byteLength": 24}],
        "accessors": [
            {"bufferView": 0, "componentType": 5126, "count": 4, "type": "VEC3",
             "min": [0, 0, 0], "max": [1, 1, 0]},
            {"bufferView": 1, "componentType": index_type, "count": 6, "type": "SCALAR"},
        ],
    }
    if images:
        doc["images"] = images
    return doc


def glb(doc, binary):
    j = json.dumps(doc).encode()
    j += b" " * (-len(j) % 4)
    b = binary + b"\0" * (-len(binary) % 4)
    total = 12 + 8 + len(j) + 8 + len(b)
    return (b"glTF" + struct.pack("<II", 2, total) + struct.pack("<I", len(j)) + b"JSON" + j
            + struct.pack("<I", len(b)) + b"BIN\0" + b)


def png_bytes(w, h, rows=None):
    """A grey PNG; rows compress to almost nothing, so it can be huge."""
    def chunk(t, d):
        return struct.pack(">I", len(d)) + t + d + struct.pack(">I", zlib.crc32(t + d) & 0xFFFFFFFF)
    raw = zlib.compressobj(9)
    line = b"\0" + b"\x80" * (w * 3)
    data = b"".join(raw.compress(line) for _ in range(h)) + raw.flush()
    return (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0))
            + chunk(b"IDAT", data) + chunk(b"IEND", b""))


def setup(d):
    """Writes every hostile input below d; returns a dict of paths."""
    p = {}
    outside = os.path.join(d, "secret.bin")
    with open(outside, "wb") as f:
        f.write(SECRET * 4)
    models = os.path.join(d, "a", "b")
    os.makedirs(models)
    def model(name, doc):
        path = os.path.join(models, name)
        with open(path, "w") as f:
            json.dump(doc, f)
        return path
    p["uri_abs"] = model("abs.gltf", quad_json("/etc/passwd"))
    p["uri_file"] = model("file.gltf", quad_json("file:///etc/passwd"))
    p["uri_dotdot"] = model("dotdot.gltf", quad_json("../../secret.bin"))
    p["uri_pct"] = model("pct.gltf", quad_json("..%2F..%2Fsecret.bin"))
    p["uri_zero"] = model("zero.gltf", quad_json("/dev/zero"))
    os.symlink(outside, os.path.join(models, "link.bin"))
    p["uri_link"] = model("link.gltf", quad_json("link.bin"))
    with open(os.path.join(models, "quad.bin"), "wb") as f:
        f.write(quad_bin())
    p["image_zero"] = model("image.gltf", quad_json("quad.bin", images=[{"uri": "/dev/zero"}]))
    dag = [{"children": [i + 1, i + 1]} for i in range(39)] + [{"mesh": 0}]
    p["dag"] = model("dag.gltf", quad_json("quad.bin", nodes=dag))
    p["stride"] = model("stride.gltf", quad_json("quad.bin", stride=4))
    p["float_idx"] = model("floatidx.gltf", quad_json("quad.bin", index_type=5126))
    # A 4 KB JPEG whose frame header claims 12000x12000.
    small = os.path.join(d, "small.png")
    with open(small, "wb") as f:
        f.write(png_bytes(64, 48))
    subprocess.run([EXE, "stylize", small, "-o", os.path.join(d, "small.jpg"), "--style", "toon",
                    "-q"], check=True, capture_output=True)
    jpg = bytearray(open(os.path.join(d, "small.jpg"), "rb").read())
    i = 2
    while jpg[i] == 0xFF and jpg[i + 1] not in (0xC0, 0xC1, 0xC2):
        i += 2 + struct.unpack(">H", jpg[i + 2:i + 4])[0]
    jpg[i + 5:i + 9] = struct.pack(">HH", 12000, 12000)
    p["jpeg_bomb"] = os.path.join(d, "bomb.jpg")
    open(p["jpeg_bomb"], "wb").write(jpg)
    p["jpeg_cut"] = os.path.join(d, "cut.jpg")
    good = open(os.path.join(d, "small.jpg"), "rb").read()
    open(p["jpeg_cut"], "wb").write(good[: len(good) * 2 // 3])
    p["png_huge"] = os.path.join(d, "huge.png")
    open(p["png_huge"], "wb").write(png_bytes(16384, 16384))
    p["patt_token"] = os.path.join(d, "token.patt")
    with open(p["patt_token"], "wb") as f:
        f.write(b"1" * (100 << 20))
    p["style_latin1"] = os.path.join(d, "latin1.toml")
    open(p["style_latin1"], "wb").write(b'name = "ok"\ndescription = "caf\xe9"\n')
    p["style_rgba"] = os.path.join(d, "rgba.toml")
    open(p["style_rgba"], "w").write("[palette]\ncolor1 = [1.0, 0.0, 0.0, 1.0]\n")
    p["y4m_empty"] = os.path.join(d, "empty.y4m")
    open(p["y4m_empty"], "wb").write(b"YUV4MPEG2 W64 H48 F30:1 C420jpeg\n")
    p["y4m_crlf"] = os.path.join(d, "crlf.y4m")
    open(p["y4m_crlf"], "wb").write(b"YUV4MPEG2 W64 H48 F30:1 C420jpeg\r\nFRAME\r\n")
    seq = os.path.join(d, "seq")
    os.makedirs(seq)
    for k in (0, 1, 2, 4):
        shutil.copy(small, os.path.join(seq, f"{k:04d}.png"))
    p["seq"] = os.path.join(seq, "%04d.png")
    out_seq = os.path.join(d, "outseq")
    os.makedirs(out_seq)
    shutil.copy(small, os.path.join(out_seq, "0002.png"))
    p["out_seq"] = os.path.join(out_seq, "%04d.png")
    p["small"] = small
    # Styles whose GLSL filter is a compile or GPU bomb (2026-12-22).
    styles = os.path.join(d, "styles")
    os.makedirs(os.path.join(styles, "shaders"))
    def user_style(name, glsl, extra=""):
        open(os.path.join(styles, "shaders", name + ".glsl"), "w").write(glsl)
        path = os.path.join(styles, name + ".toml")
        open(path, "w").write(f'[[pre]]\nfilter = "shaders/{name}.glsl"\n{extra}')
        return path
    sample = "#define NPR_SAMPLE\nvec4 filter_sample(ivec2 p) {\n%s}\n"
    macros = "#define X0 src_at(p)\n" + "".join(
        f"#define X{i} (X{i - 1} + X{i - 1})\n" for i in range(1, 31))
    p["glsl_macros"] = user_style("macros", macros + sample % "return X30;\n")
    p["glsl_unroll"] = user_style("unroll", sample % (
        "vec4 s = vec4(0.0);\n[[unroll]] for (int i = 0; i < 1000000; i++) { s += src_at(p + ivec2(i, 0)); }\n"
        "return s;\n"))
    p["glsl_taps"] = user_style("taps", sample % ("vec4 s = vec4(0.0);\n" + "".join(
        f"s += src_at(p + ivec2({k % 61 - 30}, {k // 61 - 30}));\n" for k in range(3000)) + "return s;\n"))
    p["glsl_slow"] = user_style("slow", sample % (
        "vec4 s = vec4(0.0);\nfor (int i = 0; i < int(P(0)); i++) {\n" + "".join(
            f"s += src_at(p + ivec2({k}, i & 7));\n" for k in range(16)) + "s = fract(s * 1.0001);\n}\n"
        "return vec4(s.rgb, 1.0);\n"),
        'params = [{ key = "n", default = 1.0, min = 0.0, max = 100000.0 }]\nn = 60000.0\n')
    p["style_passes"] = os.path.join(d, "passes.toml")
    open(p["style_passes"], "w").write('[[pre]]\nfilter = "mean"\niterations = 1000\n' * 20000)
    p["d"] = d
    return p


# --- cases -------------------------------------------------------------------

def cases(p):
    d = p["d"]
    render = ["render", "--background", "white", "--size", "64x48", "-o"]
    track = ["track", p["small"], "--json", "-"]
    o = lambda name: os.path.join(d, "out", name)
    refuse = "refuse"  # must exit 1 with a message
    return [
        ("1 glTF uri /etc/passwd", render + [o("1.png"), "--model", p["uri_abs"]], refuse),
        ("1 glTF uri file:///etc/passwd", render + [o("2.png"), "--model", p["uri_file"]], refuse),
        ("1 glTF uri ../../secret.bin", render + [o("3.png"), "--model", p["uri_dotdot"]], refuse),
        ("1 glTF uri ..%2F..%2Fsecret.bin", render + [o("4.png"), "--model", p["uri_pct"]], refuse),
        ("1 glTF uri /dev/zero", render + [o("5.png"), "--model", p["uri_zero"]], refuse),
        ("1 glTF uri: link out of the folder", render + [o("6.png"), "--model", p["uri_link"]], refuse),
        ("1 glTF image uri /dev/zero (never opened)", render + [o("7.png"), "--model", p["image_zero"]], "ok"),
        ("2 node DAG 2^39 paths", render + [o("8.png"), "--model", p["dag"]], refuse),
        ("3 byteStride < element", render + [o("9.png"), "--model", p["stride"]], refuse),
        ("3 float index accessor", render + [o("10.png"), "--model", p["float_idx"]], refuse),
        ("3 markers --size-mm inf", ["markers", "generate", "--size-mm", "inf", "-o", o("m1.png")], refuse),
        ("3 stylize seq/%999999999d.png", ["stylize", "demo", "-o", o("seq/%999999999d.png")], refuse),
        ("4 markers --size-mm 100000", ["markers", "generate", "--size-mm", "100000", "-o", o("m2.png")], refuse),
        ("4 markers --dpi 100000", ["markers", "generate", "--dpi", "100000", "-o", o("m3.png")], refuse),
        ("5 JPEG claiming 12000x12000", ["stylize", p["jpeg_bomb"], "-o", o("b1.png")], refuse),
        ("5 16384x16384 PNG", ["stylize", p["png_huge"], "-o", o("b2.png")], refuse),
        ("5 truncated JPEG", ["stylize", p["jpeg_cut"], "-o", o("b3.png")], refuse),
        ("6 --style /dev/zero", ["stylize", p["small"], "-o", o("s1.png"), "--style", "/dev/zero"], refuse),
        ("6 --patt /dev/zero", track + ["--patt", "/dev/zero"], refuse),
        ("6 --intrinsics /dev/zero", track + ["--intrinsics", "/dev/zero"], refuse),
        ("6 --model /dev/zero", render + [o("s2.png"), "--model", "/dev/zero"], refuse),
        ("6 .patt with a 100 MB token", track + ["--patt", p["patt_token"]], refuse),
        ("7 markers --dpi 0", ["markers", "generate", "--dpi", "0", "-o", o("m4.png")], refuse),
        ("7 markers --dpi nan", ["markers", "generate", "--dpi", "nan", "-o", o("m5.png")], refuse),
        ("7 stylize -o out.bmp", ["stylize", p["small"], "-o", o("out.bmp")], refuse),
        ("7 gap in a %04d sequence", ["stylize", p["seq"], "-o", o("g/%04d.png")], refuse),
        ("7 ... with --allow-gaps", ["stylize", p["seq"], "-o", o("g2/%04d.png"), "--allow-gaps"], "ok"),
        ("7 Y4M header, no frames", ["stylize", p["y4m_empty"], "-o", o("e.y4m")], refuse),
        ("7 render --yaw nan", render + [o("r1.png"), "--yaw", "nan"], refuse),
        ("7 render --distance 1e30", render + [o("r2.png"), "--distance", "1e30"], refuse),
        ("7 render --light-azimuth nan", render + [o("r3.png"), "--light-azimuth", "nan"], refuse),
        ("7 track --marker-size inf", track + ["--marker-size", "inf"], refuse),
        ("7 track --family twice", track + ["--family", "tag36h11,tag36h11"], "ok"),
        ("7 4-component colour", ["stylize", p["small"], "-o", o("c.png"), "--style", p["style_rgba"]], refuse),
        ("8 live --trace unwritable", ["live", "--source", "demo", "--frames", "2", "--trace", "/proc/npr/t.json"], refuse),
        ("8 live --summary-json unwritable", ["live", "--source", "demo", "--frames", "2", "--summary-json", "/proc/npr/s.json"], refuse),
        ("8 bench --json unwritable", ["bench", "--sizes", "64x48", "--frames", "1", "--json", "/proc/npr/b.json"], refuse),
        ("8 sequence meets an existing frame", ["stylize", "demo", "-o", p["out_seq"]], refuse),
        ("8 --screenshot-at 5 --frames 2", ["live", "--source", "demo", "--frames", "2", "--screenshot-at", "5", o("x.png")], refuse),
        ("9 non-UTF-8 style", ["stylize", p["small"], "-o", o("u.png"), "--style", p["style_latin1"]], refuse),
        ("9 unknown built-in style", ["stylize", p["small"], "-o", o("u2.png"), "--style", "thesiss"], refuse),
        ("9 CRLF Y4M header", ["stylize", p["y4m_crlf"], "-o", o("crlf.y4m")], refuse),
        ("9 bench --iterations 5000", ["bench", "--sizes", "64x48", "--iterations", "5000"], refuse),
        ("9 PNG sheet carries pHYs", ["markers", "generate", "-o", o("phys.png")], "ok"),
        ("10 GLSL macros doubling 30 times", ["stylize", p["small"], "-o", o("g1.png"), "--style", p["glsl_macros"]], refuse),
        ("10 GLSL [[unroll]] of 10^6 steps", ["stylize", p["small"], "-o", o("g2.png"), "--style", p["glsl_unroll"]], refuse),
        ("10 GLSL of 3000 taps written out", ["stylize", p["small"], "-o", o("g3.png"), "--style", p["glsl_taps"]], refuse),
        ("10 GLSL minutes of GPU, --gpu-timeout 2", ["--gpu-timeout", "2", "stylize", "demo", "-o", o("g4"), "--style", p["glsl_slow"]], refuse),
        ("10 style of 20000 x 1000 passes", ["stylize", p["small"], "-o", o("g5.png"), "--style", p["style_passes"]], refuse),
    ]


def main():
    if not os.path.exists(EXE):
        sys.exit(f"build first: cargo build --release ({EXE} missing)")
    d = tempfile.mkdtemp(prefix="npr-hostile-")
    failures = 0
    try:
        p = setup(d)
        rows = []
        for name, args, expect in cases(p):
            code, rss, secs, err, killed = run_measured(args, timeout=10 if expect == "refuse" else 60)
            first = err.decode("utf-8", "replace").strip().splitlines()
            msg = next((l for l in first if "error" in l), first[-1] if first else "")
            bad = []
            # Refusals must come within 10 s; real work (pipelines compile on
            # lavapipe) gets a minute on this noisy machine.
            if killed or secs > (10 if expect == "refuse" else 60):
                bad.append("too slow")
            if rss > 1024:
                bad.append("over 1 GB")
            if code == 101 or code < 0:
                bad.append("panic/abort")
            if expect == "refuse" and code != 1:
                bad.append(f"expected a refusal, got exit {code}")
            if expect == "ok" and code != 0:
                bad.append(f"expected success, got exit {code}")
            if SECRET[:12] in err or b"root:x:" in err:
                bad.append("echoed file bytes")
            if name.startswith("9 PNG"):
                png = open(os.path.join(d, "out", "phys.png"), "rb").read()
                if b"pHYs" not in png[:200]:
                    bad.append("no pHYs chunk")
            failures += bool(bad)
            rows.append((name, code, rss, secs, msg.replace("npr-ar: error: ", ""), "; ".join(bad) or "ok"))
        if MARKDOWN:
            print("| case | exit | peak RSS MiB | s | message | verdict |")
            print("|---|---|---|---|---|---|")
            for r in rows:
                m = r[4].replace(d, "$T").replace("|", "\\|")
                print(f"| {r[0]} | {r[1]} | {r[2]:.0f} | {r[3]:.2f} | {m[:150]} | {r[5]} |")
        else:
            for r in rows:
                print(f"{r[0]:42} exit {r[1]:3} {r[2]:6.0f} MiB {r[3]:5.2f} s  {r[5]:6}  {r[4].replace(d, '$T')[:110]}")
        print(f"{len(rows) - failures} passed, {failures} failed")
    finally:
        shutil.rmtree(d, ignore_errors=True)
    sys.exit(1 if failures else 0)


if __name__ == "__main__":
    main()
