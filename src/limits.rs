//! The resource policy for untrusted input. Every size or count that comes
//! from a file, a stream or an argument is checked against these limits
//! before anything is allocated for it, and no message echoes more than a
//! short, escaped excerpt of what the input said.
#![forbid(unsafe_code)]

use std::io::Read;
use std::path::Path;

/// Largest side of any frame (Vulkan's common `maxImageDimension2D`).
pub const MAX_SIDE: u32 = 16384;
/// Largest frame in pixels: 8192x8192 (256 MiB as RGBA), room for 8K UHD
/// (7680x4320) and long panoramas, small enough that one decoded frame and
/// its GPU copies stay well inside a desktop's memory.
pub const MAX_PIXELS: u64 = 8192 * 8192;
/// Style files, `.patt` patterns, calibration files: all are a few KB.
pub const MAX_TEXT_BYTES: u64 = 1 << 20;
/// A still image file (PNG or JPEG) on disk.
pub const MAX_IMAGE_FILE_BYTES: u64 = 256 << 20;
/// A `.gltf`/`.glb` file and every buffer it loads, together.
pub const MAX_MODEL_BYTES: u64 = 256 << 20;
/// The JSON part of a model (the `.gltf` file or the GLB's JSON chunk).
pub const MAX_MODEL_JSON_BYTES: u64 = 16 << 20;
/// Triangles drawn for one model, instances included (about 240 MB of
/// vertex data as the renderer stores it).
pub const MAX_TRIANGLES: usize = 2_000_000;

/// Why a capped read failed.
#[derive(Debug, thiserror::Error)]
pub enum ReadError {
    #[error("{0}")]
    Io(#[from] std::io::Error),
    #[error("is larger than the {} limit for {what}", bytes(*.limit))]
    TooLarge { what: &'static str, limit: u64 },
    #[error("line {line}, column {column}: not UTF-8 text")]
    NotUtf8 { line: usize, column: usize },
}

/// `1 MiB`, `256 MiB`: limits as people read them.
pub fn bytes(n: u64) -> String {
    match n {
        n if n >= 1 << 30 && n % (1 << 30) == 0 => format!("{} GiB", n >> 30),
        n if n >= 1 << 20 && n % (1 << 20) == 0 => format!("{} MiB", n >> 20),
        n if n >= 1 << 10 && n % (1 << 10) == 0 => format!("{} KiB", n >> 10),
        n => format!("{n} bytes"),
    }
}

/// Reads a whole file of at most `limit` bytes. A regular file's size is
/// checked before reading, and the read itself stops past the limit, so a
/// file that grows, a pipe or a device such as `/dev/zero` cannot exhaust
/// memory (`--style /dev/stdin` still works).
pub fn read_capped(path: &Path, limit: u64, what: &'static str) -> Result<Vec<u8>, ReadError> {
    let file = std::fs::File::open(path)?;
    let meta = file.metadata()?;
    if meta.is_file() && meta.len() > limit {
        return Err(ReadError::TooLarge { what, limit });
    }
    let mut out = Vec::with_capacity(meta.len() as usize);
    file.take(limit + 1).read_to_end(&mut out)?;
    if out.len() as u64 > limit {
        return Err(ReadError::TooLarge { what, limit });
    }
    Ok(out)
}

/// [`read_capped`] for text: invalid UTF-8 is reported by line and column.
pub fn read_text_capped(path: &Path, what: &'static str) -> Result<String, ReadError> {
    let data = read_capped(path, MAX_TEXT_BYTES, what)?;
    String::from_utf8(data).map_err(|e| {
        let valid = &e.as_bytes()[..e.utf8_error().valid_up_to()];
        let (line, column) = line_column(valid);
        ReadError::NotUtf8 { line, column }
    })
}

/// 1-based line and column of the end of `before` (columns in characters).
pub fn line_column(before: &[u8]) -> (usize, usize) {
    let line = before.iter().filter(|&&b| b == b'\n').count() + 1;
    let start = before
        .iter()
        .rposition(|&b| b == b'\n')
        .map_or(0, |i| i + 1);
    let column = String::from_utf8_lossy(&before[start..]).chars().count() + 1;
    (line, column)
}

/// Untrusted text for a message: at most 40 characters, control characters
/// escaped (a `\r` shows as `\r`), an ellipsis where it was cut.
pub fn excerpt(s: &str) -> String {
    clip(s, 40)
}

/// [`excerpt`] with another length, for whole messages of parsers that
/// quote their input (at most `max` characters).
pub fn clip(s: &str, max: usize) -> String {
    let mut out = String::new();
    for c in s.chars().take(max) {
        if c.is_control() {
            out.extend(c.escape_default());
        } else {
            out.push(c);
        }
    }
    if s.chars().nth(max).is_some() {
        out.push('…');
    }
    out
}

/// A finite number inside `[min, max]`, or a message naming the option.
pub fn check_range(name: &str, value: f64, min: f64, max: f64) -> Result<f64, String> {
    if !value.is_finite() {
        return Err(format!("{name} {value}: expected a finite number"));
    }
    if !(min..=max).contains(&value) {
        // 1e30 as 1e30, not as thirty-one digits.
        let shown = if value.abs() >= 1e6 {
            // As an f32 argument reads (most of them are f32).
            format!("{:e}", value as f32)
        } else {
            value.to_string()
        };
        return Err(format!("{name} {shown}: expected {min} to {max}"));
    }
    Ok(value)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn excerpt_cuts_and_escapes() {
        assert_eq!(excerpt("abc"), "abc");
        assert_eq!(excerpt("a\rb\n\""), "a\\rb\\n\"");
        let long = "x".repeat(100);
        assert_eq!(excerpt(&long), format!("{}…", "x".repeat(40)));
    }

    #[test]
    fn capped_reads_stop_at_the_limit() {
        let e = read_capped(Path::new("/dev/zero"), 10, "a test file").unwrap_err();
        assert!(matches!(e, ReadError::TooLarge { .. }), "{e}");
        let dir = std::env::temp_dir().join(format!("npr-limits-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let f = dir.join("big");
        std::fs::write(&f, vec![b'a'; 11]).unwrap();
        let e = read_capped(&f, 10, "a test file").unwrap_err();
        assert!(e.to_string().contains("10 bytes limit"), "{e}");
        assert_eq!(read_capped(&f, 11, "a test file").unwrap().len(), 11);
        std::fs::write(&f, b"ok\nab\xffc").unwrap();
        let e = read_text_capped(&f, "a test file").unwrap_err();
        assert!(e.to_string().contains("line 2, column 3"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn ranges() {
        assert!(check_range("--x", f64::NAN, 0.0, 1.0).is_err());
        assert!(check_range("--x", f64::INFINITY, 0.0, 1.0).is_err());
        assert!(check_range("--x", 2.0, 0.0, 1.0).is_err());
        assert_eq!(check_range("--x", 0.5, 0.0, 1.0), Ok(0.5));
    }
}
