//! Frame timing: per-frame records, the exit summary, and a Chrome trace
//! (the JSON "Trace Event Format", loadable in Perfetto and chrome://tracing).
#![forbid(unsafe_code)]

use crate::gpu::Label;
use std::time::Instant;

/// One span on a track (named by a literal or a pass's label: recording
/// spans allocates nothing but the reserved vector's rare growth).
#[derive(Clone, Debug)]
pub struct Span {
    pub name: Label,
    /// Track: "render", "tracking", "capture" or "gpu".
    pub track: &'static str,
    pub start_us: f64,
    pub dur_us: f64,
}

/// Collects spans (when tracing) and per-frame numbers (always).
pub struct Timing {
    origin: Instant,
    tracing: bool,
    spans: Vec<Span>,
    /// Present-to-present intervals, ms.
    pub frame_ms: Vec<f64>,
    /// Capture-to-present, ms.
    pub latency_ms: Vec<f64>,
    last_present: Option<Instant>,
    /// GPU spans were placed at their own times (calibrated timestamps).
    gpu_calibrated: bool,
}

fn percentile(sorted: &[f64], p: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let i = ((sorted.len() - 1) as f64 * p).round() as usize;
    sorted[i.min(sorted.len() - 1)]
}

/// p50/p95/p99 of `v`.
pub fn percentiles(v: &[f64]) -> [f64; 3] {
    percentiles_in_place(&mut v.to_vec())
}

/// p50/p95/p99 of `v`, sorting it.
pub fn percentiles_in_place(s: &mut [f64]) -> [f64; 3] {
    s.sort_by(|a, b| a.total_cmp(b));
    [percentile(s, 0.5), percentile(s, 0.95), percentile(s, 0.99)]
}

impl Timing {
    pub fn new(tracing: bool) -> Timing {
        Timing {
            origin: Instant::now(),
            tracing,
            // About 24 spans a frame: a minute's worth at 60 fps.
            spans: Vec::with_capacity(if tracing {
                24 * crate::gpu::STATS_RESERVE
            } else {
                0
            }),
            frame_ms: Vec::with_capacity(crate::gpu::STATS_RESERVE),
            latency_ms: Vec::with_capacity(crate::gpu::STATS_RESERVE),
            last_present: None,
            gpu_calibrated: false,
        }
    }

    pub fn us(&self, t: Instant) -> f64 {
        t.saturating_duration_since(self.origin).as_secs_f64() * 1e6
    }

    /// A CPU span from `start` to now.
    pub fn span(&mut self, name: &'static str, track: &'static str, start: Instant) {
        self.span_between(name, track, start, Instant::now());
    }

    pub fn span_between(
        &mut self,
        name: &'static str,
        track: &'static str,
        start: Instant,
        end: Instant,
    ) {
        if self.tracing {
            let (s, e) = (self.us(start), self.us(end));
            self.spans.push(Span {
                name: Label::Static(name),
                track,
                start_us: s,
                dur_us: (e - s).max(0.0),
            });
        }
    }

    /// GPU passes measured with timestamps: `passes` (name, ms) laid end to
    /// end on the GPU track from `started` (the frame's first timestamp on
    /// the CPU's clock, with calibrated timestamps), else ending when the
    /// CPU saw the work finish (later than it did: gaps do not show).
    pub fn gpu_spans(
        &mut self,
        passes: &[(Label, f64)],
        started: Option<Instant>,
        finished: Instant,
    ) {
        if !self.tracing {
            return;
        }
        self.gpu_calibrated = started.is_some();
        let total: f64 = passes.iter().map(|p| p.1).sum::<f64>() * 1e3;
        let mut t = match started {
            Some(s) => self.us(s),
            None => self.us(finished) - total,
        };
        for (name, ms) in passes {
            self.spans.push(Span {
                name: name.clone(),
                track: "gpu",
                start_us: t,
                dur_us: ms * 1e3,
            });
            t += ms * 1e3;
        }
    }

    /// A frame reached the window; `captured`: when its camera frame was taken.
    pub fn presented(&mut self, captured: Instant) {
        let now = Instant::now();
        if let Some(p) = self.last_present {
            self.frame_ms.push((now - p).as_secs_f64() * 1e3);
        }
        self.last_present = Some(now);
        self.latency_ms
            .push(now.saturating_duration_since(captured).as_secs_f64() * 1e3);
    }

    /// The Chrome trace as JSON text.
    pub fn chrome_trace(&self) -> String {
        let tid = |t: &str| match t {
            "render" => 1,
            "tracking" => 2,
            "capture" => 3,
            _ => 4,
        };
        let mut events = vec![serde_json::json!({
            "name": "process_name", "ph": "M", "pid": 1,
            "args": {"name": "npr-ar live"}
        })];
        let gpu = if self.gpu_calibrated {
            "GPU (timestamps, calibrated to the CPU clock)"
        } else {
            "GPU (timestamps, each frame ending where the CPU saw it done)"
        };
        for (t, name) in [
            ("render", "render thread (CPU)"),
            ("tracking", "tracking thread (CPU)"),
            ("capture", "capture thread (CPU)"),
            ("gpu", gpu),
        ] {
            events.push(serde_json::json!({
                "name": "thread_name", "ph": "M", "pid": 1, "tid": tid(t),
                "args": {"name": name}
            }));
        }
        for s in &self.spans {
            events.push(serde_json::json!({
                "name": &*s.name, "ph": "X", "pid": 1, "tid": tid(s.track),
                "ts": s.start_us, "dur": s.dur_us,
            }));
        }
        serde_json::json!({ "traceEvents": events, "displayTimeUnit": "ms" }).to_string()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn percentiles_of_known_data() {
        let v: Vec<f64> = (1..=100).map(|x| x as f64).collect();
        let [p50, p95, p99] = percentiles(&v);
        assert!((p50 - 50.0).abs() <= 1.0);
        assert!((p95 - 95.0).abs() <= 1.0);
        assert!((p99 - 99.0).abs() <= 1.0);
        assert!(percentiles(&[])[0].is_nan());
    }

    #[test]
    fn trace_is_chrome_json_with_gpu_spans_ending_at_the_fence() {
        let mut t = Timing::new(true);
        let start = Instant::now();
        t.span("pre filters", "render", start);
        t.gpu_spans(
            &[("mean".into(), 1.0), ("snn".into(), 2.0)],
            None,
            Instant::now(),
        );
        let v: serde_json::Value = serde_json::from_str(&t.chrome_trace()).unwrap();
        let ev = v["traceEvents"].as_array().unwrap();
        let x: Vec<_> = ev.iter().filter(|e| e["ph"] == "X").collect();
        assert_eq!(x.len(), 3);
        let (m, s) = (x[1], x[2]);
        assert_eq!(m["name"], "mean");
        let end_m = m["ts"].as_f64().unwrap() + m["dur"].as_f64().unwrap();
        assert!((end_m - s["ts"].as_f64().unwrap()).abs() < 1e-6);
        assert_eq!(s["dur"].as_f64().unwrap(), 2000.0);
    }
}
