//! Golden images of every bundled model with every shading (and the
//! silhouette), 160x120 over white. Tolerance: at most 0.5% of pixels may
//! differ by more than 24/255 in a channel (rasterization details differ
//! between driver versions); on failure `-actual.png` and `-diff.png` are
//! written next to the golden. `REGENERATE=1 cargo test --release --test golden`
//! rewrites the goldens.
mod common;

use npr_ar::frame::Frame;
use npr_ar::scene::models;
use npr_ar::scene::renderer::{DrawParams, ObjectRenderer, Shading};
use std::path::Path;

const W: u32 = 160;
const H: u32 = 120;

fn params(shading: Shading) -> DrawParams {
    DrawParams::standard(shading, 2.0, W, H, 0.35)
}

fn save(path: &Path, f: &Frame) {
    image::RgbaImage::from_raw(f.width, f.height, f.rgba.clone())
        .unwrap()
        .save(path)
        .unwrap();
}

#[test]
fn golden_images_of_bundled_models() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/golden");
    let regenerate = std::env::var_os("REGENERATE").is_some();
    let ctx = common::validating_context();
    let mut white = Frame::new(W, H);
    white.rgba.fill(255);
    let mut failures = Vec::new();
    for name in models::NAMES {
        let model = models::load(name, 1.0).unwrap();
        let mut r = ObjectRenderer::new(&ctx, &model.mesh).unwrap();
        for (sname, shading) in [
            ("toon", Shading::Toon),
            ("gooch", Shading::Gooch),
            ("phong", Shading::Phong),
        ] {
            let actual = r.render(&ctx, &white, &params(shading)).unwrap();
            let golden_path = dir.join(format!("{name}-{sname}.png"));
            if regenerate {
                save(&golden_path, &actual);
                continue;
            }
            // A missing golden is a failure, never a silent first write:
            // a test that writes its own expectation cannot fail.
            if !golden_path.exists() {
                save(&dir.join(format!("{name}-{sname}-actual.png")), &actual);
                failures.push(format!(
                    "{name}-{sname}: no golden {} (REGENERATE=1 writes it)",
                    golden_path.display()
                ));
                continue;
            }
            let golden = image::open(&golden_path).unwrap().to_rgba8();
            let expected = Frame {
                width: golden.width(),
                height: golden.height(),
                rgba: golden.into_raw(),
            };
            let mut diff = actual.clone();
            let mut bad = 0;
            for (d, (a, e)) in diff.rgba.chunks_exact_mut(4).zip(
                actual
                    .rgba
                    .chunks_exact(4)
                    .zip(expected.rgba.chunks_exact(4)),
            ) {
                let m = (0..3).map(|k| a[k].abs_diff(e[k])).max().unwrap();
                if m > 24 {
                    bad += 1;
                }
                d.copy_from_slice(&[m.saturating_mul(4), 0, 0, 255]);
            }
            if bad * 200 > (W * H) as usize {
                save(&dir.join(format!("{name}-{sname}-actual.png")), &actual);
                save(&dir.join(format!("{name}-{sname}-diff.png")), &diff);
                failures.push(format!("{name}-{sname}: {bad} pixels differ"));
            }
        }
        drop(r);
    }
    common::finish(ctx);
    assert!(
        failures.is_empty(),
        "golden mismatches (see tests/golden/*-actual.png): {failures:?}"
    );
}
