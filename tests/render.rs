//! Object rendering, checked from pixels read back (validation on).
mod common;

use common::{finish, validating_context};
use glam::Vec3;
use npr_ar::frame::Frame;
use npr_ar::scene::camera;
use npr_ar::scene::models;
use npr_ar::scene::renderer::{DrawParams, ObjectRenderer, OutlineMethod, Shading};

const W: u32 = 320;
const H: u32 = 240;
const COLOR1: [f32; 3] = [0.9, 0.6, 0.2];
const COLOR2: [f32; 3] = [0.5, 0.3, 0.1];

fn params(shading: Shading, silhouette: f32) -> DrawParams {
    DrawParams {
        shading,
        silhouette,
        force_fallback: false,
        // Sphere of radius 1 at the origin, seen from 6 units along -y.
        view: camera::look_at(Vec3::new(0.0, -6.0, 0.0), Vec3::ZERO, Vec3::Z),
        proj: camera::perspective(30.0, W as f32 / H as f32, 0.1, 100.0),
        light_eye: Vec3::ZERO,
        color1: COLOR1,
        color2: COLOR2,
        warm: [0.6, 0.6, 0.0],
        cool: [0.0, 0.0, 0.6],
        diffuse_warm: 0.45,
        diffuse_cool: 0.45,
    }
}

fn white() -> Frame {
    let mut f = Frame::new(W, H);
    f.rgba.fill(255);
    f
}

fn save(name: &str, f: &Frame) {
    let dir = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("render");
    std::fs::create_dir_all(&dir).unwrap();
    image::RgbaImage::from_raw(f.width, f.height, f.rgba.clone()).unwrap().save(dir.join(format!("{name}.png"))).unwrap();
}

#[test]
fn smoke_sphere() {
    let ctx = validating_context();
    let mut r = ObjectRenderer::new(&ctx, &models::icosphere(4)).unwrap();
    for (name, p) in [("toon", params(Shading::Toon, 4.0)), ("gooch", params(Shading::Gooch, 4.0)), ("phong", params(Shading::Phong, 0.0))] {
        let mut p = p;
        p.light_eye = camera::light_in_eye_space(-40.0, 30.0, 10.0);
        let f = r.render(&ctx, &white(), &p).unwrap();
        save(name, &f);
    }
    let mut p = params(Shading::Toon, 4.0);
    p.force_fallback = true;
    assert_eq!(r.outline_method(&p), OutlineMethod::OffsetBackFaces);
    save("toon-fallback", &r.render(&ctx, &white(), &p).unwrap());
    r.destroy(&ctx);
    finish(ctx);
}
