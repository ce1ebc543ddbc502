//! Style files (TOML): which filters run before and after the objects, with
//! what parameters. Every error names the file, the line and the key.
#![forbid(unsafe_code)]

use crate::filters::registry::{self, ColorDefault, ParamKind, MAX_SLOTS};
use crate::limits::{clip, excerpt, read_text_capped, ReadError};
use serde::Deserialize;
use std::collections::BTreeMap;
use std::path::Path;
use toml::Spanned;

/// Built-in styles, shipped in `assets/styles/`.
pub const BUILTIN: &[(&str, &str)] = &[
    ("toon", include_str!("../assets/styles/toon.toml")),
    ("gooch", include_str!("../assets/styles/gooch.toml")),
    ("ink", include_str!("../assets/styles/ink.toml")),
    ("paper", include_str!("../assets/styles/paper.toml")),
    ("oil", include_str!("../assets/styles/oil.toml")),
    ("thesis", include_str!("../assets/styles/thesis.toml")),
    (
        "abstraction",
        include_str!("../assets/styles/abstraction.toml"),
    ),
    ("pencil", include_str!("../assets/styles/pencil.toml")),
    ("kuwahara", include_str!("../assets/styles/kuwahara.toml")),
    ("hatching", include_str!("../assets/styles/hatching.toml")),
    ("halftone", include_str!("../assets/styles/halftone.toml")),
    ("comic", include_str!("../assets/styles/comic.toml")),
];

/// Default style for `stylize` when none is given.
pub const DEFAULT_STYLE: &str = "thesis";

// Steps and precision belong to the filters (the chain runs them); a
// style is parsed into them. Re-exported for style users.
pub use crate::filters::{Precision, Step};

impl Style {
    /// Pre then post steps: what a chain runs where no object is drawn
    /// (the composite is then the pre-filtered frame).
    pub fn all_steps(&self) -> Vec<Step> {
        self.pre.iter().chain(&self.post).cloned().collect()
    }
}

/// How virtual objects are shaded.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Shading {
    Toon,
    Gooch,
    Phong,
}

impl Shading {
    pub const NAMES: [&'static str; 3] = ["toon", "gooch", "phong"];

    pub fn parse(s: &str) -> Option<Shading> {
        match s {
            "toon" => Some(Shading::Toon),
            "gooch" => Some(Shading::Gooch),
            "phong" => Some(Shading::Phong),
            _ => None,
        }
    }
}

/// The style's `[object]` table: how virtual objects are drawn.
#[derive(Clone, Debug)]
pub struct ObjectStyle {
    pub shading: Shading,
    /// Silhouette line width in pixels; 0 = none.
    pub silhouette: f32,
    pub warm: [f32; 3],
    pub cool: [f32; 3],
    pub diffuse_warm: f32,
    pub diffuse_cool: f32,
}

impl Default for ObjectStyle {
    fn default() -> Self {
        ObjectStyle {
            shading: Shading::Toon,
            silhouette: 3.0,
            warm: [0.6, 0.6, 0.0],
            cool: [0.0, 0.0, 0.6],
            diffuse_warm: 0.45,
            diffuse_cool: 0.45,
        }
    }
}

#[derive(Clone, Debug)]
pub struct Style {
    pub name: String,
    pub description: String,
    pub precision: Precision,
    pub color1: [f32; 3],
    pub color2: [f32; 3],
    pub pre: Vec<Step>,
    pub post: Vec<Step>,
    pub object: ObjectStyle,
}

/// A style problem; `line` 0 means it has no place in a file (the file
/// could not be read, or the name is no style at all).
#[derive(Debug, thiserror::Error)]
#[error("{}", self.located())]
pub struct StyleError {
    pub origin: String,
    pub line: usize,
    pub column: usize,
    pub message: String,
}

impl StyleError {
    fn located(&self) -> String {
        if self.line == 0 {
            format!("{}: {}", self.origin, self.message)
        } else if self.column == 0 {
            // A GLSL compiler gives lines only.
            format!("{}:{}: {}", self.origin, self.line, self.message)
        } else {
            format!(
                "{}:{}:{}: {}",
                self.origin, self.line, self.column, self.message
            )
        }
    }
}

/// A `[[pre]]`/`[[post]]` table as written, with spans for error messages.
type StepTable = Spanned<BTreeMap<String, Spanned<toml::Value>>>;

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct StyleFile {
    name: Option<String>,
    description: Option<String>,
    precision: Option<Spanned<String>>,
    palette: Option<PaletteFile>,
    pre: Option<Vec<StepTable>>,
    post: Option<Vec<StepTable>>,
    object: Option<ObjectFile>,
}

/// Most steps in a style (pre and post together); the built-ins take 1-6.
pub const MAX_STEPS: usize = 256;
/// Most iterations of all steps together: a frame's passes (a step takes
/// up to 1000; the built-ins 2-12).
pub const MAX_PASSES: u64 = 2048;

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct ObjectFile {
    shading: Option<Spanned<String>>,
    silhouette: Option<Spanned<f32>>,
    warm: Option<Spanned<Vec<f32>>>,
    cool: Option<Spanned<Vec<f32>>>,
    diffuse_warm: Option<Spanned<f32>>,
    diffuse_cool: Option<Spanned<f32>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct PaletteFile {
    color1: Option<Spanned<Vec<f32>>>,
    color2: Option<Spanned<Vec<f32>>>,
}

/// Thesis' first toon colour pair.
const COLOR1: [f32; 3] = [0.9, 0.6, 0.2];
const COLOR2: [f32; 3] = [0.5, 0.3, 0.1];

struct Ctx<'a> {
    origin: &'a str,
    text: &'a str,
}

impl Ctx<'_> {
    fn err(&self, offset: usize, message: impl Into<String>) -> StyleError {
        let before = &self.text[..offset.min(self.text.len())];
        let line = before.matches('\n').count() + 1;
        let column = before.len() - before.rfind('\n').map_or(0, |i| i + 1) + 1;
        StyleError {
            origin: self.origin.into(),
            line,
            column,
            message: message.into(),
        }
    }

    /// The offset of `key` inside the table spanning `table_span`, for errors
    /// about a key (the value span starts after `key = `).
    fn key_offset(&self, value_start: usize, key: &str) -> usize {
        let before = &self.text[..value_start.min(self.text.len())];
        before.rfind(key).unwrap_or(value_start)
    }
}

impl Style {
    /// Parses a style from TOML text; `origin` names it in errors.
    pub fn parse(text: &str, origin: &str) -> Result<Style, StyleError> {
        let cx = Ctx { origin, text };
        let file: StyleFile = toml::from_str(text).map_err(|e| {
            let offset = e.span().map_or(0, |s| s.start);
            // toml quotes the offending key or value: keep messages short.
            let message = clip(&e.message().trim().replace('\n', " "), 200);
            cx.err(offset, message)
        })?;
        let precision = match &file.precision {
            None => Precision::Rgba8,
            Some(p) => match p.get_ref().as_str() {
                "rgba8" => Precision::Rgba8,
                "rgba16f" => Precision::Rgba16f,
                other => {
                    return Err(cx.err(
                        p.span().start,
                        format!(
                            "precision: unknown value \"{}\" (expected \"rgba8\" or \"rgba16f\")",
                            excerpt(other)
                        ),
                    ))
                }
            },
        };
        let mut color1 = COLOR1;
        let mut color2 = COLOR2;
        if let Some(p) = &file.palette {
            for (key, slot, target) in [
                ("color1", &p.color1, &mut color1),
                ("color2", &p.color2, &mut color2),
            ] {
                if let Some(c) = slot {
                    *target =
                        check_color(&cx, c.span().start, &format!("palette.{key}"), c.get_ref())?;
                }
            }
        }
        let mut style = Style {
            name: file.name.unwrap_or_else(|| {
                Path::new(origin)
                    .file_stem()
                    .map_or("style".into(), |s| s.to_string_lossy().into_owned())
            }),
            description: file.description.unwrap_or_default(),
            precision,
            color1,
            color2,
            pre: Vec::new(),
            post: Vec::new(),
            object: ObjectStyle::default(),
        };
        if let Some(o) = &file.object {
            let obj = &mut style.object;
            if let Some(v) = &o.shading {
                obj.shading = Shading::parse(v.get_ref()).ok_or_else(|| {
                    cx.err(
                        v.span().start,
                        format!("object.shading: unknown value \"{}\" (expected \"toon\", \"gooch\" or \"phong\")", excerpt(v.get_ref())),
                    )
                })?;
            }
            if let Some(v) = &o.silhouette {
                let w = *v.get_ref();
                if !(0.0..=64.0).contains(&w) {
                    return Err(cx.err(
                        v.span().start,
                        format!("object.silhouette: {w} is outside [0, 64] pixels"),
                    ));
                }
                obj.silhouette = w;
            }
            for (key, slot, target) in [
                ("warm", &o.warm, &mut obj.warm),
                ("cool", &o.cool, &mut obj.cool),
            ] {
                if let Some(c) = slot {
                    *target =
                        check_color(&cx, c.span().start, &format!("object.{key}"), c.get_ref())?;
                }
            }
            for (key, slot, target) in [
                ("diffuse_warm", &o.diffuse_warm, &mut obj.diffuse_warm),
                ("diffuse_cool", &o.diffuse_cool, &mut obj.diffuse_cool),
            ] {
                if let Some(v) = slot {
                    let x = *v.get_ref();
                    if !(0.0..=1.0).contains(&x) {
                        return Err(cx.err(
                            v.span().start,
                            format!("object.{key}: {x} is outside [0, 1]"),
                        ));
                    }
                    *target = x;
                }
            }
        }
        // A style from the internet must not make a frame of millions of
        // passes: 20000 steps of 1000 iterations (840 KB) took 14 GB in
        // two minutes of recording them.
        let (mut steps_in_all, mut passes) = (0usize, 0u64);
        for (stage, steps) in [("pre", &file.pre), ("post", &file.post)] {
            let mut out = Vec::new();
            for (i, table) in steps.iter().flatten().enumerate() {
                let too_many = || {
                    let mut e = cx.err(table.span().start, "");
                    e.message = format!(
                        "{stage}[{i}]: a style may have at most {MAX_STEPS} steps and \
                         {MAX_PASSES} iterations in all (pre and post together)"
                    );
                    e
                };
                // Counted before the step is parsed: a step may name a user
                // filter, which compiles.
                steps_in_all += 1;
                if steps_in_all > MAX_STEPS {
                    return Err(too_many());
                }
                let step = parse_step(&cx, &style, stage, i, table)?;
                passes += step.iterations as u64;
                if passes > MAX_PASSES {
                    return Err(too_many());
                }
                out.push(step);
            }
            if stage == "pre" {
                style.pre = out;
            } else {
                style.post = out;
            }
        }
        Ok(style)
    }

    /// A built-in style by name, or a style file by path.
    pub fn load(name_or_path: &str) -> Result<Style, StyleError> {
        if let Some((_, text)) = BUILTIN.iter().find(|(n, _)| *n == name_or_path) {
            return Style::parse(text, &format!("assets/styles/{name_or_path}.toml"));
        }
        let path = Path::new(name_or_path);
        if path.exists() || name_or_path.contains('/') || name_or_path.ends_with(".toml") {
            let text = read_text_capped(path, "a style file").map_err(|e| {
                let (line, column, message) = match e {
                    ReadError::NotUtf8 { line, column } => (
                        line,
                        column,
                        "not UTF-8 text (style files are UTF-8 TOML)".into(),
                    ),
                    e => (0, 0, format!("cannot read style file: {e}")),
                };
                StyleError {
                    origin: name_or_path.into(),
                    line,
                    column,
                    message,
                }
            })?;
            return Style::parse(&text, name_or_path);
        }
        let names: Vec<&str> = BUILTIN.iter().map(|(n, _)| *n).collect();
        Err(StyleError {
            origin: excerpt(name_or_path),
            line: 0,
            column: 0,
            message: format!(
                "unknown style: not a built-in style ({}) nor a style file; give a path to a .toml file",
                names.join(", ")
            ),
        })
    }

    /// The style as a style file: every value written out (colours
    /// resolved, defaults included), so it reads back to the same style.
    pub fn to_toml(&self) -> String {
        let q = |s: &str| toml::Value::String(s.to_string()).to_string();
        let c = |c: &[f32]| format!("[{:?}, {:?}, {:?}]", c[0], c[1], c[2]);
        let mut t = format!("name = {}\n", q(&self.name));
        if !self.description.is_empty() {
            t.push_str(&format!("description = {}\n", q(&self.description)));
        }
        if self.precision == Precision::Rgba16f {
            t.push_str("precision = \"rgba16f\"\n");
        }
        t.push_str(&format!(
            "\n[palette]\ncolor1 = {}\ncolor2 = {}\n",
            c(&self.color1),
            c(&self.color2)
        ));
        let o = &self.object;
        t.push_str(&format!(
            "\n[object]\nshading = {}\nsilhouette = {:?}\nwarm = {}\ncool = {}\n\
             diffuse_warm = {:?}\ndiffuse_cool = {:?}\n",
            q(Shading::NAMES[o.shading as usize]),
            o.silhouette,
            c(&o.warm),
            c(&o.cool),
            o.diffuse_warm,
            o.diffuse_cool
        ));
        for (stage, steps) in [("pre", &self.pre), ("post", &self.post)] {
            for st in steps.iter() {
                let name = st.filter.user.map_or(st.filter.name, |u| &u.path);
                t.push_str(&format!(
                    "\n[[{stage}]]\nfilter = {}\niterations = {}\n",
                    q(name),
                    st.iterations
                ));
                if let Some(u) = st.filter.user {
                    t.push_str(&format!("params = {}\n", u.declaration));
                    if u.passes > 1 {
                        t.push_str(&format!("passes = {}\n", u.passes));
                    }
                }
                if st.scale != 1.0 {
                    t.push_str(&format!("scale = {:?}\n", st.scale));
                }
                let mut slot = 0;
                for p in st.filter.params {
                    let v = &st.params[slot..];
                    let value = match &p.kind {
                        ParamKind::Float { .. } => format!("{:?}", v[0]),
                        ParamKind::Color(_) => c(v),
                        ParamKind::Choice { options, .. } => {
                            q(options[(v[0] as usize).min(options.len() - 1)])
                        }
                    };
                    t.push_str(&format!("{} = {value}\n", p.key));
                    slot += registry::slots(&p.kind);
                }
            }
        }
        t
    }

    /// The user GLSL files the style's steps name (watched with it).
    pub fn user_files(&self) -> Vec<std::path::PathBuf> {
        let mut v: Vec<std::path::PathBuf> = Vec::new();
        for st in self.pre.iter().chain(&self.post) {
            if let Some(u) = st.filter.user {
                if !v.contains(&u.file) {
                    v.push(u.file.clone());
                }
            }
        }
        v
    }

    /// Total filter passes (pre + post, iterations expanded).
    pub fn pass_count(&self) -> u32 {
        self.pre
            .iter()
            .chain(&self.post)
            .map(|s| s.iterations)
            .sum()
    }
}

/// An RGB colour: exactly three components, each in [0, 1].
fn check_color(cx: &Ctx<'_>, offset: usize, key: &str, c: &[f32]) -> Result<[f32; 3], StyleError> {
    let Ok(rgb) = <[f32; 3]>::try_from(c) else {
        return Err(cx.err(
            offset,
            format!(
                "{key}: a colour is [r, g, b] (3 numbers), got {} numbers",
                c.len()
            ),
        ));
    };
    if rgb.iter().any(|v| !(0.0..=1.0).contains(v)) {
        return Err(cx.err(
            offset,
            format!("{key}: colour components must be in [0, 1], got {rgb:?}"),
        ));
    }
    Ok(rgb)
}

/// A user filter's `params = [...]`: each `{ key, default, min, max }`
/// (a number) or `{ key, color = [r, g, b] }`, in the order the GLSL reads
/// them as `P(0)`, `P(1)`, ...
fn parse_declared(
    v: Option<&Spanned<toml::Value>>,
    located: &dyn Fn(&str, &Spanned<toml::Value>, String) -> StyleError,
) -> Result<Vec<crate::filters::user::Declared>, StyleError> {
    use crate::filters::user::Declared;
    let Some(v) = v else { return Ok(Vec::new()) };
    let bad = |m: String| located("params", v, m);
    let Some(items) = v.get_ref().as_array() else {
        return Err(bad(
            "expected an array of { key = ..., default/min/max or color } tables".into(),
        ));
    };
    let num = |t: &toml::Table, k: &str| -> Option<f32> {
        match t.get(k)? {
            toml::Value::Float(f) => Some(*f as f32),
            toml::Value::Integer(i) => Some(*i as f32),
            _ => None,
        }
    };
    let mut out: Vec<Declared> = Vec::new();
    for (i, item) in items.iter().enumerate() {
        let Some(t) = item.as_table() else {
            return Err(bad(format!("params[{i}]: expected a table")));
        };
        let key = t.get("key").and_then(|k| k.as_str()).unwrap_or("");
        let ident = !key.is_empty()
            && key.len() <= 32
            && key
                .chars()
                .all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '_');
        if !ident || ["filter", "iterations", "scale", "params", "passes"].contains(&key) {
            return Err(bad(format!(
                "params[{i}]: key must be a lowercase name (a-z, 0-9, _) other than filter, iterations, scale, params, passes; got {}",
                excerpt(key)
            )));
        }
        if out.iter().any(|d| d.key() == key) {
            return Err(bad(format!("params[{i}]: {key} is declared twice")));
        }
        for k in t.keys() {
            if !["key", "default", "min", "max", "color"].contains(&k.as_str()) {
                return Err(bad(format!(
                    "params[{i}]: unknown key {} (expected key, default, min, max or color)",
                    excerpt(k)
                )));
            }
        }
        if let Some(c) = t.get("color") {
            let arr: Vec<f32> = c
                .as_array()
                .map(|a| {
                    a.iter()
                        .filter_map(|x| x.as_float().or(x.as_integer().map(|i| i as f64)))
                        .map(|x| x as f32)
                        .collect()
                })
                .unwrap_or_default();
            if arr.len() != 3 || arr.iter().any(|x| !(0.0..=1.0).contains(x)) {
                return Err(bad(format!(
                    "params[{i}]: {key}: color must be 3 numbers in [0, 1]"
                )));
            }
            out.push(Declared::Color {
                key: key.into(),
                default: [arr[0], arr[1], arr[2]],
            });
            continue;
        }
        let (Some(d), Some(lo), Some(hi)) = (num(t, "default"), num(t, "min"), num(t, "max"))
        else {
            return Err(bad(format!(
                "params[{i}]: {key}: a number needs default, min and max (or give color = [r, g, b])"
            )));
        };
        if !(lo.is_finite() && hi.is_finite() && lo < hi && d >= lo && d <= hi) {
            return Err(bad(format!(
                "params[{i}]: {key}: needs min < max and default within them"
            )));
        }
        out.push(Declared::Float {
            key: key.into(),
            default: d,
            min: lo,
            max: hi,
        });
    }
    Ok(out)
}

fn parse_step(
    cx: &Ctx<'_>,
    style: &Style,
    stage: &str,
    index: usize,
    table: &StepTable,
) -> Result<Step, StyleError> {
    let entries = table.get_ref();
    let at = |key: &str, v: &Spanned<toml::Value>| cx.err(cx.key_offset(v.span().start, key), "");
    let located = |key: &str, v: &Spanned<toml::Value>, msg: String| {
        let mut e = at(key, v);
        e.message = format!("{stage}[{index}].{key}: {msg}");
        e
    };
    let Some(filter_value) = entries.get("filter") else {
        let mut e = cx.err(table.span().start, "");
        e.message = format!(
            "{stage}[{index}]: missing key `filter` (one of {})",
            registry::names().join(", ")
        );
        return Err(e);
    };
    let Some(name) = filter_value.get_ref().as_str() else {
        return Err(located("filter", filter_value, "expected a string".into()));
    };
    let user = name.ends_with(".glsl");
    let filter = if user {
        let folder = Path::new(cx.origin)
            .parent()
            .filter(|p| !p.as_os_str().is_empty())
            .unwrap_or(Path::new("."));
        let declared = parse_declared(entries.get("params"), &located)?;
        let passes = match entries.get("passes") {
            None => 1,
            Some(v) => {
                let max = crate::filters::user::MAX_PASSES;
                match v.get_ref().as_integer() {
                    Some(n) if (1..=max as i64).contains(&n) => n as u32,
                    _ => {
                        return Err(located(
                            "passes",
                            v,
                            format!("expected a whole number of passes, 1 to {max}"),
                        ))
                    }
                }
            }
        };
        let file = crate::filters::user::resolve(folder, name)
            .map_err(|e| located("filter", filter_value, e.message))?;
        crate::filters::user::load(&file, name, &declared, passes).map_err(|e| match e.file {
            // The GLSL file's own line, and which step named it.
            Some((_, line)) => StyleError {
                origin: file.display().to_string(),
                line,
                column: 0,
                message: format!(
                    "{} (the filter of {stage}[{index}] in {})",
                    e.message, cx.origin
                ),
            },
            None => located("filter", filter_value, e.message),
        })?
    } else if let Some(f) = registry::find(name) {
        f
    } else {
        return Err(located(
            "filter",
            filter_value,
            format!(
                "unknown filter \"{}\" (expected one of {})",
                excerpt(name),
                registry::names().join(", ")
            ),
        ));
    };

    let mut params = [0.0f32; MAX_SLOTS];
    let mut slot = 0;
    for p in filter.params {
        let n = registry::slots(&p.kind);
        let values: Vec<f32> = match (&p.kind, entries.get(p.key)) {
            (ParamKind::Float { default, .. }, None) => vec![*default],
            (ParamKind::Float { min, max, .. }, Some(v)) => {
                let x = match v.get_ref() {
                    toml::Value::Float(f) => *f as f32,
                    toml::Value::Integer(i) => *i as f32,
                    _ => return Err(located(p.key, v, "expected a number".into())),
                };
                if !(x >= *min && x <= *max) {
                    return Err(located(p.key, v, format!("{x} is outside [{min}, {max}]")));
                }
                vec![x]
            }
            (ParamKind::Color(d), None) => match d {
                ColorDefault::Fixed(c) => c.to_vec(),
                ColorDefault::Palette("color2") => style.color2.to_vec(),
                ColorDefault::Palette(_) => style.color1.to_vec(),
            },
            (ParamKind::Color(_), Some(v)) => {
                let arr = v.get_ref().as_array().filter(|a| a.len() == 3);
                let Some(arr) = arr else {
                    return Err(located(p.key, v, "expected an array of 3 numbers".into()));
                };
                let mut c = [0.0f32; 3];
                for (k, x) in arr.iter().enumerate() {
                    c[k] = match x {
                        toml::Value::Float(f) => *f as f32,
                        toml::Value::Integer(i) => *i as f32,
                        _ => {
                            return Err(located(p.key, v, "expected an array of 3 numbers".into()))
                        }
                    };
                }
                check_color(
                    cx,
                    cx.key_offset(v.span().start, p.key),
                    &format!("{stage}[{index}].{}", p.key),
                    &c,
                )?
                .to_vec()
            }
            (ParamKind::Choice { default, .. }, None) => vec![*default as f32],
            (ParamKind::Choice { options, .. }, Some(v)) => {
                let s = v.get_ref().as_str();
                match s.and_then(|s| options.iter().position(|o| *o == s)) {
                    Some(i) => vec![i as f32],
                    None => {
                        return Err(located(
                            p.key,
                            v,
                            format!(
                                "unknown value {} (expected one of {})",
                                excerpt(&v.get_ref().to_string()),
                                options
                                    .iter()
                                    .map(|o| format!("\"{o}\""))
                                    .collect::<Vec<_>>()
                                    .join(", ")
                            ),
                        ))
                    }
                }
            }
        };
        params[slot..slot + n].copy_from_slice(&values);
        slot += n;
    }

    let iterations = match entries.get("iterations") {
        None => 1,
        Some(v) => match v.get_ref() {
            toml::Value::Integer(i) if (0..=1000).contains(i) => *i as u32,
            toml::Value::Integer(i) => {
                return Err(located(
                    "iterations",
                    v,
                    format!("{i} is not an iteration count (expected 0 to 1000)"),
                ))
            }
            _ => return Err(located("iterations", v, "expected an integer".into())),
        },
    };

    let scale = match entries.get("scale") {
        None => 1.0,
        Some(v) => {
            let x = match v.get_ref() {
                toml::Value::Float(f) => *f as f32,
                toml::Value::Integer(i) => *i as f32,
                _ => return Err(located("scale", v, "expected a number".into())),
            };
            if ![1.0, 0.5, 0.25].contains(&x) {
                return Err(located(
                    "scale",
                    v,
                    format!("{x} is not a pyramid level (expected 1, 0.5 or 0.25)"),
                ));
            }
            if filter.history && x != 1.0 {
                return Err(located(
                    "scale",
                    v,
                    format!("\"{name}\" runs on the full frame (its history is full size)"),
                ));
            }
            x
        }
    };

    for (key, v) in entries {
        let known = key == "filter"
            || key == "iterations"
            || key == "scale"
            || (user && (key == "params" || key == "passes"))
            || filter.params.iter().any(|p| p.key == key);
        if !known {
            let own: &[&str] = if user { &["params", "passes"] } else { &[] };
            let expected: Vec<&str> = ["filter", "iterations", "scale"]
                .into_iter()
                .chain(own.iter().copied())
                .chain(filter.params.iter().map(|p| p.key))
                .collect();
            return Err(located(
                key,
                v,
                format!(
                    "unknown key for filter \"{name}\" (expected one of {})",
                    expected.join(", ")
                ),
            ));
        }
    }
    Ok(Step {
        filter,
        iterations,
        params,
        scale,
    })
}
