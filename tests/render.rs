//! Object rendering, checked from pixels read back (validation on).
mod common;

use common::{finish, validating_context};
use glam::Vec3;
use npr_ar::frame::Frame;
use npr_ar::scene::camera;
use npr_ar::scene::models;
use npr_ar::scene::renderer::{DrawParams, ObjectRenderer, Shading};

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
    image::RgbaImage::from_raw(f.width, f.height, f.rgba.clone())
        .unwrap()
        .save(dir.join(format!("{name}.png")))
        .unwrap();
}

fn is_black(p: [u8; 4]) -> bool {
    p[0] == 0 && p[1] == 0 && p[2] == 0
}

fn count(f: &Frame, pred: impl Fn([u8; 4]) -> bool) -> usize {
    (0..f.height)
        .flat_map(|y| (0..f.width).map(move |x| (x, y)))
        .filter(|&(x, y)| pred(f.pixel(x, y)))
        .count()
}

#[test]
fn silhouette_thickness_grows_with_line_width() {
    let ctx = validating_context();
    let mut r = ObjectRenderer::new(&ctx, &models::icosphere(4)).unwrap();
    // Phong never renders pure black, so black pixels are silhouette.
    let base = r
        .render(&ctx, &white(), &params(Shading::Phong, 0.0))
        .unwrap();
    assert_eq!(count(&base, is_black), 0, "no silhouette when off");
    let area = count(&base, |p| p != [255, 255, 255, 255]) as f32;
    let perimeter = 2.0 * (std::f32::consts::PI * area).sqrt();
    let mut last = 0.0;
    for width in [1.0f32, 2.0, 4.0, 8.0] {
        let mut thickness = Vec::new();
        for fallback in [false, true] {
            let mut p = params(Shading::Phong, width);
            p.force_fallback = fallback;
            let f = r.render(&ctx, &white(), &p).unwrap();
            save(&format!("silhouette-{width}-{fallback}"), &f);
            // Silhouette pixels outside the object's own outline.
            let outside = (0..H)
                .flat_map(|y| (0..W).map(move |x| (x, y)))
                .filter(|&(x, y)| {
                    is_black(f.pixel(x, y)) && base.pixel(x, y) == [255, 255, 255, 255]
                })
                .count() as f32;
            thickness.push(outside / perimeter);
        }
        let (lines, offsets) = (thickness[0], thickness[1]);
        eprintln!("width {width}: outline {lines:.2} px (wide lines), {offsets:.2} px (fallback)");
        // About half the line lies outside the outline.
        assert!(lines > last, "thickness must grow: {lines} after {last}");
        assert!(
            (lines - width * 0.5).abs() <= 0.5 + 0.15 * width,
            "width {width}: {lines}"
        );
        assert!(
            (offsets - lines).abs() <= 0.6 + 0.15 * width,
            "fallback {offsets} vs lines {lines}"
        );
        last = lines;
    }
    drop(r);
    finish(ctx);
}

/// Expected screen x (pixels from the centre) where I = N.L crosses
/// `threshold` on the sphere's horizontal great circle, light at the eye.
fn band_radius(threshold: f32) -> f32 {
    let (d, f) = (6.0f32, 1.0 / (15.0f32.to_radians()).tan());
    let i = |phi: f32| (d * phi.cos() - 1.0) / (d * d - 2.0 * d * phi.cos() + 1.0).sqrt();
    let (mut lo, mut hi) = (0.0f32, std::f32::consts::FRAC_PI_2);
    for _ in 0..60 {
        let mid = 0.5 * (lo + hi);
        if i(mid) > threshold {
            lo = mid
        } else {
            hi = mid
        }
    }
    let phi = 0.5 * (lo + hi);
    let x_ndc = phi.sin() / (d - phi.cos()) * f / (W as f32 / H as f32);
    x_ndc * W as f32 * 0.5
}

/// Same colour up to the GPU's float-to-8-bit rounding (0.3 * 255 = 76.5).
fn close(a: &[u8; 3], p: &[u8; 4]) -> bool {
    p[3] == 255 && (0..3).all(|k| a[k].abs_diff(p[k]) <= 1)
}

#[test]
fn toon_bands_sit_at_the_thesis_thresholds() {
    let ctx = validating_context();
    let mut r = ObjectRenderer::new(&ctx, &models::icosphere(5)).unwrap();
    let f = r
        .render(&ctx, &white(), &params(Shading::Toon, 0.0))
        .unwrap();
    save("toon-bands", &f);
    let q = |c: [f32; 3]| [0, 1, 2].map(|k| (c[k] * 255.0).round() as u8);
    let (hi, c1, c2) = ([204u8, 204, 204], q(COLOR1), q(COLOR2));
    let allowed = [[255u8, 255, 255], hi, c1, c2, [0, 0, 0]];
    let stray: Vec<[u8; 4]> = (0..H)
        .flat_map(|y| (0..W).map(move |x| (x, y)))
        .map(|(x, y)| f.pixel(x, y))
        .filter(|p| !allowed.iter().any(|a| close(a, p)))
        .collect();
    assert!(
        stray.is_empty(),
        "only the band colours appear, also {:?}",
        &stray[..stray.len().min(5)]
    );
    // Walk right from the centre along the middle row.
    let (cx, cy) = (W / 2, H / 2);
    let band = |x: u32| {
        let p = f.pixel(x, cy);
        allowed.iter().position(|a| close(a, &p)).unwrap()
    };
    let mut edges = Vec::new();
    let mut current = band(cx);
    assert_eq!(current, 1, "highlight at the centre");
    for x in cx..W {
        let b = band(x);
        if b != current {
            edges.push((x - cx) as f32);
            current = b;
        }
    }
    // highlight -> color1 -> color2 -> black -> background
    assert_eq!(edges.len(), 4, "{edges:?}");
    for (k, t) in [0.98f32, 0.5, 0.25].iter().enumerate() {
        let expected = band_radius(*t);
        eprintln!(
            "I = {t}: band edge at {} px, expected {expected:.1}",
            edges[k]
        );
        assert!(
            (edges[k] - expected).abs() <= 2.0,
            "I = {t}: edge at {} px, expected {expected}",
            edges[k]
        );
    }
    drop(r);
    finish(ctx);
}

#[test]
fn gooch_is_warm_where_lit_cool_away_with_the_highlight_towards_the_light() {
    let ctx = validating_context();
    let mut r = ObjectRenderer::new(&ctx, &models::icosphere(4)).unwrap();
    let mut p = params(Shading::Gooch, 0.0);
    // Light up and to the left of the camera.
    p.light_eye = camera::light_in_eye_space(-80.0, 20.0, 20.0);
    let f = r.render(&ctx, &white(), &p).unwrap();
    save("gooch-sides", &f);
    let (cx, cy) = (W as i32 / 2, H as i32 / 2);
    // The sphere's radius on screen (about 76 px here).
    let rad = band_radius(0.0);
    let left = f.pixel((cx as f32 - rad * 0.85) as u32, cy as u32);
    let right = f.pixel((cx as f32 + rad * 0.85) as u32, cy as u32);
    assert!(
        left[0] as i32 > left[2] as i32 + 60,
        "lit side warm: {left:?}"
    );
    assert!(
        right[2] as i32 > right[0] as i32 + 60,
        "far side cool: {right:?}"
    );
    // The specular spot: the centroid of the brightest pixels inside the sphere.
    let inside: Vec<(i32, i32, u32)> = (0..H as i32)
        .flat_map(|y| (0..W as i32).map(move |x| (x, y)))
        .filter(|&(x, y)| ((x - cx) as f32).hypot((y - cy) as f32) < rad - 3.0)
        .map(|(x, y)| {
            let q = f.pixel(x as u32, y as u32);
            (x, y, q[0] as u32 + q[1] as u32 + q[2] as u32)
        })
        .collect();
    let top = inside.iter().map(|p| p.2).max().unwrap();
    let spot: Vec<_> = inside.iter().filter(|p| p.2 + 3 >= top).collect();
    let n_spot = spot.len() as f32;
    let at = (
        (spot.iter().map(|p| p.0 as f32).sum::<f32>() / n_spot) as i32,
        (spot.iter().map(|p| p.1 as f32).sum::<f32>() / n_spot) as i32,
    );
    assert!(at.0 < cx && at.1 < cy, "highlight at {at:?}");
    // Expected where reflect(-L, N) points at the eye: N halfway between the
    // directions to the light and to the eye (orthographic estimate).
    let centre = Vec3::new(0.0, 0.0, -6.0);
    let n = ((p.light_eye - centre).normalize() + Vec3::Z).normalize();
    let (ex, ey) = (cx as f32 + n.x * rad, cy as f32 - n.y * rad);
    eprintln!("highlight at {at:?}, expected near ({ex:.0}, {ey:.0})");
    assert!(
        (at.0 as f32 - ex).abs() < 8.0 && (at.1 as f32 - ey).abs() < 8.0,
        "highlight at {at:?}, expected ({ex:.0}, {ey:.0})"
    );
    drop(r);
    finish(ctx);
}

#[test]
fn switching_the_mesh_draws_exactly_what_a_new_renderer_draws() {
    let ctx = validating_context();
    let p = params(Shading::Toon, 3.0);
    let sphere = models::icosphere(3);
    let mut fresh = ObjectRenderer::new(&ctx, &sphere).unwrap();
    let want = fresh.render(&ctx, &white(), &p).unwrap();
    drop(fresh);
    let built = ctx.pipelines_built();
    let mut r = ObjectRenderer::new(&ctx, &models::hex_nut()).unwrap();
    // A second renderer takes the first one's pipelines from the store.
    assert_eq!(ctx.pipelines_built(), built);
    let nut = r.render(&ctx, &white(), &p).unwrap();
    r.replace_mesh(&ctx, &sphere).unwrap();
    let got = r.render(&ctx, &white(), &p).unwrap();
    drop(r);
    assert_ne!(nut.rgba, want.rgba, "the two models look different");
    assert_eq!(got.rgba, want.rgba);
    finish(ctx);
}

/// Pixels that differ between two frames of one size.
fn differing(a: &Frame, b: &Frame) -> usize {
    a.rgba
        .chunks_exact(4)
        .zip(b.rgba.chunks_exact(4))
        .filter(|(p, q)| p != q)
        .count()
}

/// The outline drawn from the back faces near it (the default) against
/// every back face (the thesis' way), on every bundled model from views all
/// around and at the widths styles use, as wide lines and as the offset
/// fallback. Tolerance: 0.5% of the outline's
/// pixels (measured: at most 5 pixels, 0.2%; all of them single black
/// pixels where a far back face's line shows through a crack between the
/// teapot's patches).
#[test]
fn outline_from_back_faces_near_it_matches_all_back_faces() {
    let ctx = validating_context();
    let (w, h) = (320u32, 240u32);
    let mut white = Frame::new(w, h);
    white.rgba.fill(255);
    let mut worst = (0.0f64, String::new());
    for name in models::NAMES {
        let model = models::load(name, 1.0).unwrap();
        let mut r = ObjectRenderer::new(&ctx, &model.mesh).unwrap();
        for (yaw, pitch) in [(30.0, 25.0), (120.0, 5.0), (210.0, 60.0), (300.0, -20.0)] {
            // Wide lines at every width; the offset fallback (many draws a
            // frame, slow on lavapipe) at thin, the styles' and the widest.
            let cases = [1.0f32, 2.0, 3.0, 5.0, 8.0]
                .map(|w| (w, false))
                .into_iter()
                .chain([1.0f32, 3.0, 8.0].map(|w| (w, true)));
            for (width, fallback) in cases {
                let mut p = DrawParams::standard(Shading::Toon, width, w, h, 0.35);
                p.view = camera::orbit(yaw, pitch, 2.6, Vec3::new(0.0, 0.0, 0.35));
                p.force_fallback = fallback;
                r.set_all_back_faces(true);
                let all = r.render(&ctx, &white, &p).unwrap();
                r.set_all_back_faces(false);
                let near = r.render(&ctx, &white, &p).unwrap();
                let outline = count(&all, is_black).max(1);
                let differ = differing(&all, &near);
                let method = if fallback { "offsets" } else { "lines" };
                let tag = format!("{name} yaw {yaw} pitch {pitch} width {width} {method}");
                let share = differ as f64 / outline as f64;
                if share > worst.0 {
                    worst = (share, tag.clone());
                }
                if differ > 0 {
                    save(&format!("contour-{name}-{yaw}-{width}-{method}-all"), &all);
                    save(
                        &format!("contour-{name}-{yaw}-{width}-{method}-near"),
                        &near,
                    );
                }
                eprintln!("{tag}: {differ} of {outline} outline pixels differ");
                assert!(
                    differ * 200 <= outline,
                    "{tag}: {differ} of {outline} differ"
                );
            }
        }
        drop(r);
    }
    eprintln!("worst: {:.4} of the outline ({})", worst.0, worst.1);
    finish(ctx);
}

/// A triangle soup (no two triangles share a corner's position) has three
/// edges a triangle, more indices than the mesh itself: the outline's
/// edge list still fits, and draws what all back faces draw (so do the
/// offset fallback's faces).
#[test]
fn outline_of_a_triangle_soup() {
    use npr_ar::scene::mesh::Mesh;
    let ctx = validating_context();
    let sphere = models::icosphere(2);
    let mut soup = Mesh::default();
    for t in sphere.indices.chunks_exact(3) {
        let p = |i: usize| Vec3::from(sphere.vertices[t[i] as usize].position);
        let c = (p(0) + p(1) + p(2)) / 3.0;
        for (i, &k) in t.iter().enumerate() {
            let mut v = sphere.vertices[k as usize];
            // Shrunk towards its centre: no corner welds with a neighbour's.
            v.position = (c + (p(i) - c) * 0.98).to_array();
            soup.indices.push(soup.vertices.len() as u32);
            soup.vertices.push(v);
        }
    }
    let mut r = ObjectRenderer::new(&ctx, &soup).unwrap();
    for fallback in [false, true] {
        let mut p = params(Shading::Phong, 3.0);
        p.force_fallback = fallback;
        r.set_all_back_faces(true);
        let all = r.render(&ctx, &white(), &p).unwrap();
        r.set_all_back_faces(false);
        let near = r.render(&ctx, &white(), &p).unwrap();
        let outline = count(&all, is_black);
        assert!(outline > 100, "an outline: {outline}");
        let differ = differing(&all, &near);
        eprintln!("soup (fallback {fallback}): {differ} of {outline} outline pixels differ");
        assert!(differ * 200 <= outline, "{differ} of {outline} differ");
    }
    drop(r);
    finish(ctx);
}
