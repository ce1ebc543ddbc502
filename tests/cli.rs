//! The binary end to end, with --validate: outputs, overwrite protection and
//! bad input (a one-line error, non-zero exit, no panic, no hang, nothing
//! half-written).
use std::path::{Path, PathBuf};

mod common;

use common::bin::{fails_with, npr, ok};

fn tmp(name: &str) -> PathBuf {
    common::bin::tmp_dir("cli", name)
}

fn write_png(path: &Path, w: u32, h: u32) {
    let f = npr_ar::demo::scene(w, h, 0.0, 4);
    image::RgbaImage::from_raw(w, h, f.rgba)
        .unwrap()
        .save(path)
        .unwrap();
}

fn y4m_bytes(w: u32, h: u32, frames: u32, chroma: &str) -> Vec<u8> {
    let mut v = format!("YUV4MPEG2 W{w} H{h} F25:1 Ip A1:1 C{chroma}\n").into_bytes();
    let c = if chroma == "444" {
        npr_ar::io::y4m::Chroma::C444
    } else {
        npr_ar::io::y4m::Chroma::C420
    };
    for t in 0..frames {
        v.extend_from_slice(b"FRAME\n");
        v.extend(npr_ar::io::y4m::from_rgba(
            &npr_ar::demo::scene(w, h, t as f32, 8),
            c,
        ));
    }
    v
}

#[test]
fn demo_to_a_directory_then_refuses_to_overwrite() {
    let d = tmp("demo");
    let out = d.join("frames");
    let o = npr(
        &[
            "--validate",
            "stylize",
            "demo",
            "-o",
            out.to_str().unwrap(),
            "--style",
            "ink",
        ],
        None,
    );
    ok(&o);
    let n = std::fs::read_dir(&out).unwrap().count();
    assert_eq!(n, npr_ar::demo::DEMO_FRAMES as usize);
    let first = out.join("00000.png");
    let before = std::fs::read(&first).unwrap();
    let o = npr(
        &[
            "stylize",
            "demo",
            "-o",
            out.to_str().unwrap(),
            "--style",
            "oil",
        ],
        None,
    );
    fails_with(&o, "already exists");
    assert_eq!(
        std::fs::read(&first).unwrap(),
        before,
        "existing output was changed"
    );
    let o = npr(
        &[
            "--validate",
            "stylize",
            "demo",
            "-o",
            out.to_str().unwrap(),
            "--style",
            "oil",
            "--force",
        ],
        None,
    );
    ok(&o);
    assert_ne!(std::fs::read(&first).unwrap(), before);
}

#[test]
fn png_jpeg_and_pattern_inputs() {
    let d = tmp("stills");
    write_png(&d.join("in.png"), 321, 241);
    let img = image::open(d.join("in.png")).unwrap().to_rgb8();
    img.save(d.join("in.jpg")).unwrap();
    for input in ["in.png", "in.jpg"] {
        let out = d.join(format!("{input}-out.png"));
        let o = npr(
            &[
                "--validate",
                "stylize",
                d.join(input).to_str().unwrap(),
                "-o",
                out.to_str().unwrap(),
                "--style",
                "paper",
            ],
            None,
        );
        ok(&o);
        let r = image::open(&out).unwrap();
        assert_eq!((r.width(), r.height()), (321, 241));
    }
    let seq = d.join("seq");
    std::fs::create_dir_all(&seq).unwrap();
    for i in 1..=3 {
        write_png(&seq.join(format!("f{i:03}.png")), 64, 48);
    }
    let pattern = seq.join("f%03d.png");
    let out_pattern = d.join("o/%02d.png");
    let o = npr(
        &[
            "--validate",
            "stylize",
            pattern.to_str().unwrap(),
            "-o",
            out_pattern.to_str().unwrap(),
        ],
        None,
    );
    ok(&o);
    assert!(
        d.join("o/00.png").exists() && d.join("o/02.png").exists() && !d.join("o/03.png").exists()
    );
    // A directory of images as input, one .png as output: refused (several frames).
    let o = npr(
        &[
            "stylize",
            seq.to_str().unwrap(),
            "-o",
            d.join("one.png").to_str().unwrap(),
        ],
        None,
    );
    fails_with(&o, "several frames");
}

#[test]
fn y4m_file_and_pipes() {
    let d = tmp("y4m");
    let input = d.join("in.y4m");
    std::fs::write(&input, y4m_bytes(96, 64, 3, "420jpeg")).unwrap();
    let out = d.join("out.y4m");
    ok(&npr(
        &[
            "--validate",
            "stylize",
            input.to_str().unwrap(),
            "-o",
            out.to_str().unwrap(),
            "--style",
            "toon",
        ],
        None,
    ));
    let bytes = std::fs::read(&out).unwrap();
    assert!(bytes.starts_with(b"YUV4MPEG2 W96 H64 F25:1"));
    assert_eq!(bytes.windows(6).filter(|w| w == b"FRAME\n").count(), 3);
    // stdin to stdout, 4:4:4 kept.
    let o = npr(
        &["--validate", "stylize", "-", "-o", "-", "--style", "gooch"],
        Some(&y4m_bytes(33, 17, 2, "444")),
    );
    ok(&o);
    assert!(o.stdout.starts_with(b"YUV4MPEG2 W33 H17"));
    let header_end = o.stdout.iter().position(|b| *b == b'\n').unwrap();
    assert!(String::from_utf8_lossy(&o.stdout[..header_end]).contains("C444"));
    assert_eq!(o.stdout.len(), header_end + 1 + 2 * (6 + 33 * 17 * 3));
}

/// Frames in flight overlap decoding, GPU work and encoding; the bytes out
/// are the same, in order, whatever the depth (a 4:4:4 clip, so the frames
/// differ and any reordering shows).
#[test]
fn stylize_frames_in_flight_give_identical_bytes_in_order() {
    let d = tmp("in-flight");
    let input = d.join("in.y4m");
    std::fs::write(&input, y4m_bytes(160, 120, 7, "444")).unwrap();
    let mut outs = Vec::new();
    for n in ["1", "2", "3"] {
        let out = d.join(format!("out{n}.y4m"));
        ok(&npr(
            &[
                "--validate",
                "stylize",
                input.to_str().unwrap(),
                "-o",
                out.to_str().unwrap(),
                "--style",
                "thesis",
                "--frames-in-flight",
                n,
                "--force",
            ],
            None,
        ));
        outs.push(std::fs::read(&out).unwrap());
    }
    assert_eq!(outs[0].windows(6).filter(|w| w == b"FRAME\n").count(), 7);
    assert!(outs[0] == outs[1] && outs[1] == outs[2]);
    fails_with(
        &npr(
            &[
                "stylize",
                "demo",
                "-o",
                d.join("x.png").to_str().unwrap(),
                "--frames-in-flight",
                "4",
            ],
            None,
        ),
        "--frames-in-flight must be 1, 2 or 3",
    );
}

#[test]
fn bad_images_fail_cleanly() {
    let d = tmp("bad-images");
    let corrupt = d.join("corrupt.png");
    std::fs::write(&corrupt, b"\x89PNG\r\n\x1a\nthis is not a png").unwrap();
    fails_with(
        &npr(
            &[
                "stylize",
                corrupt.to_str().unwrap(),
                "-o",
                d.join("a.png").to_str().unwrap(),
            ],
            None,
        ),
        "corrupt.png",
    );
    write_png(&d.join("good.png"), 200, 100);
    let bytes = std::fs::read(d.join("good.png")).unwrap();
    let truncated = d.join("truncated.png");
    std::fs::write(&truncated, &bytes[..bytes.len() / 2]).unwrap();
    fails_with(
        &npr(
            &[
                "stylize",
                truncated.to_str().unwrap(),
                "-o",
                d.join("b.png").to_str().unwrap(),
            ],
            None,
        ),
        "truncated.png",
    );
    assert!(!d.join("b.png").exists());
    fails_with(
        &npr(
            &[
                "stylize",
                d.join("missing.png").to_str().unwrap(),
                "-o",
                d.join("c.png").to_str().unwrap(),
            ],
            None,
        ),
        "does not exist",
    );
    // Nothing partial left behind.
    let leftovers: Vec<_> = std::fs::read_dir(&d)
        .unwrap()
        .flatten()
        .filter(|e| e.file_name().to_string_lossy().contains("partial"))
        .collect();
    assert!(leftovers.is_empty());
}

#[test]
fn bad_y4m_fails_cleanly_and_leaves_no_output() {
    let d = tmp("bad-y4m");
    let out = d.join("out.y4m");
    let cases: Vec<(&str, Vec<u8>, &str)> = vec![
        (
            "truncated",
            {
                // Inside the first frame: no whole frame to read.
                let mut v = y4m_bytes(64, 48, 1, "420");
                v.truncate(v.len() - 100);
                v
            },
            "truncated",
        ),
        (
            "c422",
            b"YUV4MPEG2 W64 H48 F25:1 C422\nFRAME\n".to_vec(),
            "unsupported Y4M colour space",
        ),
        (
            "c420p10",
            b"YUV4MPEG2 W64 H48 C420p10\n".to_vec(),
            "unsupported Y4M colour space",
        ),
        ("zero", b"YUV4MPEG2 W0 H48\n".to_vec(), "empty"),
        (
            "absurd",
            b"YUV4MPEG2 W100000 H100000\n".to_vec(),
            "larger than",
        ),
        ("nosig", b"RIFF....".to_vec(), "not a Y4M"),
        ("noframe", b"YUV4MPEG2 W4 H4\nFRAMX\n".to_vec(), "FRAME"),
    ];
    for (name, bytes, needle) in cases {
        let input = d.join(format!("{name}.y4m"));
        std::fs::write(&input, bytes).unwrap();
        let o = npr(
            &[
                "stylize",
                input.to_str().unwrap(),
                "-o",
                out.to_str().unwrap(),
            ],
            None,
        );
        fails_with(&o, needle);
        assert!(!out.exists(), "{name}: output left behind");
        assert!(
            !d.join(".out.y4m.partial").exists(),
            "{name}: partial output left behind"
        );
    }
}

#[test]
fn a_y4m_cut_short_reads_its_whole_frames_and_says_so() {
    // What a killed recording leaves: whole frames, then part of one (or
    // part of a FRAME marker).
    let d = tmp("cut-y4m");
    let frame = 6 + 64 * 48 * 3 / 2;
    // The last frame loses 100 bytes, or all but "FRA".
    for (name, cut) in [("inside-frame", 100), ("inside-marker", frame - 3)] {
        let mut v = y4m_bytes(64, 48, 3, "420");
        v.truncate(v.len() - cut);
        let input = d.join(format!("{name}.y4m"));
        std::fs::write(&input, v).unwrap();
        let out = d.join(format!("{name}-out.y4m"));
        let o = npr(
            &[
                "--validate",
                "stylize",
                input.to_str().unwrap(),
                "-o",
                out.to_str().unwrap(),
            ],
            None,
        );
        ok(&o);
        let err = &o.stderr;
        assert!(
            err.contains("ends inside frame 3") && err.contains("read its 2 whole frames"),
            "{name}: {err}"
        );
        let bytes = std::fs::read(&out).unwrap();
        assert_eq!(bytes.windows(6).filter(|w| w == b"FRAME\n").count(), 2);
    }
}

#[test]
fn bad_styles_fail_cleanly() {
    let d = tmp("bad-styles");
    let out = d.join("x.png");
    fails_with(
        &npr(
            &[
                "stylize",
                "demo",
                "-o",
                d.to_str().unwrap(),
                "--style",
                "nope",
            ],
            None,
        ),
        "unknown style",
    );
    let f = d.join("broken.toml");
    std::fs::write(&f, "[[pre]]\nfilter = \"mean\"\niterations = -1\n").unwrap();
    fails_with(
        &npr(
            &[
                "stylize",
                "demo",
                "-o",
                out.to_str().unwrap(),
                "--style",
                f.to_str().unwrap(),
            ],
            None,
        ),
        "broken.toml:3:",
    );
    std::fs::write(&f, "[[pre]\n").unwrap();
    fails_with(
        &npr(
            &[
                "stylize",
                "demo",
                "-o",
                out.to_str().unwrap(),
                "--style",
                f.to_str().unwrap(),
            ],
            None,
        ),
        "broken.toml:1:",
    );
}

#[test]
fn styles_devices_and_help() {
    let o = npr(&["styles"], None);
    assert_eq!(o.code, 0);
    let text = String::from_utf8_lossy(&o.stdout).to_string();
    for name in ["toon", "gooch", "ink", "paper", "oil", "thesis"] {
        assert!(text.contains(name), "{text}");
    }
    let o = npr(&["devices"], None);
    assert_eq!(o.code, 0);
    assert!(String::from_utf8_lossy(&o.stdout).contains("timestamps"));
    for sub in ["stylize", "bench", "styles", "devices"] {
        assert_eq!(npr(&[sub, "--help"], None).code, 0);
    }
}

/// `npr-ar --validate bench ARGS --json F` in its own folder: F's document.
fn bench_json(name: &str, args: &[&str]) -> serde_json::Value {
    let json = tmp(name).join("bench.json");
    let mut all = vec!["--validate", "bench"];
    all.extend_from_slice(args);
    all.extend_from_slice(&["--json", json.to_str().unwrap()]);
    ok(&npr(&all, None));
    serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap()
}

#[test]
fn bench_writes_json() {
    let v = bench_json(
        "bench",
        &[
            "--sizes",
            "64x48",
            "--filters",
            "none,mean,snn",
            "--iterations",
            "2",
            "--frames",
            "2",
            "--path",
            "all",
        ],
    );
    let results = v["results"].as_array().unwrap();
    assert_eq!(results.len(), 3 + 3 + 3);
    for r in results {
        for key in [
            "size",
            "filter",
            "iterations",
            "path",
            "gpu_ms_per_frame",
            "gpu_ms_per_frame_p95",
            "gpu_ms_per_pass",
            "fps",
            "cpu_ms_per_frame",
        ] {
            assert!(r.get(key).is_some(), "{key} missing in {r}");
        }
        assert!(r["gpu_ms_per_frame"].as_f64().unwrap() > 0.0);
    }
    assert!(v["device"]["name"].is_string());
}

/// `bench --objects` reports what each outline submitted, in counts that
/// do not swing: the selections submit fewer primitives than all back
/// faces, the offsets one draw per offset.
#[test]
fn bench_objects_counts_the_outline() {
    let v = bench_json(
        "bench-objects",
        &["--objects", "--sizes", "320x240", "--frames", "1"],
    );
    let rows = v["objects"].as_array().unwrap();
    let row = |model: &str, outline: &str| {
        rows.iter()
            .find(|r| r["model"] == model && r["outline"] == outline)
            .unwrap_or_else(|| panic!("no {outline} row for {model}"))
    };
    let n = |r: &serde_json::Value, key: &str| r[key].as_u64().unwrap();
    for model in ["teapot", "torus-knot", "icosphere", "hex-nut"] {
        assert_eq!(n(row(model, "none"), "outline_draws"), 0);
        let (lines, all) = (row(model, "wide lines"), row(model, "lines, all backs"));
        assert_eq!(lines["outline_kind"], "lines");
        assert_eq!(all["outline_kind"], "tris");
        // Polygon mode LINE draws up to three lines per triangle submitted.
        assert!(n(lines, "outline_primitives") < 3 * n(all, "outline_primitives") / 2);
        let (offsets, every) = (
            row(model, "offset back faces"),
            row(model, "offsets, all backs"),
        );
        assert!(n(offsets, "outline_primitives") < n(every, "outline_primitives"));
        assert!(n(offsets, "outline_draws") > 1);
        assert_eq!(n(offsets, "outline_draws"), n(every, "outline_draws"));
        assert_eq!(n(every, "outline_primitives"), n(all, "outline_primitives"));
    }
}

#[test]
fn render_models_and_bad_models() {
    let d = tmp("render");
    let out = d.join("teapot.png");
    let o = npr(
        &[
            "--validate",
            "render",
            "--model",
            "teapot",
            "--style",
            "thesis",
            "--size",
            "200x150",
            "-o",
            out.to_str().unwrap(),
        ],
        None,
    );
    ok(&o);
    let img = image::open(&out).unwrap();
    assert_eq!((img.width(), img.height()), (200, 150));
    fails_with(
        &npr(&["render", "-o", out.to_str().unwrap()], None),
        "already exists",
    );
    let bg = d.join("bg.png");
    write_png(&bg, 120, 90);
    let out2 = d.join("nut.png");
    ok(&npr(
        &[
            "--validate",
            "render",
            "--model",
            "hex-nut",
            "--shading",
            "gooch",
            "--silhouette",
            "4",
            "--silhouette-fallback",
            "--background",
            bg.to_str().unwrap(),
            "-o",
            out2.to_str().unwrap(),
        ],
        None,
    ));
    assert_eq!(image::open(&out2).unwrap().width(), 120);
    let broken = d.join("broken.glb");
    std::fs::write(&broken, b"glTF\x02\x00\x00\x00garbage").unwrap();
    fails_with(
        &npr(
            &[
                "render",
                "--model",
                broken.to_str().unwrap(),
                "-o",
                d.join("x.png").to_str().unwrap(),
            ],
            None,
        ),
        "broken.glb",
    );
    fails_with(
        &npr(
            &[
                "render",
                "--model",
                "dragon",
                "-o",
                d.join("y.png").to_str().unwrap(),
            ],
            None,
        ),
        "not a bundled model",
    );
    let o = npr(&["models"], None);
    assert!(String::from_utf8_lossy(&o.stdout).contains("teapot"));
}

#[test]
fn markers_generate_and_track_them_back() {
    let d = tmp("markers");
    let png = d.join("tags.png");
    let o = npr(
        &[
            "markers",
            "generate",
            "--ids",
            "2-4",
            "--size-mm",
            "40",
            "--dpi",
            "150",
            "-o",
            png.to_str().unwrap(),
        ],
        None,
    );
    assert_eq!(o.code, 0, "{}", o.stderr);
    let json = d.join("track.json");
    let o = npr(
        &[
            "track",
            png.to_str().unwrap(),
            "--marker-size",
            "0.04",
            "--json",
            json.to_str().unwrap(),
        ],
        None,
    );
    assert_eq!(o.code, 0, "{}", o.stderr);
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    let mut ids: Vec<u64> = v[0]["markers"]
        .as_array()
        .unwrap()
        .iter()
        .map(|m| m["id"].as_u64().unwrap())
        .collect();
    ids.sort();
    assert_eq!(ids, [2, 3, 4]);
    let m = &v[0]["markers"][0];
    assert_eq!(m["rotation"].as_array().unwrap().len(), 9);
    assert_eq!(m["corners"].as_array().unwrap().len(), 4);
    assert!(m["reprojection_error_px"].as_f64().unwrap() < 0.5);
    // PDF and SVG at physical size; refuse to overwrite; bad ids.
    let pdf = d.join("tags.pdf");
    assert_eq!(
        npr(
            &[
                "markers",
                "generate",
                "--ids",
                "0-20",
                "-o",
                pdf.to_str().unwrap()
            ],
            None
        )
        .code,
        0
    );
    let bytes = std::fs::read(&pdf).unwrap();
    assert!(bytes.starts_with(b"%PDF-1.4") && bytes.ends_with(b"%%EOF\n"));
    // 80 mm squares with their white ring and quiet zone: two per A4 page.
    assert!(
        String::from_utf8_lossy(&bytes).contains("/Count 11"),
        "21 markers take 11 pages"
    );
    let svg = d.join("tags.svg");
    assert_eq!(
        npr(
            &[
                "markers",
                "generate",
                "--ids",
                "0",
                "--size-mm",
                "80",
                "-o",
                svg.to_str().unwrap()
            ],
            None
        )
        .code,
        0
    );
    assert!(
        std::fs::read_to_string(&svg)
            .unwrap()
            .contains("width=\"80.0000\" height=\"10.0000\""),
        "top border: 8 modules of 10 mm"
    );
    fails_with(
        &npr(&["markers", "generate", "-o", svg.to_str().unwrap()], None),
        "already exists",
    );
    fails_with(
        &npr(
            &[
                "markers",
                "generate",
                "--ids",
                "999",
                "-o",
                d.join("x.svg").to_str().unwrap(),
            ],
            None,
        ),
        "ids 0..",
    );
    fails_with(
        &npr(
            &[
                "markers",
                "generate",
                "--family",
                "tag7",
                "-o",
                d.join("y.svg").to_str().unwrap(),
            ],
            None,
        ),
        "unknown tag family",
    );
    fails_with(
        &npr(
            &[
                "track",
                png.to_str().unwrap(),
                "--intrinsics",
                d.join("none.yml").to_str().unwrap(),
            ],
            None,
        ),
        "none.yml",
    );
}

#[test]
fn template_markers_train_print_and_track() {
    use npr_ar::tracking::template::{marker_image, Pattern, PATT_SIZE};
    let d = tmp("patt");
    // A project-made picture: an L of blue on white with a red dot.
    let mut px = vec![255.0f32; PATT_SIZE * PATT_SIZE * 3];
    for i in 2..14 {
        for c in [(3, i), (4, i), (i, 12), (i, 13)] {
            px[(c.1 * PATT_SIZE + c.0) * 3..][..3].copy_from_slice(&[30.0, 60.0, 170.0]);
        }
    }
    px[(4 * PATT_SIZE + 11) * 3..][..3].copy_from_slice(&[210.0, 20.0, 20.0]);
    let img = marker_image(&Pattern::from_sample("l", px), 200, 50);
    let picture = d.join("l.png");
    image::RgbaImage::from_raw(img.width, img.height, img.rgba.clone())
        .unwrap()
        .save(&picture)
        .unwrap();
    let patt = d.join("l.patt");
    let o = npr(
        &[
            "markers",
            "train",
            picture.to_str().unwrap(),
            "-o",
            patt.to_str().unwrap(),
        ],
        None,
    );
    assert_eq!(o.code, 0, "{}", o.stderr);
    assert!(Pattern::load(&patt).is_ok());
    let sheet = d.join("sheet.png");
    let o = npr(
        &[
            "markers",
            "generate",
            "--patt",
            patt.to_str().unwrap(),
            "--size-mm",
            "60",
            "--dpi",
            "120",
            "-o",
            sheet.to_str().unwrap(),
        ],
        None,
    );
    assert_eq!(o.code, 0, "{}", o.stderr);
    let pdf = d.join("sheet.pdf");
    assert_eq!(
        npr(
            &[
                "markers",
                "generate",
                "--patt",
                patt.to_str().unwrap(),
                "-o",
                pdf.to_str().unwrap()
            ],
            None
        )
        .code,
        0
    );
    let json = d.join("t.json");
    let o = npr(
        &[
            "track",
            sheet.to_str().unwrap(),
            "--patt",
            patt.to_str().unwrap(),
            "--json",
            json.to_str().unwrap(),
        ],
        None,
    );
    assert_eq!(o.code, 0, "{}", o.stderr);
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    let m = &v[0]["markers"][0];
    assert_eq!(m["family"], "patt:l", "{v}");
    // Upright on the sheet: TL is the top-left corner.
    let c = m["corners"].as_array().unwrap();
    assert!(
        c[0][0].as_f64().unwrap() < c[1][0].as_f64().unwrap()
            && c[0][1].as_f64().unwrap() < c[3][1].as_f64().unwrap()
    );
    let bad = d.join("bad.patt");
    std::fs::write(&bad, "1 2 3\n").unwrap();
    fails_with(
        &npr(
            &[
                "track",
                sheet.to_str().unwrap(),
                "--patt",
                bad.to_str().unwrap(),
            ],
            None,
        ),
        "bad.patt",
    );
}

/// `page`: captures as a comic page. Three flat panels two to a row on a
/// 600-pixel page: margins 20, gutters 12, borders 3, cells 274x205 (the
/// first panel's 4:3), the last row's one panel 560 wide, a portrait
/// panel cropped to fill its cell, a caption box with ink in it.
#[test]
fn comic_page_of_three_panels() {
    let d = tmp("page");
    let out = d.join("page.png");
    let _ = std::fs::remove_file(&out);
    let mut panels = Vec::new();
    for (name, w, h, c) in [
        ("r", 400, 300, [200u8, 30, 30]),
        ("g", 400, 300, [30, 180, 60]),
        ("b", 200, 300, [40, 60, 210]),
    ] {
        let p = d.join(format!("{name}.png"));
        image::RgbImage::from_pixel(w, h, image::Rgb(c))
            .save(&p)
            .unwrap();
        panels.push((p.to_str().unwrap().to_string(), c));
    }
    let o = out.to_str().unwrap();
    let mut args = vec!["page"];
    args.extend(panels.iter().map(|(p, _)| p.as_str()));
    args.extend([
        "-o",
        o,
        "--width",
        "600",
        "--caption",
        "Meanwhile...",
        "--bubble",
        "3:0.5,0.8:Hi!",
    ]);
    let run = npr(&args, None);
    assert_eq!(run.code, 0, "{}", run.stderr);
    let page = image::open(&out).unwrap().to_rgb8();
    assert_eq!(page.dimensions(), (600, 20 + 205 + 12 + 205 + 20));
    let near = |x: u32, y: u32, c: [u8; 3]| {
        let p = page.get_pixel(x, y).0;
        assert!(
            (0..3).all(|k| p[k].abs_diff(c[k]) <= 1),
            "({x}, {y}) is {p:?}, not {c:?}"
        );
    };
    let (ink, paper) = ([0, 0, 0], [255, 255, 255]);
    near(157, 150, panels[0].1);
    near(443, 122, panels[1].1);
    near(100, 339, panels[2].1);
    near(570, 339, panels[2].1);
    for (x, y) in [(21, 100), (292, 100), (21, 339), (578, 339), (300, 238)] {
        near(x, y, ink);
    }
    for (x, y) in [(5, 5), (300, 100), (300, 230), (581, 339), (590, 450)] {
        near(x, y, paper);
    }
    // The caption box in panel 1's corner: its colour, and letters in ink.
    near(25, 25, [255, 244, 196]);
    let inked = (29..220)
        .flat_map(|x| (29..45).map(move |y| (x, y)))
        .filter(|(x, y)| page.get_pixel(*x, *y).0 == [0, 0, 0])
        .count();
    assert!(inked > 100, "{inked} ink pixels in the caption");
    // Panel 3's bubble (interior 23..577 x 240..436): pointing at (300,
    // 397), centred 2 * 20.2 + 24.5 px above it: white inside, an ink
    // outline above, ink letters, an ink tip at the point.
    let ink_near = |x0: u32, y0: u32, r: u32| {
        (x0 - r..=x0 + r)
            .flat_map(|x| (y0 - r..=y0 + r).map(move |y| (x, y)))
            .any(|(x, y)| page.get_pixel(x, y).0 == [0, 0, 0])
    };
    near(265, 353, paper);
    near(300, 331, ink);
    let letters = (276..324)
        .flat_map(|x| (345..361).map(move |y| (x, y)))
        .filter(|(x, y)| page.get_pixel(*x, *y).0 == [0, 0, 0])
        .count();
    assert!(letters > 20, "{letters} ink pixels of the bubble's text");
    assert!(ink_near(300, 399, 2), "no tail at the point");
    // Refusals, each before anything is written.
    let before = std::fs::read(&out).unwrap();
    fails_with(&npr(&["page", &panels[0].0, "-o", o], None), "exists");
    assert_eq!(std::fs::read(&out).unwrap(), before);
    let other = d.join("other.png");
    let o2 = other.to_str().unwrap();
    fails_with(
        &npr(&["page", "/nonexistent/x.png", "-o", o2], None),
        "does not exist",
    );
    fails_with(&npr(&["page", &panels[0].0, "-o", "page.y4m"], None), "PNG");
    fails_with(
        &npr(
            &[
                "page",
                &panels[0].0,
                "-o",
                o2,
                "--caption",
                "a",
                "--caption",
                "b",
            ],
            None,
        ),
        "2 captions for 1 panels",
    );
    fails_with(
        &npr(
            &["page", &panels[0].0, "-o", o2, "--bubble", "2:0.5,0.5:hi"],
            None,
        ),
        "panel 2 of 1",
    );
    let many = vec![panels[0].0.as_str(); 65];
    let mut args = vec!["page"];
    args.extend(many);
    args.extend(["-o", o2]);
    fails_with(&npr(&args, None), "at most 64");
    assert!(!other.exists());
}

/// `styles --sheet --input --style`: the styles named, in that order, on
/// the user's picture scaled to fit 640x640: a style without steps shows
/// the picture itself; a bad style file fails before anything is written.
#[test]
fn styles_contact_sheet_of_named_styles_on_a_picture() {
    let d = tmp("sheet-input");
    let (input, out, plain) = (
        d.join("flat.png"),
        d.join("sheet.png"),
        d.join("plain.toml"),
    );
    let _ = std::fs::remove_file(&out);
    // 400x300 of one colour: 640x480 once scaled, tiles of 320x240.
    let colour = [40u8, 90, 200, 255];
    image::RgbaImage::from_pixel(400, 300, image::Rgba(colour))
        .save(&input)
        .unwrap();
    std::fs::write(&plain, "name = \"plain\"\ndescription = \"no steps\"\n").unwrap();
    let (i, o, p) = (
        input.to_str().unwrap(),
        out.to_str().unwrap(),
        plain.to_str().unwrap(),
    );
    let run = npr(
        &[
            "--validate",
            "styles",
            "--sheet",
            o,
            "--input",
            i,
            "--style",
            p,
            "--style",
            "comic",
        ],
        None,
    );
    ok(&run);
    let stdout = String::from_utf8_lossy(&run.stdout);
    // Listed in the order given, the file by its style's name.
    let listed: Vec<&str> = stdout.lines().filter(|l| !l.starts_with(' ')).collect();
    assert!(listed.len() == 2 && listed[0].starts_with("plain") && listed[1].starts_with("comic"));
    let sheet = image::open(&out).unwrap().to_rgba8();
    assert_eq!(sheet.dimensions(), (2 * 320, 240 + 24));
    // The top left of each tile is the wall, far from the object.
    let corner = |x0: u32| -> Vec<[u8; 4]> {
        (0..40)
            .flat_map(|y| (x0..x0 + 40).map(move |x| (x, y)))
            .map(|(x, y)| sheet.get_pixel(x, y).0)
            .collect()
    };
    assert!(
        corner(0).iter().all(|p| *p == colour),
        "plain tile: {:?}",
        corner(0)[0]
    );
    let comic = corner(320);
    let moved = comic.iter().filter(|p| p[..3] != colour[..3]).count();
    assert!(
        moved > 1000,
        "comic left the picture as it was ({:?})",
        comic[0]
    );
    // A broken style file: its error, and no sheet.
    std::fs::remove_file(&out).unwrap();
    std::fs::write(&plain, "[[post]]\nfilter = \"nope\"\n").unwrap();
    let bad = npr(&["styles", "--sheet", o, "--input", i, "--style", p], None);
    fails_with(&bad, "plain.toml");
    assert!(!out.exists());
    // --input without a sheet says so.
    let lone = npr(&["styles", "--input", i], None);
    assert!(
        lone.code == 2 && lone.stderr.contains("--sheet"),
        "{}",
        lone.stderr
    );
}

/// `styles --sheet`: one tile per built-in style, each unlike the others,
/// and an existing sheet is not overwritten without --force.
#[test]
fn styles_contact_sheet() {
    let d = tmp("sheet");
    let out = d.join("sheet.png");
    let _ = std::fs::remove_file(&out);
    let o = npr(
        &["--validate", "styles", "--sheet", out.to_str().unwrap()],
        None,
    );
    ok(&o);
    assert!(String::from_utf8_lossy(&o.stdout).contains("comic"));
    let sheet = image::open(&out).unwrap().to_rgba8();
    let n = npr_ar::style::BUILTIN.len() as u32;
    let (tw, th) = (320, 264);
    assert_eq!(sheet.dimensions(), (4 * tw, n.div_ceil(4) * th));
    let tile = |i: u32| -> Vec<u8> {
        let (x0, y0) = ((i % 4) * tw, (i / 4) * th);
        let mut v = Vec::new();
        for y in y0..y0 + 240 {
            for x in x0..x0 + tw {
                v.extend_from_slice(&sheet.get_pixel(x, y).0[..3]);
            }
        }
        v
    };
    let tiles: Vec<Vec<u8>> = (0..n).map(tile).collect();
    for i in 0..tiles.len() {
        for j in 0..i {
            let d: u64 = tiles[i]
                .iter()
                .zip(&tiles[j])
                .map(|(a, b)| a.abs_diff(*b) as u64)
                .sum();
            let mean = d as f64 / tiles[i].len() as f64;
            assert!(mean > 1.0, "tiles {j} and {i} look alike ({mean:.2})");
        }
    }
    let before = std::fs::read(&out).unwrap();
    fails_with(
        &npr(&["styles", "--sheet", out.to_str().unwrap()], None),
        "exists",
    );
    assert_eq!(std::fs::read(&out).unwrap(), before);
}
