//! Live parameters: every number of the running style, changed from the
//! keyboard and shown in the overlay, so a user sees what each does
//! without editing TOML. `p` opens the panel, `[` `]` pick the step, `,`
//! `.` the parameter, `-` `=` step it down / up; `w` writes the style as
//! a new file (never replacing one).
#![forbid(unsafe_code)]

use super::overlay::Lines;
use crate::filters::registry::ParamKind;
use crate::style::{Step, Style};
use std::fmt::Write;

/// What a parameter of the panel is.
#[derive(Clone, Debug, PartialEq)]
enum Knob {
    Iterations,
    /// Slot `slot` of the step's parameters (a colour has three: its
    /// `channel` is r, g or b).
    Float {
        key: &'static str,
        channel: Option<&'static str>,
        slot: usize,
        min: f32,
        max: f32,
    },
    Choice {
        key: &'static str,
        slot: usize,
        options: &'static [&'static str],
    },
    Silhouette,
    DiffuseWarm,
    DiffuseCool,
}

impl Knob {
    /// Its name, padded to `width`, written into `out` (the panel's lines
    /// are rewritten in place each frame).
    fn write_name(&self, out: &mut String, width: usize) {
        let start = out.len();
        match self {
            Knob::Iterations => out.push_str("iterations"),
            Knob::Float { key, channel, .. } => {
                out.push_str(key);
                if let Some(c) = channel {
                    out.push('.');
                    out.push_str(c);
                }
            }
            Knob::Choice { key, .. } => out.push_str(key),
            Knob::Silhouette => out.push_str("silhouette"),
            Knob::DiffuseWarm => out.push_str("diffuse_warm"),
            Knob::DiffuseCool => out.push_str("diffuse_cool"),
        }
        for _ in out.len() - start..width {
            out.push(' ');
        }
    }
}

/// The keys of the panel.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Tune {
    Toggle,
    Step(i32),
    Param(i32),
    Change(i32),
    Save,
}

/// A step size of 1, 2 or 5 times a power of ten, about 1/40 of the range.
pub fn nice_step(range: f32) -> f32 {
    let raw = (range / 40.0).max(1e-4);
    let p = 10f32.powf(raw.log10().floor());
    [1.0, 2.0, 5.0, 10.0]
        .into_iter()
        .map(|m| m * p)
        .rfind(|s| *s <= raw * 1.0001)
        .unwrap_or(p)
}

#[derive(Default)]
pub struct Tuner {
    pub open: bool,
    /// Index over pre steps, post steps, then the object.
    step: usize,
    param: usize,
    /// Changed since the style was loaded or last saved.
    pub edited: bool,
}

/// The panel's steps: pre and post, then the object.
fn step_count(s: &Style) -> usize {
    s.pre.len() + s.post.len() + 1
}

/// Step `i` of the panel: its stage, its number there and the step (None:
/// the object).
fn step_at(s: &Style, i: usize) -> (&'static str, usize, Option<&Step>) {
    if i < s.pre.len() {
        ("pre", i + 1, Some(&s.pre[i]))
    } else if i < s.pre.len() + s.post.len() {
        ("post", i - s.pre.len() + 1, Some(&s.post[i - s.pre.len()]))
    } else {
        ("object", 0, None)
    }
}

/// Calls `f` with each parameter of a step (or the object) in order.
fn each_knob(step: Option<&Step>, mut f: impl FnMut(Knob)) {
    let Some(st) = step else {
        for k in [Knob::Silhouette, Knob::DiffuseWarm, Knob::DiffuseCool] {
            f(k);
        }
        return;
    };
    f(Knob::Iterations);
    let mut slot = 0;
    for p in st.filter.params {
        match &p.kind {
            ParamKind::Float { min, max, .. } => f(Knob::Float {
                key: p.key,
                channel: None,
                slot,
                min: *min,
                max: *max,
            }),
            ParamKind::Color(_) => {
                for (k, ch) in ["r", "g", "b"].into_iter().enumerate() {
                    f(Knob::Float {
                        key: p.key,
                        channel: Some(ch),
                        slot: slot + k,
                        min: 0.0,
                        max: 1.0,
                    });
                }
            }
            ParamKind::Choice { options, .. } => f(Knob::Choice {
                key: p.key,
                slot,
                options,
            }),
        }
        slot += crate::filters::registry::slots(&p.kind);
    }
}

fn knobs(step: Option<&Step>) -> Vec<Knob> {
    let mut v = Vec::new();
    each_knob(step, |k| v.push(k));
    v
}

fn knob_count(step: Option<&Step>) -> usize {
    let mut n = 0;
    each_knob(step, |_| n += 1);
    n
}

/// A knob's value, written into `out`.
fn show(out: &mut String, k: &Knob, style: &Style, step: Option<&Step>) {
    let _ = match (k, step) {
        (Knob::Iterations, Some(s)) => write!(out, "{}", s.iterations),
        (Knob::Float { slot, .. }, Some(s)) => write!(out, "{:.3}", s.params[*slot]),
        (Knob::Choice { slot, options, .. }, Some(s)) => {
            out.push_str(options.get(s.params[*slot] as usize).unwrap_or(&"?"));
            Ok(())
        }
        (Knob::Silhouette, _) => write!(out, "{:.1}", style.object.silhouette),
        (Knob::DiffuseWarm, _) => write!(out, "{:.2}", style.object.diffuse_warm),
        (Knob::DiffuseCool, _) => write!(out, "{:.2}", style.object.diffuse_cool),
        _ => Ok(()),
    };
}

impl Tuner {
    /// Keeps the selection inside the style (it may have lost steps).
    fn clamp(&mut self, style: &Style) {
        self.step = self.step.min(step_count(style) - 1);
        let n = knob_count(step_at(style, self.step).2);
        self.param = self.param.min(n.saturating_sub(1));
    }

    /// Applies a panel key; returns whether the chains must be rebuilt.
    pub fn apply(&mut self, t: Tune, style: &mut Style) -> bool {
        self.clamp(style);
        let n_steps = step_count(style) as i32;
        match t {
            Tune::Toggle => {
                self.open = !self.open;
                false
            }
            Tune::Save => false,
            Tune::Step(d) => {
                self.open = true;
                self.step = (self.step as i32 + d).rem_euclid(n_steps) as usize;
                self.param = 0;
                false
            }
            Tune::Param(d) => {
                self.open = true;
                let n = knob_count(step_at(style, self.step).2) as i32;
                self.param = (self.param as i32 + d).rem_euclid(n.max(1)) as usize;
                false
            }
            Tune::Change(d) => {
                self.open = true;
                let changed = self.change(style, d);
                self.edited |= changed;
                changed
            }
        }
    }

    fn change(&mut self, style: &mut Style, d: i32) -> bool {
        let n_pre = style.pre.len();
        let n_post = style.post.len();
        let knob = knobs(step_at(style, self.step).2).get(self.param).cloned();
        let Some(knob) = knob else { return false };
        let df = d as f32;
        let step = match self.step {
            i if i < n_pre => Some(&mut style.pre[i]),
            i if i < n_pre + n_post => Some(&mut style.post[i - n_pre]),
            _ => None,
        };
        match (knob, step) {
            (Knob::Iterations, Some(s)) => {
                let it = (s.iterations as i64 + d as i64).clamp(0, 64) as u32;
                let changed = it != s.iterations;
                s.iterations = it;
                changed
            }
            (Knob::Float { slot, min, max, .. }, Some(s)) => {
                let old = s.params[slot];
                s.params[slot] = (old + df * nice_step(max - min)).clamp(min, max);
                s.params[slot] != old
            }
            (Knob::Choice { slot, options, .. }, Some(s)) => {
                let i = (s.params[slot] as i32 + d).rem_euclid(options.len() as i32);
                s.params[slot] = i as f32;
                options.len() > 1
            }
            (Knob::Silhouette, _) => {
                let o = &mut style.object;
                o.silhouette = (o.silhouette + 0.5 * df).clamp(0.0, 64.0);
                true
            }
            (Knob::DiffuseWarm, _) => {
                let o = &mut style.object;
                o.diffuse_warm = (o.diffuse_warm + 0.05 * df).clamp(0.0, 1.0);
                true
            }
            (Knob::DiffuseCool, _) => {
                let o = &mut style.object;
                o.diffuse_cool = (o.diffuse_cool + 0.05 * df).clamp(0.0, 1.0);
                true
            }
            _ => false,
        }
    }

    /// The panel's lines, appended to the overlay's `out` while it is open:
    /// written in place, so an open panel allocates nothing per frame.
    pub fn lines_into(&mut self, style: &Style, out: &mut Lines) {
        if !self.open {
            return;
        }
        self.clamp(style);
        let (stage, number, step) = step_at(style, self.step);
        let l = out.line();
        let _ = write!(
            l,
            "{}{}  [ ] step {}/{}: ",
            style.name,
            if self.edited { " (edited)" } else { "" },
            self.step + 1,
            step_count(style)
        );
        match step {
            Some(st) => {
                let _ = write!(l, "{stage} {number}: {}", st.filter.name);
            }
            None => l.push_str(stage),
        }
        out.push(", . parameter   - = change   w save   p close");
        let mut i = 0;
        each_knob(step, |k| {
            let l = out.line();
            l.push_str(if i == self.param { "> " } else { "  " });
            k.write_name(l, 16);
            l.push(' ');
            show(l, &k, style, step);
            i += 1;
        });
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn steps_are_nice_and_changes_stay_in_range() {
        assert_eq!(nice_step(16.0), 0.2);
        assert_eq!(nice_step(1.0), 0.02);
        assert_eq!(nice_step(1000.0), 20.0);
        assert!((nice_step(4.7) - 0.1).abs() < 1e-6);
        let mut s = Style::load("ink").unwrap();
        let mut t = Tuner::default();
        // The first knob of the first step is its iteration count.
        let before = s.pre[0].iterations;
        assert!(t.apply(Tune::Change(1), &mut s));
        assert_eq!(s.pre[0].iterations, before + 1);
        assert!(t.apply(Tune::Change(-1), &mut s));
        assert_eq!(s.pre[0].iterations, before);
        // Every knob of every step moves within its range, and back.
        let n = step_count(&s);
        for _ in 0..n {
            let knobs_here = knob_count(step_at(&s, t.step).2);
            for _ in 0..knobs_here {
                for _ in 0..200 {
                    t.apply(Tune::Change(1), &mut s);
                }
                let text = s.to_toml();
                Style::parse(&text, "tuned").expect("a tuned style stays valid");
                t.apply(Tune::Param(1), &mut s);
            }
            t.apply(Tune::Step(1), &mut s);
        }
        assert!(t.edited);
        let mut lines = Lines::default();
        t.lines_into(&s, &mut lines);
        assert!(lines.as_slice().len() >= 3);
        assert!(lines.as_slice()[0].starts_with("ink (edited)  [ ] step 1/"));
        assert!(lines.as_slice()[2].starts_with("> iterations       "));
    }
}
