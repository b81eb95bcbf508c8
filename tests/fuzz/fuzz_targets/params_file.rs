//! Fuzz target `params_file`: see the table in `tests/fuzz/harness/mod.rs`.
#![no_main]

#[path = "../harness/mod.rs"]
mod harness;

libfuzzer_sys::fuzz_target!(|data: &[u8]| harness::params_file(data));
