//! The mesh readers (STL, OFF, OBJ) and the mesh builder on arbitrary bytes, and rays through
//! every mesh that builds. The body is `raycsg::fuzzing::mesh`, which `tests/fuzz_corpus.rs`
//! also runs on this target's corpus.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| raycsg::fuzzing::mesh(data));
