//! ROS camera_info YAML, the left camera's file then the right's, as
//! `--calib left.yaml --calib right.yaml` reads them; the input is both
//! files' text cut at a NUL byte, so both are mutated.
#![no_main]

use std::path::Path;

use libfuzzer_sys::fuzz_target;
use seadock_core::camera::parse_calibration;
use seadock_fuzz::{one_line, two_texts};

fuzz_target!(|data: &[u8]| {
    if let Some((left, right)) = two_texts(data) {
        one_line(parse_calibration(&[
            (Path::new("left.yaml"), left),
            (Path::new("right.yaml"), right),
        ]));
    }
});
