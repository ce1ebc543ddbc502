//! User GLSL filters named by a style: compiled at run time for every
//! path and compared with a CPU reference on a 640x480 frame; compile
//! errors name the user's file and line; paths and includes cannot reach
//! outside the style's folder; a running `live` reloads an edited filter.
mod common;

use common::bin::{fails_with, npr, npr_on, ok, tmp_dir};
use common::display::xvfb;
use npr_ar::frame::Frame;
use std::path::Path;

/// Twice the horizontal difference of the neighbours (3x3 body, exact in
/// 8 bits: no rounding ties).
const EDGES: &str = "// gain * |right - left|\n\
vec4 filter_pixel(ivec2 p, vec4 tl, vec4 t, vec4 tr, vec4 l, vec4 c, vec4 r,\n\
                  vec4 bl, vec4 b, vec4 br) {\n\
    return vec4(abs(r.rgb - l.rgb) * P(0), 1.0);\n\
}\n";

/// The pixel 3 right and 2 up, through a colour mask (a sampling filter).
const SHIFT: &str = "#define NPR_SAMPLE\n\
vec4 filter_sample(ivec2 p) {\n\
    return vec4(src_at(p + ivec2(3, -2)).rgb * P3(0), 1.0);\n\
}\n";

/// An LCG stepped P(0) times from the pixel and its left neighbour: a
/// loop no compiler unrolls. lavapipe ends an invocation's loops after
/// 65535 iterations in all; 16 rows of 8 pixels an invocation on packed
/// buffers left 511 a pixel, and the rest of the block unwritten.
const LCG: &str = "uint lcg(vec4 c, vec4 l) {\n\
    uint h = uint(c.r * 255.0 + 0.5) + 256u * uint(l.g * 255.0 + 0.5);\n\
    for (int i = 0; i < int(P(0)); i++) {\n\
        h = h * 1664525u + 1013904223u;\n\
    }\n\
    return h >> 24;\n\
}\n";

const LCG_BODY: &str =
    "vec4 filter_pixel(ivec2 p, vec4 tl, vec4 t, vec4 tr, vec4 l, vec4 c, vec4 r,\n\
                  vec4 bl, vec4 b, vec4 br) {\n\
    return vec4(float(lcg(c, l)) / 255.0, c.g, c.b, 1.0);\n\
}\n";

const LCG_SAMPLE: &str = "#define NPR_SAMPLE\n\
vec4 filter_sample(ivec2 p) {\n\
    vec4 c = src_at(p);\n\
    return vec4(float(lcg(c, src_at(p - ivec2(1, 0)))) / 255.0, c.g, c.b, 1.0);\n\
}\n";

/// Minutes of work at 640x480 on lavapipe: 16 taps (written out; a user
/// filter may not force an unroll) in a loop of P(0).
fn slow_filter() -> String {
    let taps: String = (0..16)
        .map(|k| format!("        s += src_at(p + ivec2({k}, i & 7));\n"))
        .collect();
    format!(
        "#define NPR_SAMPLE\nvec4 filter_sample(ivec2 p) {{\n    vec4 s = vec4(0.0);\n    \
         for (int i = 0; i < int(P(0)); i++) {{\n{taps}        s = fract(s * 1.0001);\n    }}\n    \
         return vec4(s.rgb, 1.0);\n}}\n"
    )
}

/// LCG's steps.
const LCG_STEPS: u32 = 3000;

fn frame_png(path: &Path) -> Frame {
    let f = npr_ar::demo::scene(640, 480, 0.0, 4);
    image::RgbaImage::from_raw(640, 480, f.rgba.clone())
        .unwrap()
        .save(path)
        .unwrap();
    f
}

fn read_png(path: &Path) -> Frame {
    let i = image::open(path).unwrap().to_rgba8();
    Frame {
        width: i.width(),
        height: i.height(),
        rgba: i.into_raw(),
    }
}

fn at(f: &Frame, x: i64, y: i64) -> &[u8] {
    let x = x.clamp(0, f.width as i64 - 1) as usize;
    let y = y.clamp(0, f.height as i64 - 1) as usize;
    let i = (y * f.width as usize + x) * 4;
    &f.rgba[i..i + 4]
}

fn reference(f: &Frame, which: &str) -> Frame {
    let mut out = Frame::new(f.width, f.height);
    for y in 0..f.height as i64 {
        for x in 0..f.width as i64 {
            let p: [u8; 4] = match which {
                "edges" => {
                    let (l, r) = (at(f, x - 1, y), at(f, x + 1, y));
                    let d = |k: usize| (2 * l[k].abs_diff(r[k]) as u32).min(255) as u8;
                    [d(0), d(1), d(2), 255]
                }
                "lcg" => {
                    let (c, l) = (at(f, x, y), at(f, x - 1, y));
                    let mut h = c[0] as u32 + 256 * l[1] as u32;
                    for _ in 0..LCG_STEPS {
                        h = h.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
                    }
                    [(h >> 24) as u8, c[1], c[2], 255]
                }
                _ => {
                    let s = at(f, x + 3, y - 2);
                    [s[0], 0, s[2], 255]
                }
            };
            out.set_pixel(x as u32, y as u32, p);
        }
    }
    out
}

fn style(dir: &Path, file: &str, body: &str, decl: &str, values: &str) -> std::path::PathBuf {
    std::fs::create_dir_all(dir.join("shaders")).unwrap();
    std::fs::write(dir.join("shaders").join(file), body).unwrap();
    let s = dir.join(format!("{file}.toml"));
    std::fs::write(
        &s,
        format!("name = \"user\"\n[[pre]]\nfilter = \"shaders/{file}\"\nparams = {decl}\n{values}"),
    )
    .unwrap();
    s
}

const PATHS: [&str; 3] = ["compute-buffer", "compute-image", "fragment"];

/// Stylizes `input` with `style` on `path` into `out` (validated) and
/// counts the pixels that differ from `want`.
fn differing_on(input: &Path, style: &Path, path: &str, out: &Path, want: &Frame) -> usize {
    ok(&npr(
        &[
            "--validate",
            "stylize",
            input.to_str().unwrap(),
            "-o",
            out.to_str().unwrap(),
            "--style",
            style.to_str().unwrap(),
            "--path",
            path,
        ],
        None,
    ));
    let got = read_png(out);
    got.rgba
        .chunks_exact(4)
        .zip(want.rgba.chunks_exact(4))
        .filter(|(a, b)| a != b)
        .count()
}

#[test]
fn user_filters_match_their_cpu_reference_on_every_path() {
    let d = tmp_dir("user", "reference");
    let input = d.join("in.png");
    let src = frame_png(&input);
    let cases = [
        (
            "edges",
            style(
                &d,
                "edges.glsl",
                EDGES,
                "[{ key = \"gain\", default = 1.0, min = 0.0, max = 4.0 }]",
                "gain = 2.0\n",
            ),
        ),
        (
            "shift",
            style(
                &d,
                "shift.glsl",
                SHIFT,
                "[{ key = \"mask\", color = [1.0, 1.0, 1.0] }]",
                "mask = [1.0, 0.0, 1.0]\n",
            ),
        ),
    ];
    let steps = format!("steps = {LCG_STEPS}.0\n");
    let decl = "[{ key = \"steps\", default = 1.0, min = 0.0, max = 10000.0 }]";
    let lcg_cases = [
        (
            "lcg",
            style(&d, "lcg.glsl", &format!("{LCG}{LCG_BODY}"), decl, &steps),
        ),
        (
            "lcg",
            style(
                &d,
                "lcg-sample.glsl",
                &format!("{LCG}{LCG_SAMPLE}"),
                decl,
                &steps,
            ),
        ),
    ];
    for (which, s) in cases.iter().chain(&lcg_cases) {
        let want = reference(&src, which);
        for path in PATHS {
            let name = s.file_stem().unwrap().to_string_lossy();
            let out = d.join(format!("{name}-{path}.png"));
            let differing = differing_on(&input, s, path, &out, &want);
            assert_eq!(differing, 0, "{which} on {path}: {differing} pixels differ");
        }
    }
}

#[test]
fn compile_errors_name_the_users_file_and_line() {
    let d = tmp_dir("user", "errors");
    let input = d.join("in.png");
    frame_png(&input);
    let broken = "vec4 filter_pixel(ivec2 p, vec4 tl, vec4 t, vec4 tr, vec4 l, vec4 c, vec4 r,\n\
                  vec4 bl, vec4 b, vec4 br) {\n\
    return vec4(undefined_thing, 1.0);\n}\n";
    let stylize = |s: &Path| {
        npr(
            &[
                "stylize",
                input.to_str().unwrap(),
                "-o",
                d.join("x.png").to_str().unwrap(),
                "--style",
                s.to_str().unwrap(),
            ],
            None,
        )
    };
    let o = stylize(&style(&d, "broken.glsl", broken, "[]", ""));
    let file = d.join("shaders/broken.glsl");
    fails_with(&o, &format!("{}:3: ", file.display()));
    assert!(o.stderr.contains("undefined_thing"), "{}", o.stderr);
    let fail = |name: &str, body: &str, decl: &str, values: &str, needle: &str| {
        fails_with(&stylize(&style(&d, name, body, decl, values)), needle);
    };
    // Includes reach npr-ar's own GLSL only.
    fail(
        "inc.glsl",
        "#include \"/etc/passwd\"\n",
        "[]",
        "",
        "may include only npr-ar's GLSL",
    );
    // Parameters are declared, typed and ranged like the built-ins'.
    fail(
        "p1.glsl",
        EDGES,
        "[{ key = \"gain\" }]",
        "",
        "needs default, min and max",
    );
    fail(
        "p2.glsl",
        EDGES,
        "[{ key = \"gain\", default = 1.0, min = 0.0, max = 4.0 }]",
        "gain = 9.0\n",
        "9 is outside [0, 4]",
    );
    fail(
        "p3.glsl",
        EDGES,
        "[{ key = \"iterations\", default = 1.0, min = 0.0, max = 4.0 }]",
        "",
        "key must be a lowercase name",
    );
    fail("p4.glsl", EDGES, "[]", "gain = 1.0\n", "unknown key");
    // Compile bombs stay in the compiler's child process: macros that
    // double 30 times (1 KB of source took glslang 14 GiB in a minute
    // in-process) end it at its memory cap; a forced unroll of a million
    // steps (20 GiB in the driver) is refused, as are its extensions.
    let mut bomb = String::from("#define X0 src_at(p)\n");
    for i in 1..=30 {
        bomb += &format!("#define X{i} (X{} + X{})\n", i - 1, i - 1);
    }
    bomb += "#define NPR_SAMPLE\nvec4 filter_sample(ivec2 p) { return X30; }\n";
    fail("bomb.glsl", &bomb, "[]", "", "out of its 1 GiB of memory");
    let unroll = "#define NPR_SAMPLE\nvec4 filter_sample(ivec2 p) {\n\
        vec4 s = vec4(0.0);\n\
        [[unroll]] for (int i = 0; i < 1000000; i++) { s += src_at(p + ivec2(i, 0)); }\n\
        return s;\n}\n";
    fail(
        "unroll.glsl",
        unroll,
        "[]",
        "",
        "unroll.glsl:4: error: 'attribute' : required extension not requested",
    );
    fail(
        "ext.glsl",
        &format!("#extension GL_EXT_control_flow_attributes : enable\n{unroll}"),
        "[]",
        "",
        "ext.glsl:1: #extension: a user filter gets npr-ar's extensions",
    );
    // Code the driver would compile for minutes (3000 taps written out:
    // 2.5 minutes and 1.4 GB in lavapipe's pipeline creation) is refused
    // by its SPIR-V size.
    let taps: String = (0..3000)
        .map(|k| {
            format!(
                "s += src_at(p + ivec2({}, {}));\n",
                k % 61 - 30,
                k / 61 - 30
            )
        })
        .collect();
    let big = format!(
        "#define NPR_SAMPLE\nvec4 filter_sample(ivec2 p) {{\nvec4 s = vec4(0.0);\n{taps}return s;\n}}\n"
    );
    fail("big.glsl", &big, "[]", "", "KiB a user filter may take");
    // A style cannot name a file outside its folder.
    let s = d.join("escape.toml");
    std::fs::write(&s, "[[pre]]\nfilter = \"../secret.glsl\"\n").unwrap();
    let o = stylize(&s);
    fails_with(&o, "must be a path inside the style's folder");
    assert!(!d.join("x.png").exists());
}

#[test]
fn a_tuned_user_filter_style_saves_and_reads_back() {
    let d = tmp_dir("user", "save");
    let s = style(
        &d,
        "edges.glsl",
        EDGES,
        "[{ key = \"gain\", default = 1.0, min = 0.0, max = 4.0 }]",
        "",
    );
    let st = npr_ar::style::Style::load(s.to_str().unwrap()).unwrap();
    // Written beside the original, it names the same GLSL file.
    let again = d.join("again.toml");
    std::fs::write(&again, st.to_toml()).unwrap();
    let back = npr_ar::style::Style::load(again.to_str().unwrap()).unwrap();
    assert_eq!(back.pre[0].filter.name, st.pre[0].filter.name);
    assert_eq!(back.pre[0].params, st.pre[0].params);
    assert_eq!(st.user_files(), vec![d.join("shaders/edges.glsl")]);
}

/// A separable box blur of `radius`, declared through the separable API in
/// two passes (x, then y): each pass rounds half up in 8 bits.
const BOX: &str = "#define NPR_SAMPLE\n\
vec4 filter_sample(ivec2 p) { return src_at(p); }\n\
#define NPR_SEPARABLE\n\
struct SepKernel { float n; };\n\
struct SepAcc { vec3 sum; };\n\
int sep_dir() { return NPR_SUBPASS + 1; }\n\
int sep_radius() { return int(P(0)); }\n\
SepKernel sep_kernel() { return SepKernel(float(2 * sep_radius() + 1)); }\n\
void sep_next(inout SepKernel k) {}\n\
SepAcc sep_begin(ivec2 p, vec4 c) { return SepAcc(c.rgb); }\n\
void sep_pair(inout SepAcc a, SepKernel k, vec4 lo, vec4 hi) { a.sum += lo.rgb + hi.rgb; }\n\
vec4 sep_end(ivec2 p, SepAcc a, SepKernel k) { return vec4(npr_average(a.sum, k.n), 1.0); }\n";

/// One 1-D box pass of radius r (clamped borders), rounded half up.
fn box_pass(f: &Frame, r: i64, along_x: bool) -> Frame {
    let mut out = Frame::new(f.width, f.height);
    let n = 2 * r as u32 + 1;
    for y in 0..f.height as i64 {
        for x in 0..f.width as i64 {
            let mut s = [0u32; 3];
            for i in -r..=r {
                let q = if along_x {
                    at(f, x + i, y)
                } else {
                    at(f, x, y + i)
                };
                for k in 0..3 {
                    s[k] += q[k] as u32;
                }
            }
            let v = |k: usize| ((2 * s[k] + n) / (2 * n)) as u8;
            out.set_pixel(x as u32, y as u32, [v(0), v(1), v(2), 255]);
        }
    }
    out
}

#[test]
fn a_user_filter_of_two_separable_passes_matches_its_reference() {
    let d = tmp_dir("user", "separable");
    let s = style(
        &d,
        "box.glsl",
        BOX,
        "[{ key = \"radius\", default = 2.0, min = 1.0, max = 8.0 }]",
        "passes = 2\nradius = 5\n",
    );
    // 640x480 and an odd size (row ends inside a buffer block).
    for (w, h) in [(640, 480), (333, 211)] {
        let input = d.join(format!("in-{w}.png"));
        let src = npr_ar::demo::scene(w, h, 0.0, 4);
        image::RgbaImage::from_raw(w, h, src.rgba.clone())
            .unwrap()
            .save(&input)
            .unwrap();
        let want = box_pass(&box_pass(&src, 5, true), 5, false);
        for path in PATHS {
            let out = d.join(format!("box-{w}-{path}.png"));
            let differing = differing_on(&input, &s, path, &out, &want);
            assert_eq!(
                differing, 0,
                "box {w}x{h} on {path}: {differing} pixels differ"
            );
        }
    }
    // Saved and read back, it keeps its passes.
    let st = npr_ar::style::Style::load(s.to_str().unwrap()).unwrap();
    assert_eq!(st.pre[0].filter.passes(&st.pre[0].params), 2);
    let again = d.join("again.toml");
    std::fs::write(&again, st.to_toml()).unwrap();
    let back = npr_ar::style::Style::load(again.to_str().unwrap()).unwrap();
    assert_eq!(back.pre[0].filter.passes(&back.pre[0].params), 2);
    // Passes are for sampling filters, and counted.
    let input = d.join("in-640.png");
    let fail = |name: &str, body: &str, values: &str, needle: &str| {
        let s = style(&d, name, body, "[]", values);
        let o = npr(
            &[
                "stylize",
                input.to_str().unwrap(),
                "-o",
                d.join("x.png").to_str().unwrap(),
                "--style",
                s.to_str().unwrap(),
            ],
            None,
        );
        fails_with(&o, needle);
    };
    fail("e1.glsl", EDGES, "passes = 2\n", "needs a sampling filter");
    fail(
        "e2.glsl",
        BOX,
        "passes = 9\n",
        "passes: expected a whole number of passes, 1 to 4",
    );
    fail("e3.glsl", BOX, "passes = \"two\"\n", ":5:");
    assert!(!d.join("x.png").exists());
}

/// A style's filter that would keep the GPU for minutes ends the run with
/// one clear error once a submission outlives `--gpu-timeout`, headless
/// and in a window (where lavapipe's present would otherwise wait for
/// good). Without the limit, packed buffers cut its loops (8191
/// iterations a pixel) and it finishes in about 20 s: no error, so this
/// fails.
#[test]
fn a_filter_that_keeps_the_gpu_too_long_ends_the_run_with_an_error() {
    let d = tmp_dir("user", "slow");
    let input = d.join("in.png");
    frame_png(&input);
    let decl = "[{ key = \"n\", default = 1.0, min = 0.0, max = 100000.0 }]";
    let s = style(&d, "slow.glsl", &slow_filter(), decl, "n = 60000.0\n");
    let s = s.to_str().unwrap();
    let out = d.join("out.png");
    let o = npr(
        &[
            "--gpu-timeout",
            "2",
            "stylize",
            input.to_str().unwrap(),
            "-o",
            out.to_str().unwrap(),
            "--style",
            s,
        ],
        None,
    );
    fails_with(&o, "did not finish a submission within 2 s");
    assert!(!out.exists(), "a half-made picture was written");
    let x = xvfb(0);
    let o = npr_on(
        Some(&x.name),
        &[
            "--gpu-timeout",
            "2",
            "live",
            "--source",
            "demo",
            "--style",
            s,
            "--frames",
            "10",
        ],
    );
    fails_with(&o, "did not finish a submission within 2 s");
}
