//! What depth and width cost: time and memory of deep and wide trees, as
//! they grow tenfold at a time.
//!
//! Three families, each at sizes a factor of ten apart:
//! * a **wide union** of `n` spheres built in code ([`super::sphere_union`]);
//! * **unions nested `n` deep**, as RON text, a ball and a translation per
//!   level: the compiler flattens the chain into one union of `n` balls;
//! * **differences nested `n` deep**, as RON text, `B0 − (B1 − (B2 − …))`
//!   for concentric boxes: a chain that cannot be flattened.
//!
//! For each it measures reading and compiling (seconds, the most bytes live
//! at once, and the bytes the solid keeps), and the time per ray of a few
//! kinds of rays. The exponent between two sizes, `log(cost ratio) /
//! log(10)`, is 1 for linear growth and 0 for constant.

use std::fmt::Write as _;
use std::hint::black_box;
use std::time::Instant;

use glam::DVec3;

use super::alloc;
use super::report::{Plot, Section, Series};
use crate::csg::{Scratch, Solid};
use crate::error::Result;
use crate::load::{Format, parse_model};
use crate::ray::Ray;

/// One family at one size.
#[derive(Clone, Debug)]
pub struct Measurement {
    /// The family.
    pub family: &'static str,
    /// Its size: primitives, or levels.
    pub n: usize,
    /// Seconds to read (where it is text) and compile.
    pub build_seconds: f64,
    /// The most bytes live at once while reading and compiling, above
    /// what was live before.
    pub peak_bytes: usize,
    /// The bytes the compiled solid keeps.
    pub solid_bytes: usize,
    /// Microseconds per ray, by kind of ray.
    pub ray_micros: Vec<(&'static str, f64)>,
}

/// The sizes measured: tenfold steps, fewer when `quick`.
fn sizes(quick: bool, full: &[usize]) -> Vec<usize> {
    if quick { full.iter().copied().take(2).map(|n| n / 10).collect() } else { full.to_vec() }
}

/// Reads and compiles with `build`, counting time and bytes.
fn measure_build(build: impl FnOnce() -> Result<Solid>) -> Result<(Solid, f64, usize, usize)> {
    let before = alloc::live();
    alloc::reset_peak();
    let start = Instant::now();
    let solid = build()?;
    let seconds = start.elapsed().as_secs_f64();
    let peak = alloc::peak().saturating_sub(before);
    let kept = alloc::live().saturating_sub(before);
    Ok((solid, seconds, peak, kept))
}

/// Microseconds per classification of `ray` over the whole line, best of
/// enough repetitions to fill about 50 ms (at least one).
fn ray_micros(solid: &Solid, ray: &Ray) -> f64 {
    let mut scratch = Scratch::default();
    let mut best = f64::INFINITY;
    let mut spent = 0.0;
    let mut reps = 0;
    while reps < 3 || (spent < 0.05 && reps < 10_000) {
        let start = Instant::now();
        let spans = solid.spans_with(black_box(ray), f64::NEG_INFINITY, f64::INFINITY, &mut scratch);
        black_box(spans.len());
        let s = start.elapsed().as_secs_f64();
        best = best.min(s);
        spent += s;
        reps += 1;
    }
    best * 1e6
}

/// Microseconds per ray, averaged over a fan of primary rays at the unit
/// cube from outside (most of them hit).
fn fan_micros(solid: &Solid) -> f64 {
    let eye = DVec3::new(0.3, -4.0, 2.5);
    let rays: Vec<Ray> = (0..32)
        .flat_map(|j| {
            (0..32).map(move |i| {
                let at = DVec3::new(f64::from(i) / 15.5 - 1.0, 0.0, f64::from(j) / 15.5 - 1.0);
                Ray::new(eye, at - eye)
            })
        })
        .collect();
    let mut scratch = Scratch::default();
    let mut best = f64::INFINITY;
    for _ in 0..3 {
        let start = Instant::now();
        for r in &rays {
            black_box(solid.spans_with(black_box(r), 0.0, f64::INFINITY, &mut scratch).len());
        }
        best = best.min(start.elapsed().as_secs_f64());
    }
    best * 1e6 / rays.len() as f64
}

/// `Union(translate: (1, 0, 0), children: [Sphere(r: 0.4), ` repeated `n`
/// times: a ball at x = 1, 2, …, n.
pub fn nested_unions(n: usize) -> String {
    let mut text = String::with_capacity(n * 64);
    for _ in 0..n {
        text.push_str("Union(translate: (1, 0, 0), children: [Sphere(r: 0.4),\n");
    }
    text.push_str("Sphere(r: 0.4)\n");
    for _ in 0..n {
        text.push_str("])\n");
    }
    text
}

/// `B0 − (B1 − (… − B(n−1)))` for concentric boxes of half-widths n, n − 1,
/// …, 1.
pub fn nested_differences(n: usize) -> String {
    let mut text = String::with_capacity(n * 64);
    for k in 0..n - 1 {
        let _ = writeln!(text, "Difference(children: [Box(size: {}, center: true),", 2 * (n - k));
    }
    text.push_str("Box(size: 2, center: true)\n");
    for _ in 0..n - 1 {
        text.push_str("])\n");
    }
    text
}

/// Measures every family at its sizes.
///
/// # Errors
/// If a generated model fails to read or compile (a defect).
pub fn measure(quick: bool) -> Result<Vec<Measurement>> {
    let mut out = Vec::new();
    for n in sizes(quick, &[100, 1_000, 10_000, 100_000]) {
        let model = super::sphere_union(n);
        let (solid, build_seconds, peak_bytes, solid_bytes) = measure_build(|| Solid::build(&model))?;
        let ray_micros = vec![
            ("a fan of primary rays", fan_micros(&solid)),
            (
                "one line through the cube",
                ray_micros(&solid, &Ray::new(DVec3::new(-3.0, 0.1, 0.2), DVec3::X)),
            ),
        ];
        out.push(Measurement { family: "wide union", n, build_seconds, peak_bytes, solid_bytes, ray_micros });
    }
    for n in sizes(quick, &[1_000, 10_000, 100_000]) {
        let text = nested_unions(n);
        let (solid, build_seconds, peak_bytes, solid_bytes) = measure_build(|| {
            let model = parse_model("nested-unions.ron", &text, Format::Ron)?;
            Solid::build(&model)
        })?;
        let along = Ray::new(DVec3::new(-1.0, 0.0, 0.0), DVec3::X);
        let across = Ray::new(DVec3::new(n as f64 / 2.0, -5.0, 0.0), DVec3::Y);
        let ray_micros = vec![
            ("along all n balls", ray_micros(&solid, &along)),
            ("across one ball", ray_micros(&solid, &across)),
        ];
        out.push(Measurement {
            family: "nested unions",
            n,
            build_seconds,
            peak_bytes,
            solid_bytes,
            ray_micros,
        });
    }
    for n in sizes(quick, &[100, 1_000, 10_000]) {
        let text = nested_differences(n);
        let (solid, build_seconds, peak_bytes, solid_bytes) = measure_build(|| {
            let model = parse_model("nested-differences.ron", &text, Format::Ron)?;
            Solid::build(&model)
        })?;
        let h = n as f64;
        // Only the outermost box's walls, then every box.
        let outer = Ray::new(DVec3::new(-2.0 * h, h - 0.25, h - 0.25), DVec3::X);
        let all = Ray::new(DVec3::new(-2.0 * h, 0.5, 0.5), DVec3::X);
        let ray_micros = vec![
            ("through the outer box only", ray_micros(&solid, &outer)),
            ("through all n boxes", ray_micros(&solid, &all)),
        ];
        out.push(Measurement {
            family: "nested differences",
            n,
            build_seconds,
            peak_bytes,
            solid_bytes,
            ray_micros,
        });
    }
    Ok(out)
}

/// The growth exponent from `a` to `b` over sizes `na` to `nb`.
fn exponent(a: f64, b: f64, na: usize, nb: usize) -> f64 {
    (b / a).ln() / (nb as f64 / na as f64).ln()
}

/// What the measurements show, from their exponents between the two
/// largest sizes of each family.
fn summary(rows: &[Measurement]) -> String {
    let mut text = String::from("\nBetween the two largest sizes of each family:\n\n");
    let mut quadratic = None;
    for fam in ["wide union", "nested unions", "nested differences"] {
        let of: Vec<&Measurement> = rows.iter().filter(|r| r.family == fam).collect();
        let [.., a, b] = of.as_slice() else { continue };
        let rays: Vec<String> = a
            .ray_micros
            .iter()
            .zip(&b.ray_micros)
            .map(|((kind, ta), (_, tb))| format!("{kind} {:.2}", exponent(*ta, *tb, a.n, b.n)))
            .collect();
        let _ = writeln!(
            text,
            "- **{fam}** ({} → {}): build time grew with exponent {:.2}, kept memory with {:.2} ({:.0} bytes \
             per primitive or level), rays with {}.",
            a.n,
            b.n,
            exponent(a.build_seconds, b.build_seconds, a.n, b.n),
            exponent(a.solid_bytes as f64, b.solid_bytes as f64, a.n, b.n),
            b.solid_bytes as f64 / b.n as f64,
            rays.join(", ")
        );
        if fam == "nested differences" {
            quadratic = b
                .ray_micros
                .iter()
                .zip(&a.ray_micros)
                .find(|(r, _)| r.0 == "through all n boxes")
                .map(|((_, tb), (_, ta))| exponent(*ta, *tb, a.n, b.n));
        }
    }
    if let Some(e) = quadratic {
        let _ = write!(
            text,
            "\nA ray through all n boxes of the difference chain grows with exponent {e:.2}, where its answer \
             has only n spans. Every level's span list is as long as the boxes below it (n − k spans at level \
             k), and the interval algebra computes each of them, so the work is the sum of the intermediate \
             answers, about n²/2 span ends, not the size of the final one. A representation of span lists \
             that complements in place (a list of boundary points with a lazy complement flag) would make \
             such a chain linear; it is not built. A ray that meets only the outer box stops at the first \
             level whose box it misses, at any depth.\n"
        );
    }
    text
}

/// The section of the accuracy report: what depth and width cost.
///
/// # Errors
/// As [`measure`].
pub fn section(quick: bool) -> Result<Section> {
    let rows = measure(quick)?;
    let counted = alloc::installed();
    let mut text = String::new();
    text.push_str(
        "Three families of trees, each at sizes ten times apart: a union of n spheres built in code; unions \
         nested n deep as RON text, with a ball and a translation at each level (the compiler flattens them \
         into one union of n + 1 balls); and right-nested differences `B0 − (B1 − (B2 − …))` of n concentric \
         boxes as RON text, which cannot be flattened. *Build* is reading (for text) and compiling. *Peak* is \
         the most bytes live at once during the build, above what was live before; *kept* is what the \
         compiled solid holds. Rays are classified over the whole line (all spans), best of several runs. \
         The exponent compares each size with the one before: 1 is linear growth, 0 constant.\n\n",
    );
    if !counted {
        text.push_str("(Memory was not counted: this program does not install the counting allocator.)\n\n");
    }
    text.push_str("| family | n | build (s) | exp. | peak (MB) | kept (MB) | kept per n (bytes) | exp. | rays (µs per ray) |\n");
    text.push_str("|---|---:|---:|---:|---:|---:|---:|---:|---|\n");
    let mut prev: Option<&Measurement> = None;
    for r in &rows {
        let same = prev.filter(|p| p.family == r.family);
        let exp = |f: &dyn Fn(&Measurement) -> f64| {
            same.map_or_else(|| "".to_owned(), |p| format!("{:.2}", exponent(f(p), f(r), p.n, r.n)))
        };
        let rays: Vec<String> = r
            .ray_micros
            .iter()
            .enumerate()
            .map(|(i, (kind, us))| {
                let e = same.map_or_else(String::new, |p| {
                    format!(" (exp. {:.2})", exponent(p.ray_micros[i].1, *us, p.n, r.n))
                });
                format!("{kind}: {us:.3}{e}")
            })
            .collect();
        let _ = writeln!(
            text,
            "| {} | {} | {:.4} | {} | {:.2} | {:.2} | {:.0} | {} | {} |",
            r.family,
            r.n,
            r.build_seconds,
            exp(&|m| m.build_seconds),
            r.peak_bytes as f64 / 1e6,
            r.solid_bytes as f64 / 1e6,
            r.solid_bytes as f64 / r.n as f64,
            exp(&|m| m.solid_bytes as f64),
            rays.join("; ")
        );
        prev = Some(r);
    }
    text.push_str(&summary(&rows));
    let families = ["wide union", "nested unions", "nested differences"];
    let series = |f: &dyn Fn(&Measurement) -> f64, suffix: &str| -> Vec<Series> {
        families
            .iter()
            .map(|fam| Series {
                name: format!("{fam}{suffix}"),
                points: rows.iter().filter(|r| r.family == *fam).map(|r| (r.n as f64, f(r))).collect(),
            })
            .collect()
    };
    let mut ray_series = Vec::new();
    for fam in families {
        let of: Vec<&Measurement> = rows.iter().filter(|r| r.family == fam).collect();
        let Some(first) = of.first() else { continue };
        for (i, (kind, _)) in first.ray_micros.iter().enumerate() {
            ray_series.push(Series {
                name: format!("{fam}: {kind}"),
                points: of.iter().map(|r| (r.n as f64, r.ray_micros[i].1)).collect(),
            });
        }
    }
    let mut plots = vec![Plot {
        file: "scaling-build".to_owned(),
        title: "Reading and compiling".to_owned(),
        x_label: "n (primitives or levels)".to_owned(),
        y_label: "seconds".to_owned(),
        log_x: true,
        log_y: true,
        series: series(&|m| m.build_seconds, ""),
    }];
    if counted {
        plots.push(Plot {
            file: "scaling-memory".to_owned(),
            title: "Memory per primitive or level".to_owned(),
            x_label: "n (primitives or levels)".to_owned(),
            y_label: "bytes per n".to_owned(),
            log_x: true,
            log_y: true,
            series: [
                series(&|m| m.peak_bytes as f64 / m.n as f64, " (peak)"),
                series(&|m| m.solid_bytes as f64 / m.n as f64, " (kept)"),
            ]
            .concat(),
        });
    }
    plots.push(Plot {
        file: "scaling-rays".to_owned(),
        title: "Time per ray".to_owned(),
        x_label: "n (primitives or levels)".to_owned(),
        y_label: "µs per ray".to_owned(),
        log_x: true,
        log_y: true,
        series: ray_series,
    });
    Ok(Section { title: "What depth and width cost".to_owned(), text, plots })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn generated_models_have_the_sizes_they_claim() {
        let u = parse_model("u.ron", &nested_unions(50), Format::Ron).unwrap();
        let s = Solid::build(&u).unwrap();
        assert_eq!(s.primitive_count(), 51);
        let d = parse_model("d.ron", &nested_differences(40), Format::Ron).unwrap();
        let s = Solid::build(&d).unwrap();
        assert_eq!((s.primitive_count(), s.tree_depth()), (40, 40));
        // Through all 40 boxes: a shell every other box, 40 spans.
        let spans =
            s.spans(&Ray::new(DVec3::new(-80.0, 0.5, 0.5), DVec3::X), f64::NEG_INFINITY, f64::INFINITY);
        assert_eq!(spans.len(), 40);
        let outer =
            s.spans(&Ray::new(DVec3::new(-80.0, 39.75, 39.75), DVec3::X), f64::NEG_INFINITY, f64::INFINITY);
        assert_eq!(outer.len(), 1);
    }

    #[test]
    fn exponents_read_growth() {
        assert!((exponent(1.0, 10.0, 100, 1000) - 1.0).abs() < 1e-12);
        assert!((exponent(1.0, 100.0, 100, 1000) - 2.0).abs() < 1e-12);
        assert!(exponent(3.0, 3.0, 10, 100).abs() < 1e-12);
    }
}
