//! Live parameters: every number of the running style, changed from the
//! keyboard and shown in the overlay, so a user sees what each does
//! without editing TOML. `p` opens the panel, `[` `]` pick the step, `,`
//! `.` the parameter, `-` `=` step it down / up; `w` writes the style as
//! a new file (never replacing one).
#![forbid(unsafe_code)]

use crate::filters::registry::ParamKind;
use crate::style::{Step, Style};

/// What a parameter of the panel is.
#[derive(Clone, Debug, PartialEq)]
enum Knob {
    Iterations,
    /// Slot `slot` of the step's parameters (a colour has three).
    Float {
        key: String,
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
    fn name(&self) -> String {
        match self {
            Knob::Iterations => "iterations".into(),
            Knob::Float { key, .. } => key.clone(),
            Knob::Choice { key, .. } => key.to_string(),
            Knob::Silhouette => "silhouette".into(),
            Knob::DiffuseWarm => "diffuse_warm".into(),
            Knob::DiffuseCool => "diffuse_cool".into(),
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

/// The panel's steps: (label, step) for pre and post, then the object.
fn steps(s: &Style) -> Vec<(String, Option<&Step>)> {
    let mut v: Vec<(String, Option<&Step>)> = Vec::new();
    for (stage, list) in [("pre", &s.pre), ("post", &s.post)] {
        for (i, st) in list.iter().enumerate() {
            v.push((format!("{stage} {}: {}", i + 1, st.filter.name), Some(st)));
        }
    }
    v.push(("object".into(), None));
    v
}

fn knobs(step: Option<&Step>) -> Vec<Knob> {
    let Some(st) = step else {
        return vec![Knob::Silhouette, Knob::DiffuseWarm, Knob::DiffuseCool];
    };
    let mut v = vec![Knob::Iterations];
    let mut slot = 0;
    for p in st.filter.params {
        match &p.kind {
            ParamKind::Float { min, max, .. } => v.push(Knob::Float {
                key: p.key.into(),
                slot,
                min: *min,
                max: *max,
            }),
            ParamKind::Color(_) => {
                for (k, ch) in ["r", "g", "b"].iter().enumerate() {
                    v.push(Knob::Float {
                        key: format!("{}.{ch}", p.key),
                        slot: slot + k,
                        min: 0.0,
                        max: 1.0,
                    });
                }
            }
            ParamKind::Choice { options, .. } => v.push(Knob::Choice {
                key: p.key,
                slot,
                options,
            }),
        }
        slot += crate::filters::registry::slots(&p.kind);
    }
    v
}

fn show(k: &Knob, style: &Style, step: Option<&Step>) -> String {
    match (k, step) {
        (Knob::Iterations, Some(s)) => s.iterations.to_string(),
        (Knob::Float { slot, .. }, Some(s)) => format!("{:.3}", s.params[*slot]),
        (Knob::Choice { slot, options, .. }, Some(s)) => options
            .get(s.params[*slot] as usize)
            .unwrap_or(&"?")
            .to_string(),
        (Knob::Silhouette, _) => format!("{:.1}", style.object.silhouette),
        (Knob::DiffuseWarm, _) => format!("{:.2}", style.object.diffuse_warm),
        (Knob::DiffuseCool, _) => format!("{:.2}", style.object.diffuse_cool),
        _ => String::new(),
    }
}

impl Tuner {
    /// Keeps the selection inside the style (it may have lost steps).
    fn clamp(&mut self, style: &Style) {
        let st = steps(style);
        self.step = self.step.min(st.len() - 1);
        let n = knobs(st[self.step].1).len();
        self.param = self.param.min(n.saturating_sub(1));
    }

    /// Applies a panel key; returns whether the chains must be rebuilt.
    pub fn apply(&mut self, t: Tune, style: &mut Style) -> bool {
        self.clamp(style);
        let n_steps = steps(style).len() as i32;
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
                let n = knobs(steps(style)[self.step].1).len() as i32;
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
        let knob = knobs(steps(style)[self.step].1).get(self.param).cloned();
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

    /// The panel's lines for the overlay.
    pub fn lines(&mut self, style: &Style) -> Vec<String> {
        if !self.open {
            return Vec::new();
        }
        self.clamp(style);
        let st = steps(style);
        let (label, step) = &st[self.step];
        let mut v = vec![
            format!(
                "{}{}  [ ] step {}/{}: {label}",
                style.name,
                if self.edited { " (edited)" } else { "" },
                self.step + 1,
                st.len()
            ),
            ", . parameter   - = change   w save   p close".into(),
        ];
        for (i, k) in knobs(*step).iter().enumerate() {
            let mark = if i == self.param { ">" } else { " " };
            v.push(format!("{mark} {:<16} {}", k.name(), show(k, style, *step)));
        }
        v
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
        let n = steps(&s).len();
        for _ in 0..n {
            let knobs_here = knobs(steps(&s)[t.step].1).len();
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
        assert!(t.lines(&s).len() >= 3);
    }
}
