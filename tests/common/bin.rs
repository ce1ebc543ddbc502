//! Running the `npr-ar` binary from tests: a hang or a panic fails the
//! test; helpers for a clean success and a clean one-line failure.
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

pub struct Out {
    pub code: i32,
    pub stdout: Vec<u8>,
    pub stderr: String,
}

pub fn npr(args: &[&str], stdin: Option<&[u8]>) -> Out {
    run(args, stdin, |_| {})
}

/// `npr-ar` on X display `display` (None: no display at all).
pub fn npr_on(display: Option<&str>, args: &[&str]) -> Out {
    run(args, None, |c| {
        c.env_remove("WAYLAND_DISPLAY");
        match display {
            Some(d) => c.env("DISPLAY", d),
            None => c.env_remove("DISPLAY"),
        };
    })
}

fn run(args: &[&str], stdin: Option<&[u8]>, env: impl FnOnce(&mut Command)) -> Out {
    // `timeout` turns a hang into a failure instead of a stuck suite.
    let mut c = Command::new("timeout");
    c.arg("300").arg(env!("CARGO_BIN_EXE_npr-ar")).args(args);
    env(&mut c);
    let mut child = c
        .stdin(if stdin.is_some() {
            Stdio::piped()
        } else {
            Stdio::null()
        })
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("run npr-ar");
    if let Some(data) = stdin {
        let mut s = child.stdin.take().unwrap();
        let data = data.to_vec();
        std::thread::spawn(move || {
            let _ = s.write_all(&data);
        });
    }
    let o = child.wait_with_output().unwrap();
    let out = Out {
        code: o.status.code().unwrap_or(-1),
        stdout: o.stdout,
        stderr: String::from_utf8_lossy(&o.stderr).into(),
    };
    assert_ne!(out.code, 124, "npr-ar hung: {args:?}");
    assert!(
        !out.stderr.contains("panicked"),
        "npr-ar panicked: {}",
        out.stderr
    );
    out
}

/// A fresh folder `group/name` under cargo's test temporary folder.
pub fn tmp_dir(group: &str, name: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join(group)
        .join(name);
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

pub fn ok(o: &Out) {
    assert_eq!(o.code, 0, "stderr: {}", o.stderr);
    assert!(
        o.stderr.contains("validation: 0 errors, 0 warnings"),
        "stderr: {}",
        o.stderr
    );
}

/// A clean failure: exit 1, one error line naming `needle`.
pub fn fails_with(o: &Out, needle: &str) {
    assert_eq!(o.code, 1, "expected failure, stderr: {}", o.stderr);
    let lines: Vec<&str> = o
        .stderr
        .lines()
        .filter(|l| l.starts_with("npr-ar: error:"))
        .collect();
    assert_eq!(lines.len(), 1, "stderr: {}", o.stderr);
    assert!(
        lines[0].contains(needle),
        "expected '{needle}' in: {}",
        lines[0]
    );
}
