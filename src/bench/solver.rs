//! The naive against the stable quadratic: error in ulps against time per
//! ray, measured on the quadric primitives (sphere, cylinder side, cone side).
//!
//! Every ray is given in the primitive's local frame (the leaf's transform is
//! the identity, so mapping the world ray into the local frame is exact), and
//! its two side crossings are computed four ways:
//!
//! * **naive**: textbook coefficients `a = d·d`, `b = o·d`, `c = o·o − r²`
//!   from the local ray as given, and [`naive_roots`];
//! * **stable**: the same coefficients with fused multiply-adds (as the cone
//!   computes them) and [`roots`] (Kahan's discriminant, `q = −(b ± √disc)`);
//! * **naive, moved**: [`naive_roots`] after moving the origin to the point
//!   of the line nearest the primitive's centre, as `Leaf::span` does;
//! * **stable, moved**: [`roots`] with FMA coefficients after the move;
//! * **kernel**: what `Leaf::span` does: the move, then
//!   [`Primitive::local_span`] (the `(r − d)(r + d)` form for the sphere and
//!   the cylinder side, [`roots`] for the cone), with the same noise estimate.
//!
//! The reference is the same computation in double-double
//! ([`twofloat::TwoFloat`], about 106 bits) from the same f64 inputs
//! (primitive parameters, origin, direction), with no move: so it measures
//! the error of the whole f64 computation, the move included.

use std::hint::black_box;
use std::time::Instant;

use glam::DVec3;
use twofloat::TwoFloat;

use super::report::{Plot, Section, Series};
use crate::error::Result;
use crate::model::Primitive;
use crate::rng::Rng;
use crate::shape::quadratic::{naive_roots, roots};
use crate::shape::{LocalSpan, Precision};
use crate::tol::TANGENT_ULPS;

/// One ray against one primitive, in the primitive's local frame.
#[derive(Clone, Debug)]
pub struct Case {
    /// A sphere, a cylinder or a cone.
    pub prim: Primitive,
    /// The local origin.
    pub o: DVec3,
    /// The local direction, of unit length.
    pub d: DVec3,
}

/// The ways of solving that are compared.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Solver {
    /// Textbook coefficients and roots on the ray as given.
    Naive,
    /// FMA coefficients and the stable roots on the ray as given.
    Stable,
    /// Textbook coefficients and roots after the kernel's move of the origin.
    NaiveMoved,
    /// FMA coefficients and the stable roots after the move.
    StableMoved,
    /// The kernel's own leaf solve: the move, then the primitive's span.
    Kernel,
}

impl Solver {
    /// All of them, in table order.
    pub const ALL: [Self; 5] = [Self::Naive, Self::Stable, Self::NaiveMoved, Self::StableMoved, Self::Kernel];

    /// The column heading.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Self::Naive => "naive",
            Self::Stable => "stable",
            Self::NaiveMoved => "naive, moved",
            Self::StableMoved => "stable, moved",
            Self::Kernel => "kernel",
        }
    }

    /// The two crossings of the primitive's side, ascending, if the solver
    /// finds any.
    #[must_use]
    #[inline]
    pub fn solve(self, c: &Case) -> Option<(f64, f64)> {
        match self {
            Self::Naive => {
                let (a, b, cc) = coefficients(&c.prim, c.o, c.d, false);
                naive_roots(a, b, cc)
            }
            Self::Stable => {
                let (a, b, cc) = coefficients(&c.prim, c.o, c.d, true);
                roots(a, b, cc)
            }
            Self::NaiveMoved => {
                let (o, tc, _) = moved(c);
                let (a, b, cc) = coefficients(&c.prim, o, c.d, false);
                naive_roots(a, b, cc).map(|(x, y)| (x + tc, y + tc))
            }
            Self::StableMoved => {
                let (o, tc, _) = moved(c);
                let (a, b, cc) = coefficients(&c.prim, o, c.d, true);
                roots(a, b, cc).map(|(x, y)| (x + tc, y + tc))
            }
            Self::Kernel => {
                let (o, tc, prec) = moved(c);
                let s: LocalSpan = c.prim.local_span(o, c.d, prec)?;
                Some((s.t0 + tc, s.t1 + tc))
            }
        }
    }
}

/// The origin moved near the primitive's centre, the parameter it was moved
/// by, and the noise estimate: `Leaf::span` with an identity frame.
#[inline]
fn moved(c: &Case) -> (DVec3, f64, Precision) {
    let b = c.prim.local_bounds();
    let (center, size) = (b.center(), b.diagonal());
    let mag = c.o.abs().max_element() + size;
    let noise = TANGENT_ULPS * f64::EPSILON * mag;
    let prec = Precision { noise, parallel: noise * c.d.length() / (c.o.length() + size) };
    let tc = (center - c.o).dot(c.d) / c.d.length_squared();
    (c.o + c.d * tc, tc, prec)
}

/// `(a, b, c)` of the side's `a t² + 2 b t + c = 0`, plainly or with FMAs.
#[inline]
fn coefficients(p: &Primitive, o: DVec3, d: DVec3, fma: bool) -> (f64, f64, f64) {
    // Every quadric here is x² + y² + s z² − w(z)² with w linear in z.
    let (s, w0, wd) = match *p {
        Primitive::Sphere { r } => (1.0, r, 0.0),
        Primitive::Cylinder { r, .. } => (0.0, r, 0.0),
        Primitive::Cone { r0, r1, z0, z1 } => {
            let k = (r1 - r0) / (z1 - z0);
            (0.0, r0 + k * (o.z - z0), k * d.z)
        }
        _ => (0.0, 0.0, 0.0),
    };
    if fma {
        let a = d.x.mul_add(d.x, d.y.mul_add(d.y, (s * d.z).mul_add(d.z, -wd * wd)));
        let b = o.x.mul_add(d.x, o.y.mul_add(d.y, (s * o.z).mul_add(d.z, -w0 * wd)));
        let c = o.x.mul_add(o.x, o.y.mul_add(o.y, (s * o.z).mul_add(o.z, -w0 * w0)));
        (a, b, c)
    } else {
        let a = d.x * d.x + d.y * d.y + s * d.z * d.z - wd * wd;
        let b = o.x * d.x + o.y * d.y + s * o.z * d.z - w0 * wd;
        let c = o.x * o.x + o.y * o.y + s * o.z * o.z - w0 * w0;
        (a, b, c)
    }
}

/// The crossings in double-double from the same f64 inputs, ascending, with
/// each one's condition number: `|∇F| |d| / |∇F · d|` at the crossing, how
/// many times a move of the origin across the ray moves the crossing.
#[must_use]
pub fn reference(c: &Case) -> Option<[(TwoFloat, f64); 2]> {
    let t = |x: f64| TwoFloat::from(x);
    let (o, d) = (c.o, c.d);
    let (s, w0, wd, k) = match c.prim {
        Primitive::Sphere { r } => (t(1.0), t(r), t(0.0), t(0.0)),
        Primitive::Cylinder { r, .. } => (t(0.0), t(r), t(0.0), t(0.0)),
        Primitive::Cone { r0, r1, z0, z1 } => {
            let k = (t(r1) - t(r0)) / (t(z1) - t(z0));
            (t(0.0), t(r0) + k * (t(o.z) - t(z0)), k * t(d.z), k)
        }
        _ => return None,
    };
    let (ox, oy, oz, dx, dy, dz) = (t(o.x), t(o.y), t(o.z), t(d.x), t(d.y), t(d.z));
    let a = dx * dx + dy * dy + s * dz * dz - wd * wd;
    let b = ox * dx + oy * dy + s * oz * dz - w0 * wd;
    let cc = ox * ox + oy * oy + s * oz * oz - w0 * w0;
    let disc = b * b - a * cc;
    if disc.hi() < 0.0 || a.hi() == 0.0 {
        return None;
    }
    let sq = disc.sqrt();
    let q = if b.hi() >= 0.0 { -(b + sq) } else { sq - b };
    if q.hi() == 0.0 {
        return None;
    }
    let (mut x, mut y) = (q / a, cc / q);
    if x.hi() > y.hi() {
        std::mem::swap(&mut x, &mut y);
    }
    // The gradient of F at the crossing p = o + t d, and F's slope along d.
    let kappa = |tt: TwoFloat| {
        let p = DVec3::new((ox + dx * tt).hi(), (oy + dy * tt).hi(), (oz + dz * tt).hi());
        let w = (w0 + wd * tt).hi();
        let grad = DVec3::new(p.x, p.y, s.hi() * p.z - w * k.hi());
        let slope = sq.hi();
        if slope > 0.0 { grad.length() * d.length() / slope } else { f64::INFINITY }
    };
    Some([(x, kappa(x)), (y, kappa(y))])
}

/// The spacing of f64 at `|x|`.
#[must_use]
pub fn ulp(x: f64) -> f64 {
    let a = x.abs();
    if a == 0.0 {
        return f64::from_bits(1);
    }
    f64::from_bits(a.to_bits() + 1) - a
}

/// The errors of one solver on one ray's two crossings.
#[derive(Clone, Copy, Debug)]
pub struct RayError {
    /// `|t − t_ref|` in ulps of `t_ref`, the larger of the two ends.
    pub ulps_t: f64,
    /// `|t − t_ref|` in units of `ulp(t) + κ ulp(M)`, where κ is the
    /// crossing's condition number and M the largest coordinate of the
    /// local origin or of the primitive: the error as a multiple of what
    /// rounding the inputs by one ulp would cause. The larger of the ends.
    pub scaled: f64,
}

/// The error of `solver` on `case` against `reference`; `None` when the
/// solver finds no crossing where the reference does (a lost chord).
#[must_use]
pub fn error(solver: Solver, case: &Case, reference: &[(TwoFloat, f64); 2]) -> Option<RayError> {
    let (t0, t1) = solver.solve(case)?;
    let size = case.prim.local_bounds().max.abs().max_element();
    let m = case.o.abs().max_element().max(size);
    let mut out = RayError { ulps_t: 0.0, scaled: 0.0 };
    for (got, (want, kappa)) in [t0, t1].into_iter().zip(reference) {
        let err = (TwoFloat::from(got) - *want).hi().abs();
        let u = ulp(want.hi());
        out.ulps_t = out.ulps_t.max(err / u);
        out.scaled = out.scaled.max(err / (u + kappa * ulp(m)));
    }
    Some(out)
}

/// A family of rays.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Class {
    /// Radius 1, origin 2 to 10 away, aimed within 0.9 of the radius.
    Generic,
    /// Passing `r (1 − 10^-k)` from the centre or axis (cone: of the
    /// cross-section at the ray's height, the ray horizontal).
    NearTangent(i32),
    /// Like generic, with the origin this far away.
    Far(f64),
    /// Like generic, every length times this.
    Scale(f64),
    /// Origin `1e-6 r` outside the surface, heading in: a small root next to
    /// a large one (where the stable form is meant to matter).
    NearSurface,
}

impl Class {
    /// The classes of the report.
    pub const ALL: [Self; 11] = [
        Self::Generic,
        Self::NearTangent(3),
        Self::NearTangent(6),
        Self::NearTangent(9),
        Self::NearTangent(12),
        Self::Far(1e3),
        Self::Far(1e5),
        Self::Far(1e8),
        Self::Scale(1e-6),
        Self::Scale(1e6),
        Self::NearSurface,
    ];

    /// The row label.
    #[must_use]
    pub fn name(self) -> String {
        match self {
            Self::Generic => "generic".into(),
            Self::NearTangent(k) => format!("near-tangent 1e-{k}"),
            Self::Far(x) => format!("far {x:e}"),
            Self::Scale(x) => format!("radius {x:e}"),
            Self::NearSurface => "origin 1e-6 off the surface".into(),
        }
    }

    /// `n` rays of this class against each of the sphere, the cylinder side
    /// and the cone side, every one crossing the side twice (by the
    /// reference). Deterministic.
    #[must_use]
    pub fn cases(self, n: usize) -> Vec<Case> {
        let mut rng = Rng(0x9E37_79B9_7F4A_7C15 ^ (self.name().len() as u64 * 0x1000_0001));
        let scale = if let Self::Scale(x) = self { x } else { 1.0 };
        let prims = [
            Primitive::Sphere { r: scale },
            Primitive::Cylinder { r: scale, z0: -4.0 * scale, z1: 4.0 * scale },
            // Radius 1.25 at z = −1, 0.75 at z = 1 (times the scale).
            Primitive::Cone { r0: 1.25 * scale, r1: 0.75 * scale, z0: -scale, z1: scale },
        ];
        let mut out = Vec::new();
        for prim in prims {
            let mut made = 0;
            let mut tries = 0;
            while made < n && tries < 100 * n {
                tries += 1;
                let c = self.case(prim.clone(), scale, &mut rng);
                if reference(&c).is_some_and(|r| inside_slab(&prim, &c, &r)) {
                    out.push(c);
                    made += 1;
                }
            }
        }
        out
    }

    fn case(self, prim: Primitive, scale: f64, rng: &mut Rng) -> Case {
        let quadric_is_sphere = matches!(prim, Primitive::Sphere { .. });
        let shape = prim.clone();
        // Directions: any for the sphere, within ±0.1 of horizontal otherwise
        // (so both crossings are on the side).
        let dir = |rng: &mut Rng| {
            if quadric_is_sphere {
                rng.dir()
            } else {
                let phi = rng.range(0.0, std::f64::consts::TAU);
                DVec3::new(phi.cos(), phi.sin(), rng.range(-0.1, 0.1)).normalize()
            }
        };
        let radius_at = |z: f64| match shape {
            Primitive::Cone { r0, r1, z0, z1 } => r0 + (r1 - r0) / (z1 - z0) * (z - z0),
            Primitive::Sphere { r } | Primitive::Cylinder { r, .. } => r,
            _ => 0.0,
        };
        let target = |rng: &mut Rng| {
            let z = rng.range(-0.3, 0.3) * scale;
            let rad = if quadric_is_sphere { 0.9 * scale } else { 0.9 * radius_at(z) };
            let (u, v) = (rng.range(-1.0, 1.0), rng.range(-1.0, 1.0));
            DVec3::new(
                u * rad * std::f64::consts::FRAC_1_SQRT_2,
                v * rad * std::f64::consts::FRAC_1_SQRT_2,
                z,
            )
        };
        match self {
            Self::Generic | Self::Scale(_) | Self::Far(_) => {
                let dist = if let Self::Far(x) = self { x * scale } else { rng.range(2.0, 10.0) * scale };
                let d = dir(rng);
                let p = target(rng);
                Case { prim, o: p - d * dist, d }
            }
            Self::NearTangent(k) => {
                let q = 1.0 - 10f64.powi(-k);
                let dist = rng.range(2.0, 10.0) * scale;
                if quadric_is_sphere {
                    let d = rng.dir();
                    let u = d.any_orthonormal_vector();
                    let w = d.cross(u);
                    let phi = rng.range(0.0, std::f64::consts::TAU);
                    let p = (u * phi.cos() + w * phi.sin()) * (scale * q);
                    Case { prim, o: p - d * dist, d }
                } else {
                    let z = rng.range(-0.3, 0.3) * scale;
                    let phi = rng.range(0.0, std::f64::consts::TAU);
                    let d = DVec3::new(phi.cos(), phi.sin(), 0.0);
                    let p = DVec3::new(-d.y, d.x, 0.0) * (radius_at(z) * q) + DVec3::new(0.0, 0.0, z);
                    Case { prim, o: p - d * dist, d }
                }
            }
            Self::NearSurface => {
                // From a point of the surface, 1e-6 out, towards a target.
                let p = target(rng);
                let out = if quadric_is_sphere {
                    rng.dir()
                } else {
                    let phi = rng.range(0.0, std::f64::consts::TAU);
                    DVec3::new(phi.cos(), phi.sin(), 0.0)
                };
                let z = if quadric_is_sphere { 0.0 } else { rng.range(-0.3, 0.3) * scale };
                let rad = if quadric_is_sphere { scale } else { radius_at(z) };
                let o = out * rad * (1.0 + 1e-6) + DVec3::new(0.0, 0.0, z);
                Case { prim, o, d: (p - o).normalize() }
            }
        }
    }
}

/// Whether both reference crossings lie well within the primitive's slab.
fn inside_slab(prim: &Primitive, c: &Case, r: &[(TwoFloat, f64); 2]) -> bool {
    let (z0, z1) = match *prim {
        Primitive::Cylinder { z0, z1, .. } | Primitive::Cone { z0, z1, .. } => (z0, z1),
        _ => return true,
    };
    let margin = 0.01 * (z1 - z0);
    r.iter().all(|(t, _)| {
        let z = c.o.z + c.d.z * t.hi();
        z0 + margin < z && z < z1 - margin
    })
}

/// The errors of one solver over one class.
#[derive(Clone, Debug, Default)]
pub struct Stats {
    /// Median, 99th percentile and largest error, in ulps of t.
    pub median: f64,
    /// See [`Stats::median`].
    pub p99: f64,
    /// See [`Stats::median`].
    pub max: f64,
    /// The largest condition-scaled error (see [`RayError::scaled`]).
    pub max_scaled: f64,
    /// Rays whose chord the solver lost (no crossing where there is one).
    pub lost: usize,
    /// Rays measured.
    pub rays: usize,
}

/// The error statistics of `solver` over `cases`.
#[must_use]
pub fn stats(solver: Solver, cases: &[Case]) -> Stats {
    let mut ulps = Vec::new();
    let mut s = Stats { rays: cases.len(), ..Stats::default() };
    for c in cases {
        let Some(r) = reference(c) else { continue };
        match error(solver, c, &r) {
            Some(e) => {
                ulps.push(e.ulps_t);
                s.max_scaled = s.max_scaled.max(e.scaled);
            }
            None => s.lost += 1,
        }
    }
    ulps.sort_by(f64::total_cmp);
    let at = |q: f64| ulps.get(((ulps.len() as f64 - 1.0) * q).round() as usize).copied().unwrap_or(0.0);
    s.median = at(0.5);
    s.p99 = at(0.99);
    s.max = ulps.last().copied().unwrap_or(0.0);
    s
}

/// Nanoseconds per ray of each solver over `cases`, best of `runs`, the
/// solvers timed in turn within each run.
#[must_use]
pub fn timings(cases: &[Case], runs: usize) -> [f64; 5] {
    let mut best = [f64::INFINITY; 5];
    for _ in 0..runs.max(1) {
        for (i, solver) in Solver::ALL.into_iter().enumerate() {
            let start = Instant::now();
            let mut acc = 0.0;
            for c in cases {
                if let Some((a, b)) = black_box(solver).solve(black_box(c)) {
                    acc += a + b;
                }
            }
            black_box(acc);
            best[i] = best[i].min(start.elapsed().as_secs_f64() * 1e9 / cases.len().max(1) as f64);
        }
    }
    best
}

fn cell(s: &Stats) -> String {
    let lost = if s.lost > 0 { format!(" ({} lost)", s.lost) } else { String::new() };
    format!("{} / {} / {}{lost}", short(s.median), short(s.p99), short(s.max))
}

fn short(x: f64) -> String {
    if x == 0.0 {
        "0".into()
    } else if x < 100.0 {
        format!("{x:.1}")
    } else {
        format!("{x:.1e}")
    }
}

/// The report section.
///
/// # Errors
/// None today; the signature matches the other sections.
pub fn section(quick: bool) -> Result<Section> {
    let (n, runs) = if quick { (100, 3) } else { (1000, 9) };
    let mut errs = String::new();
    let mut scaled = String::new();
    let mut times = String::new();
    let head = Solver::ALL.map(Solver::name).join(" | ");
    let rule = "|---".repeat(Solver::ALL.len() + 1) + "|";
    errs.push_str(&format!("| class | {head} |\n{rule}\n"));
    scaled.push_str(&format!("| class | {head} |\n{rule}\n"));
    times.push_str(&format!("| class | {head} |\n{rule}\n"));
    let mut series: Vec<Series> =
        Solver::ALL.iter().map(|s| Series { name: s.name().into(), points: Vec::new() }).collect();
    for class in Class::ALL {
        let cases = class.cases(n);
        let st = Solver::ALL.map(|s| stats(s, &cases));
        let ns = timings(&cases, runs);
        let name = class.name();
        let row = |f: &dyn Fn(usize) -> String| (0..Solver::ALL.len()).map(f).collect::<Vec<_>>().join(" | ");
        errs.push_str(&format!("| {name} | {} |\n", row(&|i| cell(&st[i]))));
        scaled.push_str(&format!("| {name} | {} |\n", row(&|i| short(st[i].max_scaled))));
        times.push_str(&format!("| {name} | {} |\n", row(&|i| format!("{:.1}", ns[i]))));
        for (i, s) in series.iter_mut().enumerate() {
            // A lost chord has no finite error: plotted at 1e17 ulps.
            let y = if st[i].lost > 0 { 1e17 } else { st[i].max.max(0.1) };
            s.points.push((ns[i], y));
        }
    }
    let text = format!(
        "Each class has {n} rays against each of a sphere, a cylinder's side and a cone's side \
         (3 × {n}), every one crossing the side twice by the reference. Rays are given in the \
         primitive's local frame (an identity leaf transform, so the world-to-local map is exact); \
         the five solvers are described in `bench::solver`: **naive** (textbook coefficients and \
         roots on the ray as given), **stable** (FMA coefficients, Kahan's discriminant and the \
         `q = −(b ± √disc)` roots on the ray as given), **naive, moved** and **stable, moved** (the \
         same after the kernel's move of the origin to the point nearest the centre) and **kernel** \
         (the move and the primitive's own span, as `Leaf::span`: the `(r − d)(r + d)` form for the \
         sphere and the cylinder, the stable roots for the cone). The reference is the same equation solved in \
         double-double from the same f64 inputs, without the move.\n\n\
         **Error in ulps of t**: `|t − t_ref| / ulp(t_ref)`, the worse of the two crossings of a \
         ray; median / 99th percentile / max per class. \"lost\" counts rays whose chord the \
         solver did not find (a negative discriminant, or the kernel deciding the ray is tangent \
         within its noise).\n\n{errs}\n\
         **Condition-scaled error**: the largest `|t − t_ref| / (ulp(t) + κ·ulp(M))`, where κ is \
         the crossing's condition number (`|∇F|/|∇F·d|`, how far the crossing moves per unit move \
         of the ray across itself, `r/h` for a sphere chord of half-length h) and M the largest \
         coordinate of the origin or the primitive: the error as a multiple of what rounding the \
         inputs by one ulp causes anyway. Near 1 is as good as f64 allows.\n\n{scaled}\n\
         **Time per ray** (ns, coefficients and roots, best of {runs} runs, the solvers timed in \
         turn in each run on the same black-boxed rays, one thread). The stable and kernel columns \
         use `mul_add`, which in a build for baseline x86-64 (no FMA instruction enabled) is a call \
         to the C library's `fma`, part of their extra time:\n\n{times}\n\
         What it shows: on the same coefficients the stable quadratic gains little over the \
         naive one (compare the first two columns): in a ray tracer the damage is done before the \
         roots, in `c = o·o − r²`, which cancels at the scale of `|o|²` whatever the \
         discriminant's form. What matters is the kernel's move of the origin to the point nearest \
         the centre, which makes `c` cancel at the scale of `r²` instead: rays from far away go \
         from up to 10⁸ ulps (and lost chords at 1e8) to about one ulp, and near-tangent rays to \
         within one condition-scaled ulp. Their errors in ulps of t, which grow as `1/√(2·10^-k)`, \
         are the rounding of the moved origin (one ulp of the radius) times the condition number: \
         f64 cannot do better from a rounded origin, and once the origin is moved, neither the stable \
         roots nor the `(r − d)(r + d)` form is more accurate there than the textbook roots (the last \
         three columns); the \
         kernel's extra time pays for its noise estimate and the cap clipping, which decide \
         tangency and the slab. Near a surface (a small root next to a large one, the textbook \
         case for the stable form) the stable roots on the ray as given gain a factor of about 3 in ulps of t, but \
         every form stays within one or two condition-scaled ulps: the small t is known to a few \
         ulps of the radius, which is all the hit point can carry.\n"
    );
    Ok(Section {
        title: "The naive against the stable quadratic: error in ulps against time per ray".into(),
        text,
        plots: vec![Plot {
            file: "solver-error-vs-time".into(),
            title: "Largest error per ray class against time per ray (a point per class; 0 drawn \
                    at 0.1, a lost chord at 1e17)"
                .into(),
            x_label: "time per ray (ns)".into(),
            y_label: "largest error (ulps of t)".into(),
            log_x: false,
            log_y: true,
            series,
        }],
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The condition-scaled error of the stable solves after the move (the
    /// kernel's, and the stable roots) on near-tangent and far rays
    /// stays within this many units. Reason: the move of the origin rounds
    /// it by about one ulp of the radius and the solve t by about one ulp
    /// (measured: below 1); the naive form on the ray as given cancels at
    /// the scale of the origin's distance squared instead, 2 to 10⁸ times
    /// worse in these classes.
    const KERNEL_SCALED_ULPS: f64 = 4.0;

    #[test]
    fn the_stable_solves_are_within_their_bound_where_the_naive_form_is_not() {
        for class in [Class::NearTangent(9), Class::NearTangent(12), Class::Far(1e5), Class::Far(1e8)] {
            let cases = class.cases(50);
            assert_eq!(cases.len(), 150, "{}", class.name());
            for solver in [Solver::StableMoved, Solver::Kernel] {
                let s = stats(solver, &cases);
                assert_eq!(s.lost, 0, "{} {}", class.name(), solver.name());
                assert!(s.max_scaled <= KERNEL_SCALED_ULPS, "{}: {} {s:?}", class.name(), solver.name());
            }
            let naive = stats(Solver::Naive, &cases);
            assert!(
                naive.lost > 0 || naive.max_scaled > KERNEL_SCALED_ULPS,
                "{}: naive {naive:?}",
                class.name()
            );
        }
    }

    #[test]
    fn the_reference_agrees_with_closed_form_chords() {
        // A ray along x at height y through the unit sphere: t = 10 ± √(1 − y²).
        let c = Case { prim: Primitive::Sphere { r: 1.0 }, o: DVec3::new(-10.0, 0.5, 0.0), d: DVec3::X };
        let r = reference(&c).unwrap();
        let h = 0.75f64.sqrt();
        assert!((r[0].0.hi() - (10.0 - h)).abs() <= 2.0 * ulp(10.0));
        assert!((r[1].0.hi() - (10.0 + h)).abs() <= 2.0 * ulp(10.0));
        assert!((r[0].1 - 1.0 / h).abs() < 1e-12);
    }
}
