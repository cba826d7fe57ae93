//! The Images section: how far a render at N samples per pixel is from a
//! 256-sample reference, against N and against seconds.

use crate::bench::accuracy::{fit, progress, secs, sig, table};
use crate::bench::report::{Plot, Section, Series};
use crate::error::Result;
use crate::load::{Format, parse_scene};
use crate::render::film::srgb8;
use crate::render::scene::Scene;
use crate::render::trace::{Frame, Shading, Tracer, render_with};

/// The scenes rendered: name and RON text.
const SCENES: [(&str, &str); 2] = [
    (crate::bench::BENCH1_SCENE_NAME, crate::bench::BENCH1_SCENE),
    ("csg-scenes/glass-and-mirror.ron", include_str!("../../csg-scenes/glass-and-mirror.ron")),
];

/// The reference's samples per pixel.
pub const REFERENCE_SPP: u32 = 256;

/// The root-mean-square difference of two frames in 8-bit sRGB codes,
/// over every channel of every pixel.
#[must_use]
pub fn rmse_srgb8(a: &Frame, b: &Frame) -> f64 {
    let (a, b) = (srgb8(a), srgb8(b));
    if a.is_empty() || a.len() != b.len() {
        return f64::NAN;
    }
    let sum: f64 = a.iter().zip(&b).map(|(&x, &y)| (f64::from(x) - f64::from(y)).powi(2)).sum();
    (sum / a.len() as f64).sqrt()
}

/// One render at `spp`: what it took and how far it is from the reference.
struct Row {
    spp: u32,
    seconds: f64,
    rays: u64,
    rmse: f64,
}

/// Measures the section.
///
/// # Errors
/// If a scene does not parse or build.
pub fn section(quick: bool) -> Result<Section> {
    let (w, h) = if quick { (48, 36) } else { (200, 150) };
    let reference_spp = if quick { 16 } else { REFERENCE_SPP };
    let spps: &[u32] = if quick { &[1, 2, 4] } else { &[1, 2, 4, 8, 9, 16, 32, 36, 64] };
    let scenes: &[(&str, &str)] = if quick { &SCENES[..1] } else { &SCENES };
    let threads = std::thread::available_parallelism().map_or(1, |n| n.get());

    let mut results = Vec::new();
    for &(name, text) in scenes {
        let scene = Scene::build(parse_scene(name, text, Format::Ron)?)?;
        let camera = scene.camera.unwrap_or_default().resolve(&scene.framed_bounds(), w, h);
        let tracer = Tracer::new(&scene, Shading::Whitted);
        let reference = render_with(&tracer, &camera, reference_spp, false, &|_| {});
        progress(&format!("images: {name} reference at {reference_spp} spp: {}", secs(reference.seconds)));
        let mut rows = Vec::new();
        for &spp in spps {
            let f = render_with(&tracer, &camera, spp, false, &|_| {});
            progress(&format!("images: {name} at {spp} spp: {}", secs(f.seconds)));
            let c = f.counts;
            rows.push(Row {
                spp,
                seconds: f.seconds,
                rays: c.camera + c.shadow + c.reflection + c.refraction,
                rmse: rmse_srgb8(&f, &reference),
            });
        }
        let effects = tracer.effects().names().join(", ");
        results.push((name, effects, reference.seconds, rows));
    }

    let mut t = format!(
        "Each scene is rendered at {w}×{h} with N samples per pixel (the `render --spp N` path: \
         N stratified samples on a ⌈√N⌉-column grid, each jittered in its cell by a fixed hash of \
         pixel and sample; 1 spp takes the pixel centre), and compared with a {reference_spp}-spp \
         render of the same scene. *RMSE* is the root-mean-square difference in 8-bit sRGB codes \
         (0 to 255), over the three channels of every pixel. *Time* is the trace alone, on \
         {threads} threads (rayon); *rays* counts every ray traced (camera, shadow, reflection, \
         refraction).\n\n\
         The reference has noise of its own, about the 1-spp error divided by √{reference_spp}, so \
         the RMSE cannot fall far below that. The guide line ∝ 1/√N in the plot starts at the 2-spp \
         point and shows what uncorrelated noise would give.\n\n"
    );
    let mut rmse_plot = Plot {
        file: "images-rmse-vs-spp".into(),
        title: format!("Images: RMSE against the {reference_spp}-spp reference"),
        x_label: "samples per pixel".into(),
        y_label: "RMSE (8-bit sRGB codes)".into(),
        log_x: true,
        log_y: true,
        series: Vec::new(),
    };
    let mut time_plot = Plot {
        file: "images-rmse-vs-seconds".into(),
        title: "Images: RMSE against trace time".into(),
        x_label: "trace seconds".into(),
        y_label: "RMSE (8-bit sRGB codes)".into(),
        log_x: true,
        log_y: true,
        series: Vec::new(),
    };
    for (name, effects, ref_seconds, rows) in &results {
        t += &format!(
            "\n### {name}\n\nEffects traced: {}. The reference took {}.\n\n",
            if effects.is_empty() { "none" } else { effects },
            secs(*ref_seconds)
        );
        t += &table(
            &["spp", "rays", "time", "RMSE", "RMSE × √spp"],
            &rows
                .iter()
                .map(|r| {
                    vec![
                        r.spp.to_string(),
                        r.rays.to_string(),
                        secs(r.seconds),
                        sig(r.rmse, 3),
                        sig(r.rmse * f64::from(r.spp).sqrt(), 3),
                    ]
                })
                .collect::<Vec<_>>(),
        );
        let jittered: Vec<(f64, f64)> = rows
            .iter()
            .filter(|r| r.spp > 1 && r.rmse > 0.0)
            .map(|r| (f64::from(r.spp).log10(), r.rmse.log10()))
            .collect();
        if let Some((_, b)) = fit(&jittered) {
            t += &format!(
                "\nOver the jittered renders (spp ≥ 2) the RMSE falls as spp^{:.2} (a least-squares \
                 fit of log RMSE against log spp; uncorrelated noise gives −0.5, stratification of \
                 smooth regions more).\n",
                b
            );
        }
        let times: Vec<(f64, f64)> = rows
            .iter()
            .filter(|r| r.seconds > 0.0)
            .map(|r| (f64::from(r.spp).log10(), r.seconds.log10()))
            .collect();
        if let Some((_, b)) = fit(&times) {
            t += &format!("Time grows as spp^{b:.2}.\n");
        }
        // A count that is not a square leaves part of the last row of strata empty.
        let at = |n: u32| rows.iter().find(|r| r.spp == n).map(|r| r.rmse * f64::from(n).sqrt());
        for (a, b) in [(8, 9), (32, 36)] {
            if let (Some(x), Some(y)) = (at(a), at(b)) {
                t += &format!(
                    "RMSE × √spp at {a} spp (a {}-column grid with {} of its cells empty): {}; at {b} spp \
                     (a full {}×{} grid): {}.\n",
                    f64::from(a).sqrt().ceil(),
                    (f64::from(a).sqrt().ceil() as u32).pow(2) - a,
                    sig(x, 3),
                    f64::from(b).sqrt(),
                    f64::from(b).sqrt(),
                    sig(y, 3)
                );
            }
        }
        let short = name.trim_start_matches("csg-scenes/").trim_end_matches(".ron");
        rmse_plot.series.push(Series {
            name: short.to_owned(),
            points: rows.iter().map(|r| (f64::from(r.spp), r.rmse)).collect(),
        });
        if let Some(r2) = rows.iter().find(|r| r.spp == 2) {
            rmse_plot.series.push(Series {
                name: format!("{short}: ∝ 1/√spp from 2 spp"),
                points: rows
                    .iter()
                    .filter(|r| r.spp >= 2)
                    .map(|r| (f64::from(r.spp), r2.rmse * (2.0 / f64::from(r.spp)).sqrt()))
                    .collect(),
            });
        }
        time_plot.series.push(Series {
            name: short.to_owned(),
            points: rows.iter().map(|r| (r.seconds, r.rmse)).collect(),
        });
    }
    Ok(Section { title: "Images".into(), text: t, plots: vec![rmse_plot, time_plot] })
}
