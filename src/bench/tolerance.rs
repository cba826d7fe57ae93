//! The Tolerance section: how the answers on coincident surfaces change
//! with the relative model tolerance, and what it costs.
//!
//! Each case is built by [`Solid::build_with_tolerance`] at a range of
//! relative tolerances around [`REL_MODEL`], and asked three things whose
//! exact answers are known: the volume, the number of spans along rays
//! aimed through its interior (too many is a seam or a film, too few a lost
//! piece), and the class of points near its coincident surfaces.

use std::f64::consts::PI;
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use glam::{DAffine3, DMat3, DVec3};

use crate::bench::accuracy::{progress, secs, sig, table};
use crate::bench::report::{Plot, Section, Series};
use crate::csg::{Scratch, Solid};
use crate::error::{Error, Result};
use crate::load::{Format, parse_model};
use crate::query::Class;
use crate::ray::Ray;
use crate::rng::Rng;
use crate::tol::REL_MODEL;

/// The thin shell's thickness, relative to its radius.
const SHELL: f64 = 1e-6;
/// How far the far case is moved from the origin, along every axis.
const FAR: f64 = 1e6;

/// A coincident case, in its local frame; the world is `world_from_local` of it.
struct Case {
    name: &'static str,
    what: &'static str,
    scad: String,
    world_from_local: DAffine3,
    volume: f64,
    /// The scale volume errors are relative to (the volume, or A's for A − A).
    volume_scale: f64,
    /// Whether a local point is inside the exact solid.
    inside: fn(DVec3) -> bool,
    /// A random local point that rays are aimed through.
    target: fn(&mut Rng) -> DVec3,
    /// The spans every such ray must have.
    spans: usize,
    /// A random local point near a coincident surface, before its offset,
    /// and the surface's normal there.
    probe: fn(&mut Rng) -> (DVec3, DVec3),
}

/// `multmatrix(...)` of an affine map, numbers printed to round-trip.
fn mm(a: &DAffine3) -> String {
    let (m, t) = (a.matrix3, a.translation);
    let row = |i: usize| format!("[{:?}, {:?}, {:?}, {:?}]", m.x_axis[i], m.y_axis[i], m.z_axis[i], t[i]);
    format!("multmatrix([{}, {}, {}, [0, 0, 0, 1]])", row(0), row(1), row(2))
}

fn in_box(p: DVec3, lo: DVec3, hi: DVec3) -> bool {
    p.cmpgt(lo).all() && p.cmplt(hi).all()
}

/// A point on a random face of the unit cube, away from its edges, and the face's normal.
fn cube_face(r: &mut Rng) -> (DVec3, DVec3) {
    let face = (r.unit() * 6.0) as usize % 6;
    let (axis, side) = (face / 2, (face % 2) as f64);
    let mut p = DVec3::new(r.range(0.1, 0.9), r.range(0.1, 0.9), r.range(0.1, 0.9));
    p[axis] = side;
    let mut n = DVec3::ZERO;
    n[axis] = if side == 0.0 { -1.0 } else { 1.0 };
    (p, n)
}

fn cases() -> Vec<Case> {
    let axis = DVec3::new(1.0, 2.0, 3.0).normalize();
    let r37 = DAffine3::from_mat3(DMat3::from_axis_angle(axis, 37f64.to_radians()));
    // The same rotation composed from two: equal in exact arithmetic,
    // different in rounding, so the coincident faces differ by a few ulps.
    let (r20, r17) = (
        DAffine3::from_mat3(DMat3::from_axis_angle(axis, 20f64.to_radians())),
        DAffine3::from_mat3(DMat3::from_axis_angle(axis, 17f64.to_radians())),
    );
    let a = format!("{} cube(1);", mm(&r37));
    let a2 = |body: &str| format!("{} {} {body}", mm(&r20), mm(&r17));
    let far = DAffine3::from_translation(DVec3::splat(FAR));
    let shell_r = 1.0 - SHELL;
    vec![
        Case {
            name: "A − A",
            what: "a unit cube less itself, the second copy rotated by 20° then 17° instead of 37° at once",
            scad: format!("difference() {{ {a} {} }}", a2("cube(1);")),
            world_from_local: r37,
            volume: 0.0,
            volume_scale: 1.0,
            inside: |_| false,
            target: |r| DVec3::new(r.range(0.2, 0.8), r.range(0.2, 0.8), r.range(0.2, 0.8)),
            spans: 0,
            probe: cube_face,
        },
        Case {
            name: "A ∩ A",
            what: "the same two copies, intersected",
            scad: format!("intersection() {{ {a} {} }}", a2("cube(1);")),
            world_from_local: r37,
            volume: 1.0,
            volume_scale: 1.0,
            inside: |p| in_box(p, DVec3::ZERO, DVec3::ONE),
            target: |r| DVec3::new(r.range(0.2, 0.8), r.range(0.2, 0.8), r.range(0.2, 0.8)),
            spans: 1,
            probe: cube_face,
        },
        Case {
            name: "shared face",
            what: "two unit cubes sharing the face x = 1, rotated (the second through the composed rotation)",
            scad: format!("union() {{ {a} {} }}", a2("translate([1, 0, 0]) cube(1);")),
            world_from_local: r37,
            volume: 2.0,
            volume_scale: 2.0,
            inside: |p| in_box(p, DVec3::ZERO, DVec3::new(2.0, 1.0, 1.0)),
            target: |r| DVec3::new(r.range(0.2, 1.8), r.range(0.2, 0.8), r.range(0.2, 0.8)),
            spans: 1,
            probe: |r| (DVec3::new(1.0, r.range(0.1, 0.9), r.range(0.1, 0.9)), DVec3::X),
        },
        Case {
            name: "flush cut",
            what: "a unit cube less the box [0, 1]² × [0.5, 1] that is flush with five of its faces, rotated",
            scad: format!("difference() {{ {a} {} }}", a2("translate([0, 0, 0.5]) cube([1, 1, 0.5]);")),
            world_from_local: r37,
            volume: 0.5,
            volume_scale: 0.5,
            inside: |p| in_box(p, DVec3::ZERO, DVec3::new(1.0, 1.0, 0.5)),
            target: |r| DVec3::new(r.range(0.2, 0.8), r.range(0.2, 0.8), r.range(0.1, 0.4)),
            spans: 1,
            probe: |r| {
                // The flush faces above the cut: the cube's and the cutter's coincide there.
                let (mut p, n) = cube_face(r);
                if n.z == 0.0 {
                    p.z = r.range(0.6, 0.9);
                }
                (p, n)
            },
        },
        Case {
            name: "thin shell",
            what: "a unit sphere less a sphere 1e-6 smaller",
            scad: format!("difference() {{ sphere(r = 1); sphere(r = {shell_r:?}); }}"),
            world_from_local: DAffine3::IDENTITY,
            volume: 4.0 * PI / 3.0 * (1.0 - shell_r.powi(3)),
            volume_scale: 4.0 * PI / 3.0 * (1.0 - shell_r.powi(3)),
            inside: |p| {
                let r = p.length();
                r > 1.0 - SHELL && r < 1.0
            },
            target: |r| r.dir() * r.range(0.0, 0.5),
            spans: 2,
            probe: |r| {
                let n = r.dir();
                // Half the points mid-shell, half on the outer sphere.
                if r.unit() < 0.5 { (n * (1.0 - SHELL / 2.0), n) } else { (n, n) }
            },
        },
        Case {
            name: "far away",
            what: "the shared-face pair moved by 1e6 along every axis",
            scad: format!("{} union() {{ {a} {} }}", mm(&far), a2("translate([1, 0, 0]) cube(1);")),
            world_from_local: far * r37,
            volume: 2.0,
            volume_scale: 2.0,
            inside: |p| in_box(p, DVec3::ZERO, DVec3::new(2.0, 1.0, 1.0)),
            target: |r| DVec3::new(r.range(0.2, 1.8), r.range(0.2, 0.8), r.range(0.2, 0.8)),
            spans: 1,
            probe: |r| (DVec3::new(1.0, r.range(0.1, 0.9), r.range(0.1, 0.9)), DVec3::X),
        },
    ]
}

/// Seconds a volume query of the full run may take before it is stopped.
const VOLUME_BUDGET: f64 = 10.0;

/// The ray and point passes are timed this many times; the best is kept.
const TIMING_RUNS: usize = 5;

/// The offsets of the probes from their surface (both sides), relative
/// to the model's size; 0 puts a probe on the surface.
const OFFSETS: [f64; 4] = [0.0, 1e-12, 1e-8, 1e-4];

/// A volume query run in a child process (`raycsg volume --rel-model`), so
/// that one which does not converge can be stopped at its time budget.
#[derive(Clone, Copy, Debug)]
enum Vol {
    Done {
        volume: f64,
        bound: f64,
        seconds: f64,
    },
    /// Stopped unfinished after this many seconds.
    TimedOut(f64),
}

/// Runs `raycsg volume FILE --rel-tol TOL --rel-model REL --json` with this
/// program, stopping it after `budget` seconds.
fn volume_in_child(file: &Path, rel: f64, vol_tol: f64, budget: f64) -> Result<Vol> {
    let exe = std::env::current_exe().map_err(|e| Error::Usage(format!("cannot find this program: {e}")))?;
    let mut child = Command::new(&exe)
        .arg("volume")
        .arg(file)
        .args(["--rel-tol", &format!("{vol_tol:e}"), "--rel-model", &format!("{rel:e}"), "--json"])
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .map_err(|e| Error::Usage(format!("cannot run {} volume: {e}", exe.display())))?;
    let start = Instant::now();
    loop {
        match child.try_wait() {
            Ok(Some(_)) => break,
            Ok(None) if start.elapsed().as_secs_f64() < budget => {
                std::thread::sleep(Duration::from_millis(10))
            }
            _ => {
                // Only this child is stopped, by its own handle.
                let _ = child.kill();
                let _ = child.wait();
                return Ok(Vol::TimedOut(start.elapsed().as_secs_f64()));
            }
        }
    }
    let out = child.wait_with_output().map_err(|e| Error::Usage(format!("raycsg volume: {e}")))?;
    let v: Option<serde_json::Value> = serde_json::from_slice(&out.stdout).ok();
    let num = |k: &str| v.as_ref().and_then(|v| v.get(k)).and_then(serde_json::Value::as_f64);
    match (out.status.success(), num("volume"), num("error_bound"), num("seconds")) {
        (true, Some(volume), Some(bound), Some(seconds)) => Ok(Vol::Done { volume, bound, seconds }),
        _ => Err(Error::Usage(format!(
            "raycsg volume {} --rel-model {rel:e} failed: {}",
            file.display(),
            String::from_utf8_lossy(&out.stderr).trim()
        ))),
    }
}

/// A table cell of a finished volume, or a dash.
fn vol_cell(v: Vol, f: impl Fn(f64) -> String) -> String {
    match v {
        Vol::Done { volume, .. } => f(volume),
        Vol::TimedOut(_) => "did not finish".into(),
    }
}

/// One case at one tolerance.
struct Row {
    rel: f64,
    linear: f64,
    build: f64,
    vol: Vol,
    /// Rays with more spans than the exact solid has, and with fewer.
    more: usize,
    fewer: usize,
    rays: usize,
    ray_s: f64,
    /// Probes classified in, on, out; and against the exact side.
    on: usize,
    wrong: usize,
    probes: usize,
    classify_s: f64,
}

/// Measures the section.
///
/// # Errors
/// If a case does not build at some tolerance (they all should).
pub fn section(quick: bool) -> Result<Section> {
    let rels: &[f64] =
        if quick { &[1e-12, 1e-9, 1e-6] } else { &[1e-15, 1e-13, 1e-11, 1e-9, 1e-7, 1e-5, 1e-3] };
    let (n_rays, n_probes) = if quick { (200, 40) } else { (20_000, 500) };
    let vol_tol = if quick { 1e-2 } else { 1e-4 };
    let all = cases();
    // Quick: A − A and the shell, whose volumes are fast.
    let cases: Vec<&Case> = if quick { vec![&all[0], &all[4]] } else { all.iter().collect() };
    let budget = if quick { 5.0 } else { VOLUME_BUDGET };
    let dir = std::env::temp_dir().join(format!("raycsg-tolerance-{}", std::process::id()));
    std::fs::create_dir_all(&dir).map_err(|source| Error::Write { path: dir.clone(), source })?;
    let measured = measure(&cases, rels, n_rays, n_probes, vol_tol, budget, &dir);
    let _ = std::fs::remove_dir_all(&dir);
    Ok(assemble(&measured?, vol_tol, budget))
}

/// The measurements of every case at every tolerance.
fn measure<'c>(
    cases: &[&'c Case],
    rels: &[f64],
    n_rays: usize,
    n_probes: usize,
    vol_tol: f64,
    budget: f64,
    dir: &Path,
) -> Result<Vec<(&'c Case, Vec<Row>)>> {
    let mut results = Vec::new();
    for c in cases {
        let model = parse_model(c.name, &c.scad, Format::Scad)?;
        let file = dir.join(format!("case{}.scad", results.len()));
        std::fs::write(&file, &c.scad).map_err(|source| Error::Write { path: file.clone(), source })?;
        // The same rays and points at every tolerance.
        let mut rng = Rng(0x9E37_79B9_7F4A_7C15);
        let rays: Vec<Ray> = (0..n_rays)
            .map(|_| {
                let p = c.world_from_local.transform_point3((c.target)(&mut rng));
                let d = rng.dir();
                Ray::new(p - d * 4.0, d)
            })
            .collect();
        let probes: Vec<(DVec3, bool)> = (0..n_probes)
            .map(|k| {
                let (p, n) = (c.probe)(&mut rng);
                let off = OFFSETS[k % OFFSETS.len()]
                    * if (k / OFFSETS.len()).is_multiple_of(2) { 1.0 } else { -1.0 };
                let local = p + n * off;
                (c.world_from_local.transform_point3(local), (c.inside)(local))
            })
            .collect();
        let mut rows = Vec::new();
        for &rel in rels {
            let t0 = Instant::now();
            let solid = Solid::build_with_tolerance(&model, rel)?;
            let build = t0.elapsed().as_secs_f64();
            let vol = volume_in_child(&file, rel, vol_tol, budget)?;
            progress(&format!(
                "tolerance: {} at {rel:e}: volume {}",
                c.name,
                match vol {
                    Vol::Done { seconds, .. } => secs(seconds),
                    Vol::TimedOut(s) => format!("stopped after {}", secs(s)),
                }
            ));
            let mut scratch = Scratch::default();
            // Each pass is a few milliseconds: the best of TIMING_RUNS.
            let (mut ray_s, mut classify_s) = (f64::INFINITY, f64::INFINITY);
            let (mut more, mut fewer, mut on, mut wrong) = (0, 0, 0, 0);
            for _ in 0..TIMING_RUNS {
                let t1 = Instant::now();
                (more, fewer) = (0, 0);
                for ray in &rays {
                    let n = solid.spans_with(ray, 0.0, f64::INFINITY, &mut scratch).len();
                    more += usize::from(n > c.spans);
                    fewer += usize::from(n < c.spans);
                }
                ray_s = ray_s.min(t1.elapsed().as_secs_f64());
                let t2 = Instant::now();
                (on, wrong) = (0, 0);
                for &(p, inside) in &probes {
                    match solid.classify(p) {
                        Class::On => on += 1,
                        Class::In => wrong += usize::from(!inside),
                        Class::Out => wrong += usize::from(inside),
                    }
                }
                classify_s = classify_s.min(t2.elapsed().as_secs_f64());
            }
            rows.push(Row {
                rel,
                linear: solid.tolerance().linear,
                build,
                vol,
                more,
                fewer,
                rays: rays.len(),
                ray_s,
                on,
                wrong,
                probes: probes.len(),
                classify_s,
            });
        }
        results.push((*c, rows));
    }
    Ok(results)
}

fn assemble(results: &[(&Case, Vec<Row>)], vol_tol: f64, budget: f64) -> Section {
    let mut t = format!(
        "Coincident cases, each built by `Solid::build_with_tolerance(model, rel)` at relative model \
         tolerances around the default `tol::REL_MODEL` = {REL_MODEL:e}. The linear tolerance in force \
         is max(rel × diagonal, 64 ulps × largest coordinate), so below about 1e-14 the ulp floor \
         decides and the rows agree. For each tolerance:\n\n\
         - **volume**: `raycsg volume --rel-tol {vol_tol:e} --rel-model REL` in a child process, \
         stopped if it has not finished after {budget:.0} s; its error relative to the exact volume \
         (for A − A, whose volume is 0, relative to A's);\n\
         - **rays**: rays aimed in random directions through random points of the exact solid's \
         interior (through the inner ball for the shell), counted when they have more spans than \
         the exact solid gives them (a seam or a film) or fewer (a lost piece), with the time per ray \
         (`spans_with`, one thread, the best of {TIMING_RUNS} passes);\n\
         - **points**: points near the coincident surfaces (on them, and {} of the size off on \
         either side), classified: how many are `on`, and how many are `in` where the exact solid \
         is out or `out` where it is in (wrong), with the time per point (the best of {TIMING_RUNS} passes).\n\n",
        OFFSETS[1..].iter().map(|o| format!("{o:e}")).collect::<Vec<_>>().join(", ")
    );
    t += &table(
        &["case", "what", "exact volume"],
        &results
            .iter()
            .map(|(c, _)| vec![c.name.to_owned(), c.what.to_owned(), sig(c.volume, 10)])
            .collect::<Vec<_>>(),
    );
    let mut vol_plot = Plot {
        file: "tolerance-volume-error".into(),
        title: "Tolerance: volume error on coincident cases".into(),
        x_label: "relative model tolerance".into(),
        y_label: "volume error (relative)".into(),
        log_x: true,
        log_y: true,
        series: Vec::new(),
    };
    let mut bad_plot = Plot {
        file: "tolerance-wrong-rays".into(),
        title: "Tolerance: rays with the wrong number of spans".into(),
        x_label: "relative model tolerance".into(),
        y_label: "rays with a seam, film or lost piece (%)".into(),
        log_x: true,
        log_y: false,
        series: Vec::new(),
    };
    let mut time_plot = Plot {
        file: "tolerance-time-per-ray".into(),
        title: "Tolerance: time per ray".into(),
        x_label: "relative model tolerance".into(),
        y_label: "microseconds per ray (one thread)".into(),
        log_x: true,
        log_y: false,
        series: Vec::new(),
    };
    for (c, rows) in results {
        t += &format!("\n### {}\n\n", c.name);
        t += &table(
            &[
                "rel",
                "linear tol",
                "build",
                "volume",
                "error (rel)",
                "bound (rel)",
                "within bound",
                "volume time",
                "rays: more spans",
                "rays: fewer",
                "per ray",
                "points on",
                "points wrong",
                "per point",
            ],
            &rows
                .iter()
                .map(|r| {
                    vec![
                        format!("{:.0e}", r.rel),
                        sig(r.linear, 2),
                        secs(r.build),
                        vol_cell(r.vol, |v| sig(v, 10)),
                        vol_cell(r.vol, |v| sig((v - c.volume).abs() / c.volume_scale, 2)),
                        match r.vol {
                            Vol::Done { bound, .. } => sig(bound / c.volume_scale, 2),
                            Vol::TimedOut(_) => "—".into(),
                        },
                        match r.vol {
                            Vol::Done { volume, bound, .. } if (volume - c.volume).abs() <= bound => {
                                "yes".into()
                            }
                            Vol::Done { .. } => "**no**".into(),
                            Vol::TimedOut(_) => "—".into(),
                        },
                        match r.vol {
                            Vol::Done { seconds, .. } => secs(seconds),
                            Vol::TimedOut(s) => format!("stopped at {}", secs(s)),
                        },
                        format!("{} / {}", r.more, r.rays),
                        format!("{} / {}", r.fewer, r.rays),
                        secs(r.ray_s / r.rays as f64),
                        format!("{} / {}", r.on, r.probes),
                        format!("{} / {}", r.wrong, r.probes),
                        secs(r.classify_s / r.probes as f64),
                    ]
                })
                .collect::<Vec<_>>(),
        );
        vol_plot.series.push(Series {
            name: c.name.to_owned(),
            points: rows
                .iter()
                .map(|r| match r.vol {
                    Vol::Done { volume, .. } => (r.rel, (volume - c.volume).abs() / c.volume_scale),
                    Vol::TimedOut(_) => (r.rel, f64::NAN),
                })
                .collect(),
        });
        bad_plot.series.push(Series {
            name: c.name.to_owned(),
            points: rows.iter().map(|r| (r.rel, 100.0 * (r.more + r.fewer) as f64 / r.rays as f64)).collect(),
        });
        time_plot.series.push(Series {
            name: c.name.to_owned(),
            points: rows.iter().map(|r| (r.rel, 1e6 * r.ray_s / r.rays as f64)).collect(),
        });
    }
    t += "\n### What changes with the tolerance\n\n";
    for (c, rows) in results {
        let list = |pred: &dyn Fn(&Row) -> bool| {
            let v: Vec<String> = rows.iter().filter(|r| pred(r)).map(|r| format!("{:.0e}", r.rel)).collect();
            if v.is_empty() { "none".to_owned() } else { v.join(", ") }
        };
        t += &format!(
            "- **{}**, at the relative tolerances where each happens: seams or films (extra spans): {}; \
             lost spans: {}; points on the wrong side: {}; volume outside its bound: {}; volume \
             unfinished after {budget:.0} s: {}. Time per ray {} to {}.\n",
            c.name,
            list(&|r| r.more > 0),
            list(&|r| r.fewer > 0),
            list(&|r| r.wrong > 0),
            list(&|r| matches!(r.vol, Vol::Done { volume, bound, .. } if (volume - c.volume).abs() > bound)),
            list(&|r| matches!(r.vol, Vol::TimedOut(_))),
            secs(rows.iter().map(|r| r.ray_s / r.rays as f64).fold(f64::INFINITY, f64::min)),
            secs(rows.iter().map(|r| r.ray_s / r.rays as f64).fold(0.0, f64::max)),
        );
    }
    t += "\nThe volume's bound covers the integration only: what regularization removes at the \
          tolerance (spans shorter than it, near edges and silhouettes) is a change of the solid, not an \
          error of the integral, so at coarse tolerances the error can exceed the bound. Times per ray \
          and per point are short measurements on a shared machine and vary by several times between \
          rows from the machine's load alone.\n";
    t += "\nA volume error of 0, or a volume stopped unfinished, is not shown on the log plot (its \
          caption counts such points).\n";
    Section { title: "Tolerance".into(), text: t, plots: vec![vol_plot, bad_plot, time_plot] }
}
