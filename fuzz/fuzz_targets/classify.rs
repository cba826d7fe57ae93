//! Random CSG trees from a bounded domain, classified along random rays. The body is `raycsg::fuzzing::classify`, which
//! `tests/fuzz_corpus.rs` also runs on this target's corpus.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| raycsg::fuzzing::classify(data));
