//! The command line: parsed low (clap), then validated and run.

use std::io::{BufRead, Write};
use std::path::{Path, PathBuf};

use clap::{Parser, Subcommand};
use glam::DVec3;
use serde_json::{Value, json};

use crate::bench::{self, BenchCamera};
use crate::csg::Solid;
use crate::error::{Error, Result, SourcePos};
use crate::load::{Format, load_model, load_scene, load_solid, parse_model, parse_scene};
use crate::query::Segment;
use crate::ray::Ray;
use crate::render::job::{self, Job, MAX_SPP};
use crate::render::scene::Scene;
use crate::render::trace::Shading;
use crate::scene::ron::MAX_IMAGE_SIDE;

/// Exact CSG queries: classify points, trace rays, measure volume.
#[derive(Debug, Parser)]
#[command(name = "raycsg", version, about)]
pub struct Cli {
    /// What to do; without one, runs the built-in example.
    #[command(subcommand)]
    pub command: Option<Command>,
}

/// The image size options of `render` and `preview`; either side alone
/// keeps the camera's aspect.
#[derive(Debug, Clone, Copy, clap::Args)]
pub struct ImageSize {
    /// Image width (default: the scene camera's).
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..=i64::from(MAX_IMAGE_SIDE)))]
    pub width: Option<u32>,
    /// Image height (default: the scene camera's).
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..=i64::from(MAX_IMAGE_SIDE)))]
    pub height: Option<u32>,
}

/// The subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Parse and validate a model; print a one-line summary.
    Check {
        /// A .ron, .scad or .csg model.
        model: PathBuf,
    },
    /// Classify points (one `x y z` per line) as in, out or on.
    Classify {
        /// A .ron, .scad or .csg model.
        model: PathBuf,
        /// The points file; `-` reads standard input.
        #[arg(long)]
        points: PathBuf,
    },
    /// The segments where a ray is inside the solid, in order (t >= 0).
    Ray {
        /// A .ron, .scad or .csg model.
        model: PathBuf,
        /// The ray origin, `X,Y,Z`.
        #[arg(long, allow_hyphen_values = true, requires = "dir", conflicts_with = "rays")]
        origin: Option<String>,
        /// The ray direction, `X,Y,Z` (normalized here).
        #[arg(long, allow_hyphen_values = true, requires = "origin")]
        dir: Option<String>,
        /// A file of rays, one `ox oy oz dx dy dz` per line; `-` reads stdin.
        #[arg(long)]
        rays: Option<PathBuf>,
        /// One JSON object per ray, one per line.
        #[arg(long)]
        json: bool,
    },
    /// The volume, with an error bound.
    Volume {
        /// A .ron, .scad or .csg model.
        model: PathBuf,
        /// The relative error to reach.
        #[arg(long, default_value_t = 1e-4)]
        rel_tol: f64,
        /// Build the solid with this relative model tolerance instead of
        /// the default 1e-9 (for studies of the tolerance policy).
        #[arg(long)]
        rel_model: Option<f64>,
        /// Print one JSON object.
        #[arg(long)]
        json: bool,
    },
    /// Render a scene (or a bare model, with default camera, light and ground).
    Render {
        /// A .ron scene, or a .ron, .scad or .csg model.
        scene: PathBuf,
        /// The PNG to write (default: the scene's name with .png, here).
        #[arg(short, long)]
        output: Option<PathBuf>,
        /// The image size.
        #[command(flatten)]
        size: ImageSize,
        /// Stratified samples per pixel.
        #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u32).range(1..=i64::from(MAX_SPP)))]
        spp: u32,
        /// Worker threads (default: every core).
        #[arg(long, value_parser = clap::value_parser!(u16).range(1..=1024))]
        threads: Option<u16>,
        /// Also write a 16-bit depth image of first-hit distances.
        #[arg(long)]
        depth: Option<PathBuf>,
        /// Also write an image of first-hit normals.
        #[arg(long)]
        normals: Option<PathBuf>,
        /// Print rays by kind, seconds by stage and the effects enabled.
        #[arg(long)]
        stats: bool,
        /// With --stats: print one JSON object instead.
        #[arg(long, requires = "stats")]
        json: bool,
    },
    /// A quick look at a model: one sample per pixel, headlight shading, no secondary rays.
    Preview {
        /// A .ron, .scad or .csg model or scene.
        model: PathBuf,
        /// The PNG to write (default: the model's name with .png, here).
        #[arg(short, long)]
        output: Option<PathBuf>,
        /// The image size.
        #[command(flatten)]
        size: ImageSize,
        /// Render again whenever the file changes (until interrupted).
        #[arg(long)]
        watch: bool,
    },
    /// Write a model as OpenSCAD source (the CSG subset raycsg reads back exactly).
    ExportScad {
        /// A .ron, .scad or .csg model or scene (a scene's objects are united).
        model: PathBuf,
        /// The .scad file to write (default: standard output).
        #[arg(short, long)]
        output: Option<PathBuf>,
    },
    /// Write a scene as POV-Ray 3.7 SDL, to render it side by side with POV-Ray.
    ExportPov {
        /// A .ron scene, or a .ron, .scad or .csg model.
        scene: PathBuf,
        /// The .pov file to write (default: standard output).
        #[arg(short, long)]
        output: Option<PathBuf>,
    },
    /// Write a model as a closed triangle mesh (binary STL), by dual contouring of its ray spans.
    ExportMesh {
        /// A .ron, .scad or .csg model.
        model: PathBuf,
        /// The .stl file to write (default: the model's name with .stl, here).
        #[arg(short, long)]
        output: Option<PathBuf>,
        /// Cells along the longest side of the model's bounds (2 to 2048).
        #[arg(long, default_value_t = crate::export::mesh::DEFAULT_RESOLUTION)]
        resolution: u32,
    },
    /// Rays per second of ray classification on the reference workloads;
    /// `bench accuracy` measures what accuracy costs instead.
    #[command(args_conflicts_with_subcommands = true)]
    Bench {
        /// A different benchmark.
        #[command(subcommand)]
        what: Option<BenchCommand>,
        /// Image width for the primary rays.
        #[arg(long, default_value_t = 640, value_parser = clap::value_parser!(u32).range(1..=16384))]
        width: u32,
        /// Image height.
        #[arg(long, default_value_t = 480, value_parser = clap::value_parser!(u32).range(1..=16384))]
        height: u32,
        /// Runs per workload (the best is kept).
        #[arg(long, default_value_t = 5, value_parser = clap::value_parser!(u32).range(1..=1000))]
        runs: u32,
        /// The CAD-like reference model (default: the built-in copy of bench1.scad).
        #[arg(long)]
        model: Option<PathBuf>,
    },
}

/// The benchmarks other than rays per second.
#[derive(Debug, Subcommand)]
pub enum BenchCommand {
    /// Measure accuracy against time (volume, images, tolerance) and write
    /// the report as markdown with PNG plots.
    Accuracy {
        /// The markdown page to write (atomically); its plots go into
        /// `accuracy/` beside it. Without it the page is printed.
        #[arg(long)]
        out: Option<PathBuf>,
        /// Tiny workloads (seconds): checks the command, measures nothing worth quoting.
        #[arg(long)]
        quick: bool,
    },
    /// Render the same scenes with raycsg and POV-Ray 3.7 (same size, 1 sample
    /// per pixel, same threads), alternating; print the times and their
    /// ratio, and the mesh approach (manifold3d + Embree) on the same geometry.
    Compare(CompareArgs),
}

/// The options of `bench compare`.
#[derive(Debug, clap::Args)]
pub struct CompareArgs {
    /// A short run (160x120, 1 round, 1 thread, up to 1000 spheres): checks the command.
    #[arg(long)]
    pub quick: bool,
    /// Thread counts, comma-separated (default 1,2; --quick: 1).
    #[arg(long, value_delimiter = ',', value_parser = clap::value_parser!(u32).range(1..=1024))]
    pub threads: Option<Vec<u32>>,
    /// Rounds per scene and thread count (default 5; --quick: 1).
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..=1000))]
    pub rounds: Option<u32>,
    /// Image width (default 640; --quick: 160).
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..=16384))]
    pub width: Option<u32>,
    /// Image height (default 480; --quick: 120).
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..=16384))]
    pub height: Option<u32>,
    /// A scene: bench1, spheres-N or glass-and-mirror; repeat for more
    /// (default: bench1, spheres-10 to spheres-100000, glass-and-mirror).
    #[arg(long = "scene")]
    pub scenes: Vec<bench::compare::SceneName>,
    /// Seconds after which a POV-Ray run is killed and reported as over the cap.
    #[arg(long, default_value_t = 300.0, value_parser = positive_seconds)]
    pub pov_cap: f64,
    /// After a POV-Ray run longer than this (seconds), its later rounds are skipped.
    #[arg(long, default_value_t = 60.0, value_parser = positive_seconds)]
    pub pov_slow: f64,
    /// Skip the mesh approach.
    #[arg(long)]
    pub no_mesh: bool,
    /// The mesh approach's largest sphere union (default 1000; --quick: 100).
    #[arg(long)]
    pub mesh_max: Option<usize>,
    /// Circular segments of the mesh approach's curved primitives.
    #[arg(long, default_value_t = 64, value_parser = clap::value_parser!(u32).range(3..=4096))]
    pub segments: u32,
    /// Seconds both renderers run at once, at 1 thread, after each scene's
    /// rounds (default 20; --quick: 2); 0 skips it.
    #[arg(long, value_parser = seconds_or_zero)]
    pub side_by_side: Option<f64>,
    /// Rounds of both renderers pinned to one core, alternated, at 1
    /// thread, after each scene's rounds (default: --rounds); 0 skips them.
    #[arg(long, value_parser = clap::value_parser!(u32).range(0..=1000))]
    pub one_core: Option<u32>,
    /// Copy each scene's files and last images into this directory.
    #[arg(long)]
    pub keep: Option<PathBuf>,
}

fn seconds_or_zero(s: &str) -> std::result::Result<f64, String> {
    match s.parse::<f64>() {
        Ok(v) if (0.0..=1e6).contains(&v) => Ok(v),
        _ => Err(format!("expected seconds from 0 to 1e6, found '{s}'")),
    }
}

fn positive_seconds(s: &str) -> std::result::Result<f64, String> {
    match s.parse::<f64>() {
        Ok(v) if v > 0.0 && v <= 1e6 => Ok(v),
        _ => Err(format!("expected seconds above 0 (at most 1e6), found '{s}'")),
    }
}

/// The smallest `--rel-tol`: below it the rounding of the span lengths
/// themselves dominates, and refinement would not converge.
pub const MIN_REL_TOL: f64 = 1e-12;

/// The reference CAD-like model, built into `bench`.
pub const EXAMPLE_NAME: &str = "csg-scenes/bench1.scad";
/// Its text.
pub const EXAMPLE: &str = include_str!("../csg-scenes/bench1.scad");

/// The built-in demo scene, rendered when no command is given.
pub const DEMO_NAME: &str = "csg-scenes/demo.ron";
/// Its text.
pub const DEMO: &str = include_str!("../csg-scenes/demo.ron");
/// Where the demo render is written.
pub const DEMO_OUTPUT: &str = "raycsg-demo.png";

/// How often `preview --watch` looks at the file.
const WATCH_POLL: std::time::Duration = std::time::Duration::from_millis(200);

/// Runs a parsed command line, writing results to `out`.
///
/// # Errors
/// Any error of loading, input parsing or output (an error about a
/// primitive of a RON file placed at its line and column, see
/// [`crate::load::place`]).
pub fn run(cli: Cli, out: &mut dyn Write) -> Result<()> {
    run_command(cli, out).map_err(crate::load::place)
}

fn run_command(cli: Cli, out: &mut dyn Write) -> Result<()> {
    match cli.command {
        None => demo(out),
        Some(Command::Check { model }) => {
            let solid = load_solid(&model)?;
            writeln!(out, "{}", summary(&solid)).map_err(stdout_err)
        }
        Some(Command::Classify { model, points }) => classify(&load_solid(&model)?, &points, out),
        Some(Command::Ray { model, origin, dir, rays, json }) => {
            let solid = load_solid(&model)?;
            match (origin, dir, rays) {
                (Some(o), Some(d), None) => {
                    let o = parse_vec3("--origin", &o)?;
                    let d = parse_vec3("--dir", &d)?;
                    let ray = Ray::try_new(o, d)
                        .ok_or_else(|| Error::Usage("--dir must be a non-zero direction".into()))?;
                    print_ray(&solid, &ray, json, out)
                }
                (None, None, Some(file)) => for_each_line(&file, 6, |nums, _| {
                    let ray = Ray::try_new(
                        DVec3::new(nums[0], nums[1], nums[2]),
                        DVec3::new(nums[3], nums[4], nums[5]),
                    )
                    .ok_or("the direction must not be zero")?;
                    print_ray(&solid, &ray, json, out).map_err(|e| e.to_string())
                }),
                _ => Err(Error::Usage("give either --origin and --dir, or --rays FILE".into())),
            }
        }
        Some(Command::Volume { model, rel_tol, rel_model, json }) => {
            if !(MIN_REL_TOL..1.0).contains(&rel_tol) {
                return Err(Error::Usage(format!(
                    "--rel-tol must be at least {MIN_REL_TOL:e} and below 1, found {rel_tol:e}"
                )));
            }
            let solid = match rel_model {
                Some(rel) => {
                    let max = crate::tol::MAX_REL_MODEL;
                    if !(rel > 0.0 && rel <= max) {
                        return Err(Error::Usage(format!(
                            "--rel-model must be above 0 and at most {max:e}, found {rel:e}"
                        )));
                    }
                    Solid::build_with_tolerance(&load_model(&model)?, rel)?
                }
                None => load_solid(&model)?,
            };
            let v = solid.volume(rel_tol);
            let line = if json {
                json!({"volume": v.volume, "error_bound": v.error_bound, "rays": v.rays, "seconds": v.seconds}).to_string()
            } else {
                format!(
                    "volume {} ± {:.3e} (relative {:.1e}), {} rays, {:.3} s",
                    v.volume,
                    v.error_bound,
                    if v.volume != 0.0 { v.error_bound / v.volume.abs() } else { 0.0 },
                    v.rays,
                    v.seconds
                )
            };
            writeln!(out, "{line}").map_err(stdout_err)
        }
        Some(Command::Render {
            scene,
            output,
            size: ImageSize { width, height },
            spp,
            threads,
            depth,
            normals,
            stats,
            json,
        }) => {
            let job = Job {
                output: output.unwrap_or_else(|| job::default_output(&scene)),
                width,
                height,
                spp,
                threads: threads.map(usize::from),
                depth,
                normals,
                shading: Shading::Whitted,
                progress: true,
            };
            let report = job::run(&job, || load_scene(&scene))?;
            let text = match (stats, json) {
                (true, true) => report.to_json().to_string() + "\n",
                (true, false) => format!("wrote {}\n{}", report.output.display(), report.to_text()),
                (false, _) => format!("wrote {}\n", report.output.display()),
            };
            out.write_all(text.as_bytes()).map_err(stdout_err)
        }
        Some(Command::Preview { model, output, size: ImageSize { width, height }, watch }) => {
            let job = Job {
                output: output.unwrap_or_else(|| job::default_output(&model)),
                width,
                height,
                spp: 1,
                threads: None,
                depth: None,
                normals: None,
                shading: Shading::Headlight,
                progress: false,
            };
            preview(&job, &model, watch, out)
        }
        Some(Command::ExportScad { model, output }) => {
            write_text(output.as_deref(), &crate::export::scad::to_scad(&load_model(&model)?), out)
        }
        Some(Command::ExportPov { scene, output }) => {
            write_text(output.as_deref(), &crate::export::pov::to_pov(&load_scene(&scene)?)?, out)
        }
        Some(Command::ExportMesh { model, output, resolution }) => {
            let output = output.unwrap_or_else(|| crate::export::mesh::default_output(&model));
            let line = crate::export::mesh::export_stl(&load_solid(&model)?, resolution, &output)?;
            writeln!(out, "{line}").map_err(stdout_err)
        }
        Some(Command::Bench { what: None, width, height, runs, model }) => {
            run_bench(width, height, runs, model.as_deref(), out)
        }
        Some(Command::Bench { what: Some(BenchCommand::Compare(args)), .. }) => {
            bench::compare::run(&compare_options(args), out)
        }
        Some(Command::Bench { what: Some(BenchCommand::Accuracy { out: page, quick }), .. }) => {
            let mut command = String::from("raycsg bench accuracy");
            if let Some(p) = &page {
                command += &format!(" --out {}", p.display());
            }
            if quick {
                command += " --quick";
            }
            let text = bench::accuracy::run(quick, page.as_deref(), &command)?;
            match &page {
                Some(p) => {
                    write_text(Some(p), &text, out)?;
                    writeln!(out, "wrote {} and its plots in {}", p.display(), {
                        let dir = p.parent().unwrap_or(Path::new("")).join(bench::accuracy::PLOT_DIR);
                        dir.display().to_string()
                    })
                    .map_err(stdout_err)
                }
                None => write_text(None, &text, out),
            }
        }
    }
}

/// Writes `text` to `path` (atomically) or, without one, to `out`.
fn write_text(path: Option<&Path>, text: &str, out: &mut dyn Write) -> Result<()> {
    match path {
        Some(p) => crate::render::film::write_atomically(p, |w| w.write_all(text.as_bytes())),
        None => out.write_all(text.as_bytes()).map_err(stdout_err),
    }
}

fn stdout_err(e: std::io::Error) -> Error {
    Error::Write { path: PathBuf::from("<stdout>"), source: e }
}

/// The one-line summary printed by `check`.
#[must_use]
pub fn summary(solid: &Solid) -> String {
    let b = solid.bounds();
    let bounds = if b.is_empty() {
        "empty".to_owned()
    } else {
        let tol = solid.tolerance().linear;
        let (lo, hi) = (b.min + DVec3::splat(tol), b.max - DVec3::splat(tol));
        format!("[{}, {}, {}] .. [{}, {}, {}]", g(lo.x), g(lo.y), g(lo.z), g(hi.x), g(hi.y), g(hi.z))
    };
    format!(
        "{}: ok: {} primitives, depth {} (compiled {}), bounds {}, tolerance {:.1e}",
        solid.source(),
        solid.primitive_count(),
        solid.model_depth(),
        solid.tree_depth(),
        bounds,
        solid.tolerance().linear
    )
}

/// A number printed with up to 6 decimals and no trailing zeros, or in
/// scientific notation when it is very large or very small.
fn g(x: f64) -> String {
    if x != 0.0 && !(1e-4..1e12).contains(&x.abs()) {
        return format!("{x:.6e}");
    }
    let s = format!("{x:.6}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    if s == "-0" { "0".to_owned() } else { s.to_owned() }
}

fn parse_vec3(flag: &str, s: &str) -> Result<DVec3> {
    let parts: Vec<&str> = s.split(',').map(str::trim).collect();
    let nums: Vec<f64> =
        parts.iter().filter_map(|p| p.parse().ok()).filter(|x: &f64| x.is_finite()).collect();
    if parts.len() != 3 || nums.len() != 3 {
        return Err(Error::Usage(format!("{flag} expects three finite numbers X,Y,Z, found `{s}`")));
    }
    Ok(DVec3::new(nums[0], nums[1], nums[2]))
}

/// Reads `n` numbers per line from a file or stdin (`-`), skipping blank
/// lines and `#` comments, and calls `f` for each line. Errors name the
/// file, line and column.
fn for_each_line(
    path: &Path,
    n: usize,
    mut f: impl FnMut(&[f64], SourcePos) -> std::result::Result<(), String>,
) -> Result<()> {
    let name = if path == Path::new("-") { "<stdin>".to_owned() } else { path.display().to_string() };
    let reader: Box<dyn BufRead> = if path == Path::new("-") {
        Box::new(std::io::stdin().lock())
    } else {
        let file = std::fs::File::open(path).map_err(|source| Error::Io { path: path.to_owned(), source })?;
        Box::new(std::io::BufReader::new(file))
    };
    for (i, line) in reader.lines().enumerate() {
        let line = line.map_err(|source| Error::Io { path: path.to_owned(), source })?;
        let lineno = u32::try_from(i + 1).unwrap_or(u32::MAX);
        let body = line.split('#').next().unwrap_or("");
        if body.trim().is_empty() {
            continue;
        }
        let mut nums = Vec::with_capacity(n);
        let mut col = 1u32;
        let mut last = SourcePos::new(lineno, 1);
        for (idx, ch_start, word) in words(body) {
            let _ = idx;
            col = ch_start;
            last = SourcePos::new(lineno, col);
            if nums.len() == n {
                return Err(Error::at(&name, last, format!("expected {n} numbers, found more: `{word}`")));
            }
            match word.parse::<f64>() {
                Ok(x) if x.is_finite() => nums.push(x),
                _ => return Err(Error::at(&name, last, format!("expected a finite number, found `{word}`"))),
            }
        }
        if nums.len() < n {
            let end =
                SourcePos::new(lineno, col.max(u32::try_from(body.chars().count() + 1).unwrap_or(u32::MAX)));
            return Err(Error::at(&name, end, format!("expected {n} numbers, found {}", nums.len())));
        }
        f(&nums, last).map_err(|m| Error::at(&name, SourcePos::new(lineno, 1), m))?;
    }
    Ok(())
}

/// The whitespace-separated words of a line with their 1-based character columns.
fn words(line: &str) -> impl Iterator<Item = (usize, u32, &str)> {
    let mut out = Vec::new();
    let mut start: Option<(usize, u32)> = None;
    let mut col = 0u32;
    for (b, ch) in line.char_indices() {
        col += 1;
        if ch.is_whitespace() {
            if let Some((s, c)) = start.take() {
                out.push((out.len(), c, &line[s..b]));
            }
        } else if start.is_none() {
            start = Some((b, col));
        }
    }
    if let Some((s, c)) = start {
        out.push((out.len(), c, &line[s..]));
    }
    out.into_iter()
}

fn classify(solid: &Solid, points: &Path, out: &mut dyn Write) -> Result<()> {
    for_each_line(points, 3, |p, _| {
        let c = solid.classify(DVec3::new(p[0], p[1], p[2]));
        writeln!(out, "{}", c.as_str()).map_err(|e| e.to_string())
    })
}

fn vec_json(v: DVec3) -> Value {
    json!([v.x, v.y, v.z])
}

fn segment_json(solid: &Solid, ray: &Ray, s: &Segment) -> Value {
    let leaf = |h: &crate::span::Hit| solid.leaves()[h.leaf as usize].label.clone();
    json!({
        "t_in": s.t_in(),
        "t_out": s.t_out(),
        "in_point": vec_json(ray.at(s.t_in())),
        "out_point": vec_json(ray.at(s.t_out())),
        "in_normal": s.enter.map(|h| vec_json(solid.normal(ray, &h))),
        "out_normal": vec_json(solid.normal(ray, &s.exit)),
        "in_leaf": s.enter.map(|h| leaf(&h)),
        "out_leaf": leaf(&s.exit),
        "in_part": s.enter.map(|h| h.part.name()),
        "out_part": s.exit.part.name(),
    })
}

fn print_ray(solid: &Solid, ray: &Ray, json_out: bool, out: &mut dyn Write) -> Result<()> {
    let segs = solid.segments(ray);
    let text = if json_out {
        json!({"segments": segs.iter().map(|s| segment_json(solid, ray, s)).collect::<Vec<_>>()}).to_string()
            + "\n"
    } else {
        let mut t = format!(
            "Origin ({}, {}, {})  Direction ({}, {}, {})\n",
            g(ray.origin.x),
            g(ray.origin.y),
            g(ray.origin.z),
            g(ray.dir.x),
            g(ray.dir.y),
            g(ray.dir.z)
        );
        if segs.is_empty() {
            t += "    (no hit)\n";
        } else {
            t += &format!(
                "    {:>12} {:>12} {:>12}  {:<28} {:<28}\n",
                "In", "Out", "Thickness", "Entered", "Left"
            );
            for s in &segs {
                let name = |h: &crate::span::Hit| {
                    format!("{} ({})", solid.leaves()[h.leaf as usize].label, h.part.name())
                };
                t += &format!(
                    "    {:>12} {:>12} {:>12}  {:<28} {:<28}\n",
                    g(s.t_in()),
                    g(s.t_out()),
                    g(s.t_out() - s.t_in()),
                    s.enter.map_or_else(|| "(origin inside)".to_owned(), |h| name(&h)),
                    name(&s.exit)
                );
            }
        }
        t
    };
    out.write_all(text.as_bytes()).map_err(stdout_err)
}

fn demo(out: &mut dyn Write) -> Result<()> {
    let job = Job {
        output: PathBuf::from(DEMO_OUTPUT),
        width: None,
        height: None,
        spp: 4,
        threads: None,
        depth: None,
        normals: None,
        shading: Shading::Whitted,
        progress: true,
    };
    let report = job::run(&job, || parse_scene(DEMO_NAME, DEMO, Format::Ron))?;
    let text = format!(
        "raycsg: rendered the built-in demo scene {DEMO_NAME} ({}x{}, {} samples per pixel) in {:.2} s\n\
         wrote {}\n\
         (render your own: raycsg render SCENE.ron|MODEL.scad -o out.png; see raycsg --help)\n",
        report.width,
        report.height,
        report.spp,
        report.seconds(),
        std::path::absolute(&report.output).unwrap_or(report.output).display(),
    );
    out.write_all(text.as_bytes()).map_err(stdout_err)
}

/// Renders a preview, and with `watch` again after every change of the file.
fn preview(job: &Job, model: &Path, watch: bool, out: &mut dyn Write) -> Result<()> {
    let stamp = |p: &Path| std::fs::metadata(p).and_then(|m| m.modified()).ok();
    let once = |out: &mut dyn Write| -> Result<()> {
        let r = job::run(job, || load_scene(model))?;
        writeln!(out, "wrote {} ({}x{}, {:.3} s)", r.output.display(), r.width, r.height, r.seconds())
            .and_then(|()| out.flush())
            .map_err(stdout_err)
    };
    if !watch {
        return once(out);
    }
    let mut seen = stamp(model);
    loop {
        // While watching, a bad edit is reported and the watch goes on.
        if let Err(e) = once(out) {
            eprintln!("error: {}", crate::load::place(e));
        }
        loop {
            std::thread::sleep(WATCH_POLL);
            let now = stamp(model);
            if now != seen {
                seen = now;
                break;
            }
        }
    }
}

fn compare_options(a: CompareArgs) -> bench::compare::Options {
    use bench::compare::SceneName;
    let q = a.quick;
    let scenes = if !a.scenes.is_empty() {
        a.scenes
    } else if q {
        SceneName::QUICK.to_vec()
    } else {
        SceneName::ALL.to_vec()
    };
    let mut command: String = std::env::args().collect::<Vec<_>>().join(" ");
    if let Some(rest) = command.find(" bench ").map(|i| command[i..].to_owned()) {
        command = format!("raycsg{rest}");
    }
    let rounds = a.rounds.unwrap_or(if q { 1 } else { 5 });
    bench::compare::Options {
        scenes,
        threads: a.threads.map_or_else(
            || if q { vec![1] } else { vec![1, 2] },
            |t| t.into_iter().map(|n| n as usize).collect(),
        ),
        rounds,
        one_core: a.one_core.unwrap_or(rounds),
        width: a.width.unwrap_or(if q { 160 } else { 640 }),
        height: a.height.unwrap_or(if q { 120 } else { 480 }),
        pov_cap: std::time::Duration::from_secs_f64(a.pov_cap),
        pov_slow: std::time::Duration::from_secs_f64(a.pov_slow),
        mesh: !a.no_mesh,
        mesh_max_spheres: a.mesh_max.unwrap_or(if q { 100 } else { 1000 }),
        segments: a.segments,
        volume_rel_tol: if q { 1e-3 } else { 1e-4 },
        volume_grid: if q { 512 } else { 2048 },
        side_by_side: std::time::Duration::from_secs_f64(a.side_by_side.unwrap_or(if q {
            2.0
        } else {
            20.0
        })),
        keep: a.keep,
        command,
    }
}

fn run_bench(width: u32, height: u32, runs: u32, model: Option<&Path>, out: &mut dyn Write) -> Result<()> {
    let solid = match model {
        Some(p) => load_solid(p)?,
        None => Solid::build(&parse_model(EXAMPLE_NAME, EXAMPLE, Format::Scad)?)?,
    };
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let mut lines = Vec::new();
    let mut report = |r: bench::BenchResult, out: &mut dyn Write| -> Result<()> {
        let line = format!(
            "{:<28} {:>7} prims {:>2} thr {:>9} rays {:>8.3} ms {:>8.2} Mrays/s ({:.1}% hit)",
            r.name,
            r.primitives,
            r.threads,
            r.rays,
            r.seconds * 1e3,
            r.rays_per_second() / 1e6,
            100.0 * r.hits as f64 / r.rays as f64
        );
        writeln!(out, "{line}").map_err(stdout_err)?;
        lines.push(line);
        Ok(())
    };
    writeln!(out, "primary-ray classification at {width}x{height}, best of {runs}").map_err(stdout_err)?;
    for threads in [1, cores] {
        report(
            bench::primary_rays(
                "bench1 (CAD scene)",
                &solid,
                &BenchCamera::BENCH1,
                width,
                height,
                threads,
                runs,
            ),
            out,
        )?;
    }
    for n in [10, 100, 1000, 10_000] {
        let s = Solid::build(&bench::sphere_union(n))?;
        for threads in [1, cores] {
            let name = format!("union of {n} spheres");
            report(
                bench::primary_rays(&name, &s, &bench::SPHERES_CAMERA, width, height, threads, runs),
                out,
            )?;
        }
    }
    let ball = Solid::build(&parse_model("sphere", "sphere(1);", Format::Scad)?)?;
    report(
        bench::primary_rays("analytic sphere", &ball, &bench::SPHERES_CAMERA, width, height, 1, runs),
        out,
    )?;
    for n in [16, 64, 256] {
        let s = Solid::build(&bench::mesh_sphere(n))?;
        let name = format!("mesh sphere, {} tris", 8 * n * n);
        report(bench::primary_rays(&name, &s, &bench::SPHERES_CAMERA, width, height, 1, runs), out)?;
    }
    writeln!(
        out,
        "rendering {} at {width}x{height}, 1 sample per pixel, shaded with shadows, best of {runs}",
        bench::BENCH1_SCENE_NAME
    )
    .map_err(stdout_err)?;
    let scene = Scene::build(parse_scene(bench::BENCH1_SCENE_NAME, bench::BENCH1_SCENE, Format::Ron)?)?;
    for threads in [1, cores] {
        let r = bench::render_scene("bench1 render", &scene, width, height, threads, runs);
        let line = format!(
            "{:<28} {:>7} prims {:>2} thr {:>9} rays {:>8.3} ms {:>8.2} Mrays/s (camera; +{} shadow rays)",
            r.name,
            r.primitives,
            r.threads,
            r.rays,
            r.seconds * 1e3,
            r.rays_per_second() / 1e6,
            r.hits
        );
        writeln!(out, "{line}").map_err(stdout_err)?;
    }
    Ok(())
}
