//! The span algebra on arbitrary span lists and expressions over them. The body is `raycsg::fuzzing::spans`,
//! which `tests/fuzz_corpus.rs` also runs on this target's corpus.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| raycsg::fuzzing::spans(data));
