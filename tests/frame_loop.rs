//! The pass model under validation and synchronization validation: frames
//! in flight (1, 2, 3) with a history image read across frames, exact
//! against the CPU reference; every barrier the recorder writes in a steady
//! frame is needed (dropping any one makes validation report it); the
//! frame's counters; the GPU overlay against its CPU reference.
mod common;

use common::{finish, validating_context};
use npr_ar::filters::history::HistoryBlend;
use npr_ar::frame::Frame;
use npr_ar::gpu::{
    vk, Access, Buffer, Context, FrameCounters, Image, MemoryLocation, PICTURE_USAGE,
};
use npr_ar::live::overlay::{draw_box, OverlayPass};

fn noise_frame(w: u32, h: u32, seed: u32) -> Frame {
    let mut x = seed.wrapping_mul(2_654_435_761).max(1);
    let mut f = Frame::new(w, h);
    for v in &mut f.rgba {
        x ^= x << 13;
        x ^= x >> 17;
        x ^= x << 5;
        *v = (x >> 24) as u8;
    }
    f
}

struct Slot {
    picture: Image,
    upload: Buffer,
    readback: Buffer,
    pending: Option<usize>,
}

/// What a run of the history loop gives back.
struct Run {
    outputs: Vec<Frame>,
    counters: FrameCounters,
    /// Barriers written before each frame (and after the last).
    barriers_before: Vec<u64>,
    /// One line per barrier written.
    log: Vec<String>,
}

/// Uploads each frame, blends it with the history, reads it back when its
/// slot comes round again (never waiting for the frame just submitted).
fn history_loop(ctx: &Context, in_flight: usize, frames: &[Frame], skip: Option<u64>) -> Run {
    let (w, h) = (frames[0].width, frames[0].height);
    let bytes = w as u64 * h as u64 * 4;
    let mut fl = ctx.create_frame_loop("test loop", in_flight).unwrap();
    fl.sync.skip_barrier = skip;
    fl.sync.log = Some(Vec::new());
    let mut blend = HistoryBlend::new(ctx).unwrap();
    let mut slots: Vec<Slot> = (0..in_flight)
        .map(|i| Slot {
            picture: ctx
                .create_image(
                    &format!("picture {i}"),
                    w,
                    h,
                    vk::Format::R8G8B8A8_UNORM,
                    PICTURE_USAGE,
                )
                .unwrap(),
            upload: ctx
                .create_buffer(
                    "upload",
                    bytes,
                    vk::BufferUsageFlags::TRANSFER_SRC,
                    MemoryLocation::CpuToGpu,
                )
                .unwrap(),
            readback: ctx
                .create_buffer(
                    "readback",
                    bytes,
                    vk::BufferUsageFlags::TRANSFER_DST,
                    MemoryLocation::GpuToCpu,
                )
                .unwrap(),
            pending: None,
        })
        .collect();
    let mut outputs: Vec<Option<Frame>> = vec![None; frames.len()];
    let read = |s: &Slot| Frame {
        width: w,
        height: h,
        rgba: s.readback.mapped().unwrap()[..bytes as usize].to_vec(),
    };
    let mut barriers_before = Vec::new();
    let record = |fr: &mut npr_ar::gpu::FrameRecorder<'_, '_>,
                  s: &Slot,
                  blend: &mut HistoryBlend|
     -> npr_ar::gpu::Result<()> {
        fr.buffer(&s.upload, Access::HostWrite);
        fr.count_upload(bytes);
        fr.buffer(&s.upload, Access::TransferRead);
        fr.image_discard(&s.picture, Access::TransferWrite);
        fr.rec().copy_buffer_to_image(&s.upload, &s.picture, w);
        blend.record(ctx, fr, &s.picture)?;
        fr.image(&s.picture, Access::TransferRead);
        fr.buffer(&s.readback, Access::TransferWrite);
        fr.rec().copy_image_to_buffer(&s.picture, &s.readback, w);
        fr.count_readback(bytes);
        fr.buffer(&s.readback, Access::HostRead);
        Ok(())
    };
    for (i, f) in frames.iter().enumerate() {
        let k = fl.begin(ctx).unwrap();
        let s = &mut slots[k];
        if let Some(j) = s.pending.take() {
            outputs[j] = Some(read(s));
        }
        s.upload.mapped_mut().unwrap()[..bytes as usize].copy_from_slice(&f.rgba);
        barriers_before.push(fl.sync.barriers());
        let s = &slots[k];
        fl.record(ctx, k, |fr| record(fr, s, &mut blend)).unwrap();
        fl.submit(ctx, k, &[], &[]).unwrap();
        slots[k].pending = Some(i);
    }
    barriers_before.push(fl.sync.barriers());
    fl.wait_all(ctx).unwrap();
    for s in &mut slots {
        if let Some(j) = s.pending.take() {
            outputs[j] = Some(read(s));
        }
    }
    let counters = fl.counters;
    let log = fl.sync.log.take().unwrap_or_default();
    drop((fl, blend, slots));
    Run {
        outputs: outputs.into_iter().map(|o| o.expect("read back")).collect(),
        counters,
        barriers_before,
        log,
    }
}

/// out[0] = in[0]; out[i] = (in[i] + out[i-1]) / 2, per channel.
fn history_reference(frames: &[Frame]) -> Vec<Frame> {
    let mut out: Vec<Frame> = Vec::new();
    for f in frames {
        let next = match out.last() {
            None => f.clone(),
            Some(prev) => Frame {
                width: f.width,
                height: f.height,
                rgba: f
                    .rgba
                    .iter()
                    .zip(&prev.rgba)
                    .map(|(a, b)| ((*a as u32 + *b as u32) / 2) as u8)
                    .collect(),
            },
        };
        out.push(next);
    }
    out
}

#[test]
fn history_across_frames_in_flight_is_exact() {
    let frames: Vec<Frame> = (0..7).map(|i| noise_frame(640, 480, i + 1)).collect();
    let want = history_reference(&frames);
    let ctx = validating_context();
    for in_flight in 1..=3 {
        let run = history_loop(&ctx, in_flight, &frames, None);
        for (i, (got, want)) in run.outputs.iter().zip(&want).enumerate() {
            assert!(
                got == want,
                "{in_flight} in flight, frame {i}: {:?}",
                common::diff(got, want)
            );
        }
        // One submission per frame; the bus crossed once each way.
        let c = run.counters;
        assert_eq!((c.frames, c.submits), (7, 7));
        assert_eq!(c.upload_bytes, 7 * 640 * 480 * 4);
        assert_eq!(c.readback_bytes, 7 * 640 * 480 * 4);
        assert_eq!(ctx.validation_report().total(), 0);
    }
    finish(ctx);
}

/// Each barrier the recorder writes in a steady frame, left out in turn,
/// must be reported by validation: none is decoration. Two kinds are exempt,
/// both needed by the memory model and both invisible to the validation
/// layers here (1.3.239): HOST_READ before the CPU reads a readback, and
/// the history image's compute-to-compute barrier (frame N+1 reading what
/// frame N wrote): the layer lets the execution dependency chained through
/// the previous frame's barrier on its picture stand in for a memory
/// barrier on the history image, which the spec does not allow. For that
/// one the test checks instead that the recorder writes it every frame.
#[test]
fn dropping_any_barrier_is_reported() {
    let frames: Vec<Frame> = (0..5).map(|i| noise_frame(64, 48, i + 1)).collect();
    let base = {
        let ctx = validating_context();
        let run = history_loop(&ctx, 2, &frames, None);
        finish(ctx);
        run
    };
    // The only compute-to-compute barrier of a frame is the history's.
    let history = |l: &str| {
        l.starts_with("image COMPUTE_SHADER")
            && l.contains("-> COMPUTE_SHADER")
            && l.ends_with("GENERAL -> GENERAL")
    };
    for f in 1..5 {
        let (a, b) = (base.barriers_before[f], base.barriers_before[f + 1]);
        let lines = &base.log[a as usize..b as usize];
        assert_eq!(
            lines.iter().filter(|l| history(l)).count(),
            1,
            "frame {f}: {lines:#?}"
        );
    }
    // Frame 3: history primed, both slots used before.
    let (first, end) = (base.barriers_before[3], base.barriers_before[4]);
    assert!(end - first >= 4, "only {} barriers in a frame", end - first);
    let mut missed = Vec::new();
    for k in first..end {
        let ctx = validating_context();
        let _ = history_loop(&ctx, 2, &frames, Some(k));
        let (report, leaks) = ctx.finish();
        assert_eq!(leaks, 0);
        if report.total() == 0 {
            missed.push(base.log[k as usize].clone());
        }
    }
    for m in &missed {
        assert!(
            m.contains("HOST") || history(m),
            "dropping `{m}` went unnoticed ({} of {} unnoticed)",
            missed.len(),
            end - first
        );
    }
}

#[test]
fn the_gpu_overlay_matches_draw_box() {
    let ctx = validating_context();
    let mut overlay = OverlayPass::new(&ctx).unwrap();
    let mut rt = ctx.create_round_trip("overlay test").unwrap();
    let help: Vec<String> = npr_ar::live::HELP.iter().map(|s| s.to_string()).collect();
    let status = vec!["demo camera disappeared: read failed - reconnecting... ÄÖ".to_string()];
    for (w, h) in [
        (640, 480),
        (1920, 1080),
        (100, 30),
        (8, 8),
        (7, 100),
        (333, 77),
    ] {
        let input = noise_frame(w, h, w * h);
        let mut want = input.clone();
        draw_box(&mut want, &help, false);
        draw_box(&mut want, &status, true);
        let mut got = Frame::new(1, 1);
        rt.run(&ctx, &input, &mut got, |fr, picture| {
            overlay.record(&ctx, fr, picture, &help, &status)
        })
        .unwrap();
        if (w, h) == (640, 480) {
            // For looking at: the help over noise and the status line.
            let p = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("overlay-640x480.png");
            image::RgbaImage::from_raw(w, h, got.rgba.clone())
                .unwrap()
                .save(&p)
                .unwrap();
        }
        if got != want {
            common::dump_failure(&format!("overlay-{w}x{h}"), &got, &want);
            panic!("{w}x{h}: {:?}", common::diff(&got, &want));
        }
    }
    drop((rt, overlay));
    finish(ctx);
}

/// Objects dropped while a frame using them is in flight are released once
/// its fence says it finished, never before: dropping a whole filter chain
/// right after submitting its frame leaves that frame's result intact, and
/// validation (which reports destroying an object a pending command buffer
/// uses) stays silent.
#[test]
fn dropping_objects_in_flight_defers_their_release() {
    use npr_ar::filters::{FilterChain, PathChoice};
    use npr_ar::style::Style;
    let ctx = validating_context();
    let style = Style::load("thesis").unwrap();
    let input = noise_frame(640, 480, 7);
    let steps = style.all_steps();
    let mut chain =
        FilterChain::from_steps(&ctx, &steps, style.precision, PathChoice::Auto).unwrap();
    let mut want = Frame::new(1, 1);
    chain.run(&ctx, &input, &mut want).unwrap();
    drop(chain);

    let allocations = ctx.live_allocations();
    let mut rt = ctx.create_pipelined_round_trip("drop test", 2).unwrap();
    let mut chain =
        FilterChain::from_steps(&ctx, &steps, style.precision, PathChoice::Auto).unwrap();
    let first = rt
        .push(&ctx, &input, |fr, picture| {
            chain.record(&ctx, fr, picture, "filters")
        })
        .unwrap();
    assert!(first.is_none(), "two in flight: nothing back yet");
    // The frame is (very likely) still running on the chain's pipelines,
    // targets and descriptor sets.
    drop(chain);
    eprintln!(
        "{} objects waiting for the frame after the drop",
        ctx.pending_releases()
    );
    let got = rt.flush(&ctx).unwrap();
    assert_eq!(got.len(), 1);
    assert!(
        got[0].rgba == want.rgba,
        "the frame in flight kept its chain"
    );
    assert_eq!(
        ctx.pending_releases(),
        0,
        "released once the fence was seen"
    );
    drop(rt);
    assert_eq!(ctx.pending_releases(), 0);
    assert_eq!(ctx.live_allocations(), allocations, "everything released");
    finish(ctx);
}
