//! Memory grows linearly with the size of a tree: the bytes a compiled
//! solid keeps, and the most live while reading and compiling it, per
//! primitive or level, stay within a factor of two (what a doubling
//! vector's spare capacity allows) over three decades of size, for wide
//! unions, deeply nested unions and deeply nested differences.
//!
//! Allocations are counted exactly by the counting allocator this test
//! binary installs, so the figures do not depend on the machine; this file
//! holds one test, so no other test allocates beside it.

use raycsg::bench::alloc::{self, Counting};
use raycsg::bench::scaling::{nested_differences, nested_unions};
use raycsg::bench::sphere_union;
use raycsg::csg::Solid;
use raycsg::load::{Format, parse_model};

#[global_allocator]
static ALLOCATOR: Counting = Counting;

/// Bytes per element (peak while building, kept after) of what `build`
/// makes from scratch.
fn per_element(n: usize, build: impl FnOnce() -> Solid) -> (f64, f64) {
    let before = alloc::live();
    alloc::reset_peak();
    let solid = build();
    let peak = alloc::peak() - before;
    let kept = alloc::live() - before;
    drop(solid);
    (peak as f64 / n as f64, kept as f64 / n as f64)
}

#[track_caller]
fn assert_linear(family: &str, rows: &[(usize, (f64, f64))]) {
    for (what, pick) in [("peak", 0), ("kept", 1)] {
        let per: Vec<f64> = rows.iter().map(|(_, r)| if pick == 0 { r.0 } else { r.1 }).collect();
        let (lo, hi) = per.iter().fold((f64::INFINITY, 0.0f64), |(a, b), &x| (a.min(x), b.max(x)));
        eprintln!("{family} {what} bytes per element: {per:.0?}");
        assert!(lo > 0.0 && hi / lo <= 2.0, "{family}: {what} bytes per element {per:?} over {rows:?}");
    }
}

#[test]
fn memory_per_primitive_and_per_level_stays_bounded() {
    alloc::mark_installed();
    let rows: Vec<_> = [1_000, 10_000, 100_000]
        .into_iter()
        .map(|n| {
            let model = sphere_union(n);
            (n, per_element(n, || Solid::build(&model).unwrap()))
        })
        .collect();
    assert_linear("wide union", &rows);
    let rows: Vec<_> = [1_000, 10_000, 100_000]
        .into_iter()
        .map(|n| {
            let text = nested_unions(n);
            (n, per_element(n, || Solid::build(&parse_model("u.ron", &text, Format::Ron).unwrap()).unwrap()))
        })
        .collect();
    assert_linear("nested unions", &rows);
    let rows: Vec<_> = [100, 1_000, 10_000]
        .into_iter()
        .map(|n| {
            let text = nested_differences(n);
            (n, per_element(n, || Solid::build(&parse_model("d.ron", &text, Format::Ron).unwrap()).unwrap()))
        })
        .collect();
    assert_linear("nested differences", &rows);
}
