//! A V4L2 output device (v4l2loopback: `modprobe v4l2loopback
//! exclusive_caps=1`): the device is checked when the run starts, told the
//! size, format and rate at the first frame, and written one whole frame
//! per `write()` (v4l2loopback's read/write I/O; no buffers to map).
#![forbid(unsafe_code)]

use super::{VideoFormat, VideoSink};
use std::io::Write;
use v4l::video::Output as _;
use v4l::{Device, FourCC};

pub struct V4l2Output {
    path: String,
    format: VideoFormat,
    device: Device,
}

/// The V4L2 output devices present (`/dev/video*` that take frames).
pub fn output_devices() -> Vec<String> {
    v4l::context::enum_devices()
        .iter()
        .filter(|n| {
            Device::with_path(n.path())
                .and_then(|d| d.query_caps())
                .is_ok_and(|c| {
                    c.capabilities
                        .contains(v4l::capability::Flags::VIDEO_OUTPUT)
                })
        })
        .map(|n| n.path().display().to_string())
        .collect()
}

impl V4l2Output {
    pub fn open(path: &str, format: VideoFormat) -> anyhow::Result<V4l2Output> {
        let hint = "load v4l2loopback first: sudo modprobe v4l2loopback devices=1 video_nr=10 \
                    card_label=npr-ar exclusive_caps=1 (see the README)";
        let device = Device::with_path(path)
            .map_err(|e| anyhow::anyhow!("--output v4l2:{path}: cannot open it ({e}); {hint}"))?;
        let caps = device
            .query_caps()
            .map_err(|e| anyhow::anyhow!("--output v4l2:{path}: not a V4L2 device ({e})"))?;
        if !caps
            .capabilities
            .contains(v4l::capability::Flags::VIDEO_OUTPUT)
        {
            anyhow::bail!(
                "--output v4l2:{path}: {} ({}) is a capture device, not an output; {hint}",
                caps.card,
                caps.driver
            );
        }
        Ok(V4l2Output {
            path: path.into(),
            format,
            device,
        })
    }
}

impl VideoSink for V4l2Output {
    fn start(&mut self, width: u32, height: u32, fps: u32) -> Result<(), String> {
        let name = &self.path;
        let fourcc = FourCC::new(&self.format.fourcc());
        let mut fmt = v4l::Format::new(width, height, fourcc);
        fmt.stride = match self.format {
            VideoFormat::Yuyv => width * 2,
            VideoFormat::Yu12 => width,
        };
        fmt.size = self.format.frame_bytes(width, height) as u32;
        fmt.colorspace = v4l::format::Colorspace::SMPTE170M;
        fmt.quantization = v4l::format::Quantization::LimitedRange;
        let got = self
            .device
            .set_format(&fmt)
            .map_err(|e| format!("{name}: the device refused {width}x{height} {fourcc}: {e}"))?;
        if (got.width, got.height, got.fourcc) != (width, height, fourcc) {
            return Err(format!(
                "{name}: asked for {width}x{height} {fourcc}, the device holds {}x{} {} \
                 (another program set it; v4l2loopback keeps the first writer's format)",
                got.width, got.height, got.fourcc
            ));
        }
        // Announced for readers that ask; not every driver keeps it.
        let _ = self
            .device
            .set_params(&v4l::video::output::Parameters::with_fps(fps));
        Ok(())
    }

    fn write(&mut self, frame: &[u8]) -> Result<(), String> {
        self.device
            .write_all(frame)
            .map_err(|e| format!("{} is gone: {e}", self.path))
    }
}
