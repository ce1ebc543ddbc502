//! Style files: built-ins parse, and every mistake names its key and line.
use npr_ar::style::{Precision, Style, BUILTIN};

fn err(text: &str) -> String {
    Style::parse(text, "my.toml").unwrap_err().to_string()
}

#[test]
fn builtins_parse_and_are_distinct() {
    assert!(BUILTIN.len() >= 6);
    for (name, _) in BUILTIN {
        let s = Style::load(name).unwrap();
        assert_eq!(s.name, *name);
        assert!(!s.description.is_empty());
        assert!(s.pass_count() > 0, "{name}");
    }
    let oil = Style::load("oil").unwrap();
    assert_eq!(oil.pre[0].filter.name, "snn");
    let thesis = Style::load("thesis").unwrap();
    let names: Vec<_> = thesis.pre.iter().map(|s| s.filter.name).collect();
    assert_eq!(names, ["mean", "snn", "sobel", "thicken", "toon"]);
    assert_eq!(thesis.post[0].filter.name, "mean");
}

#[test]
fn the_issue_example_parses() {
    let s = Style::parse(
        r#"name = "ink"
description = "black Sobel edges on white paper"
precision = "rgba16f"
[palette]
color1 = [0.9, 0.6, 0.2]
color2 = [0.5, 0.3, 0.1]
[[pre]]
filter = "mean"
iterations = 4
[[pre]]
filter = "sobel"
threshold = 0.3
background = "white"
[[post]]
filter = "mean"
iterations = 1
"#,
        "ink.toml",
    )
    .unwrap();
    assert_eq!(s.precision, Precision::Rgba16f);
    assert_eq!(s.pre.len(), 2);
    assert_eq!(s.pre[1].params[0], 0.3);
    assert_eq!(s.pre[1].params[1], 1.0); // white
    assert_eq!(s.post[0].iterations, 1);
}

#[test]
fn palette_feeds_toon_defaults() {
    let s = Style::parse(
        "[palette]\ncolor1 = [0.1, 0.2, 0.3]\n[[pre]]\nfilter = \"toon\"\n",
        "t",
    )
    .unwrap();
    assert_eq!(&s.pre[0].params[..3], &[0.1, 0.2, 0.3]);
    assert_eq!(&s.pre[0].params[3..6], &[0.5, 0.3, 0.1]);
}

#[test]
fn unknown_top_level_key_names_key_and_line() {
    let e = err("name = \"x\"\n\ncolour = 3\n");
    assert!(e.starts_with("my.toml:3:"), "{e}");
    assert!(e.contains("colour"), "{e}");
}

#[test]
fn unknown_filter_names_key_and_line() {
    let e = err("[[pre]]\nfilter = \"blurr\"\n");
    assert!(e.starts_with("my.toml:2:"), "{e}");
    assert!(
        e.contains("pre[0].filter") && e.contains("blurr") && e.contains("snn"),
        "{e}"
    );
}

#[test]
fn unknown_background_names_key_and_line() {
    let e = err("[[pre]]\nfilter = \"mean\"\n[[pre]]\nfilter = \"sobel\"\nbackground = \"grey\"\n");
    assert!(e.starts_with("my.toml:5:"), "{e}");
    assert!(
        e.contains("pre[1].background") && e.contains("paper"),
        "{e}"
    );
}

#[test]
fn key_of_another_filter_is_rejected() {
    let e = err("[[post]]\nfilter = \"mean\"\nthreshold = 0.3\n");
    assert!(e.starts_with("my.toml:3:"), "{e}");
    assert!(e.contains("post[0].threshold"), "{e}");
}

#[test]
fn wrong_types_name_key_and_line() {
    let e = err("[[pre]]\nfilter = \"mean\"\niterations = \"four\"\n");
    assert!(
        e.starts_with("my.toml:3:") && e.contains("iterations"),
        "{e}"
    );
    let e = err("[[pre]]\nfilter = \"sobel\"\nthreshold = \"high\"\n");
    assert!(
        e.starts_with("my.toml:3:") && e.contains("threshold"),
        "{e}"
    );
    let e = err("precision = 8\n");
    assert!(e.starts_with("my.toml:1:"), "{e}");
    let e = err("[palette]\ncolor1 = [1, 2]\n");
    assert!(e.starts_with("my.toml:2:"), "{e}");
}

#[test]
fn negative_iterations_name_key_and_line() {
    let e = err("[[pre]]\nfilter = \"snn\"\niterations = -2\n");
    assert!(e.starts_with("my.toml:3:"), "{e}");
    assert!(e.contains("iterations") && e.contains("-2"), "{e}");
}

#[test]
fn out_of_range_values_are_rejected() {
    let e = err("[[pre]]\nfilter = \"toon\"\ncolor1 = [1.5, 0, 0]\n");
    assert!(e.starts_with("my.toml:3:") && e.contains("color1"), "{e}");
    let e = err("precision = \"rgba32\"\n");
    assert!(e.starts_with("my.toml:1:") && e.contains("rgba16f"), "{e}");
}

#[test]
fn malformed_toml_names_line() {
    let e = err("name = \"x\"\n[[pre]\nfilter = \"mean\"\n");
    assert!(e.starts_with("my.toml:2:"), "{e}");
}

/// A frame of millions of passes (20000 steps of 1000 iterations took 14
/// GB in two minutes) is refused at the step that crosses the limit.
#[test]
fn a_style_has_at_most_256_steps_and_2048_iterations() {
    let step = "[[pre]]\nfilter = \"mean\"\niterations = 1000\n";
    let ok = Style::parse(&step.repeat(2), "my.toml").unwrap();
    assert_eq!(ok.pass_count(), 2000);
    let e = err(&step.repeat(3));
    assert!(
        e.starts_with("my.toml:7:1: pre[2]") && e.contains("2048 iterations in all"),
        "{e}"
    );
    let e = err(&"[[post]]\nfilter = \"mean\"\niterations = 0\n".repeat(257));
    assert!(
        e.contains("post[256]") && e.contains("at most 256 steps"),
        "{e}"
    );
}

#[test]
fn missing_filter_key_is_reported() {
    let e = err("[[pre]]\niterations = 2\n");
    assert!(e.contains("missing key `filter`"), "{e}");
}

#[test]
fn unknown_style_name_lists_builtins() {
    let e = Style::load("watercolour").unwrap_err().to_string();
    assert!(e.contains("unknown style") && e.contains("oil"), "{e}");
}

#[test]
fn object_table_parses_and_rejects_mistakes() {
    let s = Style::parse(
        "[object]\nshading = \"gooch\"\nsilhouette = 5.0\n",
        "o.toml",
    )
    .unwrap();
    assert_eq!(s.object.shading, npr_ar::style::Shading::Gooch);
    assert_eq!(s.object.silhouette, 5.0);
    let e = err("[object]\nshading = \"cel\"\n");
    assert!(
        e.starts_with("my.toml:2:") && e.contains("object.shading"),
        "{e}"
    );
    let e = err("[object]\n\nsilhouette = -1.0\n");
    assert!(
        e.starts_with("my.toml:3:") && e.contains("silhouette"),
        "{e}"
    );
    let e = err("[object]\nshine = 1\n");
    assert!(e.starts_with("my.toml:2:") && e.contains("shine"), "{e}");
}

/// The registry's `sampling` flag matches the GLSL: a sampling filter
/// (`#define NPR_SAMPLE`, itself or through a filter it includes) must never
/// be fused, and only sampling filters have subpasses or read the original.
#[test]
fn registry_agrees_with_the_glsl_about_sampling_filters() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("glsl/filters");
    let source = |name: &str| std::fs::read_to_string(dir.join(format!("{name}.glsl"))).unwrap();
    for spec in npr_ar::filters::registry::FILTERS {
        if spec.history {
            // Its own pass, not a filter body.
            let comp = dir.join(format!("../history/{}.comp", spec.name));
            assert!(comp.exists(), "{}: {comp:?}", spec.name);
            continue;
        }
        let mut text = source(spec.name);
        // One level of includes of sibling filters (dog.glsl -> xdog.glsl).
        for line in text.clone().lines() {
            if let Some(inc) = line.strip_prefix("#include \"") {
                let inc = inc.trim_end_matches('"');
                if !inc.contains('/') {
                    text.push_str(&source(inc.trim_end_matches(".glsl")));
                }
            }
        }
        let sampling = text.contains("#define NPR_SAMPLE");
        assert_eq!(sampling, spec.sampling, "{}: sampling flag", spec.name);
        let pointwise = text.contains("#define NPR_POINTWISE");
        assert_eq!(pointwise, spec.pointwise, "{}: pointwise flag", spec.name);
        assert!(
            !(sampling && pointwise),
            "{}: pointwise is a 3x3 body",
            spec.name
        );
        assert!(
            spec.sampling || (spec.subpasses == 1 && !spec.original),
            "{}: subpasses and original need the sampling API",
            spec.name
        );
        assert!(spec.subpasses >= 1, "{}", spec.name);
        // A specialized choice is read as NPR_VARIANT, never as its P().
        for key in spec.variant_by {
            let slot = spec.slot(key).unwrap();
            let kind = spec.params.iter().find(|p| p.key == *key).unwrap().kind;
            assert!(
                matches!(kind, npr_ar::filters::registry::ParamKind::Choice { .. }),
                "{}: {key} is not a choice",
                spec.name
            );
            assert!(text.contains("NPR_VARIANT"), "{}: variant", spec.name);
            assert!(
                !text.contains(&format!("P({slot})")),
                "{}: P({slot})",
                spec.name
            );
        }
    }
}

/// Several specialized choices make one NPR_VARIANT, the first key fastest
/// (xdog.glsl: flow + 2 * background).
#[test]
fn variant_combines_its_choices() {
    let variant = |toml: &str| {
        let step = &Style::parse(toml, "v.toml").unwrap().pre[0];
        step.filter.variant(&step.params)
    };
    assert_eq!(variant("[[pre]]\nfilter = \"dog\"\n"), 0);
    assert_eq!(variant("[[pre]]\nfilter = \"dog\"\nflow = \"tensor\"\n"), 1);
    assert_eq!(
        variant("[[pre]]\nfilter = \"xdog\"\nbackground = \"paper\"\n"),
        4
    );
    assert_eq!(
        variant("[[pre]]\nfilter = \"xdog\"\nbackground = \"white\"\nflow = \"tensor\"\n"),
        3
    );
    assert_eq!(
        variant("[[pre]]\nfilter = \"sobel\"\nbackground = \"paper\"\n"),
        2
    );
    // hatching draws on paper unless told otherwise.
    assert_eq!(variant("[[pre]]\nfilter = \"hatching\"\n"), 4);
}

/// `scale` takes the pyramid's levels only, and never on a history step.
#[test]
fn scale_is_a_pyramid_level() {
    let ok = Style::parse("[[pre]]\nfilter = \"snn\"\nscale = 0.25\n", "my.toml").unwrap();
    assert_eq!(ok.pre[0].scale, 0.25);
    let e = err("[[pre]]\nfilter = \"mean\"\n\nscale = 0.3\n");
    assert!(
        e.starts_with("my.toml:4:") && e.contains("scale") && e.contains("0.25"),
        "{e}"
    );
    let e = err("[[post]]\nfilter = \"temporal\"\nscale = 0.5\n");
    assert!(
        e.starts_with("my.toml:3:") && e.contains("full frame"),
        "{e}"
    );
    let e = err("[[pre]]\nfilter = \"mean\"\nscale = \"half\"\n");
    assert!(e.contains("expected a number"), "{e}");
}
