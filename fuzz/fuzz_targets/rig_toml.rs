//! seadock's TOML rig file, as `--calib rig.toml` reads it.
#![no_main]

use std::path::Path;

use libfuzzer_sys::fuzz_target;
use seadock_core::camera::parse_calibration;
use seadock_fuzz::{one_line, text};

fuzz_target!(|data: &[u8]| {
    if let Some(t) = text(data) {
        one_line(parse_calibration(&[(Path::new("rig.toml"), t)]));
    }
});
