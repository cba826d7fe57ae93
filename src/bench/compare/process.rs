//! One renderer process, timed from spawn to exit with a cap, and the
//! parsers of what each renderer reports about its own trace.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use serde_json::Value;

use crate::error::{Error, Result};

/// How often a running process is polled for its exit: short beside the
/// shortest process timed (about 50 ms), long enough to cost no CPU worth
/// counting.
const POLL: Duration = Duration::from_micros(500);

/// One finished run of a renderer.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Timing {
    /// Wall seconds of the whole process, spawn to exit.
    pub wall: f64,
    /// The renderer's own trace seconds.
    pub trace: f64,
}

/// What running a process gave.
#[derive(Debug)]
pub enum Ran {
    /// It exited by itself: its wall seconds, stdout and stderr.
    Exited { wall: f64, stdout: String, stderr: String },
    /// It ran past the cap and was killed.
    OverCap,
}

/// Runs `cmd` with its output going to files in `dir` (named after `tag`),
/// killing it after `cap`.
///
/// # Errors
/// If it cannot start, or exits with a failure (the error quotes the end
/// of its stderr).
pub fn run_capped(cmd: &mut Command, dir: &Path, tag: &str, cap: Duration) -> Result<Ran> {
    let out_path = dir.join(format!("{tag}.stdout"));
    let err_path = dir.join(format!("{tag}.stderr"));
    let io = |p: &PathBuf| {
        let p = p.clone();
        move |e| Error::Io { path: p, source: e }
    };
    let stdout = std::fs::File::create(&out_path).map_err(io(&out_path))?;
    let stderr = std::fs::File::create(&err_path).map_err(io(&err_path))?;
    let program = cmd.get_program().to_string_lossy().into_owned();
    let start = Instant::now();
    let mut child = cmd
        .stdin(Stdio::null())
        .stdout(stdout)
        .stderr(stderr)
        .spawn()
        .map_err(|e| Error::Usage(format!("cannot start {program}: {e}")))?;
    let status = loop {
        if let Some(status) =
            child.try_wait().map_err(|e| Error::Usage(format!("waiting for {program}: {e}")))?
        {
            break status;
        }
        if start.elapsed() > cap {
            let _ = child.kill();
            let _ = child.wait();
            return Ok(Ran::OverCap);
        }
        std::thread::sleep(POLL);
    };
    let wall = start.elapsed().as_secs_f64();
    let stdout = std::fs::read_to_string(&out_path).map_err(io(&out_path))?;
    let stderr = std::fs::read_to_string(&err_path).map_err(io(&err_path))?;
    if !status.success() {
        return Err(Error::Usage(format!("{} failed ({status}):\n{}", command_line(cmd), tail(&stderr, 20))));
    }
    Ok(Ran::Exited { wall, stdout, stderr })
}

/// The command as one line, for messages.
#[must_use]
pub fn command_line(cmd: &Command) -> String {
    std::iter::once(cmd.get_program())
        .chain(cmd.get_args())
        .map(|a| a.to_string_lossy().into_owned())
        .collect::<Vec<_>>()
        .join(" ")
}

/// The last `n` non-blank lines of `text`.
#[must_use]
pub fn tail(text: &str, n: usize) -> String {
    let lines: Vec<&str> = text.lines().filter(|l| !l.trim().is_empty()).collect();
    lines[lines.len().saturating_sub(n)..].join("\n")
}

/// The trace seconds POV-Ray 3.7 prints among its statistics on stderr:
/// the number in parentheses of the line
/// `  Trace Time:       0 hours  0 minutes  0 seconds (0.172 seconds)`.
#[must_use]
pub fn pov_trace_seconds(stderr: &str) -> Option<f64> {
    let line = stderr.lines().map(str::trim_start).find(|l| l.starts_with("Trace Time:"))?;
    let inner = &line[line.rfind('(')? + 1..];
    let number = inner.trim_end().strip_suffix(')')?.trim_end().strip_suffix("seconds")?.trim();
    number.parse::<f64>().ok().filter(|s| s.is_finite() && *s >= 0.0)
}

/// What `raycsg render --stats --json` says of its own run.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RenderStats {
    /// `stages.trace`: seconds tracing.
    pub trace: f64,
    /// `rays.camera`: camera rays traced.
    pub camera_rays: u64,
}

/// Reads the JSON object of `raycsg render --stats --json` from its stdout
/// (the last line that is an object).
///
/// # Errors
/// If there is no such line, or it lacks `stages.trace` or `rays.camera`.
pub fn raycsg_stats(stdout: &str) -> std::result::Result<RenderStats, String> {
    let line = stdout
        .lines()
        .rev()
        .map(str::trim)
        .find(|l| l.starts_with('{'))
        .ok_or_else(|| format!("no JSON object in raycsg's output: {:?}", tail(stdout, 3)))?;
    let v: Value = serde_json::from_str(line).map_err(|e| format!("raycsg's JSON does not parse: {e}"))?;
    let trace = v
        .pointer("/stages/trace")
        .and_then(Value::as_f64)
        .filter(|t| t.is_finite() && *t >= 0.0)
        .ok_or("raycsg's JSON has no valid stages.trace")?;
    let camera_rays =
        v.pointer("/rays/camera").and_then(Value::as_u64).ok_or("raycsg's JSON has no rays.camera")?;
    Ok(RenderStats { trace, camera_rays })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_povray_trace_time() {
        let stderr = "\
----------------------------------------------------------------------------
Render Time:
  Photon Time:      No photons
  Radiosity Time:   No radiosity
  Trace Time:       0 hours  0 minutes  0 seconds (0.172 seconds)
              using 1 thread(s) with 0.170 CPU-seconds total
POV-Ray finished
";
        assert_eq!(pov_trace_seconds(stderr), Some(0.172));
        let long = "  Trace Time:       0 hours  5 minutes 12 seconds (312.045 seconds)\n";
        assert_eq!(pov_trace_seconds(long), Some(312.045));
    }

    #[test]
    fn refuses_povray_output_without_a_trace_time() {
        assert_eq!(pov_trace_seconds(""), None);
        assert_eq!(pov_trace_seconds("  Parse Time:  0 hours 0 minutes 0 seconds (0.01 seconds)\n"), None);
        assert_eq!(pov_trace_seconds("  Trace Time:       0 hours  0 minutes  0 seconds\n"), None);
        assert_eq!(pov_trace_seconds("  Trace Time:  (x seconds)\n"), None);
        assert_eq!(pov_trace_seconds("  Trace Time:  (-1 seconds)\n"), None);
    }

    #[test]
    fn reads_raycsg_stats() {
        let out = r#"{"camera_rays_per_second":1551135.2,"rays":{"camera":3072,"reflection":0,"refraction":0,"shadow":3049},"stages":{"build":0.0001,"load":0.0012,"trace":0.00198,"write":0.0011},"threads":1}"#;
        assert_eq!(raycsg_stats(out), Ok(RenderStats { trace: 0.00198, camera_rays: 3072 }));
        // Lines around the object are skipped; the last object counts.
        let noisy =
            format!("rendering...\n{{\"rays\":{{\"camera\":1}},\"stages\":{{\"trace\":9}}}}\n{out}\n");
        assert_eq!(raycsg_stats(&noisy).map(|s| s.camera_rays), Ok(3072));
    }

    #[test]
    fn refuses_bad_raycsg_stats() {
        assert!(raycsg_stats("").is_err());
        assert!(raycsg_stats("{not json").is_err());
        assert!(raycsg_stats(r#"{"rays":{"camera":4}}"#).unwrap_err().contains("stages.trace"));
        assert!(raycsg_stats(r#"{"stages":{"trace":0.1}}"#).unwrap_err().contains("rays.camera"));
        assert!(raycsg_stats(r#"{"rays":{"camera":4},"stages":{"trace":-1}}"#).is_err());
    }
}
