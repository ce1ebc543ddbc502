//! Hot reload: the style file (and the GLSL files it names) are checked
//! for a new modification time or size every frame — one `stat` per file,
//! no watcher thread or crate, and it sees editors that save by renaming
//! a new file into place as well as those that write in place.
#![forbid(unsafe_code)]

use std::path::PathBuf;
use std::time::SystemTime;

type Stamp = Option<(SystemTime, u64)>;

fn stamp(p: &PathBuf) -> Stamp {
    let m = std::fs::metadata(p).ok()?;
    Some((m.modified().ok()?, m.len()))
}

pub struct Watch {
    files: Vec<(PathBuf, Stamp)>,
}

impl Watch {
    pub fn new(files: Vec<PathBuf>) -> Watch {
        Watch {
            files: files.into_iter().map(|p| (p.clone(), stamp(&p))).collect(),
        }
    }

    /// Watches `files` too (the GLSL files a reloaded style names).
    pub fn add(&mut self, files: Vec<PathBuf>) {
        for p in files {
            if !self.files.iter().any(|(f, _)| *f == p) {
                let s = stamp(&p);
                self.files.push((p, s));
            }
        }
    }

    /// The newest modification time among files that changed since the
    /// last call (a file that vanished, mid-save, waits for its return).
    pub fn changed(&mut self) -> Option<SystemTime> {
        let mut newest = None;
        for (p, old) in &mut self.files {
            let now = stamp(p);
            if now.is_some() && now != *old {
                *old = now;
                let t = now.map(|s| s.0);
                newest = newest.max(t);
            }
        }
        newest
    }
}
