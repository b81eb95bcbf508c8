//! Fuzz target `kinematics`: see the table in `tests/fuzz/harness/mod.rs`.
#![no_main]

#[path = "../harness/mod.rs"]
mod harness;

libfuzzer_sys::fuzz_target!(|data: &[u8]| harness::kinematics(data));
