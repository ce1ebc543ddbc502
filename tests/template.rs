//! ARToolKit template markers: .patt round trip, training, detection with
//! the right orientation, and no false positives.
use npr_ar::demo::Rng;
use npr_ar::frame::Frame;
use npr_ar::tracking::intrinsics::Intrinsics;
use npr_ar::tracking::template::{self, Pattern, TemplateDetector, PATT_SIZE};
use npr_ar::tracking::{apriltag, synth};

/// A project-made pattern: an asymmetric glyph (an "F" with a dot) in two
/// colours, so all four orientations differ.
fn glyph(seed: u32) -> Vec<f32> {
    let s = PATT_SIZE;
    let mut p = vec![255.0f32; s * s * 3];
    let mut set = |x: usize, y: usize, c: [f32; 3]| {
        p[(y * s + x) * 3..(y * s + x) * 3 + 3].copy_from_slice(&c)
    };
    let ink = [20.0, 40.0 + 10.0 * seed as f32, 160.0];
    for y in 2..14 {
        set(3, y, ink);
        set(4, y, ink);
    }
    for x in 3..13 {
        set(x, 2, ink);
        set(x, 3, ink);
    }
    for x in 3..10 {
        set(x, 7 + seed as usize % 3, ink);
        set(x, 8 + seed as usize % 3, ink);
    }
    for (x, y) in [(11, 11), (12, 11), (11, 12), (12, 12)] {
        set(x, y, [200.0, 30.0, 30.0]);
    }
    p
}

fn marker(p: &Pattern) -> Frame {
    template::marker_image(p, 160, 40)
}

#[test]
fn patt_round_trip_and_bad_files() {
    let p = Pattern::from_sample("glyph", glyph(0));
    let text = p.to_patt();
    assert_eq!(text.split_whitespace().count(), 4 * 3 * 16 * 16);
    let q = Pattern::parse(&text, "glyph.patt").unwrap();
    assert_eq!(q.orientations, p.orientations);
    // Orientation 1 is orientation 0 turned a quarter clockwise.
    let s = PATT_SIZE;
    assert_eq!(
        &p.orientations[1][0..3],
        &p.orientations[0][((s - 1) * s) * 3..((s - 1) * s) * 3 + 3]
    );
    let e = Pattern::parse("1 2 3", "short.patt")
        .unwrap_err()
        .to_string();
    assert!(e.contains("short.patt") && e.contains("3072"), "{e}");
    let e = Pattern::parse(&text.replacen("255", "256", 1), "big.patt")
        .unwrap_err()
        .to_string();
    assert!(e.contains("big.patt") && e.contains("256"), "{e}");
    let e = Pattern::parse(&text.replacen("255", "x", 1), "word.patt")
        .unwrap_err()
        .to_string();
    assert!(e.contains("line 1") || e.contains("line"), "{e}");
}

/// A 16x16 RGB sample turned a quarter counter-clockwise: (x, y) of the
/// result comes from (s-1-y, x) of the source.
fn turn_ccw(p: &[f32]) -> Vec<f32> {
    let s = PATT_SIZE;
    let mut out = vec![0.0; p.len()];
    for y in 0..s {
        for x in 0..s {
            for c in 0..3 {
                out[(y * s + x) * 3 + c] = p[(x * s + (s - 1 - y)) * 3 + c];
            }
        }
    }
    out
}

/// A .patt in ARToolKit's block order (arPattSave, and AR.js's trainer:
/// block k is the sample turned k quarter turns counter-clockwise, B, G, R
/// matrices): read and written the way ARToolKit does.
#[test]
fn patt_blocks_are_in_artoolkits_order() {
    let sample = glyph(2);
    let mut blocks = vec![sample.clone()];
    for k in 1..4 {
        let next = turn_ccw(&blocks[k - 1]);
        blocks.push(next);
    }
    let mut text = String::new();
    for b in &blocks {
        for c in [2, 1, 0] {
            for y in 0..PATT_SIZE {
                let row: Vec<String> = (0..PATT_SIZE)
                    .map(|x| format!("{}", b[(y * PATT_SIZE + x) * 3 + c] as i32))
                    .collect();
                text += &row.join(" ");
                text.push('\n');
            }
        }
        text.push('\n');
    }
    let ours = Pattern::from_sample("glyph", sample);
    let read = Pattern::parse(&text, "artoolkit.patt").unwrap();
    assert_eq!(
        read.orientations, ours.orientations,
        "blocks read in ARToolKit's turn"
    );
    let written: Vec<f32> = ours
        .to_patt()
        .split_whitespace()
        .map(|t| t.parse().unwrap())
        .collect();
    let expected: Vec<f32> = text
        .split_whitespace()
        .map(|t| t.parse().unwrap())
        .collect();
    assert_eq!(written, expected, "blocks written in ARToolKit's turn");
}

fn mean_difference(a: &[f32], b: &[f32]) -> f32 {
    a.iter().zip(b).map(|(x, y)| (x - y).abs()).sum::<f32>() / a.len() as f32
}

/// A marker image cut at its black border (no white margin), and the inner
/// picture alone (`--inner`), train the same pattern as the full marker.
#[test]
fn training_without_a_margin_and_from_the_inner_picture() {
    let p = Pattern::from_sample("glyph", glyph(2));
    let bare = template::marker_image(&p, 160, 0);
    let trained = template::train(&bare, "bare").unwrap();
    let d = mean_difference(&trained.orientations[0], &p.orientations[0]);
    assert!(d < 6.0, "no margin: mean difference {d}");
    // The inner half of the marker, upscaled 5x by the marker image.
    let mut inner = Frame::new(80, 80);
    for y in 0..80 {
        for x in 0..80 {
            inner.set_pixel(x, y, bare.pixel(x + 40, y + 40));
        }
    }
    let trained = template::train_inner(&inner, "inner").unwrap();
    assert_eq!(trained.orientations, p.orientations, "inner picture");
    assert!(template::train_inner(&Frame::new(8, 8), "tiny.png")
        .unwrap_err()
        .to_string()
        .contains("tiny.png"));
}

#[test]
fn training_from_an_image_recovers_the_pattern() {
    let p = Pattern::from_sample("glyph", glyph(1));
    let trained = template::train(&marker(&p), "trained").unwrap();
    let diff: f32 = trained.orientations[0]
        .iter()
        .zip(&p.orientations[0])
        .map(|(a, b)| (a - b).abs())
        .sum::<f32>()
        / (16 * 16 * 3) as f32;
    assert!(diff < 6.0, "mean difference {diff}");
    let mut blank = Frame::new(100, 100);
    blank.rgba.fill(255);
    assert!(template::train(&blank, "blank.png")
        .unwrap_err()
        .to_string()
        .contains("no black square"));
}

#[test]
fn detects_template_markers_in_synthetic_frames_with_orientation() {
    let k = Intrinsics::from_fov(640, 480, 60.0);
    let patterns = vec![
        Pattern::from_sample("a", glyph(0)),
        Pattern::from_sample("b", glyph(2)),
    ];
    let det = TemplateDetector::new(patterns.clone());
    let (mut found, mut right, n) = (0, 0, 60);
    let mut worst: f64 = 0.0;
    for seed in 0..n {
        let mut rng = Rng::new(seed);
        let which = (seed % 2) as usize;
        let mut f = npr_ar::demo::scene(640, 480, seed as f32, seed);
        let (_, _, corners, _) =
            synth::random_pose(&k, 0.08, (60.0, 220.0), 45.0, &mut rng).unwrap();
        let img = marker(&patterns[which]);
        synth::warp_image(&mut f, &img, [40.0, 200.0], &corners);
        synth::webcam_artefacts(&mut f, &mut rng);
        let dets = det.detect(&f);
        if let Some(d) = dets.iter().find(|d| d.id == which as u32) {
            found += 1;
            let err = (0..4)
                .map(|i| {
                    ((d.corners[i][0] - corners[i][0]).powi(2)
                        + (d.corners[i][1] - corners[i][1]).powi(2))
                    .sqrt()
                })
                .fold(0.0, f64::max);
            // A wrong orientation puts the corners a side length off; 2 px
            // allows a small blurred marker's worst corner.
            if err < 2.0 {
                right += 1;
                worst = worst.max(err);
            } else {
                eprintln!("seed {seed}: corners off by up to {err:.2} px");
            }
        }
        assert!(
            dets.iter().all(|d| d.id == which as u32),
            "seed {seed}: wrong pattern"
        );
    }
    eprintln!("template markers: found {found}/{n}, corners right (< 2 px, TL first) in {right}, worst {worst:.2} px");
    assert!(found as f64 >= 0.85 * n as f64, "found {found}/{n}");
    assert_eq!(
        right,
        found,
        "orientation or corners wrong in {} frames",
        found - right
    );
}

#[test]
fn no_false_template_matches_on_marker_free_or_apriltag_frames() {
    let patterns = vec![
        Pattern::from_sample("a", glyph(0)),
        Pattern::from_sample("b", glyph(2)),
    ];
    let det = TemplateDetector::new(patterns);
    let k = Intrinsics::from_fov(640, 480, 60.0);
    let fam = apriltag::family("tag36h11").unwrap();
    // These mostly white glyphs, blurred, look like any light blob in a
    // dark frame: the contrast gate (MAX_GAIN) is what keeps 84 such
    // squares of 200 frames out.
    for seed in 0..200 {
        let f = synth::distractor_frame(640, 480, 100 + seed);
        assert!(det.detect(&f).is_empty(), "distractor frame {seed}");
    }
    for seed in 0..30 {
        let s = synth::random_frame(
            &k,
            &fam,
            seed as usize,
            0.08,
            (60.0, 200.0),
            40.0,
            300 + seed,
        )
        .unwrap();
        assert!(det.detect(&s.frame).is_empty(), "AprilTag frame {seed}");
    }
}

/// The targets on hard synthetic frames (the same generator as
/// `bench --templates`, seeded): 20-200 px, tilt up to 65 degrees, blur,
/// noise, lighting gradients, JPEG 60-95, a hiro-style letters pattern.
/// At least 90% found (right corners, TL first) from 40 px up, median
/// corner error at most 0.15 px, no match on 200 marker-free frames with
/// distractors.
#[test]
fn template_markers_hold_up_on_hard_frames() {
    let k = Intrinsics::from_fov(640, 480, 60.0);
    let pattern = template::letters_pattern();
    let det = TemplateDetector::new(vec![pattern.clone()]);
    let img = template::marker_image(&pattern, 160, 40);
    let (mut big, mut big_found, mut small, mut small_found) = (0, 0, 0, 0);
    let mut errors = Vec::new();
    for seed in 0..120 {
        let Some(t) = synth::template_frame(&k, &img, 20_000 + seed) else {
            continue;
        };
        let truth = t.corners.unwrap();
        let err = det.detect(&t.frame).first().map(|d| {
            (0..4)
                .map(|i| (d.corners[i][0] - truth[i][0]).hypot(d.corners[i][1] - truth[i][1]))
                .sum::<f64>()
                / 4.0
        });
        let ok = err.is_some_and(|e| e < 3.0);
        if ok {
            errors.push(err.unwrap());
        }
        if t.side_px >= 40.0 {
            big += 1;
            big_found += ok as u32;
        } else {
            small += 1;
            small_found += ok as u32;
        }
    }
    errors.sort_by(f64::total_cmp);
    let median = errors[errors.len() / 2];
    let mut false_pos = 0;
    for seed in 0..200 {
        false_pos += det
            .detect(&synth::distractor_frame(640, 480, 30_000 + seed))
            .len();
    }
    eprintln!("template markers on hard frames: {big_found}/{big} from 40 px, {small_found}/{small} below; median corner error {median:.3} px; {false_pos} false positives on 200 marker-free frames");
    assert!(
        big_found * 10 >= big * 9,
        "{big_found}/{big} found from 40 px"
    );
    assert!(median <= 0.15, "median corner error {median}");
    assert_eq!(false_pos, 0);
}
