//! A PNG or JPEG frame, decoded as `estimate` and `track` decode one for a
//! camera of the seeds' size (32 × 24): the size is checked on the header
//! before any pixel is decoded, so the decoder is held to that size.
#![no_main]

use std::path::Path;

use libfuzzer_sys::fuzz_target;
use seadock_core::vision::decode_image;
use seadock_fuzz::one_line;

fuzz_target!(|data: &[u8]| {
    one_line(decode_image(data, Path::new("frame.png"), Some((32, 24))));
});
