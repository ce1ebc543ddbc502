//! Frame inputs (PNG/JPEG stills, image sequences, Y4M files or stdin, the
//! built-in demo) and outputs (PNG, PNG sequences, Y4M files or stdout).
//! Outputs are written to a temporary name and renamed when complete, so a
//! failure never leaves a half-written file that looks finished, and an
//! existing file is only replaced with `force`.
#![forbid(unsafe_code)]

pub mod y4m;

use crate::demo;
use crate::frame::{check_size, Frame};
use crate::limits;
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
    /// The file frame `index` came from, where frames are files.
    fn frame_path(&self, _index: usize) -> Option<&Path> {
        None
    }
    /// The Y4M chroma to keep when writing Y4M.
    fn chroma(&self) -> y4m::Chroma {
        y4m::Chroma::C420
    }
}

fn decode_image(path: &Path) -> Result<Frame, IoError> {
    let name = path.display().to_string();
    let bytes = limits::read_capped(path, limits::MAX_IMAGE_FILE_BYTES, "an image file")
        .map_err(|e| IoError::Format(format!("cannot read {name}: {e}")))?;
    decode_image_bytes(&bytes).map_err(|m| IoError::Format(format!("{name}: {m}")))
}

/// Decodes a PNG or JPEG. The size is read from the header and checked
/// before the pixels are allocated; a truncated or corrupt file is an error.
pub fn decode_image_bytes(bytes: &[u8]) -> Result<Frame, String> {
    match image::guess_format(bytes) {
        Ok(image::ImageFormat::Jpeg) => decode_jpeg(bytes, true, None),
        Ok(image::ImageFormat::Png) => decode_png(bytes),
        _ => Err("not a PNG or JPEG image".into()),
    }
}

fn decode_png(bytes: &[u8]) -> Result<Frame, String> {
    use image::ImageDecoder;
    let mut limits = image::Limits::default();
    limits.max_image_width = Some(limits::MAX_SIDE);
    limits.max_image_height = Some(limits::MAX_SIDE);
    // 16-bit RGBA at the largest frame, with room for the 8-bit copy.
    limits.max_alloc = Some(limits::MAX_PIXELS * 12);
    let decoder = image::codecs::png::PngDecoder::with_limits(std::io::Cursor::new(bytes), limits)
        .map_err(|e| format!("not a readable PNG ({e})"))?;
    let (w, h) = decoder.dimensions();
    check_size(w as u64, h as u64)?;
    png_can_hold(bytes, w as u64, h as u64)?;
    let img = image::DynamicImage::from_decoder(decoder)
        .map_err(|e| format!("corrupt or truncated PNG ({e})"))?;
    let rgba = img.into_rgba8();
    Ok(Frame {
        width: w,
        height: h,
        rgba: rgba.into_raw(),
    })
}

/// Deflate expands at most 1032-fold, so the compressed image data bounds
/// the picture a PNG can really hold; a file whose header claims more is
/// refused before its pixels are allocated.
fn png_can_hold(bytes: &[u8], w: u64, h: u64) -> Result<(), String> {
    // IHDR's bit depth and colour type give the bits per pixel.
    let (depth, color) = (*bytes.get(24).unwrap_or(&8), *bytes.get(25).unwrap_or(&6));
    let channels = match color {
        0 | 3 => 1,
        4 => 2,
        2 => 3,
        _ => 4,
    };
    let row = (w * channels * depth as u64).div_ceil(8) + 1;
    let mut idat = 0u64;
    let mut at = 8usize;
    while let Some(head) = bytes.get(at..at + 8) {
        let len = u32::from_be_bytes([head[0], head[1], head[2], head[3]]) as u64;
        if &head[4..8] == b"IDAT" {
            idat += len;
        }
        at = at.saturating_add(12 + len as usize);
    }
    if idat * 1032 + 1024 < row * h {
        return Err(format!(
            "a PNG with {idat} bytes of image data cannot hold a {w}x{h} picture (truncated, or a forged header)"
        ));
    }
    Ok(())
}

/// Decodes a JPEG to RGBA after checking the size in its header (and, for
/// a camera, that it is the negotiated one). `strict` makes a truncated or
/// damaged stream an error; cameras use the tolerant mode and drop frames
/// whose size is wrong.
pub fn decode_jpeg(
    bytes: &[u8],
    strict: bool,
    expect: Option<(u32, u32)>,
) -> Result<Frame, String> {
    use zune_core::{bytestream::ZCursor, colorspace::ColorSpace, options::DecoderOptions};
    let options = DecoderOptions::default()
        .set_strict_mode(strict)
        .set_max_width(limits::MAX_SIDE as usize)
        .set_max_height(limits::MAX_SIDE as usize)
        .jpeg_set_out_colorspace(ColorSpace::RGBA);
    let mut decoder = zune_jpeg::JpegDecoder::new_with_options(ZCursor::new(bytes), options);
    decoder
        .decode_headers()
        .map_err(|e| format!("not a readable JPEG ({e})"))?;
    let (w, h) = decoder
        .dimensions()
        .ok_or("not a readable JPEG (no frame header)")?;
    check_size(w as u64, h as u64)?;
    // Every 8x8 block of a JPEG costs at least one bit (its DC code), so a
    // file too short for its claimed size is refused before the decoder
    // allocates the picture: no small file can claim a huge one.
    let blocks = (w as u64).div_ceil(8) * (h as u64).div_ceil(8);
    if blocks > bytes.len() as u64 * 8 {
        return Err(format!(
            "a JPEG of {} bytes cannot hold a {w}x{h} picture (truncated, or a forged header)",
            bytes.len()
        ));
    }
    let (w, h) = (w as u32, h as u32);
    if let Some((ew, eh)) = expect.filter(|&e| e != (w, h)) {
        return Err(format!("JPEG frame is {w}x{h}, negotiated {ew}x{eh}"));
    }
    let rgba = decoder
        .decode()
        .map_err(|e| format!("corrupt or truncated JPEG ({e})"))?;
    if rgba.len() != w as usize * h as usize * 4 {
        return Err(format!("JPEG decoded to {} bytes for {w}x{h}", rgba.len()));
    }
    Ok(Frame {
        width: w,
        height: h,
        rgba,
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
    fn frame_path(&self, index: usize) -> Option<&Path> {
        self.paths.get(index).map(|p| p.as_path())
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

/// The built-in demo scene, animated, or with the camera held still
/// (`demo:still`: only the sensor noise changes).
pub struct DemoSource {
    pub frames: u32,
    pub width: u32,
    pub height: u32,
    pub still: bool,
    next: u32,
}

impl DemoSource {
    pub fn new(frames: u32, width: u32, height: u32) -> DemoSource {
        DemoSource {
            frames,
            width,
            height,
            still: false,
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
        let i = self.next;
        self.next += 1;
        let t = if self.still { 0.0 } else { i as f32 };
        Ok(Some(demo::scene_frame(
            self.width,
            self.height,
            t,
            i as u64,
            1,
        )))
    }
}

fn is_image(p: &Path) -> bool {
    image_kind(p).is_some()
}

/// A printf-style frame-number pattern such as `frames/%04d.png`: one
/// `%d` or `%0Nd` (N at most 9) in the file name.
#[derive(Clone, Debug)]
pub struct Pattern {
    spec: String,
    /// Folder (as written, empty for the current one) and file name parts.
    dir: PathBuf,
    prefix: String,
    width: usize,
    suffix: String,
}

impl Pattern {
    pub fn parse(spec: &str) -> Result<Pattern, IoError> {
        let bad = |m: &str| {
            IoError::Usage(format!(
                "{}: {m} (a sequence pattern has one %d or %0Nd in its file name, N at most 9, as in frames/%04d.png)",
                limits::excerpt(spec)
            ))
        };
        let path = Path::new(spec);
        let file = path
            .file_name()
            .and_then(|f| f.to_str())
            .filter(|f| f.contains('%'))
            .ok_or_else(|| bad("the frame number must be in the file name"))?;
        let start = file.find('%').unwrap_or(0);
        let rest = &file[start + 1..];
        let end = rest.find('d').ok_or_else(|| bad("no %d"))?;
        let digits = &rest[..end];
        if !digits.chars().all(|c| c.is_ascii_digit()) || rest[end + 1..].contains('%') {
            return Err(bad("not a %d or %0Nd pattern"));
        }
        let width: usize = if digits.is_empty() {
            0
        } else {
            digits.parse().map_err(|_| bad("bad width"))?
        };
        if width > 9 || (digits.len() > 1 && !digits.starts_with('0')) {
            return Err(bad("the width must be %0Nd with N from 1 to 9"));
        }
        Ok(Pattern {
            spec: spec.into(),
            dir: path.parent().map(Path::to_path_buf).unwrap_or_default(),
            prefix: file[..start].into(),
            width,
            suffix: rest[end + 1..].into(),
        })
    }

    pub fn path(&self, index: usize) -> PathBuf {
        let width = self.width;
        self.dir
            .join(format!("{}{index:0width$}{}", self.prefix, self.suffix))
    }

    /// The frame number a file name stands for, if it matches.
    fn index_of(&self, name: &str) -> Option<usize> {
        let digits = name
            .strip_prefix(&self.prefix)?
            .strip_suffix(&self.suffix)?;
        let exact = digits.len() == self.width.max(1)
            || (digits.len() > self.width.max(1) && !digits.starts_with('0'));
        if !exact || digits.len() > 18 || !digits.bytes().all(|b| b.is_ascii_digit()) {
            return None;
        }
        digits.parse().ok()
    }

    /// The frames of this pattern that exist, in order of their numbers.
    pub fn existing(&self) -> Result<Vec<(usize, PathBuf)>, IoError> {
        let dir = if self.dir.as_os_str().is_empty() {
            Path::new(".")
        } else {
            &self.dir
        };
        let entries = match fs::read_dir(dir) {
            Ok(e) => e,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Vec::new()),
            Err(e) => return Err(IoError::Read(dir.display().to_string(), e)),
        };
        let mut found: Vec<(usize, PathBuf)> = entries
            .flatten()
            .filter_map(|e| {
                let i = self.index_of(e.file_name().to_str()?)?;
                Some((i, self.path(i)))
            })
            .collect();
        found.sort();
        Ok(found)
    }
}

/// Expands a printf-style `%d` / `%0Nd` pattern with `index`.
pub fn format_pattern(pattern: &str, index: usize) -> Option<String> {
    Some(
        Pattern::parse(pattern)
            .ok()?
            .path(index)
            .display()
            .to_string(),
    )
}

/// The frames of an input sequence: contiguous from its first frame, or
/// whatever exists with `allow_gaps`.
fn sequence_frames(p: &Pattern, allow_gaps: bool) -> Result<Vec<PathBuf>, IoError> {
    let found = p.existing()?;
    let spec = limits::excerpt(&p.spec);
    if found.is_empty() {
        return Err(IoError::Usage(format!(
            "{spec}: no frame of this sequence exists"
        )));
    }
    if !allow_gaps {
        if let Some(w) = found.windows(2).find(|w| w[1].0 != w[0].0 + 1) {
            return Err(IoError::Usage(format!(
                "{spec}: frame {} is missing (frames {}..={} and {} exist); use --allow-gaps to skip missing frames",
                p.path(w[0].0 + 1).display(),
                found[0].0,
                w[0].0,
                w[1].0
            )));
        }
    }
    Ok(found.into_iter().map(|(_, path)| path).collect())
}

/// Opens an input: `demo` (or `demo:still`), `-` (Y4M on stdin), a `.y4m` file, a PNG/JPEG
/// file, a directory of PNG/JPEG files, or a pattern such as `frames/%04d.png`.
/// A source whose first frame was read when it was opened, so a corrupt,
/// oversized or empty input is an error before any GPU work starts.
struct Prefetched {
    first: Option<Frame>,
    inner: Box<dyn FrameSource>,
}

impl FrameSource for Prefetched {
    fn len_hint(&self) -> Option<usize> {
        self.inner.len_hint()
    }
    fn fps(&self) -> (u32, u32) {
        self.inner.fps()
    }
    fn stem(&self) -> String {
        self.inner.stem()
    }
    fn chroma(&self) -> y4m::Chroma {
        self.inner.chroma()
    }
    fn frame_path(&self, index: usize) -> Option<&Path> {
        self.inner.frame_path(index)
    }
    fn next_frame(&mut self) -> Result<Option<Frame>, IoError> {
        match self.first.take() {
            Some(f) => Ok(Some(f)),
            None => self.inner.next_frame(),
        }
    }
}

/// Opens an input (see `open_file_input`) and reads its first frame now:
/// an input without frames, or with a first frame that cannot be decoded,
/// is an error here.
pub fn open_input(spec: &str, allow_gaps: bool) -> Result<Box<dyn FrameSource>, IoError> {
    let mut inner = open_file_input(spec, allow_gaps)?;
    let first = inner.next_frame()?;
    if first.is_none() {
        return Err(IoError::Usage(format!(
            "{}: the input has no frames",
            limits::excerpt(spec)
        )));
    }
    Ok(Box::new(Prefetched { first, inner }))
}

/// A gap in a numbered sequence is an error unless `allow_gaps`.
fn open_file_input(spec: &str, allow_gaps: bool) -> Result<Box<dyn FrameSource>, IoError> {
    if spec == "demo" || spec == "demo:still" {
        let (w, h) = demo::DEMO_SIZE;
        let mut d = DemoSource::new(demo::DEMO_FRAMES, w, h);
        d.still = spec == "demo:still";
        return Ok(Box::new(d));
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
        let paths = sequence_frames(&Pattern::parse(spec)?, allow_gaps)?;
        return Ok(Box::new(Files { paths, next: 0 }));
    }
    let path = Path::new(spec);
    if !path.exists() {
        return Err(IoError::Usage(format!(
            "input {} does not exist (give an image, a directory, a pattern, a .y4m, -, demo or demo:still)",
            limits::excerpt(spec)
        )));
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

/// An output file, written under a hidden temporary name beside it and
/// renamed into place only by [`OutputFile::commit`]: a failed or killed run
/// never leaves a half-written file under the final name. It is created
/// before the work starts, so an existing file (without `force`), a missing
/// permission or a directory in the way is reported before any work; a
/// missing folder is created. Dropped uncommitted, it removes its temporary.
pub struct OutputFile {
    path: PathBuf,
    tmp: PathBuf,
    out: Option<BufWriter<fs::File>>,
    force: bool,
}

impl OutputFile {
    pub fn create(path: impl AsRef<Path>, force: bool) -> Result<OutputFile, IoError> {
        let path = path.as_ref();
        let name = path.display().to_string();
        if path.is_dir() {
            return Err(IoError::Usage(format!(
                "{name} is a directory, not a file name"
            )));
        }
        if path.exists() && !force {
            return Err(IoError::Exists(name));
        }
        if let Some(parent) = path.parent().filter(|p| !p.as_os_str().is_empty()) {
            fs::create_dir_all(parent).map_err(|e| {
                IoError::Format(format!(
                    "cannot write {name}: cannot create its folder {} ({e})",
                    parent.display()
                ))
            })?;
        }
        // The whole file name and the process id: `a.pdf` and `a.svg`, or two
        // runs writing the same file, never share a temporary.
        let file_name = path
            .file_name()
            .map_or("out".into(), |n| n.to_string_lossy().into_owned());
        let tmp = path.with_file_name(format!(".{file_name}.{}.partial", std::process::id()));
        let file = fs::File::create(&tmp).map_err(|e| IoError::Write(name, e))?;
        Ok(OutputFile {
            path: path.into(),
            tmp,
            out: Some(BufWriter::new(file)),
            force,
        })
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Writes `bytes` and commits: the whole file in one call.
    pub fn write_whole(mut self, bytes: &[u8]) -> Result<(), IoError> {
        self.write_all(bytes)
            .map_err(|e| IoError::Write(self.path.display().to_string(), e))?;
        self.commit()
    }

    /// Flushes and moves the file into place. Without `force` a file that
    /// appeared at the final name meanwhile is not replaced (a hard link
    /// cannot overwrite; a rename would).
    pub fn commit(mut self) -> Result<(), IoError> {
        let name = self.path.display().to_string();
        let out = self.out.take().expect("committed once");
        out.into_inner()
            .map_err(|e| IoError::Write(name.clone(), e.into_error()))?
            .sync_all()
            .map_err(|e| IoError::Write(name.clone(), e))?;
        if self.force {
            return fs::rename(&self.tmp, &self.path).map_err(|e| IoError::Write(name, e));
        }
        match fs::hard_link(&self.tmp, &self.path) {
            Ok(()) => {
                let _ = fs::remove_file(&self.tmp);
                Ok(())
            }
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => Err(IoError::Exists(name)),
            // File systems without hard links (FAT, some network mounts).
            Err(_) if !self.path.exists() => {
                fs::rename(&self.tmp, &self.path).map_err(|e| IoError::Write(name, e))
            }
            Err(e) => Err(IoError::Write(name, e)),
        }
    }
}

impl Write for OutputFile {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        self.out.as_mut().expect("open until commit").write(buf)
    }
    fn flush(&mut self) -> std::io::Result<()> {
        self.out.as_mut().expect("open until commit").flush()
    }
}

impl Drop for OutputFile {
    fn drop(&mut self) {
        // Committed files have no temporary left; otherwise remove it.
        self.out.take();
        let _ = fs::remove_file(&self.tmp);
    }
}

/// Writes a whole file through [`OutputFile`].
pub fn write_new(path: impl AsRef<Path>, bytes: &[u8], force: bool) -> Result<(), IoError> {
    OutputFile::create(path, force)?.write_whole(bytes)
}

/// Encodes RGBA as PNG; with `dpi`, a pHYs chunk records the physical size
/// (so a printed marker sheet comes out at its size).
pub fn encode_png(
    width: u32,
    height: u32,
    rgba: &[u8],
    dpi: Option<f64>,
) -> Result<Vec<u8>, IoError> {
    let mut out = Vec::new();
    let mut enc = png::Encoder::new(&mut out, width, height);
    enc.set_color(png::ColorType::Rgba);
    enc.set_depth(png::BitDepth::Eight);
    if let Some(dpi) = dpi {
        let per_metre = (dpi / 0.0254).round() as u32;
        enc.set_pixel_dims(Some(png::PixelDimensions {
            xppu: per_metre,
            yppu: per_metre,
            unit: png::Unit::Meter,
        }));
    }
    let fail = |e: png::EncodingError| IoError::Format(format!("PNG encoding failed: {e}"));
    let mut w = enc.write_header().map_err(fail)?;
    w.write_image_data(rgba).map_err(fail)?;
    w.finish().map_err(fail)?;
    Ok(out)
}

/// Encodes a frame as PNG or (by `path`'s extension) JPEG.
fn encode_frame(path: &Path, frame: &Frame) -> Result<Vec<u8>, IoError> {
    if image_kind(path) == Some(ImageKind::Jpeg) {
        let rgb: Vec<u8> = frame
            .rgba
            .chunks_exact(4)
            .flat_map(|p| [p[0], p[1], p[2]])
            .collect();
        let mut out = Vec::new();
        image::codecs::jpeg::JpegEncoder::new_with_quality(&mut out, 92)
            .encode(
                &rgb,
                frame.width,
                frame.height,
                image::ExtendedColorType::Rgb8,
            )
            .map_err(|e| IoError::Format(format!("JPEG encoding failed: {e}")))?;
        return Ok(out);
    }
    encode_png(frame.width, frame.height, &frame.rgba, None)
}

#[derive(Clone, Copy, PartialEq, Eq)]
enum ImageKind {
    Png,
    Jpeg,
}

fn image_kind(p: &Path) -> Option<ImageKind> {
    match p.extension()?.to_str()?.to_ascii_lowercase().as_str() {
        "png" => Some(ImageKind::Png),
        "jpg" | "jpeg" => Some(ImageKind::Jpeg),
        _ => None,
    }
}

const OUTPUT_KINDS: &str = ".png, .jpg/.jpeg, .y4m, a pattern such as out/%04d.png, a directory (an existing one, or a name ending in /) or - for Y4M on stdout";

struct SingleImage {
    out: Option<OutputFile>,
    name: String,
}

impl SingleImage {
    fn sink(out: OutputFile) -> Box<dyn FrameSink> {
        let name = out.path().display().to_string();
        Box::new(SingleImage {
            out: Some(out),
            name,
        })
    }
}

impl FrameSink for SingleImage {
    fn write(&mut self, frame: &Frame) -> Result<(), IoError> {
        let Some(out) = self.out.take() else {
            return Err(IoError::Usage(
                "the output holds one image but the input has several frames; use a pattern (out/%04d.png), a directory or a .y4m".into(),
            ));
        };
        let bytes = encode_frame(out.path(), frame)?;
        out.write_whole(&bytes)
    }
    fn finish(self: Box<Self>) -> Result<String, IoError> {
        match &self.out {
            // Not written: the input had no frame; the temporary goes.
            Some(_) => Err(IoError::Usage(format!(
                "the input had no frames; {} was not written",
                self.name
            ))),
            None => Ok(self.name.clone()),
        }
    }
}

struct Sequence {
    pattern: Pattern,
    next: usize,
    force: bool,
}

impl FrameSink for Sequence {
    fn write(&mut self, frame: &Frame) -> Result<(), IoError> {
        let path = self.pattern.path(self.next);
        let out = OutputFile::create(&path, self.force)?;
        out.write_whole(&encode_frame(&path, frame)?)?;
        self.next += 1;
        Ok(())
    }
    fn finish(self: Box<Self>) -> Result<String, IoError> {
        if self.next == 0 {
            return Err(IoError::Usage(format!(
                "the input had no frames; nothing was written to {}",
                self.pattern.spec
            )));
        }
        Ok(format!("{} ({} frames)", self.pattern.spec, self.next))
    }
}

enum Y4mOut {
    Stdout(BufWriter<std::io::Stdout>),
    File(OutputFile),
}

struct Y4mSink {
    out: Y4mOut,
    name: String,
    fps: (u32, u32),
    chroma: y4m::Chroma,
    size: Option<(u32, u32)>,
    frames: usize,
}

impl FrameSink for Y4mSink {
    fn write(&mut self, frame: &Frame) -> Result<(), IoError> {
        let name = self.name.clone();
        let out: &mut dyn Write = match &mut self.out {
            Y4mOut::Stdout(w) => w,
            Y4mOut::File(f) => f,
        };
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
    fn finish(self: Box<Self>) -> Result<String, IoError> {
        let Y4mSink {
            out, name, frames, ..
        } = *self;
        if frames == 0 {
            // A Y4M stream needs a header, and the header needs a frame size.
            return Err(IoError::Usage(format!(
                "the input had no frames; {name} was not written"
            )));
        }
        match out {
            Y4mOut::Stdout(mut w) => w.flush().map_err(|e| IoError::Write(name.clone(), e))?,
            Y4mOut::File(f) => f.commit()?,
        }
        Ok(format!("{name} ({frames} frames)"))
    }
}

/// Opens an output for `source`: `-` (Y4M on stdout), `*.y4m`, a pattern
/// (`out/%04d.png`), a single `.png`/`.jpg`, or else a directory (created)
/// that receives `NAME.png` for one frame or `00000.png`... for several.
/// Everything that can be checked is checked here, before any frame is
/// made: existing files, the output's kind, a sequence's existing frames.
pub fn open_output(
    spec: &str,
    source: &dyn FrameSource,
    force: bool,
) -> Result<Box<dyn FrameSink>, IoError> {
    let y4m_sink = |out: Y4mOut, name: String| -> Box<dyn FrameSink> {
        Box::new(Y4mSink {
            out,
            name,
            fps: source.fps(),
            chroma: source.chroma(),
            size: None,
            frames: 0,
        })
    };
    if spec == "-" {
        let out = Y4mOut::Stdout(BufWriter::new(std::io::stdout()));
        return Ok(y4m_sink(out, "stdout".into()));
    }
    let path = Path::new(spec);
    let ext = path
        .extension()
        .map(|e| e.to_string_lossy().to_ascii_lowercase());
    if ext.as_deref() == Some("y4m") {
        let out = Y4mOut::File(OutputFile::create(path, force)?);
        return Ok(y4m_sink(out, spec.into()));
    }
    let single = source.len_hint() == Some(1);
    if spec.contains('%') {
        let pattern = Pattern::parse(spec)?;
        if image_kind(&pattern.path(0)).is_none() {
            return Err(IoError::Usage(format!(
                "{}: a sequence is written as .png or .jpg frames",
                limits::excerpt(spec)
            )));
        }
        return sequence_sink(pattern, force);
    }
    let dir_like = spec.ends_with('/') || path.is_dir();
    if !dir_like {
        if image_kind(path).is_none() {
            if let Some(e) = ext {
                return Err(IoError::Usage(format!(
                    "{}: unsupported output type .{} (supported: {OUTPUT_KINDS})",
                    limits::excerpt(spec),
                    limits::excerpt(&e)
                )));
            }
        } else {
            if !single {
                return Err(IoError::Usage(format!(
                    "{spec} holds one image but the input has several frames; use a pattern (out/%04d.png), a directory or a .y4m"
                )));
            }
            return Ok(SingleImage::sink(OutputFile::create(path, force)?));
        }
    }
    if path.exists() && !path.is_dir() {
        return Err(IoError::Usage(format!(
            "{spec} exists and is not a directory"
        )));
    }
    if single {
        let p = path.join(format!("{}.png", source.stem()));
        return Ok(SingleImage::sink(OutputFile::create(p, force)?));
    }
    sequence_sink(
        Pattern::parse(&path.join("%05d.png").display().to_string())?,
        force,
    )
}

/// A sequence output; without `force`, any existing frame of the pattern is
/// an error now rather than a stop after earlier frames were written.
fn sequence_sink(pattern: Pattern, force: bool) -> Result<Box<dyn FrameSink>, IoError> {
    if !force {
        let existing = pattern.existing()?;
        if let Some((_, first)) = existing.first() {
            let more = match existing.len() - 1 {
                0 => String::new(),
                n => format!(" (and {n} more frames of this sequence)"),
            };
            return Err(IoError::Exists(format!("{}{more}", first.display())));
        }
    }
    Ok(Box::new(Sequence {
        pattern,
        next: 0,
        force,
    }))
}
