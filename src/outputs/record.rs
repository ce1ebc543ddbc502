//! Recording the live loop as Y4M (C420, BT.601 limited range: what ffmpeg
//! and every editor read): to a file created for this run (an existing one
//! is never touched) or to stdout (`--record -`, for a pipe into ffmpeg).
//! Each frame goes out in one write straight to the file, unbuffered, so a
//! killed run leaves every whole frame it wrote; the Y4M reader takes a
//! last frame cut short as the end of the stream.
#![forbid(unsafe_code)]

use super::VideoSink;
use std::io::Write;
use std::path::{Path, PathBuf};

enum Target {
    File(std::fs::File),
    Stdout,
}

pub struct Y4mRecording {
    target: Target,
    name: String,
    buf: Vec<u8>,
    frames: u64,
}

impl Drop for Y4mRecording {
    fn drop(&mut self) {
        // A file this run created and never wrote a frame to (a run that
        // failed to start, r pressed twice) is not left behind.
        if self.frames == 0 && matches!(self.target, Target::File(_)) {
            let _ = std::fs::remove_file(&self.name);
        }
    }
}

/// Creates `path` (never replacing a file) or takes stdout for `-`.
pub fn create(path: &str) -> anyhow::Result<Y4mRecording> {
    if path == "-" {
        return Ok(Y4mRecording {
            target: Target::Stdout,
            name: "stdout".into(),
            buf: Vec::new(),
            frames: 0,
        });
    }
    let p = Path::new(path);
    if !p.extension().is_some_and(|e| e.eq_ignore_ascii_case("y4m")) {
        anyhow::bail!("--record {path}: recordings are Y4M; name a .y4m file or - for stdout");
    }
    if let Some(parent) = p.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(parent)
            .map_err(|e| anyhow::anyhow!("--record {path}: cannot create its folder ({e})"))?;
    }
    let file = std::fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .open(p)
        .map_err(|e| match e.kind() {
            std::io::ErrorKind::AlreadyExists => anyhow::anyhow!(
                "--record {path}: the file exists; a recording never replaces one (name another)"
            ),
            _ => anyhow::anyhow!("--record {path}: {e}"),
        })?;
    Ok(Y4mRecording {
        target: Target::File(file),
        name: path.into(),
        buf: Vec::new(),
        frames: 0,
    })
}

/// The next free `DIR/npr-ar-NNNN.y4m`, created (the `r` key without
/// `--record`).
pub fn create_numbered(dir: &str) -> anyhow::Result<(String, Y4mRecording)> {
    std::fs::create_dir_all(dir)
        .map_err(|e| anyhow::anyhow!("recordings folder {dir}: cannot create it ({e})"))?;
    for n in 1..100_000 {
        let path: PathBuf = Path::new(dir).join(format!("npr-ar-{n:04}.y4m"));
        if path.exists() {
            continue;
        }
        let s = path.display().to_string();
        match create(&s) {
            Ok(r) => return Ok((s, r)),
            // Taken meanwhile (another run): the next number.
            Err(_) if path.exists() => continue,
            Err(e) => return Err(e),
        }
    }
    anyhow::bail!("recordings folder {dir} is full (99999 recordings)")
}

impl Y4mRecording {
    fn put(&mut self) -> std::io::Result<()> {
        match &mut self.target {
            Target::File(f) => f.write_all(&self.buf),
            Target::Stdout => {
                let mut out = std::io::stdout().lock();
                out.write_all(&self.buf)?;
                out.flush()
            }
        }
    }
}

impl VideoSink for Y4mRecording {
    fn start(&mut self, width: u32, height: u32, fps: u32) -> Result<(), String> {
        self.buf.clear();
        crate::io::y4m::write_header(
            &mut self.buf,
            width,
            height,
            (fps, 1),
            crate::io::y4m::Chroma::C420,
        )
        .map_err(|e| e.to_string())?;
        self.put().map_err(|e| format!("{}: {e}", self.name))
    }

    fn write(&mut self, frame: &[u8]) -> Result<(), String> {
        self.buf.clear();
        self.buf.extend_from_slice(b"FRAME\n");
        self.buf.extend_from_slice(frame);
        self.put().map_err(|e| match e.kind() {
            std::io::ErrorKind::BrokenPipe => format!("{}: the reader closed the pipe", self.name),
            _ => format!("{}: {e}", self.name),
        })?;
        self.frames += 1;
        Ok(())
    }

    fn finish(&mut self) -> Result<(), String> {
        match &mut self.target {
            Target::File(f) => f.sync_all().map_err(|e| format!("{}: {e}", self.name)),
            Target::Stdout => Ok(()),
        }
    }
}
