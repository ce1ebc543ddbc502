//! Camera pixel formats to RGBA8 on the CPU (the reference for GPU
//! conversion, and the fallback): YUYV, NV12 (BT.601 limited range), RGB24,
//! BGR24, and MJPEG through the image crate's JPEG decoder.
#![forbid(unsafe_code)]

use crate::frame::Frame;

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PixelFormat {
    Yuyv,
    Nv12,
    Rgb24,
    Bgr24,
    Mjpeg,
}

impl PixelFormat {
    /// From a V4L2 fourcc.
    pub fn from_fourcc(f: &[u8; 4]) -> Option<PixelFormat> {
        Some(match f {
            b"YUYV" => PixelFormat::Yuyv,
            b"NV12" => PixelFormat::Nv12,
            b"RGB3" => PixelFormat::Rgb24,
            b"BGR3" => PixelFormat::Bgr24,
            b"MJPG" | b"JPEG" => PixelFormat::Mjpeg,
            _ => return None,
        })
    }

    /// Bytes of a frame, where fixed.
    pub fn frame_bytes(self, w: usize, h: usize) -> Option<usize> {
        match self {
            PixelFormat::Yuyv => Some(w.div_ceil(2) * 2 * h * 2),
            PixelFormat::Nv12 => Some(w * h + w.div_ceil(2) * 2 * h.div_ceil(2)),
            PixelFormat::Rgb24 | PixelFormat::Bgr24 => Some(w * h * 3),
            PixelFormat::Mjpeg => None,
        }
    }
}

#[derive(Debug, thiserror::Error)]
pub enum ConvertError {
    #[error("unsupported camera pixel format {0} (supported: YUYV, NV12, RGB3, BGR3, MJPG)")]
    Unsupported(String),
    #[error("{format:?} frame of {got} bytes, expected {expected} for {width}x{height}")]
    Size {
        format: PixelFormat,
        got: usize,
        expected: usize,
        width: usize,
        height: usize,
    },
    #[error("MJPEG frame: {0}")]
    Jpeg(String),
}

/// BT.601 limited range YCbCr to RGB, as the Y4M reader.
#[inline]
pub fn yuv_to_rgb(y: u8, u: u8, v: u8) -> [u8; 3] {
    let yy = (y as f32 - 16.0) * (255.0 / 219.0);
    let (u, v) = (
        (u as f32 - 128.0) * (255.0 / 224.0),
        (v as f32 - 128.0) * (255.0 / 224.0),
    );
    let q = |x: f32| x.round().clamp(0.0, 255.0) as u8;
    [
        q(yy + 1.402 * v),
        q(yy - 0.344_136 * u - 0.714_136 * v),
        q(yy + 1.772 * u),
    ]
}

/// RGB to BT.601 limited-range YCbCr, the inverse of [`yuv_to_rgb`] up to rounding.
fn rgb_to_yuv(r: f32, g: f32, b: f32) -> (f32, f32, f32) {
    let y = 0.299 * r + 0.587 * g + 0.114 * b;
    (
        16.0 + y * (219.0 / 255.0),
        128.0 + (b - y) / 1.772 * (224.0 / 255.0),
        128.0 + (r - y) / 1.402 * (224.0 / 255.0),
    )
}

/// Packs an RGBA frame into a camera format (the demo camera's output, so
/// the native upload and GPU conversion run without a webcam). Chroma is the
/// mean over each 2x1 (YUYV) or 2x2 (NV12) block, as sensors subsample.
pub fn from_rgba(format: PixelFormat, f: &Frame) -> Option<Vec<u8>> {
    let (w, h) = (f.width as usize, f.height as usize);
    let mut out = vec![0u8; format.frame_bytes(w, h)?];
    let px = |x: usize, y: usize| {
        let i = (y.min(h - 1) * w + x.min(w - 1)) * 4;
        [f.rgba[i] as f32, f.rgba[i + 1] as f32, f.rgba[i + 2] as f32]
    };
    let q = |v: f32| v.round().clamp(0.0, 255.0) as u8;
    match format {
        PixelFormat::Rgb24 | PixelFormat::Bgr24 => {
            for (o, p) in out.chunks_exact_mut(3).zip(f.rgba.chunks_exact(4)) {
                o.copy_from_slice(&if format == PixelFormat::Bgr24 {
                    [p[2], p[1], p[0]]
                } else {
                    [p[0], p[1], p[2]]
                });
            }
        }
        PixelFormat::Yuyv => {
            let row = w.div_ceil(2) * 4;
            for y in 0..h {
                for x2 in 0..w.div_ceil(2) {
                    let (a, b) = (px(2 * x2, y), px(2 * x2 + 1, y));
                    let (ya, ua, va) = rgb_to_yuv(a[0], a[1], a[2]);
                    let (yb, ub, vb) = rgb_to_yuv(b[0], b[1], b[2]);
                    let m = y * row + x2 * 4;
                    out[m..m + 4].copy_from_slice(&[
                        q(ya),
                        q((ua + ub) / 2.0),
                        q(yb),
                        q((va + vb) / 2.0),
                    ]);
                }
            }
        }
        PixelFormat::Nv12 => {
            for y in 0..h {
                for x in 0..w {
                    let p = px(x, y);
                    out[y * w + x] = q(rgb_to_yuv(p[0], p[1], p[2]).0);
                }
            }
            let cw = w.div_ceil(2) * 2;
            for cy in 0..h.div_ceil(2) {
                for cx in 0..w.div_ceil(2) {
                    let (mut u, mut v) = (0.0, 0.0);
                    for (dx, dy) in [(0, 0), (1, 0), (0, 1), (1, 1)] {
                        let p = px(2 * cx + dx, 2 * cy + dy);
                        let (_, pu, pv) = rgb_to_yuv(p[0], p[1], p[2]);
                        u += pu / 4.0;
                        v += pv / 4.0;
                    }
                    let c = w * h + cy * cw + cx * 2;
                    out[c] = q(u);
                    out[c + 1] = q(v);
                }
            }
        }
        PixelFormat::Mjpeg => return None,
    }
    Some(out)
}

/// Rec. 601 luma straight from a camera frame, for the tracker (no RGBA in
/// between): YUYV's and NV12's Y stretched from limited to full range,
/// which is the luma of their RGB short of RGB's clamping and rounding;
/// for RGB24/BGR24 the weights of `Gray::from_rgba`. None for MJPEG or a
/// short frame.
pub fn to_luma(format: PixelFormat, data: &[u8], width: usize, height: usize) -> Option<Vec<u8>> {
    if data.len() < format.frame_bytes(width, height)? {
        return None;
    }
    let n = width * height;
    let stretch: [u8; 256] = std::array::from_fn(|y| {
        ((y as f32 - 16.0) * (255.0 / 219.0))
            .round()
            .clamp(0.0, 255.0) as u8
    });
    let weigh =
        |r: u8, g: u8, b: u8| ((77 * r as u32 + 150 * g as u32 + 29 * b as u32 + 128) >> 8) as u8;
    Some(match format {
        PixelFormat::Yuyv => {
            let row = width.div_ceil(2) * 4;
            let mut out = Vec::with_capacity(n);
            for r in data.chunks_exact(row).take(height) {
                out.extend(
                    r.iter()
                        .step_by(2)
                        .take(width)
                        .map(|&y| stretch[y as usize]),
                );
            }
            out
        }
        PixelFormat::Nv12 => data[..n].iter().map(|&y| stretch[y as usize]).collect(),
        PixelFormat::Rgb24 => data[..n * 3]
            .chunks_exact(3)
            .map(|p| weigh(p[0], p[1], p[2]))
            .collect(),
        PixelFormat::Bgr24 => data[..n * 3]
            .chunks_exact(3)
            .map(|p| weigh(p[2], p[1], p[0]))
            .collect(),
        PixelFormat::Mjpeg => return None,
    })
}

pub fn to_rgba(
    format: PixelFormat,
    data: &[u8],
    width: usize,
    height: usize,
) -> Result<Frame, ConvertError> {
    if let Some(expected) = format.frame_bytes(width, height) {
        if data.len() < expected {
            return Err(ConvertError::Size {
                format,
                got: data.len(),
                expected,
                width,
                height,
            });
        }
    }
    let mut f = Frame::new(width as u32, height as u32);
    let out = &mut f.rgba;
    match format {
        PixelFormat::Rgb24 | PixelFormat::Bgr24 => {
            let bgr = format == PixelFormat::Bgr24;
            for (o, p) in out.chunks_exact_mut(4).zip(data.chunks_exact(3)) {
                let [a, b, c] = [p[0], p[1], p[2]];
                o.copy_from_slice(&if bgr { [c, b, a, 255] } else { [a, b, c, 255] });
            }
        }
        PixelFormat::Yuyv => {
            let row = width.div_ceil(2) * 4;
            for y in 0..height {
                for x in 0..width {
                    let m = y * row + (x / 2) * 4;
                    let (yy, u, v) = (data[m + (x % 2) * 2], data[m + 1], data[m + 3]);
                    let rgb = yuv_to_rgb(yy, u, v);
                    out[(y * width + x) * 4..][..4].copy_from_slice(&[rgb[0], rgb[1], rgb[2], 255]);
                }
            }
        }
        PixelFormat::Nv12 => {
            let cw = width.div_ceil(2) * 2;
            let uv = &data[width * height..];
            for y in 0..height {
                for x in 0..width {
                    let c = (y / 2) * cw + (x / 2) * 2;
                    let rgb = yuv_to_rgb(data[y * width + x], uv[c], uv[c + 1]);
                    out[(y * width + x) * 4..][..4].copy_from_slice(&[rgb[0], rgb[1], rgb[2], 255]);
                }
            }
        }
        PixelFormat::Mjpeg => {
            let decoded = crate::io::decode_jpeg(data, false, Some((width as u32, height as u32)))
                .map_err(ConvertError::Jpeg)?;
            f.rgba = decoded.rgba;
        }
    }
    Ok(f)
}
