//! # seadock-io
//!
//! seadock on a vehicle: what connects the estimator of `seadock-core` to
//! cameras, recordings, log viewers and the vehicle, kept out of the core so
//! that it stays free of these dependencies.
//!
//! - [`ffmpeg`]: FFmpeg as a process, decoding any file, stream or V4L2
//!   device to RGB frames with their timestamps, and encoding RGB frames
//!   to a file or a live low-latency stream;
//! - [`stereo`]: stereo video as a `FrameSource` (two sources paired by
//!   timestamp, or one packed side by side or top-bottom), bounded queues
//!   and newest-pair tracking for live sources;
//! - [`overlay`]: both images with the estimated balls and axes, as PNGs or
//!   a video;
//! - [`mcap_log`]: MCAP logs in Foxglove's well-known schemas;
//! - [`mavlink_link`]: the MAVLink link to an ArduSub vehicle (heartbeats,
//!   the vehicle's state, MANUAL_CONTROL from the paper's voltages,
//!   VISION_POSITION_ESTIMATE, ODOMETRY, arming only when asked);
//! - [`mavlink_vehicle`]: the vehicle's end of that link, as ArduSub answers
//!   (for `seadock sim-vehicle`);
//! - [`latency`]: per-frame latency (capture → decoded → pose → command)
//!   and its p50/p99 summary.

pub mod error;
pub mod ffmpeg;
pub mod latency;
pub mod mavlink_link;
pub mod mavlink_vehicle;
pub mod mcap_log;
pub mod overlay;
pub mod stereo;

pub use error::VideoError;
