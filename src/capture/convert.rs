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

/// Packs an RGBA frame into a camera format (the demo camera's output, so
/// the native upload and GPU conversion run without a webcam). Chroma is the
/// mean over each 2x1 (YUYV) or 2x2 (NV12) block, as sensors subsample.
/// Integer BT.601 limited range with 16-bit coefficients (within one
/// step of the float matrix, see the test): a frame every 33 ms on the cores
/// the renderer shares.
pub fn from_rgba(format: PixelFormat, f: &Frame) -> Option<Vec<u8>> {
    let (w, h) = (f.width as usize, f.height as usize);
    let mut out = vec![0u8; format.frame_bytes(w, h)?];
    let px = |x: usize, y: usize| {
        let i = (y.min(h - 1) * w + x.min(w - 1)) * 4;
        [f.rgba[i] as i32, f.rgba[i + 1] as i32, f.rgba[i + 2] as i32]
    };
    // Rows of 219/255 (Y) and 224/255 (U, V) times the luma and colour
    // difference weights, scaled by 2^16; each chroma row sums to zero.
    let luma =
        |p: [i32; 3]| (((16829 * p[0] + 33039 * p[1] + 6416 * p[2] + (1 << 15)) >> 16) + 16) as u8;
    // `s`: the sum of 2^k pixels' channels.
    let chroma = |s: [i32; 3], k: u32| {
        let round = 1 << (15 + k);
        let u = (-9714 * s[0] - 19070 * s[1] + 28784 * s[2] + round) >> (16 + k);
        let v = (28784 * s[0] - 24103 * s[1] - 4681 * s[2] + round) >> (16 + k);
        ((u + 128).clamp(0, 255) as u8, (v + 128).clamp(0, 255) as u8)
    };
    let add = |a: [i32; 3], b: [i32; 3]| [a[0] + b[0], a[1] + b[1], a[2] + b[2]];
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
                    let (u, v) = chroma(add(a, b), 1);
                    let m = y * row + x2 * 4;
                    out[m..m + 4].copy_from_slice(&[luma(a), u, luma(b), v]);
                }
            }
        }
        PixelFormat::Nv12 => {
            for y in 0..h {
                for x in 0..w {
                    out[y * w + x] = luma(px(x, y));
                }
            }
            let cw = w.div_ceil(2) * 2;
            for cy in 0..h.div_ceil(2) {
                for cx in 0..w.div_ceil(2) {
                    let (x, y) = (2 * cx, 2 * cy);
                    let s = add(
                        add(px(x, y), px(x + 1, y)),
                        add(px(x, y + 1), px(x + 1, y + 1)),
                    );
                    let (u, v) = chroma(s, 2);
                    let c = w * h + cy * cw + cx * 2;
                    out[c] = u;
                    out[c + 1] = v;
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

#[cfg(test)]
mod tests {
    use super::*;

    /// BT.601 limited range, in floats: what `from_rgba` approximates.
    fn rgb_to_yuv(r: f32, g: f32, b: f32) -> (f32, f32, f32) {
        let y = 0.299 * r + 0.587 * g + 0.114 * b;
        (
            16.0 + y * (219.0 / 255.0),
            128.0 + (b - y) / 1.772 * (224.0 / 255.0),
            128.0 + (r - y) / 1.402 * (224.0 / 255.0),
        )
    }

    #[test]
    fn the_integer_encoder_is_within_a_step_of_the_float_matrix() {
        // Every 8th level of each channel, in 2x2 blocks of two colours.
        let levels: Vec<u8> = (0..=255).step_by(8).chain([255]).collect();
        let mut f = Frame::new(
            levels.len() as u32 * 2,
            (levels.len() * levels.len()) as u32 * 2,
        );
        let w = f.width as usize;
        let mut colours = Vec::new();
        for (i, &r) in levels.iter().enumerate() {
            for (j, &g) in levels.iter().enumerate() {
                for (k, &b) in levels.iter().enumerate() {
                    let (x, y) = (k * 2, (i * levels.len() + j) * 2);
                    let other = [b, r, g];
                    for (dx, dy, c) in [
                        (0, 0, [r, g, b]),
                        (1, 0, other),
                        (0, 1, [r, g, b]),
                        (1, 1, other),
                    ] {
                        let o = ((y + dy) * w + x + dx) * 4;
                        f.rgba[o..o + 4].copy_from_slice(&[c[0], c[1], c[2], 255]);
                    }
                    colours.push((x, y, [r, g, b], other));
                }
            }
        }
        let yuv = |c: [u8; 3]| rgb_to_yuv(c[0] as f32, c[1] as f32, c[2] as f32);
        let close = |got: u8, want: f32, what: &str| {
            assert!(
                (got as f32 - want).abs() <= 1.0,
                "{what}: {got} against {want}"
            );
        };
        let yuyv = from_rgba(PixelFormat::Yuyv, &f).unwrap();
        let nv12 = from_rgba(PixelFormat::Nv12, &f).unwrap();
        let h = f.height as usize;
        for (x, y, a, b) in colours {
            let (ya, ua, va) = yuv(a);
            let (yb, ub, vb) = yuv(b);
            let m = (y * w + x) * 2;
            close(yuyv[m], ya, "YUYV Y0");
            close(yuyv[m + 2], yb, "YUYV Y1");
            close(yuyv[m + 1], (ua + ub) / 2.0, "YUYV U");
            close(yuyv[m + 3], (va + vb) / 2.0, "YUYV V");
            close(nv12[y * w + x], ya, "NV12 Y");
            let c = w * h + (y / 2) * w + x;
            close(nv12[c], (ua + ub) / 2.0, "NV12 U");
            close(nv12[c + 1], (va + vb) / 2.0, "NV12 V");
        }
    }
}
