//! One render from files to files: load, build, trace, write, with the
//! time of each stage. The command line's `render`, `preview` and the
//! built-in demo all run through [`run`].

use std::path::{Path, PathBuf};
use std::time::Instant;

use serde_json::{Value, json};

use crate::error::{Error, Result};
use crate::render::film::{self, DepthRange};
use crate::render::scene::{Scene, SceneDesc};
use crate::render::trace::{Effects, RayCounts, Shading, Tracer, render_with};
use crate::scene::ron::MAX_IMAGE_SIDE;

/// The most pixels an image may have: the frame buffers take about 64
/// bytes per pixel, twice that while the tiles are gathered, so this caps
/// them near 8 GB.
pub const MAX_PIXELS: u64 = 64 << 20;
/// The most samples per pixel.
pub const MAX_SPP: u32 = 65_536;

/// What to render and where to write it.
#[derive(Clone, Debug)]
pub struct Job {
    /// The colour image's path.
    pub output: PathBuf,
    /// Overrides the camera's width (the height follows its aspect if not given).
    pub width: Option<u32>,
    /// Overrides the camera's height.
    pub height: Option<u32>,
    /// Samples per pixel.
    pub spp: u32,
    /// Worker threads; `None` uses every core.
    pub threads: Option<usize>,
    /// Also write the depth image here.
    pub depth: Option<PathBuf>,
    /// Also write the normal image here.
    pub normals: Option<PathBuf>,
    /// Full shading, or the preview's headlight.
    pub shading: Shading,
    /// Show a progress bar (it stays hidden when stderr is not a terminal).
    pub progress: bool,
}

/// What a render did.
#[derive(Clone, Debug)]
pub struct Report {
    /// The image written.
    pub output: PathBuf,
    /// Its size.
    pub width: u32,
    /// Its height.
    pub height: u32,
    /// Samples per pixel.
    pub spp: u32,
    /// Threads used.
    pub threads: usize,
    /// Rays traced by kind.
    pub rays: RayCounts,
    /// The stages that ran.
    pub effects: Effects,
    /// Seconds per stage: load, build, trace, write.
    pub stages: [(&'static str, f64); 4],
    /// The depth image's range, when one was written and something was hit.
    pub depth: Option<(PathBuf, Option<DepthRange>)>,
}

impl Report {
    /// All the stages' seconds.
    #[must_use]
    pub fn seconds(&self) -> f64 {
        self.stages.iter().map(|s| s.1).sum()
    }

    /// The report as one JSON object.
    #[must_use]
    pub fn to_json(&self) -> Value {
        let stages: serde_json::Map<String, Value> =
            self.stages.iter().map(|(k, v)| ((*k).to_owned(), json!(v))).collect();
        let trace = self.stages[2].1;
        json!({
            "output": self.output.display().to_string(),
            "width": self.width,
            "height": self.height,
            "spp": self.spp,
            "threads": self.threads,
            "rays": {
                "camera": self.rays.camera,
                "shadow": self.rays.shadow,
                "reflection": self.rays.reflection,
                "refraction": self.rays.refraction,
            },
            "effects": self.effects.names(),
            "seconds": self.seconds(),
            "stages": stages,
            "camera_rays_per_second": if trace > 0.0 { self.rays.camera as f64 / trace } else { 0.0 },
            "depth": self.depth.as_ref().map(|(p, r)| json!({
                "path": p.display().to_string(),
                "near": r.map(|r| r.near),
                "far": r.map(|r| r.far),
            })),
        })
    }

    /// The report as lines of text.
    #[must_use]
    pub fn to_text(&self) -> String {
        let r = &self.rays;
        let effects = self.effects.names();
        let mut t = format!(
            "rays: camera {}, shadow {}, reflection {}, refraction {}\neffects: {}\nseconds:",
            r.camera,
            r.shadow,
            r.reflection,
            r.refraction,
            if effects.is_empty() { "none".to_owned() } else { effects.join(", ") }
        );
        for (k, v) in &self.stages {
            t += &format!(" {k} {v:.3},");
        }
        t += &format!(" total {:.3}\n", self.seconds());
        let trace = self.stages[2].1;
        if trace > 0.0 {
            t += &format!(
                "camera rays per second: {:.3} M ({} threads)\n",
                r.camera as f64 / trace / 1e6,
                self.threads
            );
        }
        if let Some((p, range)) = &self.depth {
            match range {
                Some(d) => {
                    t += &format!("depth: {} (near {} -> 0, far {} -> 65534)\n", p.display(), d.near, d.far)
                }
                None => t += &format!("depth: {} (nothing hit)\n", p.display()),
            }
        }
        t
    }
}

/// Loads a scene from `loader`, renders it as `job` says and writes the images.
///
/// # Errors
/// Load, build and write errors, and sizes out of range.
pub fn run(job: &Job, loader: impl FnOnce() -> Result<SceneDesc>) -> Result<Report> {
    if !(1..=MAX_SPP).contains(&job.spp) {
        return Err(Error::Usage(format!("--spp must be 1 to {MAX_SPP}, found {}", job.spp)));
    }
    let t0 = Instant::now();
    let desc = loader()?;
    let t1 = Instant::now();
    let scene = Scene::build(desc)?;
    let t2 = Instant::now();
    let spec = scene.camera.unwrap_or_default();
    let (width, height) = match (job.width, job.height) {
        (Some(w), Some(h)) => (w, h),
        (Some(w), None) => (w, scaled(w, spec.height, spec.width)),
        (None, Some(h)) => (scaled(h, spec.width, spec.height), h),
        (None, None) => (spec.width, spec.height),
    };
    for (what, s) in [("width", width), ("height", height)] {
        if !(1..=MAX_IMAGE_SIDE).contains(&s) {
            return Err(Error::Usage(format!("the image {what} must be 1 to {MAX_IMAGE_SIDE}, found {s}")));
        }
    }
    if u64::from(width) * u64::from(height) > MAX_PIXELS {
        return Err(Error::Usage(format!(
            "{width}x{height} is {} pixels, more than the supported {MAX_PIXELS}",
            u64::from(width) * u64::from(height)
        )));
    }
    let camera = spec.resolve(&scene.framed_bounds(), width, height);
    let tracer = Tracer::new(&scene, job.shading);
    let threads = job.threads.unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    if threads == 0 {
        return Err(Error::Usage("--threads must be at least 1".into()));
    }
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map_err(|e| Error::Usage(format!("cannot start {threads} threads: {e}")))?;
    let tile = crate::render::trace::TILE;
    let tiles = u64::from(width.div_ceil(tile)) * u64::from(height.div_ceil(tile));
    let bar = if job.progress {
        let bar = indicatif::ProgressBar::new(tiles);
        bar.set_style(
            indicatif::ProgressStyle::with_template(
                "{spinner} rendering [{bar:40}] {percent}% {elapsed} (eta {eta})",
            )
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
        );
        bar
    } else {
        indicatif::ProgressBar::hidden()
    };
    let keep_first = job.depth.is_some() || job.normals.is_some();
    let frame = pool.install(|| render_with(&tracer, &camera, job.spp, keep_first, &|n| bar.inc(n)));
    bar.finish_and_clear();
    let t3 = Instant::now();
    // Every image is written before any replaces an existing file: a
    // failure leaves all of them as they were.
    let mut staged = vec![film::stage_color(&frame, &job.output)?];
    let depth = match &job.depth {
        Some(p) => {
            let (file, range) = film::stage_depth(&frame, p)?;
            staged.push(file);
            Some((p.clone(), range))
        }
        None => None,
    };
    if let Some(p) = &job.normals {
        staged.push(film::stage_normals(&frame, p)?);
    }
    for file in staged {
        file.commit()?;
    }
    let t4 = Instant::now();
    let secs = |a: Instant, b: Instant| (b - a).as_secs_f64();
    Ok(Report {
        output: job.output.clone(),
        width,
        height,
        spp: job.spp,
        threads,
        rays: frame.counts,
        effects: tracer.effects(),
        stages: [
            ("load", secs(t0, t1)),
            ("build", secs(t1, t2)),
            ("trace", frame.seconds),
            ("write", secs(t3, t4)),
        ],
        depth,
    })
}

/// `a × num / den`, rounded, at least 1.
fn scaled(a: u32, num: u32, den: u32) -> u32 {
    ((f64::from(a) * f64::from(num) / f64::from(den)).round() as u32).max(1)
}

/// The default output path for a scene: its file stem with `.png`, in the
/// current folder.
#[must_use]
pub fn default_output(scene: &Path) -> PathBuf {
    let stem = scene.file_stem().map_or_else(|| "render".into(), |s| s.to_os_string());
    let mut name = stem;
    name.push(".png");
    PathBuf::from(name)
}
