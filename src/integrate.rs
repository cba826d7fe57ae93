//! Adaptive 1-D integration of piecewise-smooth functions with known
//! structure, used twice over to integrate span lengths into a volume.
//!
//! The integrand tells not only its value but a *signature*: a hash of its
//! combinatorial structure (for a ray, which surfaces it crosses, in order).
//! Where the signature is constant the function is smooth (analytic, with at
//! worst square-root behaviour at the ends, as at a silhouette). So:
//!
//! 1. sample a base grid plus caller-supplied points (the ends and middles of
//!    every leaf's extent, so that no primitive hides between samples);
//! 2. bisect every change of signature down to a *band* of width at most
//!    `w`; a band contributes at most `w · bound` of error, rigorously, since
//!    `|f| <= bound` everywhere;
//! 3. integrate each smooth piece between bands with tanh-sinh quadrature,
//!    which converges double-exponentially even with square-root ends; the
//!    error of a piece is taken as the difference of the last two levels,
//!    which overestimates the true error once the method converges. A node
//!    whose signature differs reveals a change the samples missed: it is
//!    bisected and the piece split.

use std::sync::atomic::{AtomicU64, Ordering};

use rayon::prelude::*;

/// A value of the integrand, its own error bound, and its structure.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sample {
    /// The value.
    pub value: f64,
    /// An error bound on `value` (0 for an exact value).
    pub err: f64,
    /// A hash of the structure; equal signatures mean one smooth piece.
    pub sig: u64,
}

/// An integral, its error bound and how many evaluations it took.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Estimate {
    /// The value.
    pub value: f64,
    /// An error bound (see the module docs for what it rests on).
    pub err: f64,
    /// Evaluations of the integrand.
    pub evals: u64,
    /// A hash of the ordered signatures of the smooth pieces: the
    /// structure of the integrand over the whole interval.
    pub sig: u64,
}

/// A hash step for signatures (the 64-bit finalizer of MurmurHash3).
#[must_use]
pub fn mix(h: u64, x: u64) -> u64 {
    let mut k = h ^ x.wrapping_mul(0x9E37_79B9_7F4A_7C15);
    k ^= k >> 33;
    k = k.wrapping_mul(0xFF51_AFD7_ED55_8CCD);
    k ^= k >> 33;
    k
}

/// Uniform base samples over the interval, before the caller's points.
const BASE_SAMPLES: usize = 32;
/// Tanh-sinh abscissae run over `t ∈ [−T_MAX, T_MAX]`; beyond it the weights
/// fall below 1e-12 of the half width, and abscissae round to the ends.
const T_MAX: f64 = 3.0;
/// The deepest tanh-sinh level (step 2⁻⁷, 769 nodes), for pieces too
/// narrow to halve.
const MAX_LEVEL: u32 = 7;
/// A piece not converged at this level (step 2⁻⁴, 97 nodes) is halved
/// instead of refined: smooth pieces converge by then, so it holds a kink
/// that the signature does not show (an edge of the silhouette, say), and
/// halving isolates it.
const SPLIT_LEVEL: u32 = 4;
/// At most this many smooth pieces per integral: past it, pieces are
/// accepted as they are, with their error estimates.
const MAX_PIECES: usize = 20_000;
/// Pieces narrower than this fraction of the interval are left out of the
/// structure signature: near a tangency, whether bisection finds such a
/// sliver depends on where it samples, and a signature that flickered with
/// it would send the next integral chasing noise. Their values still count.
const STRUCTURE_MIN: f64 = 1e-6;
/// A piece's error is taken as this many times its last refinement's move:
/// a smooth piece's true error is far smaller, and one with a kink the
/// signature misses (its moves shrink geometrically, by 4× a level at an
/// ideal kink, less elsewhere) stays within it for ratios up to 0.8.
const MOVE_SAFETY: f64 = 4.0;
/// The share of the error budget given to the bands.
const BAND_SHARE: f64 = 0.25;

type Point = (f64, Sample);

struct Run<'a, F> {
    f: &'a F,
    evals: AtomicU64,
    /// Band width.
    w: f64,
    /// `|f| <= bound`.
    bound: f64,
}

impl<F: Fn(f64) -> Sample + Sync> Run<'_, F> {
    fn eval(&self, x: f64) -> Point {
        self.evals.fetch_add(1, Ordering::Relaxed);
        (x, (self.f)(x))
    }

    /// Bisects between two samples of different signature down to bands.
    fn bisect(&self, l: Point, r: Point, bands: &mut Vec<(Point, Point)>) {
        let mut stack = vec![(l, r)];
        while let Some((l, r)) = stack.pop() {
            let m = 0.5 * (l.0 + r.0);
            if r.0 - l.0 <= self.w || m <= l.0 || m >= r.0 {
                bands.push((l, r));
                continue;
            }
            let pm = self.eval(m);
            if pm.1.sig == l.1.sig {
                stack.push((pm, r));
            } else if pm.1.sig == r.1.sig {
                stack.push((l, pm));
            } else {
                stack.push((l, pm));
                stack.push((pm, r));
            }
        }
    }
}

enum PieceOutcome {
    Done(Estimate),
    /// A signature change was found inside: these bands split the piece.
    Split(Vec<(Point, Point)>),
    /// Not converging: integrate the two halves separately.
    Halve,
}

/// How the pieces of an integral are found.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Pieces {
    /// By the integrand's signatures, bisected between samples.
    Signatures,
    /// At the given points, which are known to hold every jump; signatures
    /// are ignored, and kinks are found by halving pieces that do not
    /// converge.
    AtPoints,
}

/// Integrates `f` over `[a, b]` to an absolute error of about `tol`, where
/// `|f| <= bound` everywhere and `points` are extra places to sample (they
/// are clamped to the interval), with pieces found by signature.
pub fn integrate<F>(f: &F, a: f64, b: f64, points: &[f64], tol: f64, bound: f64) -> Estimate
where
    F: Fn(f64) -> Sample + Sync,
{
    integrate_pieces(f, a, b, points, tol, bound, Pieces::Signatures)
}

/// [`integrate`], with the pieces found as `pieces` says.
pub fn integrate_pieces<F>(
    f: &F,
    a: f64,
    b: f64,
    points: &[f64],
    tol: f64,
    bound: f64,
    pieces: Pieces,
) -> Estimate
where
    F: Fn(f64) -> Sample + Sync,
{
    if pieces == Pieces::AtPoints {
        let g = |x: f64| Sample { sig: 0, ..f(x) };
        return run_integral(&g, a, b, points, tol, bound, true);
    }
    run_integral(f, a, b, points, tol, bound, false)
}

fn run_integral<F>(f: &F, a: f64, b: f64, points: &[f64], tol: f64, bound: f64, at_points: bool) -> Estimate
where
    F: Fn(f64) -> Sample + Sync,
{
    if !(b > a) || bound == 0.0 {
        return Estimate::default();
    }
    let width = b - a;
    let run = Run {
        f,
        evals: AtomicU64::new(0),
        w: (BAND_SHARE * tol / bound / 64.0).max(width * 4.0 * f64::EPSILON),
        bound,
    };
    let mut xs: Vec<f64> = (0..=BASE_SAMPLES).map(|i| a + width * i as f64 / BASE_SAMPLES as f64).collect();
    xs.extend(points.iter().map(|p| p.clamp(a, b)));
    xs.sort_by(f64::total_cmp);
    xs.dedup();
    let samples: Vec<Point> = xs.par_iter().map(|&x| run.eval(x)).collect();
    let mut bands: Vec<(Point, Point)> = samples
        .par_windows(2)
        .filter(|w| w[0].1.sig != w[1].1.sig)
        .flat_map_iter(|w| {
            let mut out = Vec::new();
            run.bisect(w[0], w[1], &mut out);
            out
        })
        .collect();
    let mut total = Estimate::default();
    let rep = samples[samples.len() / 2];
    let mut queue = if at_points {
        samples.windows(2).map(|w| (w[0].0, w[1].0, w[0])).collect()
    } else {
        pieces_between(a, b, rep, &mut bands)
    };
    add_bands(&mut total, &bands, bound);
    let mut pieces_seen = 0usize;
    // The structure: (start, end, signature) of every finished piece.
    let mut done: Vec<(f64, f64, u64)> = Vec::new();
    while !queue.is_empty() {
        pieces_seen += queue.len();
        let force = pieces_seen > MAX_PIECES;
        let outcomes: Vec<(f64, f64, Point, PieceOutcome)> = queue
            .par_iter()
            .map(|&(pa, pb, rep)| {
                let piece_tol = (1.0 - BAND_SHARE) * tol * (pb - pa) / width;
                (pa, pb, rep, tanh_sinh(&run, pa, pb, rep, piece_tol, force))
            })
            .collect();
        queue = Vec::new();
        for (pa, pb, rep, outcome) in outcomes {
            match outcome {
                PieceOutcome::Done(e) => {
                    done.push((pa, pb, rep.1.sig));
                    total.value += e.value;
                    total.err += e.err;
                }
                PieceOutcome::Split(mut new_bands) => {
                    queue.extend(pieces_between(pa, pb, rep, &mut new_bands));
                    add_bands(&mut total, &new_bands, bound);
                }
                PieceOutcome::Halve => {
                    let mid = 0.5 * (pa + pb);
                    queue.push((pa, mid, rep));
                    queue.push((mid, pb, rep));
                }
            }
        }
    }
    total.evals = run.evals.load(Ordering::Relaxed);
    done.retain(|p| p.1 - p.0 >= STRUCTURE_MIN * width);
    done.sort_by(|x, y| x.0.total_cmp(&y.0));
    done.dedup_by_key(|p| p.2);
    total.sig = done.iter().fold(0x5EED, |h, p| mix(h, p.2));
    total
}

/// Adds the bands' trapezoid values and their rigorous error bounds.
fn add_bands(total: &mut Estimate, bands: &[(Point, Point)], bound: f64) {
    for (l, r) in bands {
        let w = r.0 - l.0;
        total.value += w * 0.5 * (l.1.value + r.1.value);
        total.err += w * bound;
    }
}

/// The smooth pieces of `[a, b]` left between sorted bands, each with a
/// sample of its own signature (`rep` when there is no band).
fn pieces_between(a: f64, b: f64, rep: Point, bands: &mut [(Point, Point)]) -> Vec<(f64, f64, Point)> {
    bands.sort_by(|x, y| x.0.0.total_cmp(&y.0.0));
    let mut out = Vec::new();
    let mut start = (a, rep);
    let mut first = true;
    for &(l, r) in bands.iter() {
        let piece_rep = if first { l } else { start.1 };
        if l.0 > start.0 {
            out.push((start.0, l.0, piece_rep));
        }
        start = (r.0, r);
        first = false;
    }
    if b > start.0 {
        out.push((start.0, b, if first { rep } else { start.1 }));
    }
    out
}

/// Tanh-sinh quadrature of one smooth piece, refined level by level.
fn tanh_sinh<F: Fn(f64) -> Sample + Sync>(
    run: &Run<'_, F>,
    a: f64,
    b: f64,
    rep: Point,
    tol: f64,
    force: bool,
) -> PieceOutcome {
    use std::f64::consts::FRAC_PI_2;
    let c = 0.5 * (a + b);
    let hw = 0.5 * (b - a);
    if b - a <= run.w {
        return PieceOutcome::Done(Estimate {
            value: (b - a) * rep.1.value,
            err: (b - a) * run.bound,
            ..Estimate::default()
        });
    }
    let mut sum = 0.0; // Σ w f over all nodes so far (without the step h)
    let mut err_sum = 0.0; // Σ w err
    let mut prev = f64::NAN;
    let mut prev_diff = f64::INFINITY;
    for level in 0..=MAX_LEVEL {
        let h = 0.5f64.powi(level as i32);
        let n = (T_MAX / h).floor() as i64;
        let step = if level == 0 { 1 } else { 2 };
        let start = if level == 0 { -n } else { -n + (n + 1).rem_euclid(2) };
        let mut k = start;
        while k <= n {
            let t = k as f64 * h;
            let u = FRAC_PI_2 * t.sinh();
            let x = c + hw * u.tanh();
            let w = hw * FRAC_PI_2 * t.cosh() / (u.cosh() * u.cosh());
            if x > a && x < b {
                let (_, s) = run.eval(x);
                if s.sig != rep.1.sig && !force {
                    let mut bands = Vec::new();
                    let (l, r) = if x < rep.0 { ((x, s), rep) } else { (rep, (x, s)) };
                    run.bisect(l, r, &mut bands);
                    return PieceOutcome::Split(bands);
                }
                sum += w * s.value;
                err_sum += w * s.err;
            }
            k += step;
        }
        let value = h * sum;
        let diff = (value - prev).abs();
        // Converged when two successive refinements both moved less than
        // `tol`: a smooth piece then has an error far below the last move,
        // and a piece with a hidden kink (moves shrinking 4× a level) below
        // a third of it.
        let converged = level >= 3 && MOVE_SAFETY * diff <= tol && MOVE_SAFETY * prev_diff <= tol;
        if converged || level == MAX_LEVEL || (force && level >= 2) {
            return PieceOutcome::Done(Estimate {
                value,
                err: MOVE_SAFETY * diff + h * err_sum,
                ..Estimate::default()
            });
        }
        prev_diff = diff;
        if level == SPLIT_LEVEL && b - a > 64.0 * run.w {
            return PieceOutcome::Halve;
        }
        prev = value;
    }
    unreachable!("the last level returns")
}

#[cfg(test)]
mod tests {
    use super::*;

    fn smooth(v: f64, sig: u64) -> Sample {
        Sample { value: v, err: 0.0, sig }
    }

    #[test]
    fn sqrt_ends_converge() {
        // ∫₀¹ √(1 − x²) dx = π/4, with a square-root end at 1.
        let f = |x: f64| smooth((1.0 - x * x).max(0.0).sqrt(), 1);
        let e = integrate(&f, 0.0, 1.0, &[], 1e-12, 1.0);
        assert!((e.value - std::f64::consts::FRAC_PI_4).abs() <= e.err.max(1e-14), "{e:?}");
        assert!(e.err < 1e-11, "{e:?}");
    }

    #[test]
    fn jumps_are_located() {
        // A step at x = 1/3 (not on any dyadic sample): ∫₀¹ = 2/3 · 2 + 1/3 · 1.
        let f = |x: f64| if x < 1.0 / 3.0 { smooth(1.0, 7) } else { smooth(2.0, 9) };
        let e = integrate(&f, 0.0, 1.0, &[], 1e-9, 2.0);
        let exact = 1.0 / 3.0 + 2.0 * 2.0 / 3.0;
        assert!((e.value - exact).abs() <= e.err, "{e:?}");
        assert!(e.err <= 1e-9, "{e:?}");
    }

    #[test]
    fn a_narrow_feature_between_samples_is_found_from_a_hint() {
        // A spike of width 1e-4 far from every base sample: found via a hint point.
        let f = |x: f64| if (x - 0.515).abs() < 5e-5 { smooth(1.0, 2) } else { smooth(0.0, 1) };
        let missed = integrate(&f, 0.0, 1.0, &[], 1e-9, 1.0);
        let found = integrate(&f, 0.0, 1.0, &[0.515], 1e-9, 1.0);
        assert!((found.value - 1e-4).abs() <= found.err, "{found:?}");
        // Without the hint the spike may or may not be seen by a tanh-sinh node;
        // either way the value never exceeds the truth.
        assert!(missed.value <= 1e-4 + missed.err);
    }
}
