//! Window events, keys and the per-tick loop (new frame, or the last one
//! again while the camera is gone).
#![forbid(unsafe_code)]

use super::keys::{action_for, Action};
use super::App;
use crate::capture::source::CaptureStatus;
use crate::gpu::Presenter;
use anyhow::{Context as _, Result};
use std::time::{Duration, Instant};
use winit::application::ApplicationHandler;
use winit::event::{ElementState, MouseButton, WindowEvent};
use winit::event_loop::{ActiveEventLoop, ControlFlow};
use winit::raw_window_handle::{HasDisplayHandle, HasWindowHandle};
use winit::window::{Window, WindowId};

impl App<'_> {
    pub(super) fn on_resize(&mut self, w: u32, h: u32) {
        self.window_size = (w, h);
        if let Some(p) = &mut self.presenter {
            p.resize(w, h);
        }
    }

    /// A key's action; `el` is None headless (then Quit ends the loop at
    /// the next tick).
    pub(super) fn act(&mut self, el: Option<&ActiveEventLoop>, a: Action) {
        match a {
            Action::Edit(e) => self.look.apply(e, self.style_silhouette),
            Action::ToggleMarker => {
                self.marker_on = !self.marker_on;
                if !self.marker_on {
                    self.pose = None;
                    for e in &mut self.entries {
                        e.held = None;
                    }
                }
            }
            Action::NextObject => {
                let i = self.focus();
                let e = &mut self.entries[i];
                e.model = (e.model + 1) % self.object_names.len();
            }
            Action::ToggleInfo => self.show_info = !self.show_info,
            Action::ToggleHelp => self.show_help = !self.show_help,
            // The next frame's pixels are copied out and saved when its
            // slot comes round (no stall).
            Action::Screenshot => self.want_shot = true,
            // A second n while the timer runs changes nothing.
            Action::ComicPanel => {
                if self.comic_due.is_none() {
                    let wait = std::time::Duration::from_secs_f64(self.o.comic_timer);
                    let now = Instant::now();
                    self.comic_due = Some((now, now + wait));
                }
            }
            Action::Light(da, de) => {
                self.light.0 += da;
                self.light.1 = (self.light.1 + de).clamp(-85.0, 85.0);
            }
            Action::Quit => match el {
                Some(el) => el.exit(),
                None => self.quit = true,
            },
            Action::Tune(super::tune::Tune::Save) => match self.save_style() {
                Ok(p) => eprintln!("npr-ar: style saved to {p}"),
                Err(e) => eprintln!("npr-ar: cannot save the style: {e:#}"),
            },
            Action::Tune(t) => {
                if self.tuner.apply(t, &mut self.look.style) {
                    self.look.chains_changed = true;
                }
            }
            Action::Record => {
                // Frames still in flight belong to the recording `r` ends.
                if self.streams.ending_on_toggle() {
                    if let Err(e) = self.collect_all() {
                        self.error.get_or_insert(e);
                    }
                }
                match self.streams.toggle() {
                    Ok(m) => eprintln!("npr-ar: {m}"),
                    Err(e) => eprintln!("npr-ar: cannot record: {e:#}"),
                }
            }
            Action::TakeView => {
                if let Some(c) = &mut self.calib {
                    c.want = true;
                }
            }
            Action::Finish => {
                if let Some(c) = &mut self.calib {
                    c.finished = true;
                    match el {
                        Some(el) => el.exit(),
                        None => self.quit = true,
                    }
                }
            }
        }
        if let Some(w) = &self.window {
            w.set_title(&format!("npr-ar - {}", self.look.style.name));
        }
    }

    /// One turn of the loop; true once `--frames` have been shown.
    pub(super) fn tick(&mut self) -> Result<bool> {
        let status = self.capture.status();
        if status != self.last_status {
            match &status {
                CaptureStatus::Lost(m) => eprintln!("npr-ar: {m}; reconnecting"),
                CaptureStatus::Running if matches!(self.last_status, CaptureStatus::Lost(_)) => {
                    eprintln!("npr-ar: the source is back")
                }
                _ => {}
            }
            self.last_status = status.clone();
        }
        if self.o.resize_storm {
            self.storm();
        }
        if self.o.style_storm && self.frames % 7 == 6 && self.frames != self.storm_styled {
            self.storm_styled = self.frames;
            self.look
                .apply(super::look::Edit::NextStyle, self.style_silhouette);
        }
        self.check_reload();
        match self.capture.ring.wait_newest(Duration::from_millis(5)) {
            Some(cf) => {
                // Test aid: the keys --keys-at presses before this frame.
                let n = self.frames + 1;
                let keys: Vec<Action> = self
                    .o
                    .keys_at
                    .iter()
                    .filter(|(at, _)| *at == n)
                    .filter_map(|(_, k)| super::keys::action_for_name(k))
                    .collect();
                for a in keys {
                    self.act(None, a);
                }
                self.process(cf)?
            }
            None => {
                // Camera gone: keep the window alive with the last picture
                // and the message, a few times a second.
                if matches!(status, CaptureStatus::Lost(_))
                    && self.last_lost_present.elapsed() > Duration::from_millis(200)
                {
                    self.last_lost_present = Instant::now();
                    if self.window_size.0 > 0 && self.window_size.1 > 0 {
                        self.show_again()?;
                    }
                }
            }
        }
        Ok(self.quit || self.o.frames.is_some_and(|n| self.frames >= n))
    }

    /// Test aid: a new window size every other frame, a fake minimize
    /// (0 x 0, as Windows and some Wayland compositors report it) now and then.
    fn storm(&mut self) {
        const SIZES: [(u32, u32); 6] = [
            (320, 240),
            (800, 600),
            (1, 1),
            (0, 0),
            (1024, 300),
            (640, 480),
        ];
        self.storm_ticks += 1;
        if self.storm_ticks % 2 == 1 {
            return;
        }
        let (w, h) = SIZES[(self.storm_ticks / 2) as usize % SIZES.len()];
        if w == 0 {
            self.on_resize(0, 0);
        } else if let Some(win) = &self.window {
            if let Some(s) = win.request_inner_size(winit::dpi::PhysicalSize::new(w, h)) {
                self.on_resize(s.width, s.height);
            } else if self.window_size.0 == 0 {
                // No Resized event will undo the fake minimize.
                let s = win.inner_size();
                self.on_resize(s.width, s.height);
            }
        }
    }
}

impl ApplicationHandler for App<'_> {
    fn resumed(&mut self, el: &ActiveEventLoop) {
        if self.window.is_some() {
            return;
        }
        el.set_control_flow(ControlFlow::Poll);
        let (w, h) = self.o.camera_size;
        let attrs = Window::default_attributes()
            .with_title(format!("npr-ar - {}", self.look.style.name))
            .with_inner_size(winit::dpi::PhysicalSize::new(w, h));
        let made = (|| -> Result<(Window, Presenter)> {
            let window = el.create_window(attrs).context("creating the window")?;
            let size = window.inner_size();
            let presenter = self.ctx.create_presenter(
                window.display_handle()?.as_raw(),
                window.window_handle()?.as_raw(),
                (size.width, size.height),
                self.o.present_mode,
                self.o.frames_in_flight,
            )?;
            Ok((window, presenter))
        })();
        match made {
            Ok((w, p)) => {
                let s = w.inner_size();
                self.window_size = (s.width, s.height);
                self.window = Some(w);
                self.presenter = Some(p);
            }
            Err(e) => self.fail(el, e),
        }
    }

    fn window_event(&mut self, el: &ActiveEventLoop, _id: WindowId, event: WindowEvent) {
        match event {
            WindowEvent::CloseRequested => el.exit(),
            WindowEvent::Resized(s) => self.on_resize(s.width, s.height),
            WindowEvent::KeyboardInput { event, .. } if event.state == ElementState::Pressed => {
                if let Some(a) = action_for(&event.logical_key) {
                    self.act(Some(el), a);
                }
            }
            WindowEvent::MouseInput {
                state,
                button: MouseButton::Left,
                ..
            } => {
                self.drag = (state == ElementState::Pressed).then_some(self.cursor);
            }
            WindowEvent::CursorMoved { position, .. } => {
                self.cursor = (position.x, position.y);
                if let Some((x0, _)) = self.drag {
                    self.spin += (position.x - x0) as f32 * 0.5;
                    self.drag = Some((position.x, position.y));
                }
            }
            _ => {}
        }
    }

    fn about_to_wait(&mut self, el: &ActiveEventLoop) {
        if self.error.is_some() || self.presenter.is_none() {
            return;
        }
        match self.tick() {
            Ok(true) => el.exit(),
            Ok(false) => {}
            Err(e) => self.fail(el, e),
        }
    }
}
