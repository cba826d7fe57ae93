//! The OpenSCAD reader on arbitrary text. The body is `raycsg::fuzzing::scad`, which
//! `tests/fuzz_corpus.rs` also runs on this target's corpus.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| raycsg::fuzzing::scad(data));
