//! Frame inputs (PNG/JPEG stills, image sequences, Y4M files or stdin, the
//! built-in demo) and outputs (PNG, PNG sequences, Y4M files or stdout).
//! Outputs are written to a temporary name and renamed when complete, so a
//! failure never leaves a half-written file that looks finished, and an
//! existing file is only replaced with `force`.
#![forbid(unsafe_code)]

pub mod y4m;

use crate::demo;
use crate::frame::{check_size, Frame};
use std::fs;
use std::io::{BufReader, BufWriter, Write};
use std::path::{Path, PathBuf};

#[derive(Debug, thiserror::Error)]
pub enum IoError {
    #[error("cannot read {0}: {1}")]
    Read(String, std::io::Error),
    #[error("cannot write {0}: {1}")]
    Write(String, std::io::Error),
    #[error("{0}")]
    Format(String),
    #[error("{0} already exists (use --force to overwrite)")]
    Exists(String),
    #[error("{0}")]
    Usage(String),
}

/// A stream of frames.
pub trait FrameSource: Send {
    /// Number of frames if known in advance.
    fn len_hint(&self) -> Option<usize>;
    fn fps(&self) -> (u32, u32) {
        (30, 1)
    }
    /// For naming a single output in a directory.
    fn stem(&self) -> String {
        "frame".into()
    }
    fn next_frame(&mut self) -> Result<Option<Frame>, IoError>;
    /// The Y4M chroma to keep when writing Y4M.
    fn chroma(&self) -> y4m::Chroma {
        y4m::Chroma::C420
    }
}

fn decode_image(path: &Path) -> Result<Frame, IoError> {
    let name = path.display().to_string();
    let reader = image::ImageReader::open(path)
        .map_err(|e| IoError::Read(name.clone(), e))?
        .with_guessed_format()
        .map_err(|e| IoError::Read(name.clone(), e))?;
    let (w, h) = reader
        .into_dimensions()
        .map_err(|e| IoError::Format(format!("{name}: not a readable PNG or JPEG image ({e})")))?;
    check_size(w as u64, h as u64).map_err(|m| IoError::Format(format!("{name}: {m}")))?;
    let img = image::ImageReader::open(path)
        .and_then(|r| r.with_guessed_format())
        .map_err(|e| IoError::Read(name.clone(), e))?
        .decode()
        .map_err(|e| IoError::Format(format!("{name}: cannot decode image ({e})")))?;
    let rgba = img.to_rgba8();
    Ok(Frame {
        width: rgba.width(),
        height: rgba.height(),
        rgba: rgba.into_raw(),
    })
}

struct Files {
    paths: Vec<PathBuf>,
    next: usize,
}

impl FrameSource for Files {
    fn len_hint(&self) -> Option<usize> {
        Some(self.paths.len())
    }
    fn stem(&self) -> String {
        self.paths[0]
            .file_stem()
            .map_or("frame".into(), |s| s.to_string_lossy().into_owned())
    }
    fn next_frame(&mut self) -> Result<Option<Frame>, IoError> {
        let Some(p) = self.paths.get(self.next) else {
            return Ok(None);
        };
        self.next += 1;
        decode_image(p).map(Some)
    }
}

struct Y4mSource<R: std::io::BufRead> {
    reader: y4m::Y4mReader<R>,
    stem: String,
}

impl<R: std::io::BufRead + Send> FrameSource for Y4mSource<R> {
    fn len_hint(&self) -> Option<usize> {
        None
    }
    fn fps(&self) -> (u32, u32) {
        self.reader.header.fps
    }
    fn stem(&self) -> String {
        self.stem.clone()
    }
    fn chroma(&self) -> y4m::Chroma {
        self.reader.header.chroma
    }
    fn next_frame(&mut self) -> Result<Option<Frame>, IoError> {
        self.reader.next_frame()
    }
}

/// The built-in demo scene, animated.
pub struct DemoSource {
    pub frames: u32,
    pub width: u32,
    pub height: u32,
    next: u32,
}

impl DemoSource {
    pub fn new(frames: u32, width: u32, height: u32) -> DemoSource {
        DemoSource {
            frames,
            width,
            height,
            next: 0,
        }
    }
}

impl FrameSource for DemoSource {
    fn len_hint(&self) -> Option<usize> {
        Some(self.frames as usize)
    }
    fn stem(&self) -> String {
        "demo".into()
    }
    fn next_frame(&mut self) -> Result<Option<Frame>, IoError> {
        if self.next >= self.frames {
            return Ok(None);
        }
        self.next += 1;
        Ok(Some(demo::scene(
            self.width,
            self.height,
            self.next as f32 - 1.0,
            1,
        )))
    }
}

fn is_image(p: &Path) -> bool {
    matches!(
        p.extension()
            .and_then(|e| e.to_str())
            .map(|e| e.to_ascii_lowercase())
            .as_deref(),
        Some("png" | "jpg" | "jpeg")
    )
}

/// Expands a printf-style `%d` / `%0Nd` pattern with `index`.
pub fn format_pattern(pattern: &str, index: usize) -> Option<String> {
    let start = pattern.find('%')?;
    let rest = &pattern[start + 1..];
    let end = rest.find('d')?;
    let spec = &rest[..end];
    if !spec.chars().all(|c| c.is_ascii_digit()) {
        return None;
    }
    let width: usize = if spec.is_empty() {
        0
    } else {
        spec.parse().ok()?
    };
    Some(format!(
        "{}{:0width$}{}",
        &pattern[..start],
        index,
        &rest[end + 1..]
    ))
}

/// Opens an input: `demo`, `-` (Y4M on stdin), a `.y4m` file, a PNG/JPEG
/// file, a directory of PNG/JPEG files, or a pattern such as `frames/%04d.png`.
pub fn open_input(spec: &str) -> Result<Box<dyn FrameSource>, IoError> {
    if spec == "demo" {
        let (w, h) = demo::DEMO_SIZE;
        return Ok(Box::new(DemoSource::new(demo::DEMO_FRAMES, w, h)));
    }
    if spec == "-" {
        let stdin = BufReader::new(std::io::stdin());
        let reader = y4m::Y4mReader::new(stdin, "stdin")?;
        return Ok(Box::new(Y4mSource {
            reader,
            stem: "stdin".into(),
        }));
    }
    if spec.contains('%') {
        if format_pattern(spec, 0).is_none() {
            return Err(IoError::Usage(format!(
                "{spec}: a sequence pattern needs %d or %0Nd"
            )));
        }
        let first = (0..=1).find(|i| Path::new(&format_pattern(spec, *i).unwrap()).exists());
        let Some(first) = first else {
            return Err(IoError::Usage(format!(
                "{spec}: no frame 0 or 1 of this sequence exists"
            )));
        };
        let paths: Vec<PathBuf> = (first..)
            .map(|i| PathBuf::from(format_pattern(spec, i).unwrap()))
            .take_while(|p| p.exists())
            .collect();
        return Ok(Box::new(Files { paths, next: 0 }));
    }
    let path = Path::new(spec);
    if !path.exists() {
        return Err(IoError::Usage(format!("input {spec} does not exist (give an image, a directory, a pattern, a .y4m, - or demo)")));
    }
    if path.is_dir() {
        let mut paths: Vec<PathBuf> = fs::read_dir(path)
            .map_err(|e| IoError::Read(spec.into(), e))?
            .flatten()
            .map(|e| e.path())
            .filter(|p| p.is_file() && is_image(p))
            .collect();
        paths.sort();
        if paths.is_empty() {
            return Err(IoError::Usage(format!(
                "{spec}: directory holds no PNG or JPEG files"
            )));
        }
        return Ok(Box::new(Files { paths, next: 0 }));
    }
    if path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("y4m"))
    {
        let f = fs::File::open(path).map_err(|e| IoError::Read(spec.into(), e))?;
        let reader = y4m::Y4mReader::new(BufReader::new(f), spec)?;
        let stem = path
            .file_stem()
            .map_or("video".into(), |s| s.to_string_lossy().into_owned());
        return Ok(Box::new(Y4mSource { reader, stem }));
    }
    Ok(Box::new(Files {
        paths: vec![path.to_path_buf()],
        next: 0,
    }))
}

/// Where frames go.
pub trait FrameSink {
    fn write(&mut self, frame: &Frame) -> Result<(), IoError>;
    /// Completes the output; returns a description of where it went.
    fn finish(self: Box<Self>) -> Result<String, IoError>;
}

/// A sibling temporary name for atomic writes.
fn partial_name(path: &Path) -> PathBuf {
    let name = path
        .file_name()
        .map_or("out".into(), |n| n.to_string_lossy().into_owned());
    path.with_file_name(format!(".{name}.partial"))
}

fn ensure_parent(path: &Path) -> Result<(), IoError> {
    if let Some(parent) = path.parent().filter(|p| !p.as_os_str().is_empty()) {
        fs::create_dir_all(parent).map_err(|e| IoError::Write(parent.display().to_string(), e))?;
    }
    Ok(())
}

fn write_image_atomic(path: &Path, frame: &Frame, force: bool) -> Result<(), IoError> {
    let name = path.display().to_string();
    if path.exists() && !force {
        return Err(IoError::Exists(name));
    }
    ensure_parent(path)?;
    let tmp = partial_name(path);
    let format = image::ImageFormat::from_path(path).unwrap_or(image::ImageFormat::Png);
    let img = image::RgbaImage::from_raw(frame.width, frame.height, frame.rgba.clone())
        .expect("frame buffer matches its size");
    let saved = if format == image::ImageFormat::Jpeg {
        image::DynamicImage::ImageRgba8(img)
            .to_rgb8()
            .save_with_format(&tmp, format)
    } else {
        img.save_with_format(&tmp, format)
    };
    if let Err(e) = saved {
        let _ = fs::remove_file(&tmp);
        return Err(IoError::Write(name, std::io::Error::other(e.to_string())));
    }
    fs::rename(&tmp, path).map_err(|e| {
        let _ = fs::remove_file(&tmp);
        IoError::Write(name, e)
    })
}

struct SingleImage {
    path: PathBuf,
    force: bool,
    written: bool,
}

impl FrameSink for SingleImage {
    fn write(&mut self, frame: &Frame) -> Result<(), IoError> {
        if self.written {
            return Err(IoError::Usage(format!(
                "{} holds one image but the input has several frames; use a pattern (out/%04d.png), a directory or a .y4m",
                self.path.display()
            )));
        }
        write_image_atomic(&self.path, frame, self.force)?;
        self.written = true;
        Ok(())
    }
    fn finish(self: Box<Self>) -> Result<String, IoError> {
        Ok(self.path.display().to_string())
    }
}

struct Sequence {
    pattern: String,
    next: usize,
    force: bool,
}

impl FrameSink for Sequence {
    fn write(&mut self, frame: &Frame) -> Result<(), IoError> {
        let path = format_pattern(&self.pattern, self.next).expect("validated pattern");
        write_image_atomic(Path::new(&path), frame, self.force)?;
        self.next += 1;
        Ok(())
    }
    fn finish(self: Box<Self>) -> Result<String, IoError> {
        Ok(format!("{} ({} frames)", self.pattern, self.next))
    }
}

struct Y4mSink {
    out: Option<BufWriter<Box<dyn Write>>>,
    /// (temporary, final) names for a file; None for stdout.
    file: Option<(PathBuf, PathBuf)>,
    fps: (u32, u32),
    chroma: y4m::Chroma,
    size: Option<(u32, u32)>,
    frames: usize,
}

impl FrameSink for Y4mSink {
    fn write(&mut self, frame: &Frame) -> Result<(), IoError> {
        let name = self
            .file
            .as_ref()
            .map_or("stdout".into(), |f| f.1.display().to_string());
        let out = self.out.as_mut().expect("open until finish");
        match self.size {
            None => {
                y4m::write_header(out, frame.width, frame.height, self.fps, self.chroma)
                    .map_err(|e| IoError::Write(name.clone(), e))?;
                self.size = Some((frame.width, frame.height));
            }
            Some(s) if s != (frame.width, frame.height) => {
                return Err(IoError::Usage(format!(
                    "{name}: Y4M needs one frame size, got {}x{} after {}x{}",
                    frame.width, frame.height, s.0, s.1
                )));
            }
            _ => {}
        }
        out.write_all(b"FRAME\n")
            .and_then(|_| out.write_all(&y4m::from_rgba(frame, self.chroma)))
            .map_err(|e| IoError::Write(name, e))?;
        self.frames += 1;
        Ok(())
    }
    fn finish(mut self: Box<Self>) -> Result<String, IoError> {
        let name = self
            .file
            .as_ref()
            .map_or("stdout".into(), |f| f.1.display().to_string());
        let out = self.out.take().expect("finish once");
        out.into_inner()
            .map_err(|e| IoError::Write(name.clone(), e.into_error()))?
            .flush()
            .map_err(|e| IoError::Write(name.clone(), e))?;
        if let Some((tmp, path)) = self.file.take() {
            fs::rename(&tmp, &path).map_err(|e| IoError::Write(name.clone(), e))?;
        }
        Ok(format!("{name} ({} frames)", self.frames))
    }
}

impl Drop for Y4mSink {
    fn drop(&mut self) {
        // Not finished: remove the partial file.
        if let Some((tmp, _)) = self.file.take() {
            self.out.take();
            let _ = fs::remove_file(tmp);
        }
    }
}

/// Opens an output for `source`: `-` (Y4M on stdout), `*.y4m`, a pattern
/// (`out/%04d.png`), a single `.png`/`.jpg`, or else a directory (created)
/// that receives `NAME.png` for one frame or `00000.png`... for several.
pub fn open_output(
    spec: &str,
    source: &dyn FrameSource,
    force: bool,
) -> Result<Box<dyn FrameSink>, IoError> {
    if spec == "-" {
        let out: Box<dyn Write> = Box::new(std::io::stdout());
        return Ok(Box::new(Y4mSink {
            out: Some(BufWriter::new(out)),
            file: None,
            fps: source.fps(),
            chroma: source.chroma(),
            size: None,
            frames: 0,
        }));
    }
    let path = Path::new(spec);
    if path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("y4m"))
    {
        if path.exists() && !force {
            return Err(IoError::Exists(spec.into()));
        }
        ensure_parent(path)?;
        let tmp = partial_name(path);
        let f = fs::File::create(&tmp).map_err(|e| IoError::Write(spec.into(), e))?;
        let out: Box<dyn Write> = Box::new(f);
        return Ok(Box::new(Y4mSink {
            out: Some(BufWriter::new(out)),
            file: Some((tmp, path.to_path_buf())),
            fps: source.fps(),
            chroma: source.chroma(),
            size: None,
            frames: 0,
        }));
    }
    let single = source.len_hint() == Some(1);
    if spec.contains('%') {
        if format_pattern(spec, 0).is_none() {
            return Err(IoError::Usage(format!(
                "{spec}: a sequence pattern needs %d or %0Nd"
            )));
        }
        return Ok(Box::new(Sequence {
            pattern: spec.into(),
            next: 0,
            force,
        }));
    }
    if is_image(path) {
        if !single {
            return Err(IoError::Usage(format!(
                "{spec} holds one image but the input has several frames; use a pattern (out/%04d.png), a directory or a .y4m"
            )));
        }
        if path.exists() && !force {
            return Err(IoError::Exists(spec.into()));
        }
        return Ok(Box::new(SingleImage {
            path: path.into(),
            force,
            written: false,
        }));
    }
    if path.exists() && !path.is_dir() {
        return Err(IoError::Usage(format!(
            "{spec} exists and is not a directory"
        )));
    }
    if single {
        let p = path.join(format!("{}.png", source.stem()));
        if p.exists() && !force {
            return Err(IoError::Exists(p.display().to_string()));
        }
        return Ok(Box::new(SingleImage {
            path: p,
            force,
            written: false,
        }));
    }
    let pattern = path.join("%05d.png").display().to_string();
    let first = format_pattern(&pattern, 0).unwrap();
    if Path::new(&first).exists() && !force {
        return Err(IoError::Exists(first));
    }
    Ok(Box::new(Sequence {
        pattern,
        next: 0,
        force,
    }))
}
