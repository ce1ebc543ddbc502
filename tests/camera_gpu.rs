//! Camera formats converted on the GPU against the CPU reference
//! (`capture::convert::to_rgba`), byte for byte, odd sizes included, under
//! validation and synchronization validation.
mod common;

use common::{finish, validating_context};
use npr_ar::capture::convert::to_rgba;
use npr_ar::filters::camera::{CameraConvert, CameraFormat};

/// Every byte value in every position: a fixed pseudo-random frame.
fn noise(n: usize, seed: u32) -> Vec<u8> {
    let mut x = seed.wrapping_mul(2_654_435_761).max(1);
    (0..n)
        .map(|_| {
            x ^= x << 13;
            x ^= x >> 17;
            x ^= x << 5;
            (x >> 24) as u8
        })
        .collect()
}

#[test]
fn every_format_matches_the_cpu_reference_exactly() {
    let ctx = validating_context();
    let conv = CameraConvert::new(&ctx).unwrap();
    for format in CameraFormat::ALL {
        for (k, (w, h)) in [(640, 480), (641, 479), (1, 1), (3, 2), (17, 9), (2, 5)]
            .into_iter()
            .enumerate()
        {
            let data = noise(format.frame_bytes(w, h), k as u32 + 7);
            let gpu = conv.convert(&ctx, format, &data, w, h).unwrap();
            let cpu = to_rgba(format.pixel_format(), &data, w as usize, h as usize).unwrap();
            let differing = gpu
                .rgba
                .chunks_exact(4)
                .zip(cpu.rgba.chunks_exact(4))
                .filter(|(a, b)| a != b)
                .count();
            assert_eq!(
                differing, 0,
                "{format:?} {w}x{h}: {differing} pixels differ"
            );
        }
    }
    // Every (Y, U, V) triple once: 256^3 pixels would be slow; every Y with
    // a spread of chroma pairs covers the clamps and the rounding ties.
    let (w, h) = (256u32, 64u32);
    let mut data = Vec::new();
    for row in 0..h {
        for x in (0..w).step_by(2) {
            let (u, v) = ((row * 37 % 256) as u8, (row * 91 % 256) as u8);
            data.extend_from_slice(&[x as u8, u, (x + 1) as u8, v]);
        }
    }
    let gpu = conv.convert(&ctx, CameraFormat::Yuyv, &data, w, h).unwrap();
    let cpu = to_rgba(
        CameraFormat::Yuyv.pixel_format(),
        &data,
        w as usize,
        h as usize,
    )
    .unwrap();
    assert_eq!(gpu.rgba, cpu.rgba, "YUYV sweep");
    // Short input is an error, not a read past the data.
    assert!(conv
        .convert(&ctx, CameraFormat::Nv12, &data[..10], w, h)
        .is_err());
    drop(conv);
    finish(ctx);
}
