//! A sweep's `budget.csv`, as `sweep --native-budget` reads it.
#![no_main]

use std::path::Path;

use libfuzzer_sys::fuzz_target;
use seadock_fuzz::one_line;
use seadock_lab::sweep::parse_budget;

fuzz_target!(|data: &[u8]| {
    one_line(parse_budget(Path::new("budget.csv"), data));
});
