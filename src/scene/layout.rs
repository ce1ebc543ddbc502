//! Scene files: which object stands on which marker or board.
//!
//! ```toml
//! [[object]]
//! marker = 0                 # AprilTag id (of `family`, else of any --family)
//! marker_size = 0.08         # metres (default --marker-size)
//! model = "teapot"           # bundled, or a .gltf/.glb beside the scene file
//! size = 1.5                 # largest side, in marker sides (default --model-size)
//! offset = [0.0, 0.0, 0.0]   # metres, marker frame (x right, y up, z out)
//! rotation = [0.0, 0.0, 90.0]  # degrees about x, then y, then z
//! shading = "gooch"          # optional: overrides the style's
//! silhouette = 2.0           # optional: pixels
//!
//! [[object]]
//! board = "board.toml"       # a board instead of a marker
//! model = "torus-knot"
//! ```
//!
//! Every error names the file, the line and the key. Model and board
//! paths are relative to the scene file and stay inside its folder (a
//! scene from elsewhere reads nothing else).
#![forbid(unsafe_code)]

use crate::limits::{clip, excerpt, line_column};
use crate::style::Shading;
use crate::tracking::board::Board;
use serde::Deserialize;
use std::path::{Component, Path, PathBuf};
use toml::Spanned;

/// What an object stands on.
#[derive(Clone, Debug, PartialEq)]
pub enum Anchor {
    /// A single tag of `family` (None: the first --family), side `size`
    /// metres (None: --marker-size).
    Marker {
        family: Option<String>,
        id: u32,
        size: Option<f64>,
    },
    Board(Board),
}

#[derive(Clone, Debug, PartialEq)]
pub struct SceneObject {
    pub anchor: Anchor,
    /// A bundled model's name or a resolved file path.
    pub model: String,
    /// Largest side in marker sides (a board: its shorter side); None: --model-size.
    pub size: Option<f32>,
    /// Metres in the marker frame.
    pub offset: [f32; 3],
    /// Degrees about x, y, z (applied in that order).
    pub rotation: [f32; 3],
    pub shading: Option<Shading>,
    pub silhouette: Option<f32>,
    /// The line of its `[[object]]`, for messages.
    pub line: usize,
}

#[derive(Clone, Debug, PartialEq)]
pub struct Scene {
    pub objects: Vec<SceneObject>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct SceneFile {
    object: Option<Vec<Spanned<ObjectFile>>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct ObjectFile {
    marker: Option<Spanned<i64>>,
    family: Option<Spanned<String>>,
    marker_size: Option<Spanned<f64>>,
    board: Option<Spanned<String>>,
    model: Spanned<String>,
    size: Option<Spanned<f64>>,
    offset: Option<Spanned<Vec<f64>>>,
    rotation: Option<Spanned<Vec<f64>>>,
    shading: Option<Spanned<String>>,
    silhouette: Option<Spanned<f64>>,
}

/// Objects in one scene at the most.
pub const MAX_OBJECTS: usize = 64;

#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct SceneError(pub String);

/// `rel` under `dir`, or a message: relative, no `..`, no root.
fn inside(dir: &Path, rel: &str) -> Result<PathBuf, String> {
    let p = Path::new(rel);
    if p.components()
        .any(|c| !matches!(c, Component::Normal(_) | Component::CurDir))
    {
        return Err(format!(
            "'{}' leaves the scene's folder (paths are relative to the scene file, without '..')",
            excerpt(rel)
        ));
    }
    Ok(dir.join(p))
}

impl Scene {
    pub fn load(path: &Path) -> Result<Scene, SceneError> {
        let name = path.display().to_string();
        let text = crate::limits::read_text_capped(path, "a scene file")
            .map_err(|e| SceneError(format!("{name}: {e}")))?;
        let dir = path.parent().unwrap_or(Path::new("."));
        Scene::parse(&text, &name, dir)
    }

    /// Parses a scene; `origin` names it in errors, `dir` resolves paths.
    pub fn parse(text: &str, origin: &str, dir: &Path) -> Result<Scene, SceneError> {
        let at = |offset: usize, m: String| {
            let (line, column) = line_column(&text.as_bytes()[..offset.min(text.len())]);
            SceneError(format!("{origin}:{line}:{column}: {m}"))
        };
        let file: SceneFile = toml::from_str(text).map_err(|e| {
            let offset = e.span().map_or(0, |s| s.start);
            at(offset, clip(&e.message().trim().replace('\n', " "), 200))
        })?;
        let tables = file.object.unwrap_or_default();
        if tables.is_empty() {
            return Err(SceneError(format!(
                "{origin}: no [[object]] tables (each names a marker or a board and a model)"
            )));
        }
        if tables.len() > MAX_OBJECTS {
            return Err(at(
                tables[MAX_OBJECTS].span().start,
                format!("more than {MAX_OBJECTS} objects"),
            ));
        }
        let mut objects: Vec<SceneObject> = Vec::new();
        for t in &tables {
            let start = t.span().start;
            let line = line_column(&text.as_bytes()[..start.min(text.len())]).0;
            let o = t.get_ref();
            let number = |key: &str, v: &Spanned<f64>, lo: f64, hi: f64| {
                let x = *v.get_ref();
                if x.is_finite() && (lo..=hi).contains(&x) {
                    Ok(x)
                } else {
                    Err(at(
                        v.span().start,
                        format!("{key}: {x} is outside [{lo}, {hi}]"),
                    ))
                }
            };
            let triple = |key: &str, v: &Option<Spanned<Vec<f64>>>, lim: f64| match v {
                None => Ok([0.0f32; 3]),
                Some(v) => {
                    let xs = v.get_ref();
                    if xs.len() != 3 || xs.iter().any(|x| !x.is_finite() || x.abs() > lim) {
                        Err(at(
                            v.span().start,
                            format!("{key}: expected three numbers within +-{lim}"),
                        ))
                    } else {
                        Ok([xs[0] as f32, xs[1] as f32, xs[2] as f32])
                    }
                }
            };
            let anchor = match (&o.marker, &o.board) {
                (Some(_), Some(b)) => {
                    return Err(at(
                        b.span().start,
                        "board: an object stands on a marker or on a board, not both".into(),
                    ))
                }
                (None, None) => {
                    return Err(at(
                        o.model.span().start,
                        "the object names no marker (marker = ID) and no board (board = \"FILE\")"
                            .into(),
                    ))
                }
                (Some(m), None) => {
                    let id = *m.get_ref();
                    if !(0..=u32::MAX as i64).contains(&id) {
                        return Err(at(m.span().start, format!("marker: {id} is not a tag id")));
                    }
                    let family = match &o.family {
                        Some(f) => {
                            let fam = crate::tracking::apriltag::family(f.get_ref())
                                .map_err(|e| at(f.span().start, format!("family: {e}")))?;
                            if id as usize >= fam.code_data.len() {
                                return Err(at(
                                    m.span().start,
                                    format!(
                                        "marker: {} has ids 0..{}",
                                        f.get_ref(),
                                        fam.code_data.len() - 1
                                    ),
                                ));
                            }
                            Some(crate::tracking::apriltag::canonical_name(f.get_ref()).to_string())
                        }
                        None => None,
                    };
                    let size = o
                        .marker_size
                        .as_ref()
                        .map(|v| number("marker_size", v, 0.001, 100.0))
                        .transpose()?;
                    Anchor::Marker {
                        family,
                        id: id as u32,
                        size,
                    }
                }
                (None, Some(b)) => {
                    if o.family.is_some() || o.marker_size.is_some() {
                        let s = o
                            .family
                            .as_ref()
                            .map_or_else(|| o.marker_size.as_ref().unwrap().span(), |f| f.span());
                        return Err(at(
                            s.start,
                            "a board's family and sizes come from its board file".into(),
                        ));
                    }
                    let p = inside(dir, b.get_ref())
                        .map_err(|m| at(b.span().start, format!("board: {m}")))?;
                    let board =
                        Board::load(&p).map_err(|e| at(b.span().start, format!("board: {e}")))?;
                    Anchor::Board(board)
                }
            };
            let model_name = o.model.get_ref();
            let model = if crate::scene::models::NAMES.contains(&model_name.as_str()) {
                model_name.clone()
            } else {
                let p = inside(dir, model_name)
                    .map_err(|m| at(o.model.span().start, format!("model: {m}")))?;
                if !p.is_file() {
                    return Err(at(
                        o.model.span().start,
                        format!(
                            "model: '{}' is neither a bundled model ({}) nor a file beside the scene",
                            excerpt(model_name),
                            crate::scene::models::NAMES.join(", ")
                        ),
                    ));
                }
                p.display().to_string()
            };
            let shading = match &o.shading {
                None => None,
                Some(s) => Some(Shading::parse(s.get_ref()).ok_or_else(|| {
                    at(
                        s.span().start,
                        format!(
                            "shading: unknown value \"{}\" (expected {})",
                            excerpt(s.get_ref()),
                            Shading::NAMES.join(", ")
                        ),
                    )
                })?),
            };
            let obj = SceneObject {
                anchor,
                model,
                size: o
                    .size
                    .as_ref()
                    .map(|v| number("size", v, 1e-3, 100.0).map(|x| x as f32))
                    .transpose()?,
                offset: triple("offset", &o.offset, 100.0)?,
                rotation: triple("rotation", &o.rotation, 3600.0)?,
                shading,
                silhouette: o
                    .silhouette
                    .as_ref()
                    .map(|v| number("silhouette", v, 0.0, 64.0).map(|x| x as f32))
                    .transpose()?,
                line,
            };
            // The same tag (any size) or the same board twice.
            let same = |a: &Anchor, b: &Anchor| match (a, b) {
                (
                    Anchor::Marker { family, id, .. },
                    Anchor::Marker {
                        family: f2, id: i2, ..
                    },
                ) => family == f2 && id == i2,
                (a, b) => a == b,
            };
            if let Some(prev) = objects.iter().find(|p| same(&p.anchor, &obj.anchor)) {
                let what = match &obj.anchor {
                    Anchor::Marker { id, .. } => format!("marker {id}"),
                    Anchor::Board(_) => "this board".into(),
                };
                let key = o
                    .marker
                    .as_ref()
                    .map_or_else(|| o.board.as_ref().unwrap().span(), |m| m.span());
                return Err(at(
                    key.start,
                    format!("{what} already carries the object of line {}", prev.line),
                ));
            }
            objects.push(obj);
        }
        Ok(Scene { objects })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const TWO: &str = r#"
[[object]]
marker = 0
model = "teapot"
size = 1.2
rotation = [0, 0, 90]

[[object]]
marker = 3
marker_size = 0.05
model = "torus-knot"
offset = [0.0, 0.0, 0.01]
shading = "gooch"
silhouette = 2.5
"#;

    #[test]
    fn two_markers() {
        let s = Scene::parse(TWO, "s.toml", Path::new(".")).unwrap();
        assert_eq!(s.objects.len(), 2);
        assert_eq!(
            s.objects[1].anchor,
            Anchor::Marker {
                family: None,
                id: 3,
                size: Some(0.05)
            }
        );
        assert_eq!(s.objects[0].rotation, [0.0, 0.0, 90.0]);
        assert_eq!(s.objects[1].shading, Some(Shading::Gooch));
        assert_eq!((s.objects[0].line, s.objects[1].line), (2, 8));
    }

    #[test]
    fn errors_name_the_line() {
        let e = |t: &str| Scene::parse(t, "s.toml", Path::new(".")).unwrap_err().0;
        let dup = TWO.replace("marker = 3", "marker = 0");
        let m = e(&dup);
        assert!(m.starts_with("s.toml:9:") && m.contains("line 2"), "{m}");
        let m = e(&TWO.replace("\"torus-knot\"", "\"dragon\""));
        assert!(m.starts_with("s.toml:11:") && m.contains("model"), "{m}");
        let m = e(&TWO.replace("size = 1.2", "size = -1"));
        assert!(m.starts_with("s.toml:5:") && m.contains("size"), "{m}");
        let m = e(&TWO.replace("size = 1.2", "size = \"big\""));
        assert!(m.starts_with("s.toml:5:"), "{m}");
        let m = e(&TWO.replace("\"teapot\"", "\"../../etc/passwd\""));
        assert!(m.contains("leaves the scene's folder"), "{m}");
        let m = e(&TWO.replace("\"teapot\"", "\"/etc/passwd\""));
        assert!(m.contains("leaves the scene's folder"), "{m}");
        let m = e(&TWO.replace("shading = \"gooch\"", "shading = \"flat\""));
        assert!(m.starts_with("s.toml:13:") && m.contains("shading"), "{m}");
        let m = e(&TWO.replace("marker = 3\n", ""));
        assert!(m.contains("no marker"), "{m}");
        let m = e(&TWO.replace("rotation = [0, 0, 90]", "rotation = [0, 90]"));
        assert!(m.starts_with("s.toml:6:"), "{m}");
        assert!(e("").contains("no [[object]]"));
        let m = e(&TWO.replace("marker = 3", "marker = 3\nboard = \"b.toml\""));
        assert!(m.contains("not both"), "{m}");
    }
}
