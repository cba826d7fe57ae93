//! The mesh approach on the same geometry: manifold3d's boolean of the
//! tree, then Embree's ray casting of the result, run by
//! `tests/oracle/mesh_raycast.py` (one Python process per scene).

use std::io::Write as _;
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
/// at `size` (width, height; the best of `runs` casts). The scripts are written into `dir`.
///
/// # Errors
/// If the scripts cannot be written, Python fails, or its answer is not
/// what the script promises; `Ok(Err(message))` when the script ran but
/// this scene failed in it (for example out of memory).
pub fn run(
    dir: &Path,
    name: &str,
    tree: Value,
    camera: &BenchCamera,
    (w, h): (u32, u32),
    segments: u32,
    runs: u32,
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
    let mut child = Command::new("python3")
        .arg(&script)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .map_err(|e| fail(format!("cannot start python3: {e}")))?;
    if let Some(mut stdin) = child.stdin.take() {
        stdin.write_all(request.to_string().as_bytes()).map_err(|e| fail(e.to_string()))?;
    }
    let out = child.wait_with_output().map_err(|e| fail(e.to_string()))?;
    let answer: Option<Value> = serde_json::from_str(String::from_utf8_lossy(&out.stdout).trim()).ok();
    let Some(answer) = answer.filter(|_| out.status.success()) else {
        let err = String::from_utf8_lossy(&out.stderr);
        return Err(fail(format!("python3 failed ({}): {}", out.status, super::process::tail(&err, 5))));
    };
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
