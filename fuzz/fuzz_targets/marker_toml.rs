//! The marker's TOML file, as `--marker marker.toml` reads it.
#![no_main]

use std::path::Path;

use libfuzzer_sys::fuzz_target;
use seadock_core::marker::MarkerModel;
use seadock_fuzz::{one_line, text};

fuzz_target!(|data: &[u8]| {
    if let Some(t) = text(data) {
        one_line(MarkerModel::from_toml(Path::new("marker.toml"), t));
    }
});
