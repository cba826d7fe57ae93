//! Helpers shared by the renderer's tests (`tests/render.rs` and
//! `tests/render_cli.rs`) and the bad-input tests: a temporary directory,
//! running the `raycsg` command in it, and PNG readers.

// Each test crate uses a different subset of these helpers.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};

/// A fresh directory for one test, removed when the test ends.
pub struct Dir(pub PathBuf);

impl Dir {
    /// A new empty directory named after the test crate and `test`.
    #[must_use]
    pub fn new(krate: &str, test: &str) -> Self {
        let dir = std::env::temp_dir().join(format!("raycsg-{krate}-{}-{test}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).expect("create the test directory");
        Self(dir)
    }

    /// The path of `name` in the directory.
    #[must_use]
    pub fn path(&self, name: &str) -> PathBuf {
        self.0.join(name)
    }

    /// Writes `name` in the directory; returns `name` (commands run there).
    pub fn write(&self, name: &str, bytes: impl AsRef<[u8]>) -> String {
        std::fs::write(self.path(name), bytes).expect("write a test file");
        name.to_owned()
    }

    /// The names of the directory's entries, sorted.
    #[must_use]
    pub fn entries(&self) -> Vec<String> {
        let mut names: Vec<String> = std::fs::read_dir(&self.0)
            .expect("list the test directory")
            .map(|e| e.expect("a directory entry").file_name().to_string_lossy().into_owned())
            .collect();
        names.sort();
        names
    }
}

impl Drop for Dir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// Runs the binary in `dir` with `args` and no standard input.
pub fn run(dir: &Dir, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_raycsg"))
        .args(args)
        .current_dir(&dir.0)
        .stdin(Stdio::null())
        .output()
        .expect("run raycsg")
}

fn text(bytes: &[u8]) -> String {
    String::from_utf8(bytes.to_vec()).expect("UTF-8 output")
}

/// Runs a command that must succeed, without a panic; returns its standard
/// output.
#[track_caller]
pub fn ok(dir: &Dir, args: &[&str]) -> String {
    let out = run(dir, args);
    let (stdout, stderr) = (text(&out.stdout), text(&out.stderr));
    assert!(out.status.success(), "raycsg {args:?} failed ({}):\n{stderr}", out.status);
    assert!(!stderr.contains("panicked"), "raycsg {args:?} panicked:\n{stderr}");
    stdout
}

/// Runs a command that must fail with exit code `code` and an `error:`
/// message, never a panic or a stack overflow, and (for bad input, code 1)
/// print nothing first; returns its standard error.
#[track_caller]
pub fn fails_with(dir: &Dir, code: i32, args: &[&str]) -> String {
    let out = run(dir, args);
    let (stdout, stderr) = (text(&out.stdout), text(&out.stderr));
    assert_eq!(out.status.code(), Some(code), "raycsg {args:?}: stdout {stdout:?}, stderr {stderr:?}");
    assert!(
        !stderr.contains("panicked") && !stderr.contains("stack overflow"),
        "raycsg {args:?} crashed:\n{stderr}"
    );
    assert!(stderr.starts_with("error: "), "raycsg {args:?} failed without an `error:` message: {stderr:?}");
    if code == 1 {
        assert_eq!(stdout, "", "raycsg {args:?} printed before failing");
    }
    stderr
}

/// Asserts that `stderr` holds every one of `want`.
#[track_caller]
pub fn says(stderr: &str, want: &[&str]) {
    for w in want {
        assert!(stderr.contains(w), "expected {w:?} in the message {stderr:?}");
    }
}

/// An 8-bit RGB PNG, decoded.
#[track_caller]
#[must_use]
pub fn read_rgb8(path: &Path) -> image::RgbImage {
    let img = image::open(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    assert_eq!(img.color(), image::ColorType::Rgb8, "{}: not 8-bit RGB", path.display());
    img.into_rgb8()
}

/// The sRGB encoding inverted: an 8-bit channel to linear, from the
/// standard's definition (IEC 61966-2-1).
#[must_use]
pub fn srgb8_to_linear(v: u8) -> f64 {
    let c = f64::from(v) / 255.0;
    if c <= 0.040_45 { c / 12.92 } else { ((c + 0.055) / 1.055).powf(2.4) }
}
