//! The thesis' keyboard controls and the help text that lists them.
#![forbid(unsafe_code)]

use super::look::Edit;
use winit::keyboard::{Key, NamedKey};

/// Keyboard and mouse actions.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Action {
    Edit(Edit),
    ToggleMarker,
    NextObject,
    ToggleInfo,
    ToggleHelp,
    Screenshot,
    /// `calibrate --live`: take a view, calibrate.
    TakeView,
    Finish,
    /// `r`: start/end (or pause/resume) the recording.
    Record,
    /// `n`: a comic panel after the self-timer (`--comic-timer`).
    ComicPanel,
    /// The live parameter panel.
    Tune(super::tune::Tune),
    /// Light azimuth / elevation change, degrees.
    Light(f32, f32),
    Quit,
}

/// A key by name, as `--keys-at` gives it: a character, or Tab, Space,
/// Enter, F12, Left, Right, Up, Down, Esc, comma.
pub fn action_for_name(name: &str) -> Option<Action> {
    let named = |n| action_for(&Key::Named(n));
    match name {
        "Tab" => named(NamedKey::Tab),
        "Space" => named(NamedKey::Space),
        "Enter" => named(NamedKey::Enter),
        "F12" => named(NamedKey::F12),
        "Left" => named(NamedKey::ArrowLeft),
        "Right" => named(NamedKey::ArrowRight),
        "Up" => named(NamedKey::ArrowUp),
        "Down" => named(NamedKey::ArrowDown),
        "Esc" => named(NamedKey::Escape),
        // `,` separates --keys-at entries.
        "comma" => action_for(&Key::Character(",".into())),
        c => action_for(&Key::Character(c.into())),
    }
}

/// The thesis' key map (German layout: y where US keyboards have z, so
/// both work), plus help, screenshot, style and quit keys.
pub fn action_for(key: &Key) -> Option<Action> {
    use super::tune::Tune;
    use Edit::*;
    Some(match key {
        Key::Character(c) => match c.as_str() {
            "a" => Action::Edit(PreMean(true)),
            "y" | "z" => Action::Edit(PreMean(false)),
            "s" => Action::Edit(PostMean(true)),
            "x" => Action::Edit(PostMean(false)),
            "d" => Action::Edit(Snn(true)),
            "c" => Action::Edit(Snn(false)),
            "f" => Action::Edit(Silhouette(true)),
            "v" => Action::Edit(Silhouette(false)),
            "g" => Action::Edit(Thicken(true)),
            "b" => Action::Edit(Thicken(false)),
            "m" => Action::ToggleMarker,
            "h" => Action::Edit(NextShading),
            "j" => Action::Edit(NextEdgeMode),
            "k" => Action::Edit(NextColouring),
            "l" => Action::NextObject,
            "o" => Action::Edit(NextToonColours),
            "i" => Action::ToggleInfo,
            "?" => Action::ToggleHelp,
            "q" => Action::Quit,
            "r" => Action::Record,
            "n" => Action::ComicPanel,
            "p" => Action::Tune(Tune::Toggle),
            "[" => Action::Tune(Tune::Step(-1)),
            "]" => Action::Tune(Tune::Step(1)),
            "," => Action::Tune(Tune::Param(-1)),
            "." => Action::Tune(Tune::Param(1)),
            "-" => Action::Tune(Tune::Change(-1)),
            "=" | "+" => Action::Tune(Tune::Change(1)),
            "w" => Action::Tune(Tune::Save),
            _ => return None,
        },
        Key::Named(n) => match n {
            NamedKey::F1 => Action::ToggleHelp,
            NamedKey::Tab => Action::Edit(NextStyle),
            NamedKey::F12 | NamedKey::PrintScreen => Action::Screenshot,
            NamedKey::ArrowLeft => Action::Light(-10.0, 0.0),
            NamedKey::ArrowRight => Action::Light(10.0, 0.0),
            NamedKey::ArrowUp => Action::Light(0.0, 10.0),
            NamedKey::ArrowDown => Action::Light(0.0, -10.0),
            NamedKey::Escape => Action::Quit,
            NamedKey::Space => Action::TakeView,
            NamedKey::Enter => Action::Finish,
            _ => return None,
        },
        _ => return None,
    })
}

pub const HELP: &[&str] = &[
    "npr-ar live - keys (F1 or ? closes)",
    "a / y,z  pre mean +1 / reset     s / x  post mean +1 / reset",
    "d / c    SNN +1 / reset          g / b  edge thickening +1 / reset",
    "f / v    silhouette thicker / reset",
    "j  next edge mode (off, image, white, paper)",
    "k  next video colouring (toon, gooch, off)",
    "h  next object shader   l  next object   o  next toon colours",
    "m  marker detection on/off   Tab  next built-in style",
    "i  frame-rate and GPU-time overlay",
    "arrows  rotate the light   mouse drag  rotate the object",
    "p  parameters: [ ] step  , . parameter  - = change  w save style",
    "r  record (Y4M; --record: pause)   F12 / Print  screenshot",
    "n  comic panel after the self-timer (a page every --comic-panels)",
    "Esc / q  quit",
    "calibrate --live: Space  take a view   Enter  calibrate",
];

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn thesis_key_map() {
        let ch = |c: &str| action_for(&Key::Character(c.into()));
        assert_eq!(ch("a"), Some(Action::Edit(Edit::PreMean(true))));
        // German y and US z reset the pre mean.
        assert_eq!(ch("y"), Some(Action::Edit(Edit::PreMean(false))));
        assert_eq!(ch("z"), ch("y"));
        for (k, e) in [
            ("s", Edit::PostMean(true)),
            ("x", Edit::PostMean(false)),
            ("d", Edit::Snn(true)),
            ("c", Edit::Snn(false)),
            ("f", Edit::Silhouette(true)),
            ("v", Edit::Silhouette(false)),
            ("g", Edit::Thicken(true)),
            ("b", Edit::Thicken(false)),
            ("h", Edit::NextShading),
            ("j", Edit::NextEdgeMode),
            ("k", Edit::NextColouring),
            ("o", Edit::NextToonColours),
        ] {
            assert_eq!(ch(k), Some(Action::Edit(e)), "{k}");
        }
        assert_eq!(ch("m"), Some(Action::ToggleMarker));
        assert_eq!(ch("l"), Some(Action::NextObject));
        assert_eq!(ch("i"), Some(Action::ToggleInfo));
        assert_eq!(ch("r"), Some(Action::Record));
        assert_eq!(action_for_name("r"), Some(Action::Record));
        assert_eq!(action_for_name("Tab"), Some(Action::Edit(Edit::NextStyle)));
        assert_eq!(ch("?"), Some(Action::ToggleHelp));
        let named = |n| action_for(&Key::Named(n));
        assert_eq!(named(NamedKey::F1), Some(Action::ToggleHelp));
        assert_eq!(named(NamedKey::PrintScreen), Some(Action::Screenshot));
        assert_eq!(named(NamedKey::Tab), Some(Action::Edit(Edit::NextStyle)));
        assert!(matches!(
            named(NamedKey::ArrowLeft),
            Some(Action::Light(..))
        ));
        assert_eq!(ch("w"), Some(Action::Tune(super::super::tune::Tune::Save)));
        assert_eq!(ch("u"), None);
        // Every key is in the help text.
        let help = HELP.join("\n");
        for k in [
            "a / y,z", "s / x", "d / c", "f / v", "g / b", "j ", "k ", "h ", "l ", "o ", "m ",
            "i ", "r ", "F1", "F12",
        ] {
            assert!(help.contains(k), "{k} missing from the help");
        }
    }
}
