//! A stand-in output device for tests (`--output fake:FILE,...`): frames
//! are appended to FILE as the device would receive them; `delay-ms=N`
//! makes each write that slow (a consumer behind the loop), `gone-after=N`
//! makes the device vanish after N frames (an unloaded module, a closed
//! pipe). FILE gets a first line `FAKE WxH FOURCC FPS` so a test can check
//! what was announced.
#![forbid(unsafe_code)]

use super::VideoSink;
use std::io::Write;
use std::time::Duration;

pub struct FakeDevice {
    path: String,
    file: Option<std::fs::File>,
    delay: Duration,
    gone_after: Option<u64>,
    written: u64,
    fourcc: String,
}

impl FakeDevice {
    pub fn parse(spec: &str) -> anyhow::Result<FakeDevice> {
        let mut parts = spec.split(',');
        let path = parts.next().unwrap_or_default().to_string();
        if path.is_empty() {
            anyhow::bail!("--output fake: needs a file name");
        }
        let mut dev = FakeDevice {
            path,
            file: None,
            delay: Duration::ZERO,
            gone_after: None,
            written: 0,
            fourcc: String::new(),
        };
        for p in parts {
            let (k, v) = p.split_once('=').unwrap_or((p, ""));
            let n: u64 = v
                .parse()
                .map_err(|_| anyhow::anyhow!("--output fake: {k} needs a number, got {v:?}"))?;
            match k {
                "delay-ms" => dev.delay = Duration::from_millis(n),
                "gone-after" => dev.gone_after = Some(n),
                _ => anyhow::bail!("--output fake: unknown option {k:?} (delay-ms, gone-after)"),
            }
        }
        // Created now, as a device is opened now: a bad path fails at start.
        let file = std::fs::OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(&dev.path)
            .map_err(|e| anyhow::anyhow!("--output fake:{}: {e}", dev.path))?;
        dev.file = Some(file);
        Ok(dev)
    }

    /// Which format the frames are announced in (set by the output).
    pub fn with_fourcc(mut self, fourcc: &str) -> FakeDevice {
        self.fourcc = fourcc.into();
        self
    }
}

impl VideoSink for FakeDevice {
    fn start(&mut self, width: u32, height: u32, fps: u32) -> Result<(), String> {
        let f = self.file.as_mut().ok_or("not open")?;
        writeln!(f, "FAKE {width}x{height} {} {fps}", self.fourcc).map_err(|e| e.to_string())
    }

    fn write(&mut self, frame: &[u8]) -> Result<(), String> {
        if self.gone_after.is_some_and(|n| self.written >= n) {
            self.file = None;
            return Err(format!("{} is gone: No such device", self.path));
        }
        std::thread::sleep(self.delay);
        let f = self.file.as_mut().ok_or("closed")?;
        f.write_all(frame).map_err(|e| e.to_string())?;
        self.written += 1;
        Ok(())
    }
}
