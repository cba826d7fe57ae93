//! The Volume section: the kernel's ray integration over exact spans
//! against manifold3d's meshes, on models whose volume is known in closed
//! form.

use std::f64::consts::PI;
use std::io::Write;
use std::process::{Command, Stdio};

use serde_json::{Value, json};

use crate::bench::accuracy::{fit, progress, secs, sig, table};
use crate::bench::report::{Plot, Section, Series};
use crate::csg::Solid;
use crate::error::{Error, Result};
use crate::load::{Format, parse_model};
use crate::model::{BoolOp, Model, NodeKind, Primitive};

/// A model with a closed-form volume.
struct Case {
    name: &'static str,
    /// Its OpenSCAD source.
    scad: &'static str,
    /// The closed form, in words.
    formula: &'static str,
    volume: f64,
}

fn cases() -> Vec<Case> {
    // Napkin ring: the sphere of radius 1 less the coaxial cylinder of
    // radius 0.6; its height is h = 2√(1 − 0.36) = 1.6.
    let h: f64 = 1.6;
    vec![
        Case {
            name: "napkin ring",
            scad: "difference() { sphere(r = 1); cylinder(r = 0.6, h = 4, center = true); }",
            formula: "π h³ / 6, h = 2 √(R² − a²) = 1.6",
            volume: PI * h.powi(3) / 6.0,
        },
        Case {
            name: "Steinmetz solid",
            scad: "intersection() { rotate([90, 0, 0]) cylinder(r = 1, h = 4, center = true); \
                   rotate([0, 90, 0]) cylinder(r = 1, h = 4, center = true); }",
            formula: "16 r³ / 3, r = 1",
            volume: 16.0 / 3.0,
        },
        Case {
            name: "box minus sphere",
            scad: "difference() { cube(2, center = true); sphere(r = 0.8); }",
            formula: "8 − 4π r³ / 3, r = 0.8",
            volume: 8.0 - 4.0 * PI * 0.8f64.powi(3) / 3.0,
        },
    ]
}

/// The script that measures manifold3d, and the oracle module it imports.
const SCRIPT: &str = include_str!("../../tests/oracle/accuracy_manifold.py");
const ORACLE: &str = include_str!("../../tests/oracle/manifold_oracle.py");

/// One kernel measurement.
struct KernelRow {
    case: usize,
    rel_tol: f64,
    rays: u64,
    seconds: f64,
    volume: f64,
    bound: f64,
}

/// One manifold3d measurement.
struct MeshRow {
    case: usize,
    segments: u64,
    triangles: u64,
    primitives: f64,
    boolean: f64,
    volume_s: f64,
    volume: f64,
}

impl MeshRow {
    fn seconds(&self) -> f64 {
        self.primitives + self.boolean + self.volume_s
    }
}

/// The relative error, floored at one ulp of the exact value so that a
/// log axis can show it.
fn rel_err(v: f64, exact: f64) -> f64 {
    ((v - exact).abs() / exact).max(f64::EPSILON / 2.0)
}

/// Measures the section.
///
/// # Errors
/// If a model does not build or manifold3d cannot be run.
pub fn section(quick: bool) -> Result<Section> {
    let all = cases();
    let cases: Vec<&Case> = if quick { all.iter().take(1).collect() } else { all.iter().collect() };
    let tols: &[f64] = if quick { &[1e-2, 1e-3] } else { &[1e-2, 1e-3, 1e-4, 1e-5, 1e-6, 1e-7, 1e-8, 1e-9] };
    let segments: &[u64] = if quick { &[16, 32] } else { &[16, 32, 64, 128, 256, 512, 1024] };
    let runs = if quick { 1 } else { 3 };

    let mut models = Vec::new();
    for c in &cases {
        models.push(parse_model(c.name, c.scad, Format::Scad)?);
    }
    // manifold3d first, while the machine is as quiet as it will be for the kernel.
    let request = json!({
        "models": cases.iter().zip(&models).map(|(c, m)| Ok(json!({"name": c.name, "tree": oracle_tree(m)?})))
            .collect::<Result<Vec<Value>>>()?,
        "segments": segments,
        "runs": runs,
    });
    progress("volume: manifold3d meshes");
    let (version, mesh) = run_manifold(&request, &cases)?;

    let mut kernel = Vec::new();
    for (i, m) in models.iter().enumerate() {
        let solid = Solid::build(m)?;
        for &t in tols {
            let v = solid.volume(t);
            progress(&format!("volume: kernel, {} at {t:e}: {}", cases[i].name, secs(v.seconds)));
            kernel.push(KernelRow {
                case: i,
                rel_tol: t,
                rays: v.rays,
                seconds: v.seconds,
                volume: v.volume,
                bound: v.error_bound,
            });
        }
    }
    Ok(assemble(&cases, &kernel, &mesh, &version, runs))
}

fn assemble(cases: &[&Case], kernel: &[KernelRow], mesh: &[MeshRow], version: &str, runs: usize) -> Section {
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let mut t = String::new();
    t += "Models whose volume is known in closed form, measured two ways:\n\n\
          - **kernel**: `Solid::volume(rel_tol)` (the `volume` command), which integrates the exact \
          span lengths of rays along z and stops when its error bound meets `rel_tol`; on all cores \
          (rayon), one run each. *Rays* counts every ray cast.\n\
          - **manifold3d** ";
    t += &format!(
        "{version}: the same tree built from meshes with N circular segments per curved primitive \
         (`tests/oracle/accuracy_manifold.py`), timed with `time.perf_counter`, the best of {runs} runs: \
         building the primitives' meshes, the boolean (forced, since manifold3d evaluates lazily), \
         and the volume of the result. Its time below is the sum of the three.\n\n"
    );
    t += "Errors are relative, |V − V_exact| / V_exact, against the closed form (an error below \
          one ulp is shown as half an ulp, 1.1e-16, so that the log axes can show it). \
          *Digits* is −log10 of the relative error.\n\n";
    t += &table(
        &["model", "OpenSCAD", "exact volume"],
        &cases
            .iter()
            .map(|c| {
                vec![
                    c.name.to_owned(),
                    format!("`{}`", c.scad),
                    format!("{} = {}", c.formula, sig(c.volume, 12)),
                ]
            })
            .collect::<Vec<_>>(),
    );

    t += &format!("\n### Kernel: ray integration over exact spans ({cores} threads)\n\n");
    let rows: Vec<Vec<String>> = kernel
        .iter()
        .map(|r| {
            let c = cases[r.case];
            let err = rel_err(r.volume, c.volume);
            let bound = r.bound / c.volume;
            vec![
                c.name.to_owned(),
                format!("{:.0e}", r.rel_tol),
                r.rays.to_string(),
                secs(r.seconds),
                sig(r.volume, 15),
                sig(bound, 2),
                sig(err, 2),
                if (r.volume - c.volume).abs() <= r.bound { "yes".into() } else { "**no**".into() },
            ]
        })
        .collect();
    t += &table(
        &["model", "rel_tol", "rays", "time", "volume", "bound (rel)", "actual error (rel)", "within bound"],
        &rows,
    );

    t += "\n### manifold3d: meshes at N segments\n\n";
    let rows: Vec<Vec<String>> = mesh
        .iter()
        .map(|r| {
            let c = cases[r.case];
            vec![
                c.name.to_owned(),
                r.segments.to_string(),
                r.triangles.to_string(),
                secs(r.primitives),
                secs(r.boolean),
                secs(r.volume_s),
                secs(r.seconds()),
                sig(r.volume, 12),
                sig(rel_err(r.volume, c.volume), 2),
            ]
        })
        .collect();
    t += &table(
        &["model", "N", "triangles", "primitives", "boolean", "volume", "total", "volume", "error (rel)"],
        &rows,
    );

    // The cost of a digit: the slope of log10(seconds) against digits.
    t += "\nIn the plots the points of each model are joined in the order of `rel_tol` (1e-2 first), \
          so a line that turns back means a tighter tolerance that took fewer rays.\n";
    t += "\n### What a further digit costs\n\n\
          For each approach and model, a least-squares line through (digits, log10 seconds) over \
          the measured points; its slope b says each further digit multiplies the time by 10^b. \
          *Seconds per digit* is the slope of seconds against digits over the same points (how \
          many seconds one more digit adds, on average over the range). The kernel's digits are \
          those it achieved, not those it was asked for: it often exceeds its target by far.\n\n";
    let mut rows = Vec::new();
    let mut slopes: Vec<(&str, f64)> = Vec::new();
    for (i, c) in cases.iter().enumerate() {
        let k: Vec<(f64, f64)> = kernel
            .iter()
            .filter(|r| r.case == i)
            .map(|r| (-rel_err(r.volume, c.volume).log10(), r.seconds))
            .collect();
        let m: Vec<(f64, f64)> = mesh
            .iter()
            .filter(|r| r.case == i)
            .map(|r| (-rel_err(r.volume, c.volume).log10(), r.seconds()))
            .collect();
        for (name, pts) in [("kernel", k), ("manifold3d", m)] {
            let (row, b) = digit_row(c.name, name, &pts);
            rows.push(row);
            slopes.extend(b.map(|b| (name, b)));
        }
    }
    t += &table(
        &[
            "model",
            "approach",
            "digits reached",
            "time range",
            "time × per digit (10^b)",
            "seconds per digit",
        ],
        &rows,
    );
    let slopes = |approach: &str| -> Vec<f64> {
        slopes.iter().filter(|(a, _)| *a == approach).map(|(_, b)| *b).collect()
    };
    let range = |v: &[f64]| {
        let (a, b) = v.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| (a.min(x), b.max(x)));
        if v.is_empty() { "n/a".to_owned() } else { format!("{a:.2} to {b:.2}") }
    };
    t += &format!(
        "\nMeasured slopes b: kernel {}, manifold3d {}. What to expect: a mesh's volume error falls \
         as 1/N² while its triangles (and so its time, once meshing dominates) grow as N² on a \
         sphere, so b near 1 (ten times the time per digit), and as N on the Steinmetz solid, whose \
         cylinders are strips of N facets, so b near 1/2; the kernel refines where its error estimate says, with \
         tanh-sinh quadrature that converges double-exponentially on each smooth piece, and its time \
         is dominated by a floor of rays it casts at any tolerance (every piece gets a few levels), \
         so b well below 1. The mesh's digits also stop at the largest N measured.\n",
        range(&slopes("kernel")),
        range(&slopes("manifold3d"))
    );

    let mut rays = Plot {
        file: "volume-error-vs-rays".into(),
        title: "Kernel volume: actual relative error against rays".into(),
        x_label: "rays cast".into(),
        y_label: "relative error".into(),
        log_x: true,
        log_y: true,
        series: Vec::new(),
    };
    let mut bounds = Plot {
        file: "volume-bound-vs-rays".into(),
        title: "Kernel volume: reported error bound against rays".into(),
        x_label: "rays cast".into(),
        y_label: "error bound (relative)".into(),
        log_x: true,
        log_y: true,
        series: Vec::new(),
    };
    let mut time = Plot {
        file: "volume-error-vs-seconds".into(),
        title: "Volume: relative error against seconds".into(),
        x_label: "seconds".into(),
        y_label: "relative error".into(),
        log_x: true,
        log_y: true,
        series: Vec::new(),
    };
    for (i, c) in cases.iter().enumerate() {
        let ks: Vec<&KernelRow> = kernel.iter().filter(|r| r.case == i).collect();
        rays.series.push(Series {
            name: c.name.to_owned(),
            points: ks.iter().map(|r| (r.rays as f64, rel_err(r.volume, c.volume))).collect(),
        });
        bounds.series.push(Series {
            name: c.name.to_owned(),
            points: ks.iter().map(|r| (r.rays as f64, r.bound / c.volume)).collect(),
        });
        time.series.push(Series {
            name: format!("kernel, {}", c.name),
            points: ks.iter().map(|r| (r.seconds, rel_err(r.volume, c.volume))).collect(),
        });
    }
    for (i, c) in cases.iter().enumerate() {
        time.series.push(Series {
            name: format!("manifold3d, {}", c.name),
            points: mesh
                .iter()
                .filter(|r| r.case == i)
                .map(|r| (r.seconds(), rel_err(r.volume, c.volume)))
                .collect(),
        });
    }
    Section { title: "Volume".into(), text: t, plots: vec![rays, bounds, time] }
}

/// A row of the cost-of-a-digit table, and the slope b of log10(seconds) against digits.
fn digit_row(model: &str, approach: &str, pts: &[(f64, f64)]) -> (Vec<String>, Option<f64>) {
    let (d0, d1) = pts.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| (a.min(p.0), b.max(p.0)));
    let (s0, s1) = pts.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| (a.min(p.1), b.max(p.1)));
    let logs: Vec<(f64, f64)> = pts.iter().filter(|p| p.1 > 0.0).map(|p| (p.0, p.1.log10())).collect();
    let b = fit(&logs).map(|(_, b)| b);
    let ratio = b.map_or_else(|| "n/a".into(), |b| format!("× {} (b = {:.2})", sig(10f64.powf(b), 3), b));
    let per =
        fit(pts).map_or_else(|| "n/a".into(), |(_, b)| secs(b.abs()) + if b < 0.0 { " less" } else { "" });
    let row = vec![
        model.to_owned(),
        approach.to_owned(),
        format!("{d0:.1} to {d1:.1}"),
        format!("{} to {}", secs(s0), secs(s1)),
        ratio,
        per,
    ];
    (row, b)
}

/// Runs the manifold3d script on `request`: its version and rows.
fn run_manifold(request: &Value, cases: &[&Case]) -> Result<(String, Vec<MeshRow>)> {
    let fail = |m: String| {
        Error::Usage(format!(
            "the Volume section needs python3 with manifold3d (install it with `pip install manifold3d`): {m}"
        ))
    };
    let dir = std::env::temp_dir().join(format!("raycsg-accuracy-{}", std::process::id()));
    let io = |e: std::io::Error| Error::Io { path: dir.clone(), source: e };
    std::fs::create_dir_all(&dir).map_err(io)?;
    let result = (|| {
        std::fs::write(dir.join("accuracy_manifold.py"), SCRIPT).map_err(io)?;
        std::fs::write(dir.join("manifold_oracle.py"), ORACLE).map_err(io)?;
        let mut child = Command::new("python3")
            .arg(dir.join("accuracy_manifold.py"))
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .map_err(|e| fail(format!("cannot start python3: {e}")))?;
        if let Some(mut stdin) = child.stdin.take() {
            stdin.write_all(request.to_string().as_bytes()).map_err(|e| fail(e.to_string()))?;
        }
        let out = child.wait_with_output().map_err(|e| fail(e.to_string()))?;
        let stdout = String::from_utf8_lossy(&out.stdout);
        let answer: Option<Value> = serde_json::from_str(stdout.trim()).ok();
        if !out.status.success() || answer.is_none() {
            let stderr = String::from_utf8_lossy(&out.stderr);
            let why = answer
                .as_ref()
                .and_then(|a| a.get("error"))
                .and_then(Value::as_str)
                .map(str::to_owned)
                .unwrap_or_else(|| stderr.trim().to_owned());
            let last = why.lines().rev().find(|l| !l.trim().is_empty()).unwrap_or("no message").trim();
            return Err(fail(last.to_owned()));
        }
        Ok(answer.unwrap_or(Value::Null))
    })();
    let _ = std::fs::remove_dir_all(&dir);
    let answer = result?;
    let bad = |what: &str| fail(format!("its answer has no valid `{what}`"));
    let version = answer.get("manifold3d").and_then(Value::as_str).unwrap_or("(unknown version)").to_owned();
    let mut rows = Vec::new();
    for r in answer.get("results").and_then(Value::as_array).ok_or_else(|| bad("results"))? {
        let name = r.get("model").and_then(Value::as_str).ok_or_else(|| bad("model"))?;
        let case = cases.iter().position(|c| c.name == name).ok_or_else(|| bad("model"))?;
        let f = |k: &str| r.get(k).and_then(Value::as_f64).filter(|v| v.is_finite()).ok_or_else(|| bad(k));
        let n = |k: &str| r.get(k).and_then(Value::as_u64).ok_or_else(|| bad(k));
        rows.push(MeshRow {
            case,
            segments: n("segments")?,
            triangles: n("triangles")?,
            primitives: f("seconds_primitives")?,
            boolean: f("seconds_boolean")?,
            volume_s: f("seconds_volume")?,
            volume: f("volume")?,
        });
    }
    Ok((version, rows))
}

/// `model` as the oracle's JSON tree (see `tests/oracle/manifold_oracle.py`),
/// built without recursion.
///
/// # Errors
/// If the model is empty or holds a mesh leaf.
pub fn oracle_tree(model: &Model) -> Result<Value> {
    let root = model.root.ok_or_else(|| Error::Usage(format!("{} is empty", model.source)))?;
    let mut order = vec![root];
    let mut i = 0;
    while i < order.len() {
        order.extend_from_slice(&model.nodes[order[i]].children);
        i += 1;
    }
    let mut done: Vec<Option<Value>> = vec![None; model.nodes.len()];
    for &n in order.iter().rev() {
        let node = &model.nodes[n];
        let mut v = match &node.kind {
            NodeKind::Primitive(p) => match *p {
                Primitive::Sphere { r } => json!({"prim": "sphere", "r": r}),
                Primitive::Cuboid { min, max } => {
                    json!({"prim": "cuboid", "min": min.to_array(), "max": max.to_array()})
                }
                Primitive::Cylinder { r, z0, z1 } => json!({"prim": "cylinder", "r": r, "z0": z0, "z1": z1}),
                Primitive::Cone { r0, r1, z0, z1 } => {
                    json!({"prim": "cone", "r0": r0, "r1": r1, "z0": z0, "z1": z1})
                }
                Primitive::Mesh(_) | Primitive::Torus { .. } => {
                    let kind = p.kind_name();
                    return Err(Error::Usage(format!("{}: {kind} leaves have no oracle tree", model.source)));
                }
            },
            NodeKind::Bool(op) => {
                let kids: Vec<Value> = node.children.iter().filter_map(|&c| done[c].take()).collect();
                let op = match op {
                    BoolOp::Union => "union",
                    BoolOp::Intersection => "intersection",
                    BoolOp::Difference => "difference",
                };
                json!({"op": op, "children": kids})
            }
        };
        let a = node.parent_from_local;
        if a != glam::DAffine3::IDENTITY {
            let (m, t) = (a.matrix3, a.translation);
            let rows: Vec<f64> = (0..3).flat_map(|i| [m.x_axis[i], m.y_axis[i], m.z_axis[i], t[i]]).collect();
            v["matrix"] = json!(rows);
        }
        done[n] = Some(v);
    }
    done[root].take().ok_or_else(|| Error::Usage(format!("{}: the tree has no root", model.source)))
}
