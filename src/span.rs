//! Spans: the 1-D interval algebra at the heart of ray classification.
//!
//! A [`SpanList`] holds the parts of a ray that lie inside a solid. It is
//! always sorted and disjoint, with gaps and lengths above the tolerance it
//! was built with. Each end is a [`Hit`]: the ray parameter, the leaf whose
//! surface was crossed, which part of that surface, and whether the surface
//! normal must be flipped (surfaces of subtracted operands face inwards).
//! Normals and texture coordinates are not carried: they are computed later,
//! only for the hit that is used.

use smallvec::SmallVec;

/// Which part of a primitive's surface a ray crossed.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Part {
    /// The surface of a sphere.
    Sphere,
    /// A box face, normal −x.
    NegX,
    /// A box face, normal +x.
    PosX,
    /// A box face, normal −y.
    NegY,
    /// A box face, normal +y.
    PosY,
    /// A box face, normal −z.
    NegZ,
    /// A box face, normal +z.
    PosZ,
    /// The curved side of a cylinder or cone.
    Side,
    /// The bottom cap (z = z0) of a cylinder or cone.
    Bottom,
    /// The top cap (z = z1) of a cylinder or cone.
    Top,
    /// The surface of a torus.
    Torus,
    /// A triangle of a mesh, by its index in the mesh.
    Facet(u32),
}

impl Part {
    /// A number that tells parts apart (the facet's index above 16).
    #[must_use]
    pub fn key(self) -> u64 {
        match self {
            Self::Sphere => 0,
            Self::NegX => 1,
            Self::PosX => 2,
            Self::NegY => 3,
            Self::PosY => 4,
            Self::NegZ => 5,
            Self::PosZ => 6,
            Self::Side => 7,
            Self::Bottom => 8,
            Self::Top => 9,
            Self::Torus => 10,
            Self::Facet(k) => 16 + u64::from(k),
        }
    }

    /// A short human-readable name.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Self::Sphere => "surface",
            Self::NegX => "-x face",
            Self::PosX => "+x face",
            Self::NegY => "-y face",
            Self::PosY => "+y face",
            Self::NegZ => "-z face",
            Self::PosZ => "+z face",
            Self::Side => "side",
            Self::Bottom => "bottom cap",
            Self::Top => "top cap",
            Self::Torus => "surface",
            Self::Facet(_) => "facet",
        }
    }
}

/// One end of a span: where the ray crosses a leaf's surface.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Hit {
    /// The ray parameter (a distance, for unit rays).
    pub t: f64,
    /// The index of the leaf crossed.
    pub leaf: u32,
    /// The part of the leaf's surface crossed.
    pub part: Part,
    /// Whether the leaf's outward normal must be reversed to point out of
    /// the solid (true for surfaces of subtracted operands).
    pub flip: bool,
}

impl Hit {
    /// The same crossing seen from the other side.
    #[must_use]
    pub fn flipped(self) -> Self {
        Self { flip: !self.flip, ..self }
    }
}

/// A part of a ray inside a solid, from `enter` to `exit`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Span {
    /// Where the ray enters.
    pub enter: Hit,
    /// Where it leaves.
    pub exit: Hit,
}

impl Span {
    /// The span from `enter` to `exit`.
    ///
    /// # Panics
    /// In debug builds, if `exit.t < enter.t` or either is NaN.
    #[must_use]
    pub fn new(enter: Hit, exit: Hit) -> Self {
        debug_assert!(enter.t <= exit.t, "span ends out of order: {} > {}", enter.t, exit.t);
        Self { enter, exit }
    }

    /// `exit.t - enter.t`.
    #[must_use]
    pub fn len(&self) -> f64 {
        self.exit.t - self.enter.t
    }
}

/// Storage for spans: a few inline, more on the heap.
pub type SpanVec = SmallVec<[Span; INLINE_SPANS]>;

/// Spans a [`SpanList`] holds without a heap buffer: a convex primitive's
/// one, or a torus's two.
pub const INLINE_SPANS: usize = 2;

/// A sorted, disjoint list of spans, regularized at a tolerance: no gap and
/// no span is shorter than the tolerance it was built with.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SpanList {
    spans: SpanVec,
}

impl SpanList {
    /// The empty list.
    #[must_use]
    pub fn new() -> Self {
        Self { spans: SmallVec::new() }
    }

    /// A list of one span, or the empty list if it is not longer than `eps`.
    #[must_use]
    pub fn single(span: Span, eps: f64) -> Self {
        let mut spans = SmallVec::new();
        if span.len() > eps {
            spans.push(span);
        }
        Self { spans }
    }

    /// A list from spans in any order, possibly overlapping: they are sorted,
    /// merged and regularized at `eps`.
    #[must_use]
    pub fn from_unsorted(mut raw: Vec<Span>, eps: f64) -> Self {
        raw.retain(|s| s.enter.t <= s.exit.t);
        raw.sort_by(|a, b| a.enter.t.total_cmp(&b.enter.t));
        let mut out = Self::new();
        for s in raw {
            out.push_raw(s, eps);
        }
        out.drop_short(eps);
        out
    }

    /// A list from spans already sorted by entry and not overlapping (a
    /// primitive's own intervals), fused and regularized at `eps`.
    #[must_use]
    pub fn from_sorted(spans: impl IntoIterator<Item = Span>, eps: f64) -> Self {
        let mut out = Self::new();
        out.fill_sorted(spans, eps);
        out
    }

    /// Empties the list (keeping its buffer) and fills it as
    /// [`SpanList::from_sorted`] does.
    pub(crate) fn fill_sorted(&mut self, spans: impl IntoIterator<Item = Span>, eps: f64) {
        self.spans.clear();
        for s in spans {
            self.push_raw(s, eps);
        }
        self.drop_short(eps);
    }

    /// The spans, sorted and disjoint.
    #[must_use]
    pub fn as_slice(&self) -> &[Span] {
        &self.spans
    }

    /// Whether the ray is nowhere inside.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.spans.is_empty()
    }

    /// How many spans.
    #[must_use]
    pub fn len(&self) -> usize {
        self.spans.len()
    }

    /// The total length of the spans.
    #[must_use]
    pub fn total_len(&self) -> f64 {
        self.spans.iter().map(Span::len).sum()
    }

    /// `[first enter, last exit]`, or `None` when empty.
    #[must_use]
    pub fn extent(&self) -> Option<(f64, f64)> {
        Some((self.spans.first()?.enter.t, self.spans.last()?.exit.t))
    }

    /// Checks the invariants: sorted, disjoint, gaps and lengths above `eps`.
    #[must_use]
    pub fn is_regular(&self, eps: f64) -> bool {
        self.spans.iter().all(|s| s.len() > eps && !s.enter.t.is_nan() && !s.exit.t.is_nan())
            && self.spans.windows(2).all(|w| w[1].enter.t - w[0].exit.t > eps)
    }

    /// Appends a span that starts at or after every span already held,
    /// fusing it with the last one when the gap is at most `eps`.
    ///
    /// Coincident ends (within `eps`) keep the extreme `t` but the surface
    /// of the lower leaf index, so that which of two coincident faces is
    /// reported does not flicker with rounding from ray to ray.
    fn push_raw(&mut self, s: Span, eps: f64) {
        if let Some(last) = self.spans.last_mut()
            && merge(last, s, eps)
        {
            return;
        }
        self.spans.push(s);
    }

    /// The first span end at or after `lo`.
    #[must_use]
    pub fn first_end_from(&self, lo: f64) -> Option<f64> {
        self.spans.iter().find_map(|s| {
            if s.enter.t >= lo {
                Some(s.enter.t)
            } else if s.exit.t >= lo {
                Some(s.exit.t)
            } else {
                None
            }
        })
    }

    /// Appends `other`'s spans without merging: the list is unsorted until
    /// [`SpanList::regularize`] runs (a union gathering its operands).
    pub(crate) fn append_unsorted(&mut self, other: &[Span]) {
        self.spans.extend_from_slice(other);
    }

    /// Sorts, merges and regularizes spans gathered by
    /// [`SpanList::append_unsorted`]: their union.
    pub(crate) fn regularize(&mut self, eps: f64) {
        if self.spans.windows(2).all(|w| w[1].enter.t - w[0].exit.t > eps) {
            return;
        }
        // In place, so that a buffer taken from a pool is kept, and without
        // the buffer a stable sort allocates for long lists (the order of
        // spans entering at the same t is made total instead).
        self.spans.sort_unstable_by(|a, b| {
            a.enter
                .t
                .total_cmp(&b.enter.t)
                .then(a.enter.leaf.cmp(&b.enter.leaf))
                .then(a.exit.t.total_cmp(&b.exit.t))
        });
        let mut kept = 0;
        for k in 0..self.spans.len() {
            let s = self.spans[k];
            if kept > 0 && merge(&mut self.spans[kept - 1], s, eps) {
                continue;
            }
            self.spans[kept] = s;
            kept += 1;
        }
        self.spans.truncate(kept);
        self.drop_short(eps);
    }

    /// Whether the spans live on the heap (more than fit inline).
    pub(crate) fn spilled(&self) -> bool {
        self.spans.spilled()
    }

    /// Empties the list, keeping its buffer.
    pub(crate) fn clear(&mut self) {
        self.spans.clear();
    }

    /// `self op other` written into `out` (emptied first, its buffer kept):
    /// [`SpanList::union`], [`SpanList::intersection`] or
    /// [`SpanList::difference`] without a new buffer.
    pub(crate) fn combine_into(&self, other: &[Span], op: crate::model::BoolOp, eps: f64, out: &mut Self) {
        use crate::model::BoolOp;
        out.clear();
        let copy = match op {
            BoolOp::Union if other.is_empty() => Some(self.as_slice()),
            BoolOp::Union if self.is_empty() => Some(other),
            BoolOp::Intersection if self.is_empty() || other.is_empty() => return,
            BoolOp::Difference if self.is_empty() || other.is_empty() => Some(self.as_slice()),
            _ => None,
        };
        if let Some(list) = copy {
            out.spans.extend_from_slice(list);
            return;
        }
        match op {
            BoolOp::Union => combine(&self.spans, other, |a, b| a || b, false, eps, out),
            BoolOp::Intersection => combine(&self.spans, other, |a, b| a && b, false, eps, out),
            BoolOp::Difference => combine(&self.spans, other, |a, b| a && !b, true, eps, out),
        }
    }

    fn drop_short(&mut self, eps: f64) {
        self.spans.retain(|s| s.len() > eps);
    }

    /// The union, regularized at `eps`.
    #[must_use]
    pub fn union(&self, other: &Self, eps: f64) -> Self {
        if other.is_empty() {
            return self.clone();
        }
        if self.is_empty() {
            return other.clone();
        }
        let mut out = Self::new();
        combine(&self.spans, &other.spans, |a, b| a || b, false, eps, &mut out);
        out
    }

    /// The intersection, regularized at `eps`.
    #[must_use]
    pub fn intersection(&self, other: &Self, eps: f64) -> Self {
        if self.is_empty() || other.is_empty() {
            return Self::new();
        }
        let mut out = Self::new();
        combine(&self.spans, &other.spans, |a, b| a && b, false, eps, &mut out);
        out
    }

    /// The difference `self − other`, regularized at `eps`. Ends that come
    /// from `other` are flipped: they bound the result from the outside of
    /// `other`.
    #[must_use]
    pub fn difference(&self, other: &Self, eps: f64) -> Self {
        if self.is_empty() || other.is_empty() {
            return self.clone();
        }
        let mut out = Self::new();
        combine(&self.spans, &other.spans, |a, b| a && !b, true, eps, &mut out);
        out
    }

    /// Keeps only the spans that reach into `[lo, hi]` (ends outside the
    /// window are kept as they are: they are exact).
    pub fn cull(&mut self, lo: f64, hi: f64) {
        self.spans.retain(|s| s.exit.t >= lo && s.enter.t <= hi);
    }
}

/// A sweep over the ends of two sorted disjoint lists, emitting the spans
/// where `op(inside a, inside b)` holds. At equal t, entries are handled
/// before exits, so that touching spans of a union never open a gap.
///
/// Where an end of one list and an end of the other are within `eps` of
/// each other and rounding could have put either first with the same
/// result (the faces of `A ∩ A'` for a copy `A'` of `A` that differs by a
/// few ulps), the end reported is the one of the lower leaf index, at the
/// `t` of the transition: which of two coincident faces a span names then
/// does not flicker from ray to ray (the volume integration compares those
/// names between samples, and the renderer shows their materials).
/// The result is appended to `out`.
fn combine(
    a: &[Span],
    b: &[Span],
    op: impl Fn(bool, bool) -> bool,
    flip_b: bool,
    eps: f64,
    out: &mut SpanList,
) {
    if let ([x], [y]) = (a, b)
        && apart(x, y, eps)
    {
        return combine_apart(x, y, op, flip_b, eps, out);
    }
    // The sweep compares only the `t` of the next ends; a whole end is read
    // at a transition, and the previous end is kept as where it lies.
    let end = |s: &Span, inside: bool| if inside { s.exit } else { s.enter };
    let reported = |from_a: bool, k: usize, inside: bool| {
        if from_a {
            end(&a[k], inside)
        } else if flip_b {
            end(&b[k], inside).flipped()
        } else {
            end(&b[k], inside)
        }
    };
    let (mut i, mut j) = (0, 0);
    let (mut in_a, mut in_b) = (false, false);
    let mut start: Option<Hit> = None;
    // The previous end taken: whether from `a`, its span's index, whether
    // it was that span's exit, and the state before it.
    let mut prev: Option<(bool, usize, bool, bool, bool)> = None;
    let toggled = |(x, y): (bool, bool), from_a: bool| if from_a { (!x, y) } else { (x, !y) };
    loop {
        let take_a = match (a.get(i), b.get(j)) {
            (None, None) => break,
            (Some(_), None) => true,
            (None, Some(_)) => false,
            (Some(x), Some(y)) => {
                let (x, y) = (end(x, in_a).t, end(y, in_b).t);
                // Entries before exits at equal t.
                x < y || (x == y && (!in_a || in_b))
            }
        };
        let was = (in_a, in_b);
        let before = op(in_a, in_b);
        let (k, inside) = if take_a { (i, in_a) } else { (j, in_b) };
        if take_a {
            i += usize::from(in_a);
            in_a = !in_a;
        } else {
            j += usize::from(in_b);
            in_b = !in_b;
        }
        let after = op(in_a, in_b);
        if before != after {
            let hit = reported(take_a, k, inside);
            let mut shown = hit;
            // The other list's end just before, which made no transition:
            // taken after this one, it would have made this transition.
            if let Some((p_from_a, pk, p_inside, s0a, s0b)) = prev
                && p_from_a != take_a
            {
                let p = reported(p_from_a, pk, p_inside);
                if hit.t - p.t <= eps
                    && op(s0a, s0b) == before
                    && op(toggled((s0a, s0b), take_a).0, toggled((s0a, s0b), take_a).1) == before
                    && p.leaf < shown.leaf
                {
                    shown = Hit { t: hit.t, ..p };
                }
            }
            // The other list's end just after: taken before this one, it
            // would have made this transition, and this one none.
            let other = if take_a {
                (j < b.len()).then(|| reported(false, j, in_b))
            } else {
                (i < a.len()).then(|| reported(true, i, in_a))
            };
            if let Some(n) = other
                && n.t - hit.t <= eps
                && n.leaf < shown.leaf
            {
                let first = toggled(was, !take_a);
                let both = toggled((in_a, in_b), !take_a);
                if op(first.0, first.1) == after && op(both.0, both.1) == after {
                    shown = Hit { t: hit.t, ..n };
                }
            }
            if after {
                start = Some(shown);
            } else if let Some(s) = start.take() {
                out.push_raw(Span::new(s, shown), eps);
            }
        }
        prev = Some((take_a, k, inside, was.0, was.1));
    }
    out.drop_short(eps);
}

/// Whether no end of `x` lies within `eps` of an end of `y` (false if any
/// is NaN).
#[inline]
fn apart(x: &Span, y: &Span, eps: f64) -> bool {
    let far = |p: f64, q: f64| (p - q).abs() > eps;
    far(x.enter.t, y.enter.t)
        && far(x.enter.t, y.exit.t)
        && far(x.exit.t, y.enter.t)
        && far(x.exit.t, y.exit.t)
}

/// [`combine`] for one span against one whose ends are all [`apart`] from
/// its own (the common case of two convex leaves): no tie rule can apply,
/// so the four ends are taken in order of `t` and each transition reports
/// its own end, which is what the full sweep does then.
#[inline]
fn combine_apart(
    x: &Span,
    y: &Span,
    op: impl Fn(bool, bool) -> bool,
    flip_b: bool,
    eps: f64,
    out: &mut SpanList,
) {
    let flip = |h: Hit| if flip_b { h.flipped() } else { h };
    let (xs, ys) = ([x.enter, x.exit], [flip(y.enter), flip(y.exit)]);
    let (mut i, mut j) = (0, 0);
    let mut start: Option<Hit> = None;
    for _ in 0..4 {
        let take_x = j == 2 || (i < 2 && xs[i].t < ys[j].t);
        let hit = if take_x { xs[i] } else { ys[j] };
        if take_x {
            i += 1;
        } else {
            j += 1;
        }
        // Inside a span once its entry is taken and until its exit is.
        match (op(i == 1, j == 1), start) {
            (true, None) => start = Some(hit),
            (false, Some(s)) => {
                out.push_raw(Span::new(s, hit), eps);
                start = None;
            }
            _ => {}
        }
    }
    out.drop_short(eps);
}

/// Merges `s` into `last` if the gap between them is within `eps` (they
/// are in order of entry); returns whether it did. Coincident ends (within
/// `eps`) report the lower leaf index, so that which of two coincident
/// faces is reported does not flicker with rounding from ray to ray.
fn merge(last: &mut Span, s: Span, eps: f64) -> bool {
    if s.enter.t - last.exit.t > eps {
        return false;
    }
    if (s.enter.t - last.enter.t).abs() <= eps && s.enter.leaf < last.enter.leaf {
        last.enter = Hit { t: last.enter.t.min(s.enter.t), ..s.enter };
    }
    if (s.exit.t - last.exit.t).abs() <= eps {
        let t = last.exit.t.max(s.exit.t);
        if s.exit.leaf < last.exit.leaf {
            last.exit = s.exit;
        }
        last.exit.t = t;
    } else if s.exit.t > last.exit.t {
        last.exit = s.exit;
    }
    true
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The sweep as first written, which read whole ends at every step:
    /// [`combine`] must report the same spans, bit for bit.
    fn combine_reference(
        a: &[Span],
        b: &[Span],
        op: impl Fn(bool, bool) -> bool,
        flip_b: bool,
        eps: f64,
        out: &mut SpanList,
    ) {
        let (mut i, mut j) = (0, 0);
        let (mut in_a, mut in_b) = (false, false);
        let mut start: Option<Hit> = None;
        // The previous end taken: as reported, whether from `a`, and the state
        // before it.
        let mut prev: Option<(Hit, bool, bool, bool)> = None;
        let next = |list: &[Span], k: usize, inside: bool| -> Option<Hit> {
            list.get(k).map(|s| if inside { s.exit } else { s.enter })
        };
        let toggled = |(x, y): (bool, bool), from_a: bool| if from_a { (!x, y) } else { (x, !y) };
        loop {
            let ha = next(a, i, in_a);
            let hb = next(b, j, in_b);
            let take_a = match (ha, hb) {
                (None, None) => break,
                (Some(_), None) => true,
                (None, Some(_)) => false,
                (Some(x), Some(y)) => {
                    // Entries before exits at equal t.
                    x.t < y.t || (x.t == y.t && (!in_a || in_b))
                }
            };
            let was = (in_a, in_b);
            let before = op(in_a, in_b);
            let hit = if take_a {
                let h = ha.expect("checked above");
                if in_a {
                    i += 1;
                }
                in_a = !in_a;
                h
            } else {
                let h = hb.expect("checked above");
                if in_b {
                    j += 1;
                }
                in_b = !in_b;
                if flip_b { h.flipped() } else { h }
            };
            let after = op(in_a, in_b);
            if before != after {
                let mut shown = hit;
                // The other list's end just before, which made no transition:
                // taken after this one, it would have made this transition.
                if let Some((p, p_from_a, s0a, s0b)) = prev
                    && p_from_a != take_a
                    && hit.t - p.t <= eps
                    && op(s0a, s0b) == before
                    && op(toggled((s0a, s0b), take_a).0, toggled((s0a, s0b), take_a).1) == before
                    && p.leaf < shown.leaf
                {
                    shown = Hit { t: hit.t, ..p };
                }
                // The other list's end just after: taken before this one, it
                // would have made this transition, and this one none.
                let other = if take_a { next(b, j, in_b) } else { next(a, i, in_a) };
                if let Some(n) = other
                    && n.t - hit.t <= eps
                    && n.leaf < shown.leaf
                {
                    let first = toggled(was, !take_a);
                    let both = toggled((in_a, in_b), !take_a);
                    if op(first.0, first.1) == after && op(both.0, both.1) == after {
                        let n = if take_a && flip_b { n.flipped() } else { n };
                        shown = Hit { t: hit.t, ..n };
                    }
                }
                if after {
                    start = Some(shown);
                } else if let Some(s) = start.take() {
                    out.push_raw(Span::new(s, shown), eps);
                }
            }
            prev = Some((hit, take_a, was.0, was.1));
        }
        out.drop_short(eps);
    }

    #[test]
    fn the_sweep_reports_what_the_first_one_did_bit_for_bit() {
        // Ends on a coarse grid, some nudged by a few ulps or by about the
        // tolerance, so that ties and near-ties between the lists abound.
        let eps = 1e-9;
        let mut rng = crate::rng::Rng(0x9E37_79B9_7F4A_7C15);
        let parts = [Part::Sphere, Part::NegX, Part::PosZ, Part::Side, Part::Facet(7)];
        let random_list = |rng: &mut crate::rng::Rng| {
            let n = (rng.unit() * 4.0) as usize;
            let mut ts: Vec<f64> = (0..2 * n)
                .map(|_| {
                    let t = (rng.unit() * 8.0).floor() / 4.0;
                    match (rng.unit() * 4.0) as u32 {
                        0 => t,
                        1 => t + 1e-15 * (rng.unit() - 0.5),
                        2 => t + eps * (rng.unit() * 2.0 - 1.0),
                        _ => t + rng.unit() * 0.25,
                    }
                })
                .collect();
            ts.sort_by(f64::total_cmp);
            let mut hit = |t| Hit {
                t,
                leaf: (rng.unit() * 4.0) as u32,
                part: parts[(rng.unit() * parts.len() as f64) as usize],
                flip: rng.unit() < 0.3,
            };
            let raw = ts.chunks(2).map(|p| Span::new(hit(p[0]), hit(p[1]))).collect();
            SpanList::from_unsorted(raw, eps)
        };
        let (mut compared, mut apart_pairs) = (0, 0);
        for _ in 0..200_000 {
            let (a, b) = (random_list(&mut rng), random_list(&mut rng));
            // One span against one, well apart: `combine_apart`'s case.
            apart_pairs +=
                usize::from(matches!((a.as_slice(), b.as_slice()), ([x], [y]) if apart(x, y, eps)));
            for (op, flip_b) in [(0, false), (1, false), (2, true)] {
                let f = |x: bool, y: bool| match op {
                    0 => x || y,
                    1 => x && y,
                    _ => x && !y,
                };
                let (mut got, mut want) = (SpanList::new(), SpanList::new());
                combine(a.as_slice(), b.as_slice(), f, flip_b, eps, &mut got);
                combine_reference(a.as_slice(), b.as_slice(), f, flip_b, eps, &mut want);
                assert_eq!(got, want, "op {op} on {a:?} and {b:?}");
                compared += usize::from(!want.is_empty());
            }
        }
        assert!(compared > 100_000, "only {compared} non-empty results");
        assert!(apart_pairs > 5_000, "only {apart_pairs} pairs of single spans apart");
    }

    fn h(t: f64, leaf: u32) -> Hit {
        Hit { t, leaf, part: Part::Sphere, flip: false }
    }
    fn list(v: &[(f64, f64)], leaf: u32) -> SpanList {
        SpanList::from_unsorted(v.iter().map(|&(a, b)| Span::new(h(a, leaf), h(b, leaf))).collect(), 1e-9)
    }
    fn ts(l: &SpanList) -> Vec<(f64, f64)> {
        l.as_slice().iter().map(|s| (s.enter.t, s.exit.t)).collect()
    }

    #[test]
    fn touching_union_fuses() {
        let u = list(&[(0.0, 1.0)], 0).union(&list(&[(1.0 + 1e-12, 2.0)], 1), 1e-9);
        assert_eq!(ts(&u), vec![(0.0, 2.0)]);
    }

    #[test]
    fn coincident_union_ends_report_the_lower_leaf() {
        // Two faces in one plane, met at t values a rounding apart: the
        // surface reported is the lower leaf's whichever is nearer, and the
        // span keeps the outermost t.
        for (d0, d1) in [(0.0, 1e-13), (1e-13, 0.0)] {
            let mut u = list(&[(1.0 + d0, 2.0 + d1)], 3);
            u.append_unsorted(list(&[(1.0 + d1, 2.0 + d0)], 1).as_slice());
            u.regularize(1e-9);
            let s = u.as_slice();
            assert_eq!(s.len(), 1);
            assert_eq!((s[0].enter.leaf, s[0].exit.leaf), (1, 1), "{d0} {d1}");
            assert_eq!((s[0].enter.t, s[0].exit.t), (1.0, 2.0 + 1e-13));
        }
    }

    #[test]
    fn self_difference_is_empty() {
        let a = list(&[(0.0, 1.0), (2.0, 3.0)], 0);
        let b = list(&[(1e-15, 1.0 - 1e-15), (2.0, 3.0 + 1e-13)], 1);
        assert!(a.difference(&b, 1e-9).is_empty());
    }

    #[test]
    fn difference_flips_cutter_ends() {
        let d = list(&[(0.0, 3.0)], 0).difference(&list(&[(1.0, 2.0)], 1), 1e-9);
        assert_eq!(ts(&d), vec![(0.0, 1.0), (2.0, 3.0)]);
        let s = d.as_slice();
        assert!(!s[0].enter.flip && s[0].exit.flip && s[1].enter.flip && !s[1].exit.flip);
        assert_eq!((s[0].exit.leaf, s[1].enter.leaf), (1, 1));
    }

    #[test]
    fn intersection_picks_inner_ends() {
        let i = list(&[(0.0, 2.0), (3.0, 5.0)], 0).intersection(&list(&[(1.0, 4.0)], 1), 1e-9);
        assert_eq!(ts(&i), vec![(1.0, 2.0), (3.0, 4.0)]);
        assert_eq!(i.as_slice()[0].enter.leaf, 1);
        assert_eq!(i.as_slice()[0].exit.leaf, 0);
    }
}
