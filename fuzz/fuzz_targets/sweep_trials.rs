//! A sweep's `trials.csv`, read as `sweep --resume` reads it (a torn last
//! line dropped) or as `sweep merge` does (every line whole): the input's
//! first byte chooses, the rest is the file.
#![no_main]

use std::path::Path;

use libfuzzer_sys::fuzz_target;
use seadock_fuzz::one_line;
use seadock_lab::sweep::parse_trials;

fuzz_target!(|data: &[u8]| {
    if let Some((&mode, file)) = data.split_first() {
        one_line(parse_trials(Path::new("trials.csv"), file, mode & 1 == 1));
    }
});
