//! The bytes a vehicle sends on the MAVLink link, read as the link's reader
//! reads them: frames parsed by the mavlink crate (MAVLink 2, the
//! connection's default) one after the other, each taken into the
//! `VehicleState` by `VehicleState::observe`, until the stream ends.
#![no_main]

use std::time::Instant;

use libfuzzer_sys::fuzz_target;
use mavlink::ardupilotmega::MavMessage;
use mavlink::error::MessageReadError;
use mavlink::{MavlinkVersion, peek_reader::PeekReader, read_versioned_msg};
use seadock_io::mavlink_link::VehicleState;

fuzz_target!(|data: &[u8]| {
    let mut reader = PeekReader::new(data);
    let mut vehicle = VehicleState::default();
    let now = Instant::now();
    loop {
        match read_versioned_msg::<MavMessage, _>(&mut reader, MavlinkVersion::V2) {
            Ok((header, message)) => vehicle.observe((1, 191), &header, &message, now),
            // The stream has ended (the link's reader waits for more).
            Err(MessageReadError::Io(_)) => break,
            // A frame that does not parse is skipped, as the reader does.
            Err(_) => {}
        }
    }
});
