//! `raycsg bench compare`: raycsg against POV-Ray 3.7 on the same scenes,
//! and against the mesh approach (manifold3d's boolean, then Embree) on the
//! same geometry.
//!
//! For each scene and thread count the two renderers run in alternation,
//! round by round, the order flipping every round, at the same size, one
//! sample per pixel, no antialiasing and the same threads. Each run is a
//! fresh process: its whole wall time is measured here, its trace time is
//! what the renderer reports (raycsg: `stages.trace` of `render --stats
//! --json`; POV-Ray: the `Trace Time` line of its statistics). Each
//! renderer runs once, on a tiny image, before a scene's rounds, so that
//! both start warm.
//!
//! At one thread, each scene is then also measured side by side: both
//! renderers run at once, each back to back, for a set time, one process
//! each on the machine's two cores. The alternated rounds see the machine's
//! speed swing between runs (by up to 2× here, in spells of a few seconds)
//! and a swing that falls on one renderer's runs decides their ratio; side
//! by side, both run through the same spells.
//!
//! The scenes are written to a temporary directory, removed afterwards:
//! raycsg renders the RON file written there, POV-Ray its POV file
//! (`csg-scenes/bench1.pov` for bench1, `export-pov` of the RON file for
//! the others).

mod mesh;
mod process;
mod scenes;

use std::fmt::Write as _;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

pub use scenes::SceneName;

use self::process::{Ran, Timing, pov_trace_seconds, raycsg_stats, run_capped};
use self::scenes::Prepared;
use crate::bench::{self, volume::oracle_tree};
use crate::csg::Solid;
use crate::error::{Error, Result};

/// The size of the image POV-Ray and raycsg warm up on.
const WARM_UP_SIZE: (u32, u32) = (8, 6);

/// What to measure.
#[derive(Clone, Debug)]
pub struct Options {
    /// The scenes, in order.
    pub scenes: Vec<SceneName>,
    /// The thread counts.
    pub threads: Vec<usize>,
    /// Rounds per scene and thread count.
    pub rounds: u32,
    /// Image width.
    pub width: u32,
    /// Image height.
    pub height: u32,
    /// A POV-Ray run longer than this is killed and reported as over it.
    pub pov_cap: Duration,
    /// After a POV-Ray run longer than this, its later rounds at that
    /// thread count are skipped.
    pub pov_slow: Duration,
    /// Whether to run the mesh approach.
    pub mesh: bool,
    /// The mesh approach runs on sphere unions of at most this many spheres.
    pub mesh_max_spheres: usize,
    /// Circular segments of the mesh approach's spheres, cylinders and cones.
    pub segments: u32,
    /// The relative tolerance of raycsg's volume, the reference of the
    /// mesh's volume error.
    pub volume_rel_tol: f64,
    /// The sphere unions' volume comes from a grid of this many rays a side instead.
    pub volume_grid: u32,
    /// How long both renderers run side by side at one thread (zero: not at all).
    pub side_by_side: Duration,
    /// Rounds of both renderers pinned to one core at one thread (zero: none).
    pub one_core: u32,
    /// A directory to copy the scenes and the last images into.
    pub keep: Option<PathBuf>,
    /// The command line, for the header.
    pub command: String,
}

/// One scene at one thread count.
struct Row {
    scene: SceneName,
    primitives: usize,
    threads: usize,
    raycsg: Vec<Timing>,
    pov: Pov,
}

/// One scene at one thread, measured apart from its rounds (both
/// renderers at once, or both pinned to one core): the runs of each.
struct SideRow {
    scene: SceneName,
    raycsg: Vec<Timing>,
    pov: Vec<Timing>,
}

/// The largest sphere union against the base one, their raycsg renders
/// alternated round by round at one thread count: each round's ratio of
/// trace times (the same camera rays, so the ratio per ray).
struct ScalingRow {
    base: usize,
    top: usize,
    threads: usize,
    ratios: Vec<f64>,
}

/// What POV-Ray gave at one scene and thread count.
enum Pov {
    /// Not run: POV-Ray is not installed.
    Skipped,
    /// Its runs; `true` when one ran past the cap and was killed.
    Runs(Vec<Timing>, bool),
}

/// The mesh approach on one scene, beside raycsg's primary rays.
struct MeshRow {
    scene: SceneName,
    run: std::result::Result<mesh::MeshRun, String>,
    raycsg_build: f64,
    raycsg: bench::BenchResult,
    /// The same rays asking only for their first crossing.
    raycsg_first: bench::BenchResult,
    volume: Reference,
}

/// raycsg's volume of a solid, the reference of the mesh's volume error.
#[derive(Clone, Copy, Debug)]
struct Reference {
    volume: f64,
    /// The true volume lies about within `volume ± bound`.
    bound: f64,
    /// How it was found: `kernel` (the `volume` query), `grid N` (below).
    grid: Option<u32>,
}

/// The volume by the midpoint rule over an `n × n` grid of z rays across
/// the solid's bounds, each ray's inside length exact, with the change from
/// the `n/2 × n/2` grid (the even cells of this one) as its bound. The
/// kernel's `volume` query is rigorous but slow on hundreds of curved
/// silhouettes; at 64 segments a mesh's error is thousands of times this
/// grid's.
fn grid_volume(solid: &Solid, n: u32) -> Reference {
    use rayon::prelude::*;
    let b = solid.bounds();
    let ext = b.max - b.min;
    let (dx, dy) = (ext.x / f64::from(n), ext.y / f64::from(n));
    let zc = b.center().z;
    let (fine, coarse) = (0..n)
        .into_par_iter()
        .map_init(crate::csg::Scratch::default, |scratch, j| {
            let y = b.min.y + dy * (f64::from(j) + 0.5);
            let (mut fine, mut coarse) = (0.0, 0.0);
            for i in 0..n {
                let x = b.min.x + dx * (f64::from(i) + 0.5);
                let ray = crate::ray::Ray::new(glam::DVec3::new(x, y, zc), glam::DVec3::Z);
                let len = solid.spans_with(&ray, f64::NEG_INFINITY, f64::INFINITY, scratch).total_len();
                fine += len;
                if i % 2 == 0 && j % 2 == 0 {
                    coarse += len;
                }
            }
            (fine, coarse)
        })
        .reduce(|| (0.0, 0.0), |a, b| (a.0 + b.0, a.1 + b.1));
    let (fine, coarse) = (fine * dx * dy, coarse * 4.0 * dx * dy);
    Reference { volume: fine, bound: (fine - coarse).abs(), grid: Some(n) }
}

/// Removes the temporary directory when dropped.
struct TempDir(PathBuf);

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// Runs the comparison and prints its report to `out` (progress goes to stderr).
///
/// # Errors
/// If a renderer fails, a file cannot be written, or the mesh script fails.
pub fn run(opts: &Options, out: &mut dyn Write) -> Result<()> {
    let start = Instant::now();
    let pr = |out: &mut dyn Write, s: &str| -> Result<()> {
        out.write_all(s.as_bytes()).map_err(|e| Error::Write { path: PathBuf::from("<stdout>"), source: e })
    };
    let exe =
        std::env::current_exe().map_err(|e| Error::Usage(format!("cannot find the raycsg binary: {e}")))?;
    let pov_version = povray_version();
    let mesh_ok = if opts.mesh { mesh::available() } else { Err("--no-mesh".to_owned()) };
    pr(out, &header(opts, pov_version.as_ref().ok().map(String::as_str)))?;
    if let Err(why) = &pov_version {
        pr(out, &format!("skipped: POV-Ray, every scene: {why}\n"))?;
    }
    if let Err(why) = &mesh_ok {
        pr(out, &format!("skipped: the mesh approach (manifold3d + Embree): {why}\n"))?;
    }
    let dir = TempDir(std::env::temp_dir().join(format!("raycsg-compare-{}", std::process::id())));
    std::fs::create_dir_all(&dir.0).map_err(|e| Error::Write { path: dir.0.clone(), source: e })?;

    let (w, h) = (opts.width, opts.height);
    let mut rows = Vec::new();
    let mut mesh_rows = Vec::new();
    let mut side_rows = Vec::new();
    let mut pinned_rows = Vec::new();
    let mut notes = String::new();
    // The two sphere unions whose time per ray is compared, kept to be
    // alternated once every scene is measured.
    let sphere_ns: Vec<usize> = opts.scenes.iter().filter_map(SceneName::spheres).collect();
    let pair = base_of(&sphere_ns).zip(sphere_ns.iter().copied().max()).filter(|(b, t)| b != t);
    let (mut base_scene, mut top_scene) = (None, None);
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    // The core both renderers are pinned to: the last, away from the
    // interrupts and daemons that favour the first.
    let core = cores - 1;
    let pin_ok = if opts.one_core == 0 { Err("--one-core 0".to_owned()) } else { pinning(core) };
    if let (Err(why), true) = (&pin_ok, pov_version.is_ok()) {
        pr(out, &format!("skipped: one core each, every scene: {why}\n"))?;
    }
    for &name in &opts.scenes {
        let scene = scenes::prepare(name, &dir.0, w, h)?;
        let _ =
            writeln!(notes, "{name}: {} primitives; POV-Ray renders {}", scene.primitives, scene.pov_origin);
        let pov = pov_version.is_ok();
        warm_up(&exe, &scene, &dir.0, pov, opts)?;
        for &threads in &opts.threads {
            rows.push(measure(&exe, &scene, &dir.0, threads, pov, opts.rounds, None, opts)?);
        }
        let one = rows.iter().rev().take(opts.threads.len()).find(|r| r.threads == 1);
        if pov && !opts.side_by_side.is_zero() {
            match side_by_side_blocker(one, cores) {
                Some(why) => {
                    let _ = writeln!(notes, "{name}: not measured side by side: {why}");
                }
                None => side_rows.push(side_by_side(&exe, &scene, &dir.0, opts)?),
            }
        }
        if pov && pin_ok.is_ok() {
            match one_thread_blocker(one) {
                Some(why) => {
                    let _ = writeln!(notes, "{name}: not measured on one core: {why}");
                }
                None => pinned_rows.push(one_core(&exe, &scene, &dir.0, core, opts)?),
            }
        }
        if let Some(keep) = &opts.keep {
            keep_files(&dir.0, keep, name)?;
        }
        if mesh_ok.is_ok() {
            match (scene.camera, name) {
                (None, _) => {}
                (Some(_), SceneName::Spheres(n)) if n > opts.mesh_max_spheres => {
                    let _ = writeln!(
                        notes,
                        "{name}: skipped the mesh approach: more than --mesh-max {} spheres",
                        opts.mesh_max_spheres
                    );
                }
                (Some(camera), _) => mesh_rows.push(measure_mesh(&scene, &camera, &dir.0, opts)?),
            }
        }
        match (pair, name.spheres()) {
            (Some((b, _)), Some(n)) if n == b => base_scene = Some(scene),
            (Some((_, t)), Some(n)) if n == t => top_scene = Some(scene),
            _ => {}
        }
    }
    let mut scaling = Vec::new();
    if let (Some(base), Some(top)) = (&base_scene, &top_scene) {
        for &threads in &opts.threads {
            scaling.push(alternate_scaling(&exe, base, top, &dir.0, threads, opts)?);
        }
    }

    pr(out, &format!("\n{notes}"))?;
    pr(out, &render_table(&rows, opts))?;
    if !side_rows.is_empty() {
        pr(out, &side_table(&side_rows, opts))?;
    }
    if !pinned_rows.is_empty() {
        pr(out, &pinned_table(&pinned_rows, &rows, core, opts))?;
    }
    pr(out, &per_ray_table(&rows, opts))?;
    pr(out, &scaling_line(&scaling))?;
    if !mesh_rows.is_empty() {
        pr(out, &mesh_table(&mesh_rows, opts))?;
    }
    pr(out, &targets(&rows, &side_rows, &pinned_rows, &scaling, &mesh_rows))?;
    pr(out, &format!("\nwhole run: {:.0} s\n", start.elapsed().as_secs_f64()))
}

/// POV-Ray's version line, or why it cannot run.
fn povray_version() -> std::result::Result<String, String> {
    match Command::new("povray").arg("--version").output() {
        Err(e) => Err(format!("povray does not run ({e}); install it with `apt-get install povray`")),
        Ok(o) => {
            let text =
                format!("{}{}", String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr));
            text.lines().map(str::trim).find(|l| l.starts_with("POV-Ray")).map(str::to_owned).ok_or_else(
                || format!("`povray --version` does not say it is POV-Ray: {}", process::tail(&text, 2)),
            )
        }
    }
}

fn header(opts: &Options, pov: Option<&str>) -> String {
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let cpu = bench::cpu_name().unwrap_or_else(|| "unknown CPU".to_owned());
    let threads: Vec<String> = opts.threads.iter().map(ToString::to_string).collect();
    format!(
        "{}\nraycsg {} against {} on {cpu}, {cores} cores\n\
         {}x{}, 1 sample per pixel, no antialiasing; threads {}; {} round(s), the order flipping every round; \
         POV-Ray capped at {} s\n",
        opts.command,
        env!("CARGO_PKG_VERSION"),
        pov.unwrap_or("POV-Ray (not installed)"),
        opts.width,
        opts.height,
        threads.join(", "),
        opts.rounds,
        opts.pov_cap.as_secs_f64()
    )
}

/// `cmd` run through `taskset -c core`: it and every thread it starts run
/// on that core alone.
fn on_core(cmd: &Command, core: usize) -> Command {
    let mut c = Command::new("taskset");
    c.arg("-c").arg(core.to_string()).arg(cmd.get_program()).args(cmd.get_args());
    c
}

/// Whether a process can be pinned to `core` (`taskset`, from util-linux,
/// runs and the system lets it), or why not.
fn pinning(core: usize) -> std::result::Result<(), String> {
    let mut cmd = on_core(&Command::new("true"), core);
    match cmd.output() {
        Ok(o) if o.status.success() => Ok(()),
        Ok(o) => Err(format!(
            "`{}` failed: {}",
            process::command_line(&cmd),
            process::tail(&String::from_utf8_lossy(&o.stderr), 2)
        )),
        Err(e) => Err(format!("taskset does not run ({e}); it comes with util-linux")),
    }
}

fn raycsg_cmd(exe: &Path, scene: &Prepared, dir: &Path, threads: usize, (w, h): (u32, u32)) -> Command {
    let mut c = Command::new(exe);
    c.arg("render")
        .arg(&scene.ron)
        .arg("-o")
        .arg(dir.join(format!("{}-raycsg.png", scene.name)))
        .args(["--width", &w.to_string(), "--height", &h.to_string(), "--spp", "1"])
        .args(["--threads", &threads.to_string(), "--stats", "--json"]);
    c
}

fn pov_cmd(scene: &Prepared, dir: &Path, threads: usize, (w, h): (u32, u32)) -> Command {
    let mut c = Command::new("povray");
    c.arg(format!("+I{}", scene.pov.display()))
        .arg(format!("+O{}", dir.join(format!("{}-pov.png", scene.name)).display()))
        .arg(format!("+W{w}"))
        .arg(format!("+H{h}"))
        .args(["-D", "-A", "+FN"])
        .arg(format!("+WT{threads}"));
    c
}

/// One raycsg run (on core `pin` alone, if given): its times, checked
/// against the rays asked for.
fn run_raycsg(
    exe: &Path,
    scene: &Prepared,
    dir: &Path,
    threads: usize,
    size: (u32, u32),
    pin: Option<usize>,
) -> Result<Timing> {
    let mut cmd = raycsg_cmd(exe, scene, dir, threads, size);
    if let Some(core) = pin {
        cmd = on_core(&cmd, core);
    }
    let Ran::Exited { wall, stdout, .. } = run_capped(&mut cmd, dir, "raycsg", Duration::MAX)? else {
        unreachable!("no cap");
    };
    let stats =
        raycsg_stats(&stdout).map_err(|e| Error::Usage(format!("{}: {e}", process::command_line(&cmd))))?;
    let want = u64::from(size.0) * u64::from(size.1);
    if stats.camera_rays != want {
        return Err(Error::Usage(format!(
            "{}: traced {} camera rays, expected {want}",
            process::command_line(&cmd),
            stats.camera_rays
        )));
    }
    Ok(Timing { wall, trace: stats.trace })
}

/// One POV-Ray run (on core `pin` alone, if given); `None` when it ran
/// past `cap`.
fn run_pov(
    scene: &Prepared,
    dir: &Path,
    threads: usize,
    size: (u32, u32),
    cap: Duration,
    pin: Option<usize>,
) -> Result<Option<Timing>> {
    let mut cmd = pov_cmd(scene, dir, threads, size);
    if let Some(core) = pin {
        cmd = on_core(&cmd, core);
    }
    match run_capped(&mut cmd, dir, "pov", cap)? {
        Ran::OverCap => Ok(None),
        Ran::Exited { wall, stderr, .. } => {
            let trace = pov_trace_seconds(&stderr).ok_or_else(|| {
                Error::Usage(format!(
                    "{}: no \"Trace Time: ... (S seconds)\" line in POV-Ray's output:\n{}",
                    process::command_line(&cmd),
                    process::tail(&stderr, 10)
                ))
            })?;
            Ok(Some(Timing { wall, trace }))
        }
    }
}

/// A line of progress on stderr, with the seconds since the first.
fn progress(what: &str) {
    static START: std::sync::OnceLock<Instant> = std::sync::OnceLock::new();
    let t = START.get_or_init(Instant::now).elapsed().as_secs_f64();
    eprintln!("bench compare: [{t:6.1} s] {what}");
}

fn warm_up(exe: &Path, scene: &Prepared, dir: &Path, pov: bool, opts: &Options) -> Result<()> {
    progress(&format!("{}: warming up", scene.name));
    let threads = opts.threads[0];
    run_raycsg(exe, scene, dir, threads, WARM_UP_SIZE, None)?;
    if pov {
        run_pov(scene, dir, threads, WARM_UP_SIZE, opts.pov_cap, None)?;
    }
    Ok(())
}

/// `rounds` rounds of both renderers (POV-Ray if `pov`) at `threads`,
/// alternated with the order flipping every round, each process on core
/// `pin` alone if given. After a POV-Ray run over the cap or past
/// `--pov-slow`, the runs before it stand for POV-Ray.
#[allow(clippy::too_many_arguments)]
fn measure(
    exe: &Path,
    scene: &Prepared,
    dir: &Path,
    threads: usize,
    pov: bool,
    rounds: u32,
    pin: Option<usize>,
    opts: &Options,
) -> Result<Row> {
    let size = (opts.width, opts.height);
    let mut raycsg = Vec::new();
    let (mut pov_runs, mut over_cap, mut pov_done) = (Vec::new(), false, !pov);
    let on = pin.map_or_else(String::new, |core| format!(", both on core {core}"));
    for round in 1..=rounds {
        progress(&format!("{}, {threads} thread(s){on}, round {round}/{rounds}", scene.name));
        let pov_first = round % 2 == 0;
        for turn in 0..2 {
            if (turn == 0) == pov_first {
                if pov_done {
                    continue;
                }
                match run_pov(scene, dir, threads, size, opts.pov_cap, pin)? {
                    None => (over_cap, pov_done) = (true, true),
                    Some(t) => {
                        pov_done = t.wall > opts.pov_slow.as_secs_f64();
                        pov_runs.push(t);
                    }
                }
            } else {
                raycsg.push(run_raycsg(exe, scene, dir, threads, size, pin)?);
            }
        }
    }
    let pov = if pov { Pov::Runs(pov_runs, over_cap) } else { Pov::Skipped };
    Ok(Row { scene: scene.name, primitives: scene.primitives, threads, raycsg, pov })
}

/// Why a scene is not measured side by side after its rounds (`one` is
/// its row at 1 thread), if it is not.
fn side_by_side_blocker(one: Option<&Row>, cores: usize) -> Option<String> {
    if cores < 2 {
        return Some(format!("{cores} core(s); it takes two"));
    }
    one_thread_blocker(one)
}

/// Why a scene is not measured at one thread apart from its rounds (`one`
/// is its row at 1 thread), if it is not: POV-Ray did not run every round.
fn one_thread_blocker(one: Option<&Row>) -> Option<String> {
    let Some(one) = one else { return Some("no rounds at 1 thread".to_owned()) };
    match &one.pov {
        Pov::Runs(_, true) => Some("POV-Ray ran past --pov-cap".to_owned()),
        Pov::Runs(v, false) if v.len() < one.raycsg.len() => Some("POV-Ray ran past --pov-slow".to_owned()),
        Pov::Skipped => Some("POV-Ray did not run".to_owned()),
        Pov::Runs(..) => None,
    }
}

/// Both renderers at one thread and at once, each running back to back:
/// POV-Ray until `opts.side_by_side` has passed, raycsg as long as POV-Ray
/// runs. A raycsg run still going when POV-Ray's last one ends (so partly
/// alone) is left out.
fn side_by_side(exe: &Path, scene: &Prepared, dir: &Path, opts: &Options) -> Result<SideRow> {
    progress(&format!("{}, 1 thread, side by side for {:.0} s", scene.name, opts.side_by_side.as_secs_f64()));
    let size = (opts.width, opts.height);
    let deadline = Instant::now() + opts.side_by_side;
    let pov_done = std::sync::atomic::AtomicBool::new(false);
    let done = || pov_done.load(std::sync::atomic::Ordering::Acquire);
    let (raycsg, pov) = std::thread::scope(|s| {
        let pov = s.spawn(|| {
            let mut runs = Vec::new();
            let result = loop {
                if !runs.is_empty() && Instant::now() >= deadline {
                    break Ok(runs);
                }
                match run_pov(scene, dir, 1, size, opts.pov_cap, None) {
                    Ok(Some(t)) => runs.push(t),
                    Ok(None) => break Ok(runs),
                    Err(e) => break Err(e),
                }
            };
            pov_done.store(true, std::sync::atomic::Ordering::Release);
            result
        });
        let mut runs = Vec::new();
        let raycsg = loop {
            if done() {
                break Ok(runs);
            }
            match run_raycsg(exe, scene, dir, 1, size, None) {
                Ok(_) if done() => break Ok(runs),
                Ok(t) => runs.push(t),
                Err(e) => break Err(e),
            }
        };
        (raycsg, pov.join())
    });
    let pov =
        pov.map_err(|_| Error::Usage("the side-by-side POV-Ray runs stopped unexpectedly".into()))??;
    Ok(SideRow { scene: scene.name, raycsg: raycsg?, pov })
}

/// Both renderers at one thread, alternated for `opts.one_core` rounds
/// with the order flipping, each pinned to `core`. POV-Ray 3.7 renders on
/// its `+WT` threads but hands the pixels to a front-end thread that works
/// beside them (at 1280×960, 0.5–0.6 CPU seconds against its render
/// thread's 0.9–1.2): unpinned, that thread takes a second core, so its
/// one-thread rounds have two cores at work to raycsg's one. Pinned, the
/// two renderers have one core each.
fn one_core(exe: &Path, scene: &Prepared, dir: &Path, core: usize, opts: &Options) -> Result<SideRow> {
    let row = measure(exe, scene, dir, 1, true, opts.one_core, Some(core), opts)?;
    let pov = match row.pov {
        Pov::Runs(v, _) => v,
        Pov::Skipped => Vec::new(),
    };
    Ok(SideRow { scene: row.scene, raycsg: row.raycsg, pov })
}

/// raycsg's renders of the sphere unions `base` and `top` alternated for
/// `opts.rounds` rounds at `threads`, the order flipping every round, so
/// that each round's two renders run within a second or two of each other,
/// through the same speed of the machine. (Measured scene by scene, the
/// two are minutes apart; POV-Ray, dropped after its capped runs at 10⁵
/// spheres, no longer runs between the larger one's renders either.)
fn alternate_scaling(
    exe: &Path,
    base: &Prepared,
    top: &Prepared,
    dir: &Path,
    threads: usize,
    opts: &Options,
) -> Result<ScalingRow> {
    let size = (opts.width, opts.height);
    let mut ratios = Vec::new();
    for round in 1..=opts.rounds {
        progress(&format!(
            "{} against {}, {threads} thread(s), round {round}/{}",
            top.name, base.name, opts.rounds
        ));
        let (b, t) = if round % 2 == 0 {
            let t = run_raycsg(exe, top, dir, threads, size, None)?;
            (run_raycsg(exe, base, dir, threads, size, None)?, t)
        } else {
            let b = run_raycsg(exe, base, dir, threads, size, None)?;
            (b, run_raycsg(exe, top, dir, threads, size, None)?)
        };
        ratios.push(t.trace / b.trace);
    }
    let n = |s: &Prepared| s.name.spheres().expect("a sphere union");
    Ok(ScalingRow { base: n(base), top: n(top), threads, ratios })
}

/// The alternated sphere unions' ratios, one line.
fn scaling_line(rows: &[ScalingRow]) -> String {
    let Some(first) = rows.first() else { return String::new() };
    let parts: Vec<String> = rows
        .iter()
        .filter_map(|r| {
            let m = median(r.ratios.clone())?;
            let lo = r.ratios.iter().copied().fold(f64::INFINITY, f64::min);
            let hi = r.ratios.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            Some(format!("{m:.2}x at {} thread(s) (rounds {lo:.2}-{hi:.2})", r.threads))
        })
        .collect();
    format!(
        "raycsg, spheres-{} against spheres-{}, per camera ray, the two alternated round by round (median of \
         the rounds' ratios): {}\n",
        first.top,
        first.base,
        parts.join(", ")
    )
}

fn keep_files(dir: &Path, keep: &Path, name: SceneName) -> Result<()> {
    std::fs::create_dir_all(keep).map_err(|e| Error::Write { path: keep.to_path_buf(), source: e })?;
    for file in [
        format!("{name}.ron"),
        format!("{name}.pov"),
        format!("{name}-raycsg.png"),
        format!("{name}-pov.png"),
    ] {
        let from = dir.join(&file);
        if from.exists() {
            std::fs::copy(&from, keep.join(&file))
                .map_err(|e| Error::Write { path: keep.join(&file), source: e })?;
        }
    }
    Ok(())
}

fn measure_mesh(
    scene: &Prepared,
    camera: &bench::BenchCamera,
    dir: &Path,
    opts: &Options,
) -> Result<MeshRow> {
    let (w, h) = (opts.width, opts.height);
    progress(&format!("{}: the mesh approach ({} segments)", scene.name, opts.segments));
    let tree = oracle_tree(&scene.solid)?;
    let t = Instant::now();
    let solid = Solid::build(&scene.solid)?;
    let raycsg_build = t.elapsed().as_secs_f64();
    // raycsg's primary rays, one run of each kind between Embree's casts;
    // the best of each, as of Embree's.
    let label = scene.name.to_string();
    let (mut every, mut first): (Option<bench::BenchResult>, Option<bench::BenchResult>) = (None, None);
    let keep = |best: &mut Option<bench::BenchResult>, r: bench::BenchResult| {
        if best.as_ref().is_none_or(|b| r.seconds < b.seconds) {
            *best = Some(r);
        }
    };
    let run = mesh::run(dir, &label, tree, camera, (w, h), opts.segments, opts.rounds, || {
        keep(&mut every, bench::primary_rays(&label, &solid, camera, w, h, 1, 1));
        keep(&mut first, bench::primary_first_crossings(&label, &solid, camera, w, h, 1, 1));
    })?;
    progress(&format!("{}: raycsg volume", scene.name));
    // A scene that failed in the script never reached its casts.
    let raycsg = every.unwrap_or_else(|| bench::primary_rays(&label, &solid, camera, w, h, 1, opts.rounds));
    let raycsg_first =
        first.unwrap_or_else(|| bench::primary_first_crossings(&label, &solid, camera, w, h, 1, opts.rounds));
    let volume = if matches!(scene.name, SceneName::Spheres(_)) {
        grid_volume(&solid, opts.volume_grid)
    } else {
        let v = solid.volume(opts.volume_rel_tol);
        Reference { volume: v.volume, bound: v.error_bound, grid: None }
    };
    Ok(MeshRow { scene: scene.name, run, raycsg_build, raycsg, raycsg_first, volume })
}

fn median(mut v: Vec<f64>) -> Option<f64> {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    match n {
        0 => None,
        _ if n % 2 == 1 => Some(v[n / 2]),
        _ => Some(0.5 * (v[n / 2 - 1] + v[n / 2])),
    }
}

fn secs(s: f64) -> String {
    if s < 0.1 { format!("{s:.4}") } else { format!("{s:.3}") }
}

fn ratio(a: f64, b: f64) -> String {
    if b > 0.0 { format!("{:.2}", a / b) } else { "inf".to_owned() }
}

fn mrays(rays: f64, s: f64) -> String {
    if s > 0.0 { format!("{:.2}", rays / s / 1e6) } else { "inf".to_owned() }
}

/// Rows of cells as an aligned table, the first column left-aligned.
fn table(head: &[&str], rows: &[Vec<String>]) -> String {
    let mut widths: Vec<usize> = head.iter().map(|h| h.chars().count()).collect();
    for r in rows {
        for (w, c) in widths.iter_mut().zip(r) {
            *w = (*w).max(c.chars().count());
        }
    }
    let line = |cells: &[String]| {
        let parts: Vec<String> = cells
            .iter()
            .zip(&widths)
            .enumerate()
            .map(|(i, (c, &w))| if i == 0 { format!("{c:<w$}") } else { format!("{c:>w$}") })
            .collect();
        parts.join("  ").trim_end().to_owned() + "\n"
    };
    let mut s = line(&head.iter().map(|h| (*h).to_owned()).collect::<Vec<_>>());
    for r in rows {
        s += &line(r);
    }
    s
}

/// Medians of the whole process and of the trace.
struct Medians {
    wall: f64,
    trace: f64,
}

fn medians(runs: &[Timing]) -> Option<Medians> {
    Some(Medians {
        wall: median(runs.iter().map(|t| t.wall).collect())?,
        trace: median(runs.iter().map(|t| t.trace).collect())?,
    })
}

fn render_table(rows: &[Row], opts: &Options) -> String {
    let rays = f64::from(opts.width) * f64::from(opts.height);
    let cap = format!("> {:.0}", opts.pov_cap.as_secs_f64());
    let cells: Vec<Vec<String>> = rows
        .iter()
        .map(|r| {
            let rc = medians(&r.raycsg).expect("at least one round");
            let (runs, pw, pt) = match &r.pov {
                Pov::Skipped => ("-".to_owned(), None, None),
                Pov::Runs(v, over) => {
                    let n = if *over { format!("{}+1 killed", v.len()) } else { v.len().to_string() };
                    let m = medians(v);
                    (n, m.as_ref().map(|m| m.wall), m.as_ref().map(|m| m.trace))
                }
            };
            let pov_cell = |v: Option<f64>| match (&r.pov, v) {
                (Pov::Skipped, _) => "skipped".to_owned(),
                (_, Some(v)) => secs(v),
                (_, None) => cap.clone(),
            };
            let or = |v: Option<f64>, f: &dyn Fn(f64) -> String| v.map_or_else(|| "-".to_owned(), f);
            vec![
                r.scene.to_string(),
                r.primitives.to_string(),
                r.threads.to_string(),
                format!("{}/{runs}", r.raycsg.len()),
                secs(rc.wall),
                pov_cell(pw),
                or(pw, &|p| ratio(p, rc.wall)),
                secs(rc.trace),
                pov_cell(pt),
                or(pt, &|p| ratio(p, rc.trace)),
                mrays(rays, rc.trace),
                or(pt, &|p| mrays(rays, p)),
            ]
        })
        .collect();
    let head = [
        "scene",
        "prims",
        "thr",
        "runs",
        "raycsg s",
        "POV s",
        "POV/raycsg",
        "raycsg trace s",
        "POV trace s",
        "POV/raycsg",
        "raycsg Mray/s",
        "POV Mray/s",
    ];
    format!(
        "\nrendering, medians: s is the whole process (spawn to exit), trace s the renderer's own trace time, \
         Mray/s camera rays ({}x{}) per trace second; runs: raycsg/POV-Ray\n{}",
        opts.width,
        opts.height,
        table(&head, &cells)
    )
}

fn side_table(rows: &[SideRow], opts: &Options) -> String {
    let cells: Vec<Vec<String>> = rows
        .iter()
        .map(|r| {
            let (rc, pov) = (medians(&r.raycsg).map(|m| m.trace), medians(&r.pov).map(|m| m.trace));
            let or = |v: Option<f64>| v.map_or_else(|| "-".to_owned(), secs);
            vec![
                r.scene.to_string(),
                r.raycsg.len().to_string(),
                or(rc),
                r.pov.len().to_string(),
                or(pov),
                rc.zip(pov).map_or_else(|| "-".to_owned(), |(a, p)| ratio(p, a)),
            ]
        })
        .collect();
    let head = ["scene", "raycsg runs", "raycsg trace s", "POV runs", "POV trace s", "POV/raycsg"];
    format!(
        "\nside by side at 1 thread: both renderers at once, each back to back for {:.0} s, one process on \
         each core; medians of the trace seconds (a raycsg run that outlasts POV-Ray's last is left out)\n{}",
        opts.side_by_side.as_secs_f64(),
        table(&head, &cells)
    )
}

/// The one-core rounds, with each renderer's pinned median trace against
/// its unpinned one in the scene's alternated rounds at 1 thread (`rows`).
fn pinned_table(pinned: &[SideRow], rows: &[Row], core: usize, opts: &Options) -> String {
    let cells: Vec<Vec<String>> = pinned
        .iter()
        .map(|r| {
            let (rc, pov) = (medians(&r.raycsg).map(|m| m.trace), medians(&r.pov).map(|m| m.trace));
            let free = rows.iter().find(|x| x.scene == r.scene && x.threads == 1);
            let free_rc = free.and_then(|x| medians(&x.raycsg)).map(|m| m.trace);
            let free_pov = free.and_then(|x| match &x.pov {
                Pov::Runs(v, _) => medians(v).map(|m| m.trace),
                Pov::Skipped => None,
            });
            let or = |v: Option<f64>| v.map_or_else(|| "-".to_owned(), secs);
            let over = |a: Option<f64>, b: Option<f64>| {
                a.zip(b).map_or_else(|| "-".to_owned(), |(a, b)| ratio(a, b))
            };
            vec![
                r.scene.to_string(),
                format!("{}/{}", r.raycsg.len(), r.pov.len()),
                or(rc),
                or(pov),
                over(pov, rc),
                over(rc, free_rc),
                over(pov, free_pov),
            ]
        })
        .collect();
    let head = [
        "scene",
        "runs",
        "raycsg trace s",
        "POV trace s",
        "POV/raycsg",
        "raycsg pinned/free",
        "POV pinned/free",
    ];
    format!(
        "\none core each at 1 thread: both renderers pinned to core {core} (taskset -c {core}), alternated for {} \
         round(s); POV-Ray's front-end thread then shares its render thread's core instead of taking another; \
         medians of the trace seconds, and each renderer's against its own in the 1-thread rounds (free)\n{}",
        opts.one_core,
        table(&head, &cells)
    )
}

/// The sphere unions present, as (spheres, row).
fn sphere_rows(rows: &[Row]) -> Vec<(usize, &Row)> {
    rows.iter().filter_map(|r| Some((r.scene.spheres()?, r))).collect()
}

/// The sphere union the others are compared with: 100 spheres, else the fewest.
fn base_spheres(rows: &[Row]) -> Option<usize> {
    base_of(&sphere_rows(rows).iter().map(|(n, _)| *n).collect::<Vec<_>>())
}

/// Of the sphere unions of `ns`, the one the others are compared with.
fn base_of(ns: &[usize]) -> Option<usize> {
    if ns.contains(&100) { Some(100) } else { ns.iter().copied().min() }
}

/// Trace seconds per camera ray of one row: raycsg's, POV-Ray's.
fn per_ray(r: &Row, rays: f64) -> (f64, Option<f64>) {
    let rc = medians(&r.raycsg).expect("at least one round").trace / rays;
    let pov = match &r.pov {
        Pov::Runs(v, _) => medians(v).map(|m| m.trace / rays),
        Pov::Skipped => None,
    };
    (rc, pov)
}

fn per_ray_table(rows: &[Row], opts: &Options) -> String {
    let rays = f64::from(opts.width) * f64::from(opts.height);
    let spheres = sphere_rows(rows);
    let Some(base) = base_spheres(rows) else {
        return String::new();
    };
    let base_of = |threads: usize| {
        spheres.iter().find(|(n, r)| *n == base && r.threads == threads).map(|(_, r)| per_ray(r, rays))
    };
    let cells: Vec<Vec<String>> = spheres
        .iter()
        .map(|(_, r)| {
            let (rc, pov) = per_ray(r, rays);
            let (brc, bpov) = base_of(r.threads).unwrap_or((f64::NAN, None));
            let dash = || "-".to_owned();
            vec![
                r.scene.to_string(),
                r.threads.to_string(),
                format!("{:.1}", rc * 1e9),
                format!("{:.2}", rc / brc),
                pov.map_or_else(dash, |p| format!("{:.1}", p * 1e9)),
                pov.zip(bpov)
                    .map_or_else(dash, |(p, b)| if b > 0.0 { format!("{:.2}", p / b) } else { dash() }),
            ]
        })
        .collect();
    let head = ["scene", "thr", "raycsg ns/ray", "vs base", "POV ns/ray", "vs base"];
    let mut s = format!(
        "\nrender time per camera ray (median trace seconds / camera rays; every ray's shadow ray included), \
         base spheres-{base}\n{}",
        table(&head, &cells)
    );
    if let Some(&(top, _)) = spheres.iter().max_by_key(|(n, _)| *n).filter(|(n, _)| *n != base) {
        let parts: Vec<String> = opts
            .threads
            .iter()
            .filter_map(|&t| {
                let (r, _) = per_ray(spheres.iter().find(|(n, r)| *n == top && r.threads == t)?.1, rays);
                let (b, _) = base_of(t)?;
                Some(format!("{:.2}x at {t} thread(s)", r / b))
            })
            .collect();
        let _ =
            writeln!(s, "raycsg, spheres-{top} against spheres-{base}, per camera ray: {}", parts.join(", "));
    }
    s
}

fn mesh_table(rows: &[MeshRow], opts: &Options) -> String {
    let mut versions = None;
    let mut notes = String::new();
    let cells: Vec<Vec<String>> = rows
        .iter()
        .map(|m| {
            let raycsg_rate = m.raycsg.rays_per_second();
            let first_rate = m.raycsg_first.rays_per_second();
            let how = m.volume.grid.map_or_else(|| "kernel".to_owned(), |n| format!("grid {n}"));
            let vol = format!("{:.9} ± {:.1e} ({how})", m.volume.volume, m.volume.bound);
            match &m.run {
                Err(e) => {
                    let _ = writeln!(notes, "{}: the mesh approach failed: {e}", m.scene);
                    let mut v = vec![m.scene.to_string()];
                    v.extend(std::iter::repeat_n("-".to_owned(), 8));
                    v.extend([
                        vol,
                        secs(m.raycsg_build),
                        mrays(m.raycsg.rays as f64, m.raycsg.seconds),
                        "-".into(),
                        mrays(m.raycsg_first.rays as f64, m.raycsg_first.seconds),
                        "-".into(),
                    ]);
                    v
                }
                Ok(r) => {
                    versions = Some(r.versions.clone());
                    let cpu = |(wall, cpu): (f64, f64)| if wall > 0.0 { format!("{:.2}", cpu / wall) } else { "-".into() };
                    let _ = writeln!(
                        notes,
                        "{}: CPU/wall seconds (above 1: more than one thread): boolean {}, build {}, cast {}; \
                         {} of {} rays hit (raycsg: {})",
                        m.scene,
                        cpu(r.boolean),
                        cpu(r.build),
                        cpu(r.cast),
                        r.hits,
                        r.rays,
                        m.raycsg.hits
                    );
                    let embree_rate = r.rays as f64 / r.cast.0;
                    vec![
                        m.scene.to_string(),
                        r.triangles.to_string(),
                        secs(r.boolean.0),
                        secs(r.build.0),
                        secs(r.cast.0),
                        secs(r.first_image()),
                        mrays(r.rays as f64, r.cast.0),
                        format!("{:.9}", r.volume),
                        format!("{:+.2e}", (r.volume - m.volume.volume) / m.volume.volume),
                        vol,
                        secs(m.raycsg_build),
                        mrays(m.raycsg.rays as f64, m.raycsg.seconds),
                        format!("{:.2}", raycsg_rate / embree_rate),
                        mrays(m.raycsg_first.rays as f64, m.raycsg_first.seconds),
                        format!("{:.2}", first_rate / embree_rate),
                    ]
                }
            }
        })
        .collect();
    let head = [
        "scene",
        "triangles",
        "boolean s",
        "build s",
        "cast s",
        "first image s",
        "Embree Mray/s",
        "mesh volume",
        "volume error",
        "raycsg volume",
        "raycsg build s",
        "raycsg Mray/s",
        "raycsg/Embree",
        "first-hit Mray/s",
        "first-hit/Embree",
    ];
    format!(
        "\nthe mesh approach: {} at {} circular segments, boolean (manifold3d) + mesh copy and BVH build (Embree) \
         + casting one primary ray per pixel, {}x{}, closest hit (Embree, one thread), best of {} casts; \
         first image s = boolean + build + cast. raycsg: Solid::build, then primary-ray classification \
         (every span of each ray; first-hit: only its first crossing, as Embree's closest hit) on 1 thread, \
         best of {}, each run of both kinds between two of Embree's casts (the order flipping every round), \
         the rays made before timing as Embree's are; its volume is the reference of the volume \
         error: by the kernel's integration (`volume --rel-tol {:e}`), or for the sphere unions by the \
         midpoint rule on a grid of {}x{} z rays of exact inside length (± its change from half the grid)\n{}{notes}",
        versions.as_deref().unwrap_or("manifold3d, embreex"),
        opts.segments,
        opts.width,
        opts.height,
        opts.rounds,
        opts.rounds,
        opts.volume_rel_tol,
        opts.volume_grid,
        opts.volume_grid,
        table(&head, &cells)
    )
}

/// The targets, each with what this run measured.
fn targets(
    rows: &[Row],
    side_rows: &[SideRow],
    pinned_rows: &[SideRow],
    scaling: &[ScalingRow],
    mesh_rows: &[MeshRow],
) -> String {
    let mut s = String::from("\ntargets:\n");
    for r in rows.iter().filter(|r| r.scene == SceneName::Bench1) {
        let rc = medians(&r.raycsg).expect("at least one round");
        let got = match &r.pov {
            Pov::Runs(v, _) => medians(v).map(|p| ratio(p.trace, rc.trace) + "x"),
            Pov::Skipped => None,
        };
        let _ = writeln!(
            s,
            "  bench1 at {} thread(s), POV-Ray trace / raycsg trace >= 3: {}",
            r.threads,
            got.as_deref().unwrap_or("not measured (no POV-Ray)")
        );
    }
    for (how, rows) in [("side by side", side_rows), ("one core each", pinned_rows)] {
        for r in rows.iter().filter(|r| r.scene == SceneName::Bench1) {
            if let (Some(rc), Some(pov)) = (medians(&r.raycsg), medians(&r.pov)) {
                let _ = writeln!(
                    s,
                    "  bench1 at 1 thread, {how}, POV-Ray trace / raycsg trace >= 3: {}x",
                    ratio(pov.trace, rc.trace)
                );
            }
        }
    }
    let spheres = sphere_rows(rows);
    let rays = 1.0; // a ratio of times per ray over the same image size
    for (_, top) in spheres.iter().filter(|(n, _)| *n == 100_000) {
        if let Some((_, base)) = spheres.iter().find(|(n, r)| *n == 100 && r.threads == top.threads) {
            let _ = writeln!(
                s,
                "  spheres-100000 / spheres-100 raycsg time per camera ray at {} thread(s) <= 3: {:.2}x",
                top.threads,
                per_ray(top, rays).0 / per_ray(base, rays).0
            );
        }
    }
    for r in scaling.iter().filter(|r| r.base == 100 && r.top == 100_000) {
        if let Some(m) = median(r.ratios.clone()) {
            let _ = writeln!(
                s,
                "  spheres-100000 / spheres-100 raycsg time per camera ray at {} thread(s), the two alternated \
                 <= 3: {m:.2}x",
                r.threads
            );
        }
    }
    for m in mesh_rows.iter().filter(|m| m.scene == SceneName::Bench1) {
        if let Ok(r) = &m.run {
            let embree = r.rays as f64 / r.cast.0;
            let _ = writeln!(
                s,
                "  bench1 primary rays, raycsg / Embree mesh casting (1 thread) >= 0.5: {:.2} for the first \
                 crossing, {:.2} for every span",
                m.raycsg_first.rays_per_second() / embree,
                m.raycsg.rays_per_second() / embree
            );
        }
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn medians_of_odd_and_even_counts() {
        assert_eq!(median(vec![]), None);
        assert_eq!(median(vec![3.0, 1.0, 2.0]), Some(2.0));
        assert_eq!(median(vec![4.0, 1.0, 2.0, 3.0]), Some(2.5));
    }

    #[test]
    fn side_by_side_takes_two_cores_and_povray_runs_at_one_thread() {
        let t = Timing { wall: 1.0, trace: 0.5 };
        let row = |pov| Row { scene: SceneName::Bench1, primitives: 1, threads: 1, raycsg: vec![t, t], pov };
        let why = |r: Option<&Row>, cores| side_by_side_blocker(r, cores);
        assert_eq!(why(Some(&row(Pov::Runs(vec![t, t], false))), 2), None);
        let two = why(Some(&row(Pov::Runs(vec![t, t], false))), 1);
        assert_eq!(two.as_deref(), Some("1 core(s); it takes two"));
        assert_eq!(why(None, 2).as_deref(), Some("no rounds at 1 thread"));
        assert_eq!(
            why(Some(&row(Pov::Runs(vec![t], true))), 2).as_deref(),
            Some("POV-Ray ran past --pov-cap")
        );
        // Dropped after one slow run: fewer runs than raycsg's.
        let slow = why(Some(&row(Pov::Runs(vec![t], false))), 2);
        assert_eq!(slow.as_deref(), Some("POV-Ray ran past --pov-slow"));
        assert_eq!(why(Some(&row(Pov::Skipped)), 2).as_deref(), Some("POV-Ray did not run"));
        // Pinned to one core, both run on one: a second is not needed.
        assert_eq!(one_thread_blocker(Some(&row(Pov::Runs(vec![t, t], false)))), None);
        assert_eq!(one_thread_blocker(Some(&row(Pov::Skipped))).as_deref(), Some("POV-Ray did not run"));
    }

    #[test]
    fn pinned_commands_run_the_same_program_and_arguments_through_taskset() {
        let mut cmd = Command::new("povray");
        cmd.args(["+Ia.pov", "+WT1"]);
        let pinned = on_core(&cmd, 1);
        assert_eq!(process::command_line(&pinned), "taskset -c 1 povray +Ia.pov +WT1");
    }

    #[test]
    fn sphere_unions_are_compared_with_100_else_the_fewest() {
        assert_eq!(base_of(&[10, 100, 1000]), Some(100));
        assert_eq!(base_of(&[1000, 10]), Some(10));
        assert_eq!(base_of(&[]), None);
        let line = scaling_line(&[
            ScalingRow { base: 100, top: 1000, threads: 1, ratios: vec![1.5, 1.2, 2.0] },
            ScalingRow { base: 100, top: 1000, threads: 2, ratios: vec![1.0, 3.0] },
        ]);
        assert_eq!(
            line,
            "raycsg, spheres-1000 against spheres-100, per camera ray, the two alternated round by round \
             (median of the rounds' ratios): 1.50x at 1 thread(s) (rounds 1.20-2.00), 2.00x at 2 thread(s) \
             (rounds 1.00-3.00)\n"
        );
        assert_eq!(scaling_line(&[]), "");
    }

    #[test]
    fn tables_align() {
        let t = table(&["a", "bb"], &[vec!["xyz".into(), "1".into()]]);
        assert_eq!(t, "a    bb\nxyz   1\n");
    }
}
