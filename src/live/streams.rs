//! The live loop's video outputs: virtual webcams (`--output`) and the
//! recording (`--record`, or `r`). The frames reach them from the slot
//! readback (converted to YUV on the GPU), a frame or two after they were
//! drawn, so nothing here waits for the GPU.
#![forbid(unsafe_code)]

use super::overlay::Lines;
use crate::outputs::{self, record, Output, OutputStats, VideoFormat};
use anyhow::Result;
use std::fmt::Write as _;
use std::time::{Duration, Instant};

/// Frames a recording may fall behind before it drops (about half a
/// second at 30 fps; a file keeps up unless the disk stalls).
const RECORD_QUEUE: usize = 16;

struct Recording {
    output: Output,
    path: String,
    /// From `--record`: `r` pauses and resumes this file. Else `r` ends it.
    from_flag: bool,
    paused: bool,
    recorded: Duration,
    since: Option<Instant>,
}

impl Recording {
    fn elapsed(&self) -> Duration {
        self.recorded + self.since.map_or(Duration::ZERO, |s| s.elapsed())
    }
}

pub(super) struct Streams {
    cams: Vec<Output>,
    recording: Option<Recording>,
    fps: u32,
    folder: String,
    /// Stopped outputs already reported on stderr.
    reported: Vec<String>,
    done: Vec<OutputStats>,
}

impl Streams {
    /// Opens every `--output` and the `--record` file now, so a missing
    /// device or an existing file fails before the window opens.
    pub fn open(o: &super::LiveOptions) -> Result<Streams> {
        let fps = o.camera_fps;
        let fixed_size = matches!(o.source.as_str(), "demo" | "camera" | "auto");
        let mut cams = Vec::new();
        for spec in &o.outputs {
            if fixed_size {
                let (w, h) = o.camera_size;
                o.output_format.check_size(w, h).map_err(|e| {
                    anyhow::anyhow!("--output {spec}: {e}; choose an even --camera-size")
                })?;
            }
            cams.push(outputs::open(spec, o.output_format, fps)?);
        }
        let mut s = Streams {
            cams,
            recording: None,
            fps,
            folder: o.recordings.clone(),
            reported: Vec::new(),
            done: Vec::new(),
        };
        if let Some(path) = &o.record {
            if fixed_size {
                let (w, h) = o.camera_size;
                VideoFormat::Yu12
                    .check_size(w, h)
                    .map_err(|e| anyhow::anyhow!("--record: {e}; choose an even --camera-size"))?;
            }
            let sink = record::create(path)?;
            s.start(path.clone(), Box::new(sink), true);
        }
        Ok(s)
    }

    fn start(&mut self, path: String, sink: Box<dyn outputs::VideoSink>, from_flag: bool) {
        self.recording = Some(Recording {
            output: Output::new(
                path.clone(),
                VideoFormat::Yu12,
                sink,
                self.fps,
                RECORD_QUEUE,
            ),
            path,
            from_flag,
            paused: false,
            recorded: Duration::ZERO,
            since: Some(Instant::now()),
        });
    }

    /// Whether `r` will end the recording (so its frames in flight should
    /// be collected first).
    pub fn ending_on_toggle(&self) -> bool {
        self.recording.as_ref().is_some_and(|r| !r.from_flag)
    }

    /// `r`: pause or resume `--record`'s file; else start or end a
    /// numbered recording. Returns what to tell the user.
    pub fn toggle(&mut self) -> Result<String> {
        match &mut self.recording {
            Some(r) if r.from_flag => {
                r.paused = !r.paused;
                if r.paused {
                    r.recorded += r.since.take().map_or(Duration::ZERO, |s| s.elapsed());
                    Ok(format!("recording {} paused", r.path))
                } else {
                    r.since = Some(Instant::now());
                    Ok(format!("recording {} resumed", r.path))
                }
            }
            Some(_) => {
                let r = self.recording.take().expect("matched");
                let s = r.output.finish();
                let m = describe(&s);
                self.done.push(s);
                Ok(m)
            }
            None => {
                let (path, sink) = record::create_numbered(&self.folder)?;
                self.start(path.clone(), Box::new(sink), false);
                Ok(format!("recording {path} (r stops)"))
            }
        }
    }

    /// The formats this frame is converted to, into `f` (emptied first).
    pub fn formats_into(&self, f: &mut Vec<VideoFormat>) {
        f.clear();
        let rec = self
            .recording
            .as_ref()
            .filter(|r| !r.paused && r.output.running())
            .map(|r| r.output.format);
        for x in self
            .cams
            .iter()
            .filter(|c| c.running())
            .map(|c| c.format)
            .chain(rec)
        {
            if !f.contains(&x) {
                f.push(x);
            }
        }
    }

    /// An output that cannot take this frame size stops with the reason.
    pub fn refuse(&mut self, format: VideoFormat, why: &str) {
        let rec = self.recording.as_mut().map(|r| &mut r.output);
        for o in self.cams.iter_mut().chain(rec) {
            if o.format == format && o.running() {
                o.fail(why.to_string());
            }
        }
    }

    /// A converted frame to every output that takes its format.
    pub fn deliver(&mut self, format: VideoFormat, w: u32, h: u32, bytes: &[u8]) {
        // Paused or not, a frame converted for the recording belongs to it
        // (the pause takes effect with the frames drawn after it).
        let rec = self.recording.as_mut().map(|r| &mut r.output);
        for o in self
            .cams
            .iter_mut()
            .chain(rec)
            .filter(|o| o.format == format && o.running())
        {
            // Each output gets its copy in a buffer its writer gave back.
            let mut b = o.spare_buffer();
            b.extend_from_slice(bytes);
            o.send(w, h, b);
        }
        self.report();
    }

    /// Says once on stderr when an output stops.
    fn report(&mut self) {
        let rec = self.recording.as_ref().map(|r| &r.output);
        for o in self.cams.iter().chain(rec) {
            if let Some(e) = o.error() {
                if !self.reported.contains(&o.name) {
                    eprintln!("npr-ar: output {} stopped: {e}", o.name);
                    self.reported.push(o.name.clone());
                }
            }
        }
    }

    /// The overlay's lines, added to `v`: the recording, and outputs that
    /// stopped (written in place: they change every frame).
    pub fn lines_into(&self, v: &mut Lines) {
        if let Some(r) = &self.recording {
            let t = r.elapsed().as_secs();
            let l = v.line();
            let _ = match (r.output.error(), r.paused) {
                (Some(e), _) => write!(l, "REC stopped: {e}"),
                (None, true) => write!(l, "REC paused"),
                (None, false) => write!(l, "REC"),
            };
            let _ = write!(
                l,
                " {}:{:02} {}  {} frames, {} dropped  (r {})",
                t / 60,
                t % 60,
                r.path,
                r.output.sent,
                r.output.dropped,
                if r.from_flag { "pauses" } else { "stops" }
            );
        }
        for c in &self.cams {
            if let Some(e) = c.error() {
                let _ = write!(v.line(), "virtual camera {} stopped: {e}", c.name);
            } else if c.dropped > 0 {
                let _ = write!(v.line(), "virtual camera {}: {} dropped", c.name, c.dropped);
            }
        }
    }

    /// Ends every output, waiting for what their queues hold.
    pub fn finish(mut self) -> Vec<OutputStats> {
        let mut all = std::mem::take(&mut self.done);
        all.extend(self.cams.drain(..).map(Output::finish));
        if let Some(r) = self.recording.take() {
            all.push(r.output.finish());
        }
        all
    }
}

pub(super) fn describe(s: &OutputStats) -> String {
    let mut m = format!(
        "{} ({}): {} frames written, {} dropped",
        s.name, s.format, s.written, s.dropped
    );
    if let Some(e) = &s.error {
        m.push_str(&format!("; stopped: {e}"));
    }
    m
}
