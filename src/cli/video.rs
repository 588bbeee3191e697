//! `seadock track` on a vehicle: video input (files, streams, cameras), and
//! what a run writes beside its records (the latency of each frame, the
//! overlay, the MCAP log) and sends (MAVLink). The
//! library side is `seadock-io`; here are the flags and their errors.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::Instant;

use clap::{Args, ValueEnum};
use seadock_core::Error;
use seadock_core::camera::StereoRig;
use seadock_core::estimator::Estimate;
use seadock_core::marker::MarkerModel;
use seadock_core::sequence::{
    FrameSource, FrameTiming, SequenceFrame, SourceCounters, SourcedFrame,
};
use seadock_io::VideoError;
use seadock_io::ffmpeg::{Input, StreamClock};
use seadock_io::latency::{FrameLatency, LatencyTally};
use seadock_io::mavlink_link::{Link, LinkConfig};
use seadock_io::mcap_log::{McapError, McapLog};
use seadock_io::overlay::{Caption, Overlay, OverlayWriter, Shown};
use seadock_io::stereo::{Layout, StereoInput, VideoOptions, VideoStereo};

use super::args::positive;
use super::errors::{CliError, Result};

/// How a `--stereo` source packs the two images.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum LayoutArg {
    /// Side by side: left image on the left half
    Sbs,
    /// Top-bottom: left image on the top half
    Tb,
}

/// Whose clock a live stream's timestamps are on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum ClockArg {
    /// This machine's, as each packet arrives (cameras, BlueROV2)
    Reception,
    /// The sender's Unix time in its MPEG-TS timestamps, on a clock shared
    /// with this machine (seadock sim-vehicle's stream)
    Sender,
}

/// The video flags of `track`.
#[derive(Debug, Args)]
pub struct VideoArgs {
    /// One video carrying both images (file, rtsp:// or udp:// URL, .sdp,
    /// /dev/videoN), packed as --layout says
    #[arg(long, value_name = "SRC", conflicts_with_all = ["left", "right"], requires = "layout")]
    pub stereo: Option<String>,

    /// How --stereo packs the images: sbs (side by side) or tb (top-bottom)
    #[arg(long, value_enum, requires = "stereo")]
    pub layout: Option<LayoutArg>,

    /// Largest difference of timestamps, ms, at which a left and a right
    /// video frame are one pair (others are counted as unpaired)
    #[arg(long, value_name = "MS", default_value_t = 15.0, value_parser = positive, allow_hyphen_values = true)]
    pub pair_tolerance_ms: f64,

    /// Frames queued per video source; a live source drops its oldest
    /// beyond this and the newest pair is tracked
    #[arg(long, value_name = "N", default_value_t = 4, value_parser = clap::value_parser!(u32).range(1..=1000))]
    pub queue: u32,

    /// Whose clock a live stream's timestamps (the capture time, t_s) are
    /// on: reception (this machine's, as packets arrive) or sender
    #[arg(long, value_enum, value_name = "CLOCK", default_value_t = ClockArg::Reception)]
    pub stream_clock: ClockArg,

    /// Write each frame's latency (capture → decoded → pose → command, ms)
    /// to this CSV
    #[arg(long, value_name = "FILE")]
    pub latency: Option<PathBuf>,

    /// Write an overlay video (both images, the estimated balls and axes,
    /// fitness, frame and time) to FILE (.mp4, .mkv), at --fps, by FFmpeg
    #[arg(long, value_name = "FILE")]
    pub overlay: Option<PathBuf>,

    /// Write each frame's overlay as DIR/NNNNNN.png
    #[arg(long, value_name = "DIR")]
    pub overlay_dir: Option<PathBuf>,

    /// Log the run to FILE.mcap for Foxglove: transforms, pose, images,
    /// balls, telemetry (written in chunks as it runs)
    #[arg(long, value_name = "FILE")]
    pub mcap: Option<PathBuf>,

    /// Act as the companion computer of an ArduSub vehicle on this MAVLink
    /// link (udpout:HOST:PORT, udpin:HOST:PORT, tcpout:HOST:PORT,
    /// serial:/dev/ttyACM0:115200): heartbeats, and the marker's relative
    /// pose as VISION_POSITION_ESTIMATE for each detected frame
    #[arg(long, value_name = "URL")]
    pub mavlink: Option<String>,

    /// With --mavlink: open nothing, print each message it would send on
    /// stderr
    #[arg(long, requires = "mavlink")]
    pub dry_run: bool,
}

/// Whether `src` of `--left`/`--right` is a video rather than images: not a
/// directory and not a glob (a URL's `?` options are not a glob).
pub fn is_video(src: &str) -> bool {
    !Path::new(src).is_dir() && (src.contains("://") || !src.contains(['*', '?', '[']))
}

/// The video input the flags name, if they name one: `--stereo`, or
/// `--left`/`--right` both videos.
pub fn input(
    args: &VideoArgs,
    left: Option<&str>,
    right: Option<&str>,
) -> Result<Option<StereoInput>> {
    let checked = |flag: &str, src: &str| {
        let input = Input::parse(src);
        match &input {
            Input::File(p) if !p.is_file() => Err(CliError::flag(
                flag,
                format!("{src}: no such file, directory or glob"),
            )),
            _ => Ok(input),
        }
    };
    if let (Some(src), Some(layout)) = (&args.stereo, args.layout) {
        let layout = match layout {
            LayoutArg::Sbs => Layout::SideBySide,
            LayoutArg::Tb => Layout::TopBottom,
        };
        return Ok(Some(StereoInput::Packed {
            input: checked("--stereo", src)?,
            layout,
        }));
    }
    match (left, right) {
        (Some(l), Some(r)) if is_video(l) || is_video(r) => {
            if !(is_video(l) && is_video(r)) {
                let flag = if is_video(l) { "--right" } else { "--left" };
                return Err(CliError::flag(
                    flag,
                    "give videos for both --left and --right, or images for both",
                ));
            }
            Ok(Some(StereoInput::Pair {
                left: checked("--left", l)?,
                right: checked("--right", r)?,
            }))
        }
        _ => Ok(None),
    }
}

/// Opens `input` for `rig`.
pub fn open(args: &VideoArgs, input: &StereoInput, rig: &StereoRig) -> Result<VideoStereo> {
    let options = VideoOptions {
        tolerance_s: args.pair_tolerance_ms / 1000.0,
        queue: args.queue as usize,
        clock: match args.stream_clock {
            ClockArg::Reception => StreamClock::Reception,
            ClockArg::Sender => StreamClock::Sender,
        },
    };
    VideoStereo::open(input, rig, options).map_err(|e| video_error(input, e))
}

/// A video error as one line naming the flag of the source it is about.
pub fn video_error(input: &StereoInput, e: VideoError) -> CliError {
    let about = |i: &Input| e.to_string().starts_with(&i.name());
    let flag = match input {
        StereoInput::Packed { .. } => "--stereo",
        StereoInput::Pair { right, .. } if about(right) => "--right",
        StereoInput::Pair { .. } => "--left",
    };
    CliError::flag(flag, e.to_string())
}

/// Any frame source with its errors as the command line's.
pub struct CliSource<S, F>(pub S, pub F);

impl<S: FrameSource, F: FnMut(S::Error) -> CliError> FrameSource for CliSource<S, F> {
    type Error = CliError;

    fn next_frame(&mut self) -> Option<Result<SourcedFrame>> {
        self.0.next_frame().map(|f| f.map_err(&mut self.1))
    }

    fn remaining(&self) -> Option<usize> {
        self.0.remaining()
    }

    fn counters(&self) -> SourceCounters {
        self.0.counters()
    }
}

/// What a run writes beside its records: each frame's latency and overlay.
pub struct RunLog {
    latencies: LatencyTally,
    csv: Option<(PathBuf, std::io::BufWriter<std::fs::File>)>,
    overlay: Option<(Overlay, OverlayWriter)>,
    mcap: Option<McapLog>,
    link: Option<Link>,
}

/// An overlay error named by its flag.
pub fn overlay_error(args: &VideoArgs, e: VideoError) -> CliError {
    let flag = match (&args.overlay, &e) {
        (_, VideoError::Io { .. }) if args.overlay_dir.is_some() => "--overlay-dir",
        (Some(_), _) => "--overlay",
        _ => "--overlay-dir",
    };
    CliError::flag(flag, e.to_string())
}

fn mcap_error(e: McapError) -> CliError {
    CliError::flag("--mcap", e.to_string())
}

impl RunLog {
    /// Opens the files the flags name; overlays are of `marker` seen by
    /// `rig`, the video at `fps`.
    pub fn open(
        args: &VideoArgs,
        rig: &StereoRig,
        marker: &MarkerModel,
        fps: f64,
    ) -> Result<RunLog> {
        let overlay = if args.overlay.is_some() || args.overlay_dir.is_some() {
            let overlay = Overlay::new(rig.clone(), marker.clone());
            let writer = OverlayWriter::create(
                args.overlay.as_deref(),
                args.overlay_dir.as_deref(),
                overlay.size(),
                fps,
            )
            .map_err(|e| overlay_error(args, e))?;
            Some((overlay, writer))
        } else {
            None
        };
        let csv = match &args.latency {
            Some(path) => {
                let file = std::fs::File::create(path).map_err(|e| Error::io(path, e))?;
                let mut out = std::io::BufWriter::new(file);
                writeln!(
                    out,
                    "frame,t_s,capture_to_decoded_ms,decoded_to_pose_ms,pose_to_command_ms,total_ms"
                )
                .map_err(|e| Error::io(path, e))?;
                Some((path.clone(), out))
            }
            None => None,
        };
        let mcap = match &args.mcap {
            Some(path) => Some(McapLog::create(path, rig, marker).map_err(mcap_error)?),
            None => None,
        };
        let link = match &args.mavlink {
            Some(url) => {
                let mut config = LinkConfig::new(url);
                config.dry_run = args.dry_run;
                let link = Link::open(config, Box::new(std::io::stderr()))
                    .map_err(|e| CliError::flag("--mavlink", e.to_string()))?;
                Some(link)
            }
            None => None,
        };
        Ok(RunLog {
            latencies: LatencyTally::new(),
            csv,
            overlay,
            mcap,
            link,
        })
    }

    /// Sends what follows from `estimate` on the MAVLink link, where one is
    /// open: the marker's relative pose when it is detected. Returns when it
    /// was sent.
    pub fn command(
        &mut self,
        frame: &SequenceFrame,
        estimate: &Estimate,
    ) -> Result<Option<Instant>> {
        match &self.link {
            Some(link) if estimate.detected => {
                let usec = (frame.t_s.max(0.0) * 1e6).round() as u64;
                link.send_vision_position_estimate(&estimate.pose, usec)
                    .map_err(|e| CliError::flag("--mavlink", e.to_string()))?;
                Ok(Some(Instant::now()))
            }
            _ => Ok(None),
        }
    }

    /// Logs `frame`, its `estimate` and `latency`, and the source's
    /// `counters` so far to the MCAP log, where one is asked.
    pub fn mcap(
        &mut self,
        frame: &SequenceFrame,
        estimate: &Estimate,
        latency: Option<&FrameLatency>,
        counters: SourceCounters,
    ) -> Result<()> {
        match &mut self.mcap {
            Some(log) => log
                .frame(frame, estimate, latency, counters)
                .map_err(mcap_error),
            None => Ok(()),
        }
    }

    /// Draws the overlay of `frame` with its `estimate` and `caption`,
    /// where one is asked.
    pub fn overlay(
        &mut self,
        args: &VideoArgs,
        frame: &SequenceFrame,
        estimate: &Estimate,
        caption: &Caption,
    ) -> Result<()> {
        if let Some((overlay, writer)) = &mut self.overlay {
            writer
                .write(
                    frame.index,
                    &overlay.draw(frame, &Shown::from(estimate), caption),
                )
                .map_err(|e| overlay_error(args, e))?;
        }
        Ok(())
    }

    /// Records the latency of frame `index` at `t_s`, decoded as `timing`
    /// says, its pose done at `pose`, its command sent at `command`.
    pub fn latency(
        &mut self,
        index: usize,
        t_s: f64,
        timing: &FrameTiming,
        pose: Instant,
        command: Option<Instant>,
    ) -> Result<FrameLatency> {
        let l = FrameLatency::new(timing, pose, command);
        self.latencies.add(&l);
        if let Some((path, out)) = &mut self.csv {
            let opt = |v: Option<f64>| v.map_or(String::new(), |v| format!("{v:.3}"));
            writeln!(
                out,
                "{index},{t_s},{},{:.3},{},{:.3}",
                opt(l.capture_to_decoded_ms),
                l.decoded_to_pose_ms,
                opt(l.pose_to_command_ms),
                l.total_ms
            )
            .and_then(|()| out.flush())
            .map_err(|e| Error::io(&*path, e))?;
        }
        Ok(l)
    }

    /// The end of a run: the overlay video finished, the latency summary
    /// and what the source left out, one line each on stderr (nothing for a
    /// source without timing).
    pub fn finish(self, args: &VideoArgs, counters: SourceCounters) -> Result<()> {
        if let Some((_, writer)) = self.overlay {
            writer.finish().map_err(|e| overlay_error(args, e))?;
        }
        if let Some(log) = self.mcap {
            log.finish().map_err(mcap_error)?;
        }
        if self.latencies.frames() == 0 {
            return Ok(());
        }
        eprintln!("seadock: {}", self.latencies.summary());
        eprintln!(
            "seadock: video: {} pairs tracked, {} left and {} right frames unpaired, {} dropped",
            self.latencies.frames(),
            counters.unpaired_left,
            counters.unpaired_right,
            counters.dropped
        );
        Ok(())
    }
}
