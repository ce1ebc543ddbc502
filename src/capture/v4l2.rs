//! V4L2 cameras (v4l crate): format negotiation, mmap streaming, listing.
#![forbid(unsafe_code)]

use super::convert::{to_rgba, PixelFormat};
use super::source::{CapturedFrame, LiveSource, Pixels, SourceError};
use std::time::{Duration, Instant};
use v4l::buffer::Type;
use v4l::io::mmap::Stream;
use v4l::io::traits::CaptureStream;
use v4l::video::Capture;
use v4l::{Device, FourCC};

/// Formats we can convert, best first: uncompressed YUV is cheapest to
/// convert; MJPEG gets large sizes at full rate over USB 2.
const PREFERENCE: [&[u8; 4]; 5] = [b"YUYV", b"MJPG", b"NV12", b"RGB3", b"BGR3"];

/// A camera as listed by `npr-ar devices`.
#[derive(Clone, Debug, serde::Serialize)]
pub struct CameraInfo {
    pub path: String,
    pub name: String,
    /// "FOURCC WxH@fps,fps ..." per format.
    pub formats: Vec<String>,
}

/// Video capture devices (/dev/video*), with their formats, sizes and rates.
pub fn list_cameras() -> Vec<CameraInfo> {
    let mut out = Vec::new();
    for node in v4l::context::enum_devices() {
        let path = node.path().display().to_string();
        let Ok(dev) = Device::with_path(node.path()) else {
            continue;
        };
        let Ok(caps) = dev.query_caps() else { continue };
        if !caps
            .capabilities
            .contains(v4l::capability::Flags::VIDEO_CAPTURE)
        {
            continue;
        }
        let mut formats = Vec::new();
        for f in dev.enum_formats().unwrap_or_default() {
            let usable = PixelFormat::from_fourcc(&f.fourcc.repr).is_some();
            let mut sizes = Vec::new();
            for s in dev.enum_framesizes(f.fourcc).unwrap_or_default() {
                for d in s.size.to_discrete() {
                    let rates: Vec<String> = dev
                        .enum_frameintervals(f.fourcc, d.width, d.height)
                        .unwrap_or_default()
                        .iter()
                        .filter_map(|i| match &i.interval {
                            v4l::frameinterval::FrameIntervalEnum::Discrete(fr)
                                if fr.numerator > 0 =>
                            {
                                Some(format!(
                                    "{:.0}",
                                    fr.denominator as f64 / fr.numerator as f64
                                ))
                            }
                            _ => None,
                        })
                        .collect();
                    sizes.push(format!("{}x{}@{}", d.width, d.height, rates.join(",")));
                }
            }
            formats.push(format!(
                "{} ({}){}: {}",
                f.fourcc,
                f.description,
                if usable { "" } else { " [not supported]" },
                sizes.join(" ")
            ));
        }
        out.push(CameraInfo {
            path,
            name: caps.card,
            formats,
        });
    }
    out
}

/// The first capture device, if any.
pub fn first_camera() -> Option<String> {
    list_cameras().into_iter().next().map(|c| c.path)
}

pub struct V4l2Camera {
    pub path: String,
    pub size: (u32, u32),
    pub fps: u32,
    stream: Option<Stream<'static>>,
    // Kept alive while streaming (the stream holds its handle).
    device: Option<Device>,
    format: Option<(PixelFormat, u32, u32, u32)>,
    sequence: u64,
    bad_frames: u64,
    bad_in_a_row: u32,
}

impl V4l2Camera {
    pub fn new(path: &str, size: (u32, u32), fps: u32) -> V4l2Camera {
        V4l2Camera {
            path: path.into(),
            size,
            fps,
            stream: None,
            device: None,
            format: None,
            sequence: 0,
            bad_frames: 0,
            bad_in_a_row: 0,
        }
    }

    fn lost(&self, e: impl std::fmt::Display) -> SourceError {
        SourceError::Lost(self.name(), e.to_string())
    }
}

impl LiveSource for V4l2Camera {
    fn name(&self) -> String {
        format!("camera {}", self.path)
    }

    fn open(&mut self) -> Result<(), SourceError> {
        self.stream = None;
        self.device = None;
        let unavailable = |e: &dyn std::fmt::Display| {
            SourceError::Unavailable(format!("camera {}", self.path), e.to_string())
        };
        let dev = Device::with_path(&self.path).map_err(|e| unavailable(&e))?;
        let capture = dev.query_caps().is_ok_and(|c| {
            c.capabilities
                .contains(v4l::capability::Flags::VIDEO_CAPTURE)
        });
        if !capture {
            return Err(unavailable(&"not a V4L2 video capture device"));
        }
        let offered: Vec<FourCC> = dev
            .enum_formats()
            .map_err(|e| unavailable(&e))?
            .iter()
            .map(|f| f.fourcc)
            .collect();
        let Some(fourcc) = PREFERENCE
            .iter()
            .map(|f| FourCC::new(f))
            .find(|f| offered.contains(f))
        else {
            let names: Vec<String> = offered.iter().map(|f| f.to_string()).collect();
            return Err(SourceError::Unsupported(format!(
                "{} offers only {} (supported: YUYV, MJPG, NV12, RGB3, BGR3)",
                self.path,
                names.join(", ")
            )));
        };
        let mut fmt = dev.format().map_err(|e| unavailable(&e))?;
        fmt.width = self.size.0;
        fmt.height = self.size.1;
        fmt.fourcc = fourcc;
        let fmt = dev.set_format(&fmt).map_err(|e| unavailable(&e))?;
        let Some(pf) = PixelFormat::from_fourcc(&fmt.fourcc.repr) else {
            return Err(SourceError::Unsupported(format!(
                "{} switched to the unsupported format {}",
                self.path, fmt.fourcc
            )));
        };
        if (fmt.width, fmt.height) != self.size {
            eprintln!(
                "npr-ar: {} gives {}x{} instead of {}x{}",
                self.path, fmt.width, fmt.height, self.size.0, self.size.1
            );
        }
        // Not every driver takes a frame rate; the stream still runs.
        let _ = dev.set_params(&v4l::video::capture::Parameters::with_fps(self.fps));
        let mut stream =
            Stream::with_buffers(&dev, Type::VideoCapture, 4).map_err(|e| unavailable(&e))?;
        // An unplugged camera makes dequeue fail or stall; never wait forever.
        stream.set_timeout(Duration::from_secs(2));
        self.format = Some((pf, fmt.width, fmt.height, fmt.stride));
        self.stream = Some(stream);
        self.device = Some(dev);
        Ok(())
    }

    fn next(&mut self) -> Result<CapturedFrame, SourceError> {
        let not_open = self.lost("not open");
        let (pf, w, h, stride) = self.format.ok_or(not_open.clone())?;
        let stream = self.stream.as_mut().ok_or(not_open)?;
        let (buf, meta) = match stream.next() {
            Ok(v) => v,
            Err(e) => {
                let err = SourceError::Lost(self.name(), e.to_string());
                self.stream = None;
                self.device = None;
                return Err(err);
            }
        };
        let captured = Instant::now();
        let used = (meta.bytesused as usize).min(buf.len());
        let data = &buf[..used];
        let bpp = match pf {
            PixelFormat::Yuyv => 2,
            PixelFormat::Rgb24 | PixelFormat::Bgr24 => 3,
            PixelFormat::Nv12 => 1,
            PixelFormat::Mjpeg => 0,
        };
        let (w, h) = (w as usize, h as usize);
        let packed;
        let data = if bpp > 0 && stride as usize > w * bpp {
            // Rows padded by the driver: repack to tight rows.
            let rows = if pf == PixelFormat::Nv12 {
                h + h / 2
            } else {
                h
            };
            packed = data
                .chunks(stride as usize)
                .take(rows)
                .flat_map(|r| &r[..(w * bpp).min(r.len())])
                .copied()
                .collect::<Vec<u8>>();
            &packed[..]
        } else {
            data
        };
        // Fixed-size formats cross the bus as they are (converted on the
        // GPU); MJPEG is decoded here, off the render thread.
        let pixels = if pf == PixelFormat::Mjpeg {
            to_rgba(pf, data, w, h).map(Pixels::Rgba)
        } else {
            let want = pf.frame_bytes(w, h).unwrap_or(0);
            if data.len() < want {
                Err(super::convert::ConvertError::Size {
                    format: pf,
                    got: data.len(),
                    expected: want,
                    width: w,
                    height: h,
                })
            } else {
                Ok(Pixels::Native {
                    format: pf,
                    width: w as u32,
                    height: h as u32,
                    data: data[..want].to_vec(),
                })
            }
        };
        let pixels = match pixels {
            Ok(p) => p,
            // Webcams send the odd corrupt MJPEG frame (often right after
            // start): skip it; only a run of them means the stream is gone.
            Err(e) if self.bad_in_a_row < 30 => {
                self.bad_in_a_row += 1;
                self.bad_frames += 1;
                if self.bad_frames.is_power_of_two() {
                    eprintln!(
                        "npr-ar: {}: skipped {} bad frame(s): {e}",
                        self.path, self.bad_frames
                    );
                }
                return self.next();
            }
            Err(e) => return Err(self.lost(e)),
        };
        self.bad_in_a_row = 0;
        self.sequence += 1;
        Ok(CapturedFrame {
            pixels: std::sync::Arc::new(pixels),
            captured,
            sequence: self.sequence,
            making: (captured, Instant::now()),
        })
    }
}
