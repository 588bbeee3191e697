//! The errors of video input and output, each naming its source or file.

use std::path::PathBuf;

/// What went wrong reading or writing video.
#[derive(Debug, thiserror::Error)]
pub enum VideoError {
    /// FFmpeg could not be started.
    #[error("{}: cannot run FFmpeg ({source}); install it (Debian: apt-get install ffmpeg) or set SEADOCK_FFMPEG", program.display())]
    Spawn {
        /// The program tried.
        program: PathBuf,
        /// What the operating system said.
        source: std::io::Error,
    },
    /// FFmpeg failed on an input: what it last logged.
    #[error("{input}: FFmpeg failed: {message}")]
    Ffmpeg {
        /// The input's path or URL.
        input: String,
        /// FFmpeg's last lines.
        message: String,
    },
    /// An input ended without a single frame.
    #[error("{input}: no video frames")]
    NoFrames {
        /// The input's path or URL.
        input: String,
    },
    /// A frame's size is not the one the calibration (and layout) expects.
    #[error("{input}: frames are {}x{} pixels, expected {}x{}", got.0, got.1, want.0, want.1)]
    Size {
        /// The input or output.
        input: String,
        /// The frame's width and height.
        got: (u32, u32),
        /// The expected width and height.
        want: (u32, u32),
    },
    /// FFmpeg failed to encode a video.
    #[error("{}: FFmpeg could not encode: {message}", path.display())]
    Encode {
        /// The output file.
        path: PathBuf,
        /// FFmpeg's error output.
        message: String,
    },
    /// A file could not be written.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// What the operating system said.
        source: std::io::Error,
    },
}
