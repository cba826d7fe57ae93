//! The span algebra on arbitrary span lists (the `spans` fuzz target).
//!
//! The bytes draw a tolerance and three raw lists of spans (unsorted,
//! overlapping, with ends on a coarse grid nudged by fractions of the
//! tolerance and by a few ulps, so that coincidences are common), then a
//! random expression over them. Checked:
//!
//! * every list the algebra returns is regular: sorted, disjoint, gaps and
//!   lengths above the tolerance;
//! * pointwise truth: at every parameter farther than twice the tolerance
//!   from every raw end, a list holds the parameter exactly when the boolean
//!   formula of its expression says so on the raw spans (this covers
//!   `from_unsorted` itself, and every operation);
//! * the set identities (commutation, association, distribution, the
//!   difference laws, absorption, idempotence) agree pointwise;
//! * every end a result reports lies exactly at a raw end's parameter, and
//!   names the leaf, part and flip of a raw end near it, its flip reversed
//!   once for each difference that subtracted it;
//! * the in-place forms (`combine_into`, `append_unsorted` + `regularize`)
//!   agree with the allocating ones, and `first_end_from` with a scan.

use super::Bytes;
use crate::model::BoolOp;
use crate::span::{Hit, Part, Span, SpanList};

/// The tolerances drawn: zero, rounding-sized, the kernel's usual range,
/// and coarser than the grid the ends are drawn on (everything fuses).
const EPSILONS: &[f64] = &[0.0, 1e-12, 1e-9, 1e-6, 0.01, 0.3];

/// Raw spans drawn per list, at most.
const MAX_SPANS: u8 = 7;

/// How far (in tolerances) a reported end's surface may come from the raw
/// end it names: each operation may move a label by one tolerance to the
/// lower leaf of two coincident ends, and the deepest expression has three
/// levels above the lists.
const LABEL_DRIFT: f64 = 4.0;

/// Parts drawn for ends, so that labels carry something to check.
const PARTS: &[Part] = &[Part::Sphere, Part::NegX, Part::PosZ, Part::Side, Part::Top, Part::Facet(7)];

/// The three operand lists are named by `leaf % 3`.
const LISTS: u32 = 3;

/// An expression over the three lists.
#[derive(Clone, Debug)]
enum Expr {
    List(usize),
    Op(BoolOp, Box<Expr>, Box<Expr>),
}

use Expr::List;

fn op(o: BoolOp, a: Expr, b: Expr) -> Expr {
    Expr::Op(o, Box::new(a), Box::new(b))
}
fn u(a: Expr, b: Expr) -> Expr {
    op(BoolOp::Union, a, b)
}
fn i(a: Expr, b: Expr) -> Expr {
    op(BoolOp::Intersection, a, b)
}
fn d(a: Expr, b: Expr) -> Expr {
    op(BoolOp::Difference, a, b)
}

impl Expr {
    /// Whether `t` is inside, by the formula on the raw spans.
    fn holds(&self, raw: &[Vec<Span>; 3], t: f64) -> bool {
        match self {
            List(k) => raw[*k].iter().any(|s| s.enter.t < t && t < s.exit.t),
            Self::Op(o, a, b) => {
                let (x, y) = (a.holds(raw, t), b.holds(raw, t));
                match o {
                    BoolOp::Union => x || y,
                    BoolOp::Intersection => x && y,
                    BoolOp::Difference => x && !y,
                }
            }
        }
    }

    /// The result through the allocating operations.
    fn eval(&self, lists: &[SpanList; 3], eps: f64) -> SpanList {
        match self {
            List(k) => lists[*k].clone(),
            Self::Op(o, a, b) => {
                let (x, y) = (a.eval(lists, eps), b.eval(lists, eps));
                let out = match o {
                    BoolOp::Union => x.union(&y, eps),
                    BoolOp::Intersection => x.intersection(&y, eps),
                    BoolOp::Difference => x.difference(&y, eps),
                };
                let mut again = SpanList::from_sorted([Span::new(hit(0.0), hit(1.0))], eps);
                x.combine_into(y.as_slice(), *o, eps, &mut again);
                assert_eq!(again, out, "combine_into differs from the operation for {self:?}");
                if matches!(o, BoolOp::Union) {
                    let mut gathered = x.clone();
                    gathered.append_unsorted(y.as_slice());
                    gathered.regularize(eps);
                    assert!(gathered.is_regular(eps), "regularize gave {gathered:?} for {self:?}");
                }
                out
            }
        }
    }

    /// Whether the list `k` occurs below an even number of subtractions
    /// (its ends' flips kept) and whether below an odd number (reversed).
    fn flips(&self, k: usize) -> [bool; 2] {
        match self {
            List(j) => [*j == k, false],
            Self::Op(o, a, b) => {
                let (x, mut y) = (a.flips(k), b.flips(k));
                if matches!(o, BoolOp::Difference) {
                    y.swap(0, 1);
                }
                [x[0] || y[0], x[1] || y[1]]
            }
        }
    }
}

fn hit(t: f64) -> Hit {
    Hit { t, leaf: u32::MAX, part: Part::Sphere, flip: false }
}

/// A parameter near the grid `k / 4`, nudged by fractions of `eps` or by
/// ulps, sometimes scaled far up or down.
fn value(b: &mut Bytes, eps: f64) -> f64 {
    let grid = b.quarter(-32, 32);
    let nudge = b.u8();
    let v = match nudge % 4 {
        0 => grid,
        1 => grid + f64::from(i32::from(nudge / 4 % 7) - 3) * eps / 2.0,
        2 => grid * (1.0 + f64::from(i32::from(nudge / 4 % 5) - 2) * f64::EPSILON),
        _ => grid + f64::from(nudge / 4) * eps / 64.0,
    };
    match b.u8() % 16 {
        0 => v * 1e6,
        1 => v * 1e-6,
        _ => v,
    }
}

fn raw_list(b: &mut Bytes, list: u32, eps: f64) -> Vec<Span> {
    let n = b.u8() % (MAX_SPANS + 1);
    (0..n)
        .map(|_| {
            let end = |b: &mut Bytes| {
                let t = value(b, eps);
                let leaf = list + LISTS * u32::from(b.u8() % 4);
                let part = b.pick(PARTS);
                Hit { t, leaf, part, flip: b.flag() }
            };
            let (x, y) = (end(b), end(b));
            if x.t <= y.t { Span::new(x, y) } else { Span::new(y, x) }
        })
        .collect()
}

fn gen_expr(b: &mut Bytes, depth: usize) -> Expr {
    let tag = b.u8();
    if depth >= 3 || tag.is_multiple_of(4) {
        return List(usize::from(tag / 4) % 3);
    }
    let o = [BoolOp::Union, BoolOp::Intersection, BoolOp::Difference][usize::from(tag / 4) % 3];
    op(o, gen_expr(b, depth + 1), gen_expr(b, depth + 1))
}

/// Pairs of expressions every set algebra makes equal, by name.
fn identities() -> Vec<(&'static str, Expr, Expr)> {
    let (a, b, c) = (|| List(0), || List(1), || List(2));
    vec![
        ("A ∪ B = B ∪ A", u(a(), b()), u(b(), a())),
        ("A ∩ B = B ∩ A", i(a(), b()), i(b(), a())),
        ("(A ∪ B) ∪ C = A ∪ (B ∪ C)", u(u(a(), b()), c()), u(a(), u(b(), c()))),
        ("(A ∩ B) ∩ C = A ∩ (B ∩ C)", i(i(a(), b()), c()), i(a(), i(b(), c()))),
        ("A ∩ (B ∪ C) = (A ∩ B) ∪ (A ∩ C)", i(a(), u(b(), c())), u(i(a(), b()), i(a(), c()))),
        ("A ∪ (B ∩ C) = (A ∪ B) ∩ (A ∪ C)", u(a(), i(b(), c())), i(u(a(), b()), u(a(), c()))),
        ("A − (B ∪ C) = (A − B) − C", d(a(), u(b(), c())), d(d(a(), b()), c())),
        ("A − (B ∩ C) = (A − B) ∪ (A − C)", d(a(), i(b(), c())), u(d(a(), b()), d(a(), c()))),
        ("A − B = A − (A ∩ B)", d(a(), b()), d(a(), i(a(), b()))),
        ("(A ∪ B) − C = (A − C) ∪ (B − C)", d(u(a(), b()), c()), u(d(a(), c()), d(b(), c()))),
        ("A ∪ (A ∩ B) = A", u(a(), i(a(), b())), a()),
        ("A ∩ (A ∪ B) = A", i(a(), u(a(), b())), a()),
        ("A ∪ A = A", u(a(), a()), a()),
        ("A ∩ A = A", i(a(), a()), a()),
        ("(A − B) ∩ B = ∅", i(d(a(), b()), b()), d(a(), a())),
    ]
}

/// Whether `t` lies strictly inside a span of `list`.
fn inside(list: &SpanList, t: f64) -> bool {
    list.as_slice().iter().any(|s| s.enter.t < t && t < s.exit.t)
}

/// Arbitrary span lists and an expression over them; see the module docs.
///
/// # Panics
/// If an invariant of the span algebra is broken.
pub fn spans(data: &[u8]) {
    let mut b = Bytes { data, at: 0 };
    let eps = b.pick(EPSILONS);
    let raw: [Vec<Span>; 3] = std::array::from_fn(|k| raw_list(&mut b, k as u32, eps));
    let lists: [SpanList; 3] = std::array::from_fn(|k| SpanList::from_unsorted(raw[k].clone(), eps));
    let ctx = || format!("at eps {eps}, raw lists {raw:?}");

    // The parameters to probe: between neighbouring raw ends and beyond
    // them, where every end is farther than twice the tolerance.
    let mut ends: Vec<f64> = raw.iter().flatten().flat_map(|s| [s.enter.t, s.exit.t]).collect();
    ends.sort_by(f64::total_cmp);
    ends.dedup();
    let mut probes: Vec<f64> = ends.windows(2).map(|w| w[0] + (w[1] - w[0]) / 2.0).collect();
    if let (Some(&lo), Some(&hi)) = (ends.first(), ends.last()) {
        probes.extend([lo - 1.0 - lo.abs(), hi + 1.0 + hi.abs()]);
    }
    probes.retain(|&t| ends.iter().all(|&e| (t - e).abs() > 2.0 * eps));

    let mut exprs: Vec<Expr> = (0..3).map(List).collect();
    exprs.push(gen_expr(&mut b, 0));
    for e in &exprs {
        let got = e.eval(&lists, eps);
        assert!(got.is_regular(eps), "{e:?} gave irregular spans {got:?} {}", ctx());
        for &t in &probes {
            assert_eq!(inside(&got, t), e.holds(&raw, t), "{e:?} at t = {t}: {got:?} {}", ctx());
        }
        check_labels(e, &got, &raw, eps, &ctx);
        check_first_end(&got, &probes, &ends);
    }
    for (name, lhs, rhs) in identities() {
        let (l, r) = (lhs.eval(&lists, eps), rhs.eval(&lists, eps));
        if let Some(&t) = probes.iter().find(|&&t| inside(&l, t) != inside(&r, t)) {
            panic!("{name} fails at t = {t}: {l:?} against {r:?} {}", ctx());
        }
    }
}

/// Every reported end sits at a raw end's parameter and names a raw end of
/// the same leaf and part within [`LABEL_DRIFT`] tolerances, with the flip
/// its subtractions give it.
fn check_labels(e: &Expr, got: &SpanList, raw: &[Vec<Span>; 3], eps: f64, ctx: &impl Fn() -> String) {
    let raw_ends = || raw.iter().flatten().flat_map(|s| [s.enter, s.exit]);
    for h in got.as_slice().iter().flat_map(|s| [s.enter, s.exit]) {
        assert!(raw_ends().any(|r| r.t == h.t), "{e:?}: end {h:?} is at no raw end's t {}", ctx());
        let k = (h.leaf % LISTS) as usize;
        let parity = e.flips(k);
        assert!(parity != [false; 2], "{e:?}: end {h:?} of a list not in it {}", ctx());
        let named = raw_ends().any(|r| {
            r.leaf == h.leaf
                && r.part == h.part
                && parity[usize::from(r.flip != h.flip)]
                && (r.t - h.t).abs() <= LABEL_DRIFT * eps
        });
        assert!(named, "{e:?}: end {h:?} names no raw end near it (flips possible: {parity:?}) {}", ctx());
    }
}

/// `first_end_from` agrees with a scan of the ends, from each probe and
/// from each end itself.
fn check_first_end(got: &SpanList, probes: &[f64], ends: &[f64]) {
    for &lo in probes.iter().chain(ends) {
        let scan = got
            .as_slice()
            .iter()
            .flat_map(|s| [s.enter.t, s.exit.t])
            .filter(|&t| t >= lo)
            .min_by(f64::total_cmp);
        assert_eq!(got.first_end_from(lo), scan, "first end from {lo} of {got:?}");
    }
}
