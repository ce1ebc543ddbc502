//! Hot reload and live parameters of `npr-ar live`: a style file edited
//! during a windowed demo run (Xvfb, lavapipe, validation) changes the
//! frames that come out; a broken edit is reported with its line and the
//! last good chain keeps running; keys tune the running style and `w` /
//! `--save-style` write it as a new file.
mod common;

use common::bin::{fails_with, npr, ok, tmp_dir};
use common::display::xvfb;
use npr_ar::io::y4m::Y4mReader;
use std::io::{BufRead, Read};
use std::process::{Command, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

const PLAIN: &str = "name = \"plain\"\n[[pre]]\nfilter = \"mean\"\n";
const BROKEN: &str = "name = \"plain\"\n[[pre]]\nfilter = \"mean\"\niterations = \"many\"\n";
const MAGENTA: &str = "name = \"magenta\"\n[palette]\ncolor1 = [1.0, 0.0, 1.0]\n\
                       color2 = [0.5, 0.0, 0.5]\n[[pre]]\nfilter = \"toon\"\n";

/// Share of a frame's pixels in the toon bands' magentas (either band;
/// black and grey are the others).
fn magenta(f: &npr_ar::frame::Frame) -> f64 {
    let n = f
        .rgba
        .chunks_exact(4)
        .filter(|p| p[0] > 100 && p[1] < 50 && p[2] > 100 && p[0].abs_diff(p[2]) < 40)
        .count();
    n as f64 / (f.width * f.height) as f64
}

/// A `live --record -` run whose stderr lines and stdout video are collected.
struct Run {
    child: std::process::Child,
    rx: mpsc::Receiver<String>,
    log: Vec<String>,
    video: std::thread::JoinHandle<Vec<u8>>,
}

impl Run {
    fn start(args: &[&str], display: Option<&str>) -> Run {
        let mut c = Command::new(env!("CARGO_BIN_EXE_npr-ar"));
        c.args(args).env_remove("WAYLAND_DISPLAY");
        match display {
            Some(d) => c.env("DISPLAY", d),
            None => c.env_remove("DISPLAY"),
        };
        let mut child = c
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        let mut out = child.stdout.take().unwrap();
        let video = std::thread::spawn(move || {
            let mut v = Vec::new();
            out.read_to_end(&mut v).unwrap();
            v
        });
        let (tx, rx) = mpsc::channel::<String>();
        let err = child.stderr.take().unwrap();
        std::thread::spawn(move || {
            for l in std::io::BufReader::new(err).lines().map_while(Result::ok) {
                let _ = tx.send(l);
            }
        });
        Run {
            child,
            rx,
            log: Vec::new(),
            video,
        }
    }

    fn wait_for(&mut self, needle: &str) -> String {
        let t = Instant::now();
        while t.elapsed() < Duration::from_secs(180) {
            if let Ok(l) = self.rx.recv_timeout(Duration::from_millis(100)) {
                self.log.push(l.clone());
                if l.contains(needle) {
                    return l;
                }
            }
        }
        panic!("no {needle:?} in:\n{}", self.log.join("\n"));
    }

    /// Waits for the end; the magenta share of every recorded frame.
    fn finish(mut self, frames: usize) -> Vec<f64> {
        let status = self.child.wait().unwrap();
        self.log.extend(self.rx.try_iter());
        let all = self.log.join("\n");
        assert!(status.success(), "{all}");
        assert!(all.contains("validation: 0 errors, 0 warnings"), "{all}");
        let bytes = self.video.join().unwrap();
        let mut r = Y4mReader::new(std::io::Cursor::new(bytes), "stdout").unwrap();
        let mut v = Vec::new();
        while let Some(f) = r.next_frame().unwrap() {
            v.push(magenta(&f));
        }
        assert_eq!(v.len(), frames);
        v
    }
}

#[test]
fn saving_the_style_file_restyles_the_running_loop() {
    let d = tmp_dir("reload", "edit");
    let style = d.join("style.toml");
    std::fs::write(&style, PLAIN).unwrap();
    let x = xvfb(0);
    let mut run = Run::start(
        &[
            "--validate",
            "live",
            "--source",
            "demo",
            "--frames",
            "150",
            "--style",
            style.to_str().unwrap(),
            "--record",
            "-",
        ],
        Some(&x.name),
    );
    run.wait_for("watching");
    // A broken save: reported with file, line and column; the loop goes on.
    std::fs::write(&style, BROKEN).unwrap();
    let e = run.wait_for("keeps running");
    assert!(
        e.contains(&format!("{}:4:", style.display())) && e.contains("iterations"),
        "{e}"
    );
    // A good save the way editors do it: a new file renamed into place.
    let tmp = d.join(".style.toml.swp");
    std::fs::write(&tmp, MAGENTA).unwrap();
    std::fs::rename(&tmp, &style).unwrap();
    run.wait_for("reloaded");
    let line = run.wait_for("first frame was submitted");
    let ms: f64 = line
        .split("submitted ")
        .nth(1)
        .and_then(|r| r.split(' ').next())
        .and_then(|n| n.parse().ok())
        .unwrap();
    eprintln!("save to first new frame: {ms} ms");
    // The recording shows the plain look first and the magenta toon last.
    let frames = run.finish(150);
    let last = frames[frames.len() - 1];
    eprintln!("magenta: first {:.3}, last {last:.3}", frames[0]);
    assert!(frames[0] < 0.01, "first frame {:.3} magenta", frames[0]);
    assert!(last > 0.3, "last frame {last:.3} magenta");
}

#[test]
fn an_edited_user_glsl_filter_reloads_and_a_broken_one_names_its_line() {
    let d = tmp_dir("reload", "glsl");
    std::fs::create_dir_all(d.join("shaders")).unwrap();
    let glsl = d.join("shaders/look.glsl");
    let body = |rgb: &str| {
        format!(
            "vec4 filter_pixel(ivec2 p, vec4 tl, vec4 t, vec4 tr, vec4 l, vec4 c, vec4 r,\n\
             vec4 bl, vec4 b, vec4 br) {{\n    return vec4({rgb}, 1.0);\n}}\n"
        )
    };
    std::fs::write(&glsl, body("c.rgb")).unwrap();
    let style = d.join("user.toml");
    std::fs::write(&style, "[[pre]]\nfilter = \"shaders/look.glsl\"\n").unwrap();
    let mut run = Run::start(
        &[
            "--validate",
            "live",
            "--headless",
            "--source",
            "demo",
            "--frames",
            "120",
            "--style",
            style.to_str().unwrap(),
            "--record",
            "-",
        ],
        None,
    );
    run.wait_for("watching");
    std::fs::write(&glsl, body("c.rgb * nonsense")).unwrap();
    let e = run.wait_for("keeps running");
    assert!(e.contains(&format!("{}:3:", glsl.display())), "{e}");
    std::fs::write(&glsl, body("vec3(1.0, 0.0, 1.0)")).unwrap();
    run.wait_for("first frame was submitted");
    let frames = run.finish(120);
    assert!(frames[0] < 0.01, "first frame {:.3} magenta", frames[0]);
    // Everything but the object drawn over the pre chain.
    assert!(frames[119] > 0.9, "last frame {:.3} magenta", frames[119]);
}

#[test]
fn keys_tune_the_style_and_save_it_as_a_new_file() {
    let d = tmp_dir("reload", "tune");
    let saved = d.join("tuned.toml");
    // p opens the panel on pre 1 (toon's mean x3): = twice makes it 5;
    // ] moves to pre 2, ] to pre 3 (sobel), . to its threshold, - lowers it.
    let o = npr(
        &[
            "--validate",
            "live",
            "--headless",
            "--source",
            "demo",
            "--frames",
            "10",
            "--style",
            "toon",
            "--save-style",
            saved.to_str().unwrap(),
            "--keys-at",
            "2:p,3:=,4:=,5:],6:],7:.,8:-,9:w",
        ],
        None,
    );
    ok(&o);
    assert!(
        o.stderr
            .contains(&format!("style saved to {}", saved.display())),
        "{}",
        o.stderr
    );
    let s = npr_ar::style::Style::load(saved.to_str().unwrap()).unwrap();
    let toon = npr_ar::style::Style::load("toon").unwrap();
    assert_eq!(s.name, "toon-tuned");
    assert_eq!(s.pre[0].iterations, toon.pre[0].iterations + 2);
    let th = |st: &npr_ar::style::Style| st.pre[2].params[0];
    assert!(th(&s) < th(&toon), "{} vs {}", th(&s), th(&toon));
    assert_eq!(s.pre[1].params, toon.pre[1].params);
    // A second run saving to the same name never replaces it: unsaved
    // changes go to the next free name at exit.
    let before = std::fs::read(&saved).unwrap();
    fails_with(
        &npr(
            &[
                "live",
                "--headless",
                "--source",
                "demo",
                "--frames",
                "3",
                "--save-style",
                saved.to_str().unwrap(),
            ],
            None,
        ),
        "a saved style never replaces one",
    );
    let auto = d.join("auto.toml");
    let o = npr(
        &[
            "--validate",
            "live",
            "--headless",
            "--source",
            "demo",
            "--frames",
            "4",
            "--style",
            saved.to_str().unwrap(),
            "--save-style",
            auto.to_str().unwrap(),
            "--keys-at",
            "2:=,3:w,4:=",
        ],
        None,
    );
    ok(&o);
    assert_eq!(std::fs::read(&saved).unwrap(), before);
    let a = npr_ar::style::Style::load(auto.to_str().unwrap()).unwrap();
    let b = npr_ar::style::Style::load(d.join("auto-2.toml").to_str().unwrap()).unwrap();
    assert_eq!(a.pre[0].iterations, s.pre[0].iterations + 1);
    assert_eq!(b.pre[0].iterations, s.pre[0].iterations + 2);
}

#[test]
fn every_built_in_style_reads_back_from_its_saved_form() {
    for (name, _) in npr_ar::style::BUILTIN {
        let s = npr_ar::style::Style::load(name).unwrap();
        let back = npr_ar::style::Style::parse(&s.to_toml(), "saved").unwrap();
        assert_eq!(format!("{:?}", back), format!("{:?}", s), "{name}");
    }
}
