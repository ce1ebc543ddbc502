//! The end of a run (teardown, summary text and JSON, trace) and the
//! timing overlay's lines.
#![forbid(unsafe_code)]

use super::overlay::Lines;
use super::timing::{percentiles, percentiles_in_place};
use super::App;
use crate::capture::source::CaptureStatus;
use crate::tracking::pose;
use anyhow::Result;
use std::collections::BTreeMap;
use std::fmt::Write as _;

/// GPU time per label over the run (for the share of each pass).
#[derive(Default)]
pub(super) struct PassTotals {
    ms: BTreeMap<String, (f64, u32)>,
    order: Vec<String>,
}

impl PassTotals {
    pub(super) fn add(&mut self, label: &str, ms: f64) {
        // A label seen before allocates nothing (this runs per pass per frame).
        let e = match self.ms.get_mut(label) {
            Some(e) => e,
            None => {
                self.order.push(label.to_string());
                self.ms.entry(label.to_string()).or_default()
            }
        };
        e.0 += ms;
        e.1 += 1;
    }
}

impl App<'_> {
    /// Tears everything down (GPU objects before the window), writes the
    /// trace and summary, and checks validation and leaks.
    pub(super) fn finish(
        mut self,
        loop_error: Option<anyhow::Error>,
    ) -> Result<super::LiveSummary> {
        // While the capture and tracking threads still run.
        let cpu = super::cpu::CpuSample::now().per_frame_since(&self.cpu_start, self.frames);
        // Live parameter changes not yet saved go to --save-style.
        if self.tuner.edited && self.o.save_style.is_some() && self.error.is_none() {
            match self.save_style() {
                Ok(p) => eprintln!("npr-ar: style saved to {p}"),
                Err(e) => eprintln!("npr-ar: cannot save the style: {e:#}"),
            }
        }
        // The frame limit ends a calibration as Enter does (test runs).
        let limit_reached = self.o.frames.is_some_and(|n| self.frames >= n);
        let calibration = self.calib.take().map(|c| c.end(limit_reached));
        // A screenshot of the last frames is still in flight.
        let collected = match (&self.error, &loop_error) {
            (None, None) => self.collect_all(),
            _ => Ok(()),
        };
        // A page under way is written as it stands.
        self.comic_page();
        let _ = self.ctx.wait_idle();
        let rebuilds = self.presenter.as_ref().map_or(0, |p| p.rebuilds());
        // The presenter goes before its window.
        self.presenter.take();
        self.pre.take();
        self.post.take();
        self.objects.clear();
        self.window.take();
        self.tracker.take();
        let ring = self.capture.ring.stats();
        let elapsed = self.started.elapsed().as_secs_f64();
        let calibrated = self.ctx.info().calibrated_timestamps;
        let App {
            ctx,
            gpu,
            streams,
            timing,
            totals,
            frames,
            pipelines_s,
            pipelines_at_start,
            first_frame_s,
            allocs_from,
            allocs_to,
            screenshot,
            shot_at,
            outputs,
            error,
            intrinsics,
            ..
        } = self;
        let counters = gpu.frames.counters;
        let in_flight = gpu.frames.in_flight();
        let [c50, c95, _] = percentiles(&gpu.cpu_ms);
        let [idle50, idle95, _] = percentiles(gpu.frames.gpu_idle_ms());
        drop(gpu);
        let pipelines_later = ctx.pipelines_built() - pipelines_at_start;
        let finished = ctx.finish_checked();
        if let Some(e) = error.or(loop_error) {
            return Err(e);
        }
        // The outputs' queues drain now (after the last frames arrived).
        let streamed = streams.finish();
        collected?;
        finished?;
        let per_frame = |v: u64| v as f64 / counters.frames.max(1) as f64;
        let [f50, f95, f99] = percentiles(&timing.frame_ms);
        let [l50, l95, l99] = percentiles(&timing.latency_ms);
        let gpu_total: f64 = totals
            .order
            .iter()
            .map(|k| totals.ms[k].0 / totals.ms[k].1.max(1) as f64)
            .sum();
        let mut shares = Vec::new();
        for k in &totals.order {
            let (sum, n) = totals.ms[k];
            let mean = sum / n.max(1) as f64;
            shares.push(serde_json::json!({
                "pass": k, "gpu_ms": mean,
                "share": if gpu_total > 0.0 { mean / gpu_total } else { 0.0 },
            }));
        }
        let mut text = format!(
            "{frames} frames in {elapsed:.1} s; frame time p50/p95/p99 {f50:.1}/{f95:.1}/{f99:.1} ms ({:.1} fps); \
             capture-to-present p50/p95/p99 {l50:.1}/{l95:.1}/{l99:.1} ms; dropped {} of {} captured frames",
            1e3 / f50,
            ring.dropped,
            ring.pushed
        );
        if let Some(first) = first_frame_s {
            text.push_str(&format!(
                "\nstart-up: first frame submitted {first:.2} s after start, {pipelines_s:.2} s of it building \
                 {pipelines_at_start} pipelines; {pipelines_later} built later"
            ));
        }
        text.push_str(&format!(
            "\n{in_flight} frames in flight; per frame: {:.2} submits, {:.2} fence waits, {:.0} bytes up, \
             {:.0} bytes back, {:.1} barriers; render-thread CPU p50 {c50:.2} ms",
            per_frame(counters.submits),
            per_frame(counters.fence_waits),
            per_frame(counters.upload_bytes),
            per_frame(counters.readback_bytes),
            per_frame(counters.barriers),
        ));
        // Steady state: from the end of the warm-up to the last frame.
        let allocs = match (allocs_from, allocs_to) {
            (Some((f0, n0)), Some((f1, n1))) if f1 > f0 => Some((f1 - f0, n1 - n0)),
            _ => None,
        };
        if let Some((n, count)) = allocs {
            text.push_str(&format!(
                "; {:.2} heap allocations per frame on the render thread ({count} in frames {}-{})",
                count as f64 / n as f64,
                super::driver::ALLOC_WARM_UP + 1,
                super::driver::ALLOC_WARM_UP + n
            ));
        }
        text.push_str(&format!(
            "\nGPU per frame {gpu_total:.2} ms, idle between frames p50 {idle50:.2} ms:"
        ));
        for s in &shares {
            text.push_str(&format!(
                " {} {:.2} ms ({:.0}%);",
                s["pass"].as_str().unwrap_or(""),
                s["gpu_ms"].as_f64().unwrap_or(0.0),
                100.0 * s["share"].as_f64().unwrap_or(0.0)
            ));
        }
        if !cpu.is_empty() {
            let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
            text.push_str(&format!(
                "\nCPU per frame ({cores} cores, {:.1} ms of core time per frame at p50):",
                cores as f64 * f50
            ));
            for (group, ms) in &cpu {
                text.push_str(&format!(" {group} {ms:.2} ms;"));
            }
        }
        if let (Some((n, path)), Some(_)) = (&shot_at, &outputs.screenshot) {
            text.push_str(&format!(
                "\n--screenshot-at {n} was not reached ({frames} frames); {path} was not written"
            ));
        }
        for s in &streamed {
            text.push_str(&format!("\noutput {}", super::streams::describe(s)));
        }
        if let Some(out) = outputs.trace {
            let path = out.path().display().to_string();
            out.write_whole(timing.chrome_trace().as_bytes())?;
            text.push_str(&format!("\ntrace written to {path}"));
        }
        {
            let shot = screenshot.as_ref().map(|s| {
                let t = s.tracked.as_ref();
                let first = t.and_then(|t| t.first());
                // Where the filtered pose puts the marker's corners (a
                // board's: its outline as tracked).
                let corners = first.and_then(|f| {
                    intrinsics.as_ref().map(|k| match f.square {
                        Some(side) => pose::marker_corners(side)
                            .map(|c| k.project(f.pose.rotation * c + f.pose.translation)),
                        None => f.corners,
                    })
                });
                serde_json::json!({
                    "path": s.path, "frame": s.frame, "sequence": s.sequence,
                    "tracked_sequence": t.map(|t| t.sequence),
                    "marker_id": first.map(|f| f.id),
                    "detected_corners": first.map(|f| f.corners),
                    "pose_corners": corners,
                    "objects_tracked": t.map(|t| t.targets.iter().filter(|x| x.is_some()).count()),
                })
            });
            let v = serde_json::json!({
                "frames": frames, "seconds": elapsed,
                "startup_s": {"first_frame": first_frame_s, "pipelines": pipelines_s},
                "pipelines_built": {"at_start": pipelines_at_start, "later": pipelines_later},
                "frame_ms": {"p50": f50, "p95": f95, "p99": f99,
                             "max": timing.frame_ms.iter().copied().fold(0.0, f64::max)},
                "latency_ms": {"p50": l50, "p95": l95, "p99": l99},
                "captured": ring.pushed, "dropped": ring.dropped,
                "gpu_ms_per_frame": gpu_total, "passes": shares,
                "gpu_idle_ms": {"p50": idle50, "p95": idle95},
                // How the trace places GPU spans: on the CPU's clock, or
                // each frame ending where the CPU saw it finish.
                "gpu_clock": if calibrated { "calibrated" } else { "fence" },
                "swapchain_builds": rebuilds,
                "frames_in_flight": in_flight,
                "gpu_frames": counters.frames,
                "submits_per_frame": per_frame(counters.submits),
                "fence_waits_per_frame": per_frame(counters.fence_waits),
                "upload_bytes_per_frame": per_frame(counters.upload_bytes),
                "readback_bytes_per_frame": per_frame(counters.readback_bytes),
                "barriers_per_frame": per_frame(counters.barriers),
                "render_thread_cpu_ms": {"p50": c50, "p95": c95},
                "render_thread_allocations": allocs.map(|(n, count)| serde_json::json!({
                    "first_frame": super::driver::ALLOC_WARM_UP + 1, "frames": n,
                    "count": count, "per_frame": count as f64 / n as f64,
                })),
                "cpu_ms_per_frame": cpu.iter().cloned().collect::<BTreeMap<String, f64>>(),
                "screenshot": shot,
                "outputs": streamed,
            });
            if let Some(out) = outputs.summary {
                out.write_whole(serde_json::to_string_pretty(&v)?.as_bytes())?;
            }
            Ok(super::LiveSummary {
                text,
                json: v,
                calibration,
            })
        }
    }

    /// The timing overlay's lines, added to `v` (no allocation once its
    /// lines have been this long: the overlay is on while profiling).
    pub(super) fn info_lines(&self, v: &mut Lines) {
        let recent = &self.timing.frame_ms[self.timing.frame_ms.len().saturating_sub(30)..];
        let mut sorted = [0.0; 30];
        let sorted = &mut sorted[..recent.len()];
        sorted.copy_from_slice(recent);
        let [p50, _, p99] = percentiles_in_place(sorted);
        let lat = self.timing.latency_ms.last().copied().unwrap_or(f64::NAN);
        let ring = self.capture.ring.stats();
        let _ = write!(
            v.line(),
            "{:.1} fps  frame p50 {p50:.1} ms p99 {p99:.1} ms  latency {lat:.1} ms  dropped {}",
            1e3 / p50,
            ring.dropped
        );
        self.look.describe_into(v.line());
        let gpu: f64 = self.last_gpu.iter().map(|g| g.1).sum();
        let _ = write!(v.line(), "GPU {gpu:.2} ms per frame:");
        for (label, ms) in &self.last_gpu {
            let _ = write!(v.line(), "  {label:<22} {ms:6.2} ms");
        }
        let first = self.pose.as_ref().and_then(|t| t.first());
        let l = v.line();
        let _ = match (first, self.marker_on) {
            (_, false) => write!(l, "marker detection off"),
            (Some(t), _) => write!(
                l,
                "marker {} at {:.2} m, tracking {:.1} ms",
                t.id,
                t.pose.translation.length(),
                self.last_tracking_ms
            ),
            (None, _) => write!(l, "no marker, tracking {:.1} ms", self.last_tracking_ms),
        };
        let _ = if self.entries.len() == 1 {
            write!(l, "  object {}", self.object_names[self.entries[0].model])
        } else {
            write!(
                l,
                "  {} of {} objects shown, l: {}",
                self.entries.iter().filter(|e| e.held.is_some()).count(),
                self.entries.len(),
                self.object_names[self.entries[self.focus()].model]
            )
        };
        l.push_str("  ");
        if let Some(p) = &self.presenter {
            let _ = write!(l, "{:?}", p.present_mode());
        }
    }

    /// The overlay's boxes, into `overlay_top` and `overlay_bottom`: help
    /// or timings at the top, the camera's state at the bottom.
    pub(super) fn overlay_lines(&mut self) {
        let mut top = std::mem::take(&mut self.overlay_top);
        let mut bottom = std::mem::take(&mut self.overlay_bottom);
        top.clear();
        bottom.clear();
        if self.show_help {
            for l in super::keys::HELP {
                top.push(l);
            }
        } else {
            self.tuner.lines_into(&self.look.style, &mut top);
            if self.show_info {
                self.info_lines(&mut top);
            }
        }
        if let CaptureStatus::Lost(m) = &self.last_status {
            let _ = write!(bottom.line(), "{m} - reconnecting...");
        }
        if let Some(c) = &self.calib {
            for l in c.lines() {
                bottom.push(&l);
            }
        }
        self.streams.lines_into(&mut bottom);
        if let Some((_, due)) = self.comic_due {
            let left = due.saturating_duration_since(std::time::Instant::now());
            let _ = write!(
                bottom.line(),
                "comic panel {} of {} in {:.0} s",
                self.comic.len() + 1,
                self.o.comic_panels,
                left.as_secs_f64().ceil()
            );
        }
        if let Some(e) = &self.reload_error {
            bottom.push(&crate::limits::clip(e, 150));
            bottom.push("(the last good style keeps running; save a fix to reload)");
        }
        self.overlay_top = top;
        self.overlay_bottom = bottom;
    }
}
