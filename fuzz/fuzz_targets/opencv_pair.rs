//! OpenCV FileStorage YAML in two files, intrinsics then extrinsics, as
//! `--calib intrinsics.yml --calib extrinsics.yml` reads them; the input is
//! both files' text cut at a NUL byte, so both are mutated.
#![no_main]

use std::path::Path;

use libfuzzer_sys::fuzz_target;
use seadock_core::camera::parse_calibration;
use seadock_fuzz::{one_line, two_texts};

fuzz_target!(|data: &[u8]| {
    if let Some((intrinsics, extrinsics)) = two_texts(data) {
        one_line(parse_calibration(&[
            (Path::new("intrinsics.yml"), intrinsics),
            (Path::new("extrinsics.yml"), extrinsics),
        ]));
    }
});
