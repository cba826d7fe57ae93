//! The mesh approach on the same geometry: manifold3d's boolean of the
//! tree, then Embree's ray casting of the result, run by
//! `tests/oracle/mesh_raycast.py` (one Python process per scene), its
//! casts interleaved with the caller's own measurement.

use std::io::{BufRead as _, BufReader, Write as _};
use std::path::Path;
use std::process::{Command, Stdio};

use serde_json::{Value, json};

use crate::bench::BenchCamera;
use crate::error::{Error, Result};

const SCRIPT: &str = include_str!("../../../tests/oracle/mesh_raycast.py");
const ORACLE: &str = include_str!("../../../tests/oracle/manifold_oracle.py");

/// What the mesh approach gave on one scene.
#[derive(Clone, Debug)]
pub struct MeshRun {
    /// Triangles of the boolean's result.
    pub triangles: u64,
    /// Its volume.
    pub volume: f64,
    /// Primary rays cast, and how many hit.
    pub rays: u64,
    /// Rays that hit.
    pub hits: u64,
    /// Wall and CPU seconds of the boolean.
    pub boolean: (f64, f64),
    /// … of the mesh copy and the BVH build.
    pub build: (f64, f64),
    /// … of the ray casting.
    pub cast: (f64, f64),
    /// The library versions, `manifold3d X, embreex Y`.
    pub versions: String,
}

impl MeshRun {
    /// Boolean, build and cast: the time to the first image.
    #[must_use]
    pub fn first_image(&self) -> f64 {
        self.boolean.0 + self.build.0 + self.cast.0
    }
}

/// Whether python3 with manifold3d, embreex and numpy runs here; `Err`
/// says why not.
pub fn available() -> std::result::Result<(), String> {
    let out = Command::new("python3")
        .args(["-c", "import manifold3d, embreex, numpy"])
        .output()
        .map_err(|e| format!("python3 does not run ({e})"))?;
    if out.status.success() {
        Ok(())
    } else {
        let err = String::from_utf8_lossy(&out.stderr);
        let last = err.lines().rev().find(|l| !l.trim().is_empty()).unwrap_or("an import fails");
        Err(format!("python3 cannot import manifold3d, embreex and numpy ({})", last.trim()))
    }
}

/// Runs the mesh approach on `tree` (see `bench::volume::oracle_tree`)
/// with `segments` circular segments, casting the primary rays of `camera`
/// at `size` (width, height) `runs` times and keeping the best cast. Each
/// cast alternates with a call of `beside`, the order flipping every round
/// (`beside` first in the second, fourth, …), so that what `beside` times
/// runs through the same spells of the machine's speed as the casts.
/// `beside` is not called when the scene fails in the script. The scripts
/// are written into `dir`.
///
/// # Errors
/// If the scripts cannot be written, Python fails, or its answer is not
/// what the script promises; `Ok(Err(message))` when the script ran but
/// this scene failed in it (for example out of memory).
#[allow(clippy::too_many_arguments)]
pub fn run(
    dir: &Path,
    name: &str,
    tree: Value,
    camera: &BenchCamera,
    (w, h): (u32, u32),
    segments: u32,
    runs: u32,
    mut beside: impl FnMut(),
) -> Result<std::result::Result<MeshRun, String>> {
    let io = |p: &Path| {
        let p = p.to_path_buf();
        move |e| Error::Io { path: p, source: e }
    };
    let script = dir.join("mesh_raycast.py");
    let oracle = dir.join("manifold_oracle.py");
    std::fs::write(&script, SCRIPT).map_err(io(&script))?;
    std::fs::write(&oracle, ORACLE).map_err(io(&oracle))?;
    let request = json!({
        "segments": segments,
        "runs": runs,
        "cases": [{
            "name": name,
            "tree": tree,
            "camera": {
                "eye": camera.eye.to_array(),
                "look_at": camera.look_at.to_array(),
                "up": camera.up.to_array(),
                "hfov": camera.hfov_deg,
            },
            "width": w,
            "height": h,
        }],
    });
    let fail = |m: String| Error::Usage(format!("the mesh approach ({}): {m}", script.display()));
    // Its stderr goes to a file: a pipe nobody reads could fill and stall it.
    let err_path = dir.join("mesh_raycast.stderr");
    let err_file = std::fs::File::create(&err_path).map_err(io(&err_path))?;
    let mut child = Command::new("python3")
        .arg(&script)
        .arg("--interleave")
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(err_file)
        .spawn()
        .map_err(|e| fail(format!("cannot start python3: {e}")))?;
    let talk = (child.stdin.take(), child.stdout.take().map(BufReader::new));
    let (Some(mut stdin), Some(mut stdout)) = talk else {
        return Err(fail("python3's stdin and stdout are not piped".into()));
    };
    // A broken exchange ends with the script's own account of why, when it
    // has one (it died, or refused a line).
    let broken = |what: String, child: &mut std::process::Child| {
        let status = child.wait().map_or_else(|e| e.to_string(), |s| s.to_string());
        let err = std::fs::read_to_string(&err_path).unwrap_or_default();
        fail(format!("{what} (python3: {status}): {}", super::process::tail(&err, 5)))
    };
    let line = |stdout: &mut BufReader<std::process::ChildStdout>| -> std::result::Result<Value, String> {
        let mut text = String::new();
        match stdout.read_line(&mut text) {
            Ok(0) => Err("its output ended".to_owned()),
            Ok(_) => {
                serde_json::from_str(&text).map_err(|e| format!("a line of its output is not JSON ({e})"))
            }
            Err(e) => Err(format!("reading its output: {e}")),
        }
    };
    let say = |stdin: &mut std::process::ChildStdin, text: &str| -> std::result::Result<(), String> {
        writeln!(stdin, "{text}").and_then(|()| stdin.flush()).map_err(|e| format!("writing to it: {e}"))
    };
    let exchange = (|| -> std::result::Result<Value, String> {
        say(&mut stdin, &request.to_string())?;
        let first = line(&mut stdout)?;
        if first.get("ready") != Some(&Value::Bool(true)) {
            // The scene failed before it was built: that is the answer.
            return Ok(first);
        }
        for round in 0..runs.max(1) {
            let beside_first = round % 2 == 1;
            if beside_first {
                beside();
            }
            say(&mut stdin, "cast")?;
            let cast = line(&mut stdout)?;
            if cast.get("cast_s").and_then(Value::as_f64).is_none() {
                return Err(format!("it answered `cast` with {cast}"));
            }
            if !beside_first {
                beside();
            }
        }
        say(&mut stdin, "done")?;
        line(&mut stdout)
    })();
    drop(stdin);
    let answer = match exchange {
        Ok(answer) => answer,
        Err(what) => return Err(broken(what, &mut child)),
    };
    let status = child.wait().map_err(|e| fail(e.to_string()))?;
    if !status.success() {
        return Err(broken(format!("it exited with {status}"), &mut child));
    }
    parse_answer(&answer).map_err(fail)
}

/// The one result of the script's answer.
fn parse_answer(answer: &Value) -> std::result::Result<std::result::Result<MeshRun, String>, String> {
    let r = answer.pointer("/results/0").ok_or("its answer has no result")?;
    if let Some(e) = r.get("error").and_then(Value::as_str) {
        return Ok(Err(e.to_owned()));
    }
    let f = |k: &str| {
        r.get(k)
            .and_then(Value::as_f64)
            .filter(|v| v.is_finite())
            .ok_or(format!("its answer has no valid `{k}`"))
    };
    let n = |k: &str| r.get(k).and_then(Value::as_u64).ok_or(format!("its answer has no valid `{k}`"));
    let version = |k: &str| answer.get(k).and_then(Value::as_str).unwrap_or("(unknown version)").to_owned();
    Ok(Ok(MeshRun {
        triangles: n("triangles")?,
        volume: f("volume")?,
        rays: n("rays")?,
        hits: n("hits")?,
        boolean: (f("boolean_s")?, f("boolean_cpu_s")?),
        build: (f("build_s")?, f("build_cpu_s")?),
        cast: (f("cast_s")?, f("cast_cpu_s")?),
        versions: format!("manifold3d {}, embreex {}", version("manifold3d"), version("embreex")),
    }))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_the_scripts_answer() {
        let answer: Value = serde_json::from_str(
            r#"{"manifold3d": "4.0.0", "embreex": "4.4.0", "segments": 64, "results": [{"name": "s",
            "triangles": 12, "volume": 4.5, "rays": 100, "hits": 40, "boolean_s": 1.0, "boolean_cpu_s": 1.5,
            "build_s": 0.25, "build_cpu_s": 0.25, "cast_s": 0.5, "cast_cpu_s": 0.5}]}"#,
        )
        .expect("json");
        let run = parse_answer(&answer).expect("well formed").expect("no error");
        assert_eq!((run.triangles, run.rays, run.hits), (12, 100, 40));
        assert_eq!(run.first_image(), 1.75);
        assert_eq!(run.versions, "manifold3d 4.0.0, embreex 4.4.0");
        let failed: Value =
            serde_json::from_str(r#"{"results": [{"name": "s", "error": "MemoryError: "}]}"#).unwrap();
        assert_eq!(parse_answer(&failed).expect("well formed").unwrap_err(), "MemoryError: ");
        let bad: Value = serde_json::from_str(r#"{"results": [{"name": "s", "triangles": 1}]}"#).unwrap();
        assert!(parse_answer(&bad).unwrap_err().contains("volume"));
        assert!(parse_answer(&json!({})).is_err());
    }
}
