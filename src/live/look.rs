//! The live look: a style plus the thesis' keyboard edits to it. Keys act
//! on the style's steps (the first mean, SNN, Sobel, thicken and colouring
//! step of the pre chain, the first mean of the post chain) and add a step
//! where the style has none, in the thesis' order: mean, SNN, edges,
//! thicken, colouring.
#![forbid(unsafe_code)]

use crate::style::{Shading, Step, Style, BUILTIN};

/// Toon colour pairs cycled by `o`; the first is the thesis'.
pub const TOON_PAIRS: &[([f32; 3], [f32; 3])] = &[
    ([0.9, 0.6, 0.2], [0.5, 0.3, 0.1]),
    ([0.4, 0.7, 1.0], [0.1, 0.3, 0.6]),
    ([0.6, 0.9, 0.4], [0.2, 0.5, 0.2]),
    ([1.0, 0.6, 0.8], [0.6, 0.2, 0.4]),
];

/// Edge modes cycled by `j`: off, then the Sobel backgrounds.
const EDGE_MODES: [Option<&str>; 4] = [None, Some("image"), Some("white"), Some("paper")];

/// Something the keyboard asked for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Edit {
    PreMean(bool),
    PostMean(bool),
    Snn(bool),
    Thicken(bool),
    /// `true` = thicker, `false` = back to the style's width.
    Silhouette(bool),
    NextEdgeMode,
    NextColouring,
    NextShading,
    NextToonColours,
    NextStyle,
}

#[derive(Clone, Debug)]
pub struct Look {
    pub style: Style,
    /// Index into [`BUILTIN`] when the style is a built-in one.
    builtin: Option<usize>,
    toon_pair: usize,
    /// Set when the filter chains must be rebuilt.
    pub chains_changed: bool,
}

fn default_step(name: &str, style: &Style) -> Step {
    let text = format!(
        "[palette]\ncolor1 = {:?}\ncolor2 = {:?}\n[[pre]]\nfilter = \"{name}\"\n",
        style.color1, style.color2
    );
    Style::parse(&text, "(live)")
        .expect("built-in step")
        .pre
        .remove(0)
}

impl Look {
    pub fn new(style: Style) -> Look {
        let builtin = BUILTIN.iter().position(|(n, _)| *n == style.name);
        Look {
            style,
            builtin,
            toon_pair: 0,
            chains_changed: true,
        }
    }

    fn find(steps: &[Step], names: &[&str]) -> Option<usize> {
        steps.iter().position(|s| names.contains(&s.filter.name))
    }

    /// Where a new pre step of `name` goes (the thesis' order).
    fn insert_at(&self, name: &str) -> usize {
        const ORDER: [&str; 5] = ["mean", "snn", "sobel", "thicken", "colour"];
        let rank = |n: &str| {
            let n = if n == "toon" || n == "gooch" {
                "colour"
            } else {
                n
            };
            ORDER.iter().position(|o| *o == n).unwrap_or(ORDER.len())
        };
        let mine = rank(name);
        self.style
            .pre
            .iter()
            .position(|s| rank(s.filter.name) > mine)
            .unwrap_or(self.style.pre.len())
    }

    fn bump_pre(&mut self, name: &str, more: bool) {
        match Self::find(&self.style.pre, &[name]) {
            Some(i) => {
                let s = &mut self.style.pre[i];
                s.iterations = if more { s.iterations + 1 } else { 0 };
            }
            None if more => {
                let at = self.insert_at(name);
                let step = default_step(name, &self.style);
                self.style.pre.insert(at, step);
            }
            None => return,
        }
        self.chains_changed = true;
    }

    pub fn apply(&mut self, edit: Edit, style_silhouette: f32) {
        match edit {
            Edit::PreMean(more) => self.bump_pre("mean", more),
            Edit::Snn(more) => self.bump_pre("snn", more),
            Edit::Thicken(more) => self.bump_pre("thicken", more),
            Edit::PostMean(more) => {
                match Self::find(&self.style.post, &["mean"]) {
                    Some(i) => {
                        let s = &mut self.style.post[i];
                        s.iterations = if more { s.iterations + 1 } else { 0 };
                    }
                    None if more => {
                        let step = default_step("mean", &self.style);
                        self.style.post.insert(0, step);
                    }
                    None => return,
                }
                self.chains_changed = true;
            }
            Edit::Silhouette(more) => {
                let w = &mut self.style.object.silhouette;
                *w = if more {
                    (*w + 1.0).min(64.0)
                } else {
                    style_silhouette
                };
            }
            Edit::NextEdgeMode => {
                let at = Self::find(&self.style.pre, &["sobel"]);
                let current = at.map(|i| self.style.pre[i].params[1] as usize + 1);
                let next = EDGE_MODES[(current.unwrap_or(0) + 1) % EDGE_MODES.len()];
                match (at, next) {
                    (Some(i), None) => {
                        self.style.pre.remove(i);
                    }
                    (Some(i), Some(_)) => self.style.pre[i].params[1] += 1.0,
                    (None, Some(_)) => {
                        let at = self.insert_at("sobel");
                        let step = default_step("sobel", &self.style);
                        self.style.pre.insert(at, step);
                    }
                    (None, None) => {}
                }
                self.chains_changed = true;
            }
            Edit::NextColouring => {
                match Self::find(&self.style.pre, &["toon", "gooch"]) {
                    Some(i) if self.style.pre[i].filter.name == "toon" => {
                        self.style.pre[i] = default_step("gooch", &self.style);
                    }
                    Some(i) => {
                        self.style.pre.remove(i);
                    }
                    None => {
                        let at = self.insert_at("toon");
                        let step = default_step("toon", &self.style);
                        self.style.pre.insert(at, step);
                    }
                }
                self.chains_changed = true;
            }
            Edit::NextShading => {
                let o = &mut self.style.object;
                o.shading = match o.shading {
                    Shading::Toon => Shading::Gooch,
                    Shading::Gooch => Shading::Phong,
                    Shading::Phong => Shading::Toon,
                };
            }
            Edit::NextToonColours => {
                self.toon_pair = (self.toon_pair + 1) % TOON_PAIRS.len();
                let (c1, c2) = TOON_PAIRS[self.toon_pair];
                self.style.color1 = c1;
                self.style.color2 = c2;
                for s in self.style.pre.iter_mut().chain(&mut self.style.post) {
                    if s.filter.name == "toon" {
                        s.params[..3].copy_from_slice(&c1);
                        s.params[3..6].copy_from_slice(&c2);
                    }
                }
                self.chains_changed = true;
            }
            Edit::NextStyle => {
                let next = self.builtin.map_or(0, |i| (i + 1) % BUILTIN.len());
                let style = Style::load(BUILTIN[next].0).expect("built-in style");
                *self = Look::new(style);
            }
        }
    }

    /// One line describing the chains, for the overlay.
    pub fn describe(&self) -> String {
        let mut s = String::new();
        self.describe_into(&mut s);
        s
    }

    /// [`Look::describe`] written into `out` (the overlay's reused line).
    pub fn describe_into(&self, out: &mut String) {
        use std::fmt::Write;
        let list = |out: &mut String, steps: &[Step]| {
            let mut any = false;
            for s in steps.iter().filter(|s| s.iterations > 0) {
                if any {
                    out.push(' ');
                }
                any = true;
                out.push_str(s.filter.name);
                if s.filter.name == "sobel" {
                    let mode = EDGE_MODES[s.params[1] as usize + 1].unwrap_or("?");
                    let _ = write!(out, "/{mode}");
                }
                if s.iterations > 1 {
                    let _ = write!(out, "x{}", s.iterations);
                }
            }
            if !any {
                out.push('-');
            }
        };
        let _ = write!(out, "{}: pre ", self.style.name);
        list(out, &self.style.pre);
        let _ = write!(
            out,
            " | object {:?} silhouette {} | post ",
            self.style.object.shading, self.style.object.silhouette
        );
        list(out, &self.style.post);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn names(steps: &[Step]) -> Vec<(String, u32)> {
        steps
            .iter()
            .map(|s| (s.filter.name.to_string(), s.iterations))
            .collect()
    }

    #[test]
    fn thesis_keys_edit_the_chain_in_order() {
        let mut l = Look::new(Style::load("thesis").unwrap());
        l.apply(Edit::PreMean(true), 3.0);
        l.apply(Edit::Snn(false), 3.0);
        l.apply(Edit::PostMean(false), 3.0);
        assert_eq!(
            names(&l.style.pre),
            [
                ("mean", 5),
                ("snn", 0),
                ("sobel", 1),
                ("thicken", 1),
                ("toon", 1)
            ]
            .map(|(n, i)| (n.to_string(), i))
        );
        assert_eq!(l.style.post[0].iterations, 0);
        // Edges: image -> white -> paper -> off -> image.
        for want in [1.0, 2.0] {
            l.apply(Edit::NextEdgeMode, 3.0);
            assert_eq!(l.style.pre[2].params[1], want);
        }
        l.apply(Edit::NextEdgeMode, 3.0);
        assert!(l.style.pre.iter().all(|s| s.filter.name != "sobel"));
        l.apply(Edit::NextEdgeMode, 3.0);
        assert_eq!(l.style.pre[2].filter.name, "sobel");
        assert!(l.describe().contains("sobel/image"));
        // Colouring: toon -> gooch -> none -> toon.
        l.apply(Edit::NextColouring, 3.0);
        assert_eq!(l.style.pre.last().unwrap().filter.name, "gooch");
        l.apply(Edit::NextColouring, 3.0);
        assert!(l.style.pre.iter().all(|s| s.filter.name != "gooch"));
        l.apply(Edit::NextColouring, 3.0);
        assert_eq!(l.style.pre.last().unwrap().filter.name, "toon");
    }

    #[test]
    fn missing_steps_are_added_where_the_thesis_has_them() {
        let mut l = Look::new(Style::load("ink").unwrap());
        l.apply(Edit::Snn(true), 3.0);
        l.apply(Edit::PreMean(true), 3.0);
        l.apply(Edit::Thicken(true), 3.0);
        let n = names(&l.style.pre);
        let pos = |f: &str| n.iter().position(|(x, _)| x == f).unwrap();
        assert!(pos("mean") < pos("snn"));
        assert!(pos("snn") < pos("sobel"));
        assert!(pos("sobel") < pos("thicken"));
    }

    #[test]
    fn toon_colours_silhouette_shading_and_styles_cycle() {
        let mut l = Look::new(Style::load("thesis").unwrap());
        l.apply(Edit::NextToonColours, 3.0);
        let toon = l
            .style
            .pre
            .iter()
            .find(|s| s.filter.name == "toon")
            .unwrap();
        assert_eq!(toon.params[..3], TOON_PAIRS[1].0);
        assert_eq!(l.style.color1, TOON_PAIRS[1].0);
        l.apply(Edit::Silhouette(true), 3.0);
        l.apply(Edit::Silhouette(true), 3.0);
        assert_eq!(l.style.object.silhouette, 5.0);
        l.apply(Edit::Silhouette(false), 3.0);
        assert_eq!(l.style.object.silhouette, 3.0);
        l.apply(Edit::NextShading, 3.0);
        assert_eq!(l.style.object.shading, Shading::Gooch);
        let mut seen = vec![l.style.name.clone()];
        for _ in 0..BUILTIN.len() {
            l.apply(Edit::NextStyle, 3.0);
            seen.push(l.style.name.clone());
        }
        assert_eq!(seen.first(), seen.last());
        assert_eq!(seen.len() - 1, BUILTIN.len());
    }
}
