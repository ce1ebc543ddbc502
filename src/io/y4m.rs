//! YUV4MPEG2 (Y4M) reading and writing, 8-bit 4:2:0, 4:4:4 and mono.
//! Colour: BT.601, limited range unless the header says `XCOLORRANGE=FULL`.
#![forbid(unsafe_code)]

use super::IoError;
use crate::frame::{check_size, Frame};
use std::io::{BufRead, Read, Write};

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Chroma {
    C420,
    C444,
    Mono,
}

#[derive(Clone, Debug)]
pub struct Header {
    pub width: u32,
    pub height: u32,
    pub fps: (u32, u32),
    pub chroma: Chroma,
    pub full_range: bool,
}

impl Header {
    pub fn frame_bytes(&self) -> usize {
        let luma = self.width as usize * self.height as usize;
        let cw = (self.width as usize).div_ceil(2);
        let ch = (self.height as usize).div_ceil(2);
        match self.chroma {
            Chroma::C420 => luma + 2 * cw * ch,
            Chroma::C444 => 3 * luma,
            Chroma::Mono => luma,
        }
    }
}

pub struct Y4mReader<R: BufRead> {
    reader: R,
    pub header: Header,
    origin: String,
    index: usize,
    buf: Vec<u8>,
    /// Set when the stream ended inside a frame (after whole ones).
    pub cut: Option<String>,
}

fn read_line<R: BufRead>(r: &mut R, limit: usize) -> std::io::Result<Option<Vec<u8>>> {
    let mut line = Vec::new();
    let n = r.by_ref().take(limit as u64).read_until(b'\n', &mut line)?;
    if n == 0 {
        return Ok(None);
    }
    Ok(Some(line))
}

impl<R: BufRead> Y4mReader<R> {
    pub fn new(mut reader: R, origin: &str) -> Result<Self, IoError> {
        let bad = |m: String| IoError::Format(format!("{origin}: {m}"));
        let line = read_line(&mut reader, 1024)
            .map_err(|e| IoError::Read(origin.into(), e))?
            .ok_or_else(|| bad("empty input, expected a YUV4MPEG2 header".into()))?;
        if !line.starts_with(b"YUV4MPEG2") {
            return Err(bad("not a Y4M stream (no YUV4MPEG2 signature)".into()));
        }
        if !line.ends_with(b"\n") {
            return Err(bad("Y4M header is not terminated within 1024 bytes".into()));
        }
        if line.ends_with(b"\r\n") {
            return Err(bad(
                "the Y4M header line ends in \\r\\n (a Windows line ending); Y4M lines end in \\n alone"
                    .into(),
            ));
        }
        let text = String::from_utf8_lossy(&line[..line.len() - 1]).to_string();
        let mut tokens = text.split(' ');
        if tokens.next() != Some("YUV4MPEG2") {
            return Err(bad("not a Y4M stream (no YUV4MPEG2 signature)".into()));
        }
        let (mut w, mut h, mut fps, mut chroma, mut full) =
            (None, None, (30, 1), Chroma::C420, false);
        for t in tokens.filter(|t| !t.is_empty()) {
            // By character: a hostile header may hold any UTF-8.
            let mut chars = t.chars();
            let tag = chars.next().map_or("", |c| &t[..c.len_utf8()]);
            let v = chars.as_str();
            match tag {
                "W" => w = v.parse::<u64>().ok(),
                "H" => h = v.parse::<u64>().ok(),
                "F" => {
                    let mut it = v.split(':').map(|x| x.parse::<u32>().ok());
                    if let (Some(Some(n)), Some(Some(d))) = (it.next(), it.next()) {
                        if n > 0 && d > 0 {
                            fps = (n, d);
                        }
                    }
                }
                "C" => {
                    chroma = match v {
                        "420" | "420jpeg" | "420paldv" | "420mpeg2" => Chroma::C420,
                        "444" => Chroma::C444,
                        "mono" => Chroma::Mono,
                        other => {
                            return Err(bad(format!(
                                "unsupported Y4M colour space C{} (supported: 420, 420jpeg, 420paldv, 420mpeg2, 444, mono; 8-bit only)",
                                crate::limits::excerpt(other)
                            )))
                        }
                    }
                }
                "I" if v != "p" && v != "?" => {
                    return Err(bad(format!(
                        "interlaced Y4M (I{}) is not supported",
                        crate::limits::excerpt(v)
                    )));
                }
                "X" if v == "COLORRANGE=FULL" => full = true,
                _ => {}
            }
        }
        let (Some(w), Some(h)) = (w, h) else {
            return Err(bad("Y4M header lacks a valid W or H".into()));
        };
        check_size(w, h).map_err(bad)?;
        let header = Header {
            width: w as u32,
            height: h as u32,
            fps,
            chroma,
            full_range: full,
        };
        // Grown as frame data arrives (and kept): a header alone cannot make
        // us allocate a frame.
        let buf = Vec::new();
        Ok(Y4mReader {
            reader,
            header,
            origin: origin.into(),
            index: 0,
            buf,
            cut: None,
        })
    }

    pub fn next_frame(&mut self) -> Result<Option<Frame>, IoError> {
        let origin = self.origin.clone();
        let bad = |m: String| IoError::Format(format!("{origin}: {m}"));
        let Some(line) =
            read_line(&mut self.reader, 1024).map_err(|e| IoError::Read(origin.clone(), e))?
        else {
            return Ok(None);
        };
        // A recording cut short (a killed run) ends in part of a frame:
        // after whole frames that is the end of the stream, said aloud.
        if self.index > 0 && !line.ends_with(b"\n") && b"FRAME\n".starts_with(&line) {
            self.cut_short(0);
            return Ok(None);
        }
        if !line.starts_with(b"FRAME") || !line.ends_with(b"\n") {
            return Err(bad(format!(
                "frame {}: expected a FRAME marker",
                self.index
            )));
        }
        let want = self.header.frame_bytes();
        self.buf.clear();
        (&mut self.reader)
            .take(want as u64)
            .read_to_end(&mut self.buf)
            .map_err(|e| IoError::Read(origin.clone(), e))?;
        let got = self.buf.len();
        if got < want && self.index > 0 {
            self.cut_short(got);
            return Ok(None);
        }
        if got < want {
            return Err(bad(format!(
                "frame {} is truncated: {got} of {want} bytes",
                self.index
            )));
        }
        self.index += 1;
        Ok(Some(to_rgba(&self.header, &self.buf)))
    }
}

impl<R: BufRead> Y4mReader<R> {
    fn cut_short(&mut self, got: usize) {
        let m = format!(
            "{}: the stream ends inside frame {} ({got} of {} bytes; a recording cut short?): read its {} whole frames",
            self.origin,
            self.index + 1,
            self.header.frame_bytes(),
            self.index
        );
        eprintln!("npr-ar: warning: {m}");
        self.cut = Some(m);
    }
}

fn to_rgba(h: &Header, data: &[u8]) -> Frame {
    let (w, ht) = (h.width as usize, h.height as usize);
    let mut f = Frame::new(h.width, h.height);
    let luma = &data[..w * ht];
    let cw = w.div_ceil(2);
    let (ys, cs) = if h.full_range {
        (1.0, 1.0)
    } else {
        (255.0 / 219.0, 255.0 / 224.0)
    };
    let (y0, c0) = if h.full_range {
        (0.0, 128.0)
    } else {
        (16.0, 128.0)
    };
    for y in 0..ht {
        for x in 0..w {
            let yy = (luma[y * w + x] as f32 - y0) * ys;
            let (u, v) = match h.chroma {
                Chroma::Mono => (0.0, 0.0),
                Chroma::C444 => (
                    data[w * ht + y * w + x] as f32,
                    data[2 * w * ht + y * w + x] as f32,
                ),
                Chroma::C420 => {
                    let i = (y / 2) * cw + x / 2;
                    let plane = cw * ht.div_ceil(2);
                    (data[w * ht + i] as f32, data[w * ht + plane + i] as f32)
                }
            };
            let (u, v) = if h.chroma == Chroma::Mono {
                (0.0, 0.0)
            } else {
                ((u - c0) * cs, (v - c0) * cs)
            };
            let r = yy + 1.402 * v;
            let g = yy - 0.344_136 * u - 0.714_136 * v;
            let b = yy + 1.772 * u;
            let q = |x: f32| x.round().clamp(0.0, 255.0) as u8;
            f.set_pixel(x as u32, y as u32, [q(r), q(g), q(b), 255]);
        }
    }
    f
}

/// Converts a frame to Y4M planes (limited-range BT.601).
pub fn from_rgba(f: &Frame, chroma: Chroma) -> Vec<u8> {
    let (w, h) = (f.width as usize, f.height as usize);
    let mut yp = vec![0u8; w * h];
    let mut up = vec![0f32; w * h];
    let mut vp = vec![0f32; w * h];
    // The live outputs' conversion (one definition, one set of constants).
    for (i, p) in f.rgba.chunks_exact(4).enumerate() {
        let (y, u, v) = crate::outputs::yuv(p);
        yp[i] = y.round().clamp(0.0, 255.0) as u8;
        up[i] = u;
        vp[i] = v;
    }
    let q = |x: f32| x.round().clamp(0.0, 255.0) as u8;
    let mut out = yp;
    match chroma {
        Chroma::Mono => {}
        Chroma::C444 => {
            out.extend(up.iter().map(|x| q(*x)));
            out.extend(vp.iter().map(|x| q(*x)));
        }
        Chroma::C420 => {
            let (cw, ch) = (w.div_ceil(2), h.div_ceil(2));
            for plane in [&up, &vp] {
                for cy in 0..ch {
                    for cx in 0..cw {
                        let mut s = 0.0;
                        let mut n = 0.0;
                        for (dx, dy) in [(0, 0), (1, 0), (0, 1), (1, 1)] {
                            let (x, y) = (cx * 2 + dx, cy * 2 + dy);
                            if x < w && y < h {
                                s += plane[y * w + x];
                                n += 1.0;
                            }
                        }
                        // 1/n is exact for n = 1, 2, 4: the same as s / n.
                        out.push(q(s * (1.0 / n)));
                    }
                }
            }
        }
    }
    out
}

pub fn write_header<W: Write + ?Sized>(
    w: &mut W,
    width: u32,
    height: u32,
    fps: (u32, u32),
    chroma: Chroma,
) -> std::io::Result<()> {
    let c = match chroma {
        Chroma::C420 => "C420jpeg",
        Chroma::C444 => "C444",
        Chroma::Mono => "Cmono",
    };
    writeln!(
        w,
        "YUV4MPEG2 W{width} H{height} F{}:{} Ip A1:1 {c}",
        fps.0, fps.1
    )
}
