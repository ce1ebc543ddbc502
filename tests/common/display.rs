//! A virtual X server (Xvfb) per test, for the window tests.
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// An Xvfb server for one test, killed when dropped.
pub struct Display {
    child: Child,
    pub name: String,
}

impl Drop for Display {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// A fresh display; `slot` keeps parallel tests of one binary apart.
pub fn xvfb(slot: u32) -> Display {
    let base = 300 + (std::process::id() % 200) * 8 + slot;
    for n in base..base + 400 {
        if Path::new(&format!("/tmp/.X11-unix/X{n}")).exists()
            || Path::new(&format!("/tmp/.X{n}-lock")).exists()
        {
            continue;
        }
        let child = Command::new("Xvfb")
            .arg(format!(":{n}"))
            .args(["-screen", "0", "1280x1024x24", "-nolisten", "tcp"])
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .expect("Xvfb is needed for the window tests (scripts/setup.sh installs xvfb)");
        let mut d = Display {
            child,
            name: format!(":{n}"),
        };
        let start = Instant::now();
        while start.elapsed() < Duration::from_secs(10) {
            if Path::new(&format!("/tmp/.X11-unix/X{n}")).exists() {
                // The socket may be another test's server that won the
                // race for this number; ours then exits on the lock soon.
                // Only a server still running after that is ours (else two
                // tests share one and the first to finish kills it).
                std::thread::sleep(Duration::from_millis(300));
                if let Ok(None) = d.child.try_wait() {
                    return d;
                }
                break;
            }
            if let Ok(Some(_)) = d.child.try_wait() {
                break; // lost a race for this number; try the next
            }
            std::thread::sleep(Duration::from_millis(50));
        }
        let _ = d.child.kill();
    }
    panic!("could not start Xvfb");
}
