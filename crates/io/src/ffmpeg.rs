//! FFmpeg as a process: one decoder per video source, writing raw RGB24
//! frames on a pipe, and one encoder reading them. FFmpeg does every codec,
//! container, network protocol and device; nothing here parses a bitstream.
//!
//! A decoder runs `ffmpeg … -vf format=rgb24,showinfo -f rawvideo -` and
//! reads, for each frame, the `showinfo` line FFmpeg logs on stderr (the
//! frame's presentation timestamp and size, logged before the frame is
//! written) and then the frame's bytes on stdout, so that every image comes
//! with its timestamp and a size is checked before it is read.

use std::collections::VecDeque;
use std::io::{BufRead, BufReader, Read, Write};
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdin, Command, Stdio};
use std::sync::mpsc;
use std::sync::{Arc, Mutex};

use image::RgbImage;

use crate::error::VideoError;

/// The program run for decoding and encoding: `$SEADOCK_FFMPEG` or `ffmpeg`
/// on the `PATH`.
pub fn program() -> PathBuf {
    std::env::var_os("SEADOCK_FFMPEG")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from("ffmpeg"))
}

/// Whether FFmpeg can be run here (`ffmpeg -version` succeeds).
pub fn available() -> bool {
    Command::new(program())
        .arg("-version")
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
        .is_ok_and(|s| s.success())
}

/// Whose clock a live stream's timestamps are read on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum StreamClock {
    /// This machine's, as each packet is received: the capture time as
    /// seen here (a camera's own timestamps have an unknown origin).
    #[default]
    Reception,
    /// The sender's: its MPEG-TS timestamps are its Unix time (as
    /// [`Encoder::stream`] sends them, on a clock shared with this machine),
    /// 33 bits of 90 kHz, so they wrap every 2³³/90000 s (≈ 26.5 h) and are
    /// unwrapped against this machine's clock by [`unwrap_sender_time`].
    Sender,
}

/// The period of MPEG-TS timestamps, s: 2³³ ticks of the 90 kHz clock
/// (ISO/IEC 13818-1, the PES header's 33-bit PTS).
pub const MPEG_TS_WRAP_S: f64 = 8_589_934_592.0 / 90_000.0;

/// The sender's Unix time of a timestamp `pts_s` of a [`StreamClock::Sender`]
/// stream (the Unix time modulo [`MPEG_TS_WRAP_S`], perhaps shifted by whole
/// periods where FFmpeg unwrapped it) received at Unix time `now_s`: the
/// latest time at or before `now_s` with that remainder.
///
/// ```
/// use seadock_io::ffmpeg::{MPEG_TS_WRAP_S, unwrap_sender_time};
/// let sent = 1_797_289_301.25;
/// let pts = sent % MPEG_TS_WRAP_S;
/// assert!((unwrap_sender_time(pts, sent + 0.12) - sent).abs() < 1e-6);
/// assert!((unwrap_sender_time(pts + MPEG_TS_WRAP_S, sent + 0.12) - sent).abs() < 1e-6);
/// ```
pub fn unwrap_sender_time(pts_s: f64, now_s: f64) -> f64 {
    now_s - (now_s - pts_s).rem_euclid(MPEG_TS_WRAP_S)
}

/// Where a video comes from, as FFmpeg opens it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Input {
    /// A recording (MP4, MKV, AVI, …): read as fast as it decodes, every
    /// frame kept.
    File(PathBuf),
    /// A network stream (`rtsp://`, `udp://`, `rtp://`, `tcp://`, `srt://`)
    /// or an SDP file describing RTP (as a BlueROV2's H.264 on UDP 5600):
    /// live.
    Stream(String),
    /// A V4L2 camera (`/dev/videoN`): live.
    Device(PathBuf),
}

impl Input {
    /// What `src` names: a URL with a scheme is a stream, `/dev/video…` a
    /// device, a `.sdp` file an RTP stream, anything else a file.
    ///
    /// ```
    /// use seadock_io::ffmpeg::Input;
    /// assert!(Input::parse("udp://127.0.0.1:5600").is_live());
    /// assert!(Input::parse("/dev/video2").is_live());
    /// assert!(Input::parse("bluerov.sdp").is_live());
    /// assert!(!Input::parse("run.mp4").is_live());
    /// ```
    pub fn parse(src: &str) -> Input {
        let path = Path::new(src);
        if src.contains("://") {
            Input::Stream(src.to_string())
        } else if src.starts_with("/dev/video") {
            Input::Device(path.to_path_buf())
        } else if path
            .extension()
            .is_some_and(|e| e.eq_ignore_ascii_case("sdp"))
        {
            Input::Stream(src.to_string())
        } else {
            Input::File(path.to_path_buf())
        }
    }

    /// Whether frames arrive in real time (a stream or a device), so that
    /// old frames are dropped rather than queued.
    pub fn is_live(&self) -> bool {
        !matches!(self, Input::File(_))
    }

    /// How the input is named in messages: the path or the URL.
    pub fn name(&self) -> String {
        match self {
            Input::File(p) | Input::Device(p) => p.display().to_string(),
            Input::Stream(url) => url.clone(),
        }
    }

    /// FFmpeg's input options and `-i`, timestamps on `clock` when live.
    fn args(&self, clock: StreamClock) -> Vec<String> {
        let s = |v: &[&str]| v.iter().map(|a| a.to_string()).collect::<Vec<_>>();
        let mut args = Vec::new();
        if self.is_live() {
            // Live: no input buffering, a short probe, and (on the
            // reception clock) each packet's timestamp taken from this
            // machine's clock as it is received (kept by -copyts): the
            // capture time on our clock.
            args.extend(s(&[
                "-fflags",
                "nobuffer",
                "-flags",
                "low_delay",
                "-probesize",
                "500000",
                "-analyzeduration",
                "500000",
                // Frame threading holds frames back; slices do not.
                "-thread_type",
                "slice",
            ]));
            if clock == StreamClock::Reception {
                args.extend(s(&["-use_wallclock_as_timestamps", "1"]));
            }
        }
        // Timestamps as the source has them (FFmpeg would otherwise shift
        // each input to start at 0, and two cameras could no longer be
        // paired by them).
        args.push("-copyts".into());
        match self {
            Input::File(p) => args.extend(["-i".into(), p.display().to_string()]),
            Input::Device(p) => {
                args.extend(s(&["-f", "v4l2", "-i"]));
                args.push(p.display().to_string());
            }
            Input::Stream(url) => {
                if url.to_ascii_lowercase().ends_with(".sdp") {
                    args.extend(s(&["-protocol_whitelist", "file,udp,rtp"]));
                }
                args.extend(["-i".into(), url.clone()]);
            }
        }
        args
    }
}

/// One decoded frame as FFmpeg gave it.
#[derive(Debug)]
pub struct RawFrame {
    /// Presentation timestamp, seconds: from the start of a recording, or
    /// this machine's clock (Unix time) when a live packet was received.
    pub pts_s: f64,
    /// The image.
    pub image: RgbImage,
}

/// What the stderr reader found in one line.
#[derive(Clone, Copy)]
enum Logged {
    /// `config in time_base: N/D`.
    TimeBase(f64),
    /// A frame's `pts:` (in the time base) and size.
    Frame { pts: i64, width: u32, height: u32 },
}

fn parse_line(line: &str) -> Option<Logged> {
    if !line.contains("Parsed_showinfo") {
        return None;
    }
    if let Some(rest) = line.split("config in time_base:").nth(1) {
        let tb = rest.split(',').next()?.trim();
        let (n, d) = tb.split_once('/')?;
        let (n, d): (f64, f64) = (n.trim().parse().ok()?, d.trim().parse().ok()?);
        return (d > 0.0).then_some(Logged::TimeBase(n / d));
    }
    let field = |name: &str| {
        let at = line.find(name)? + name.len();
        line[at..].split_whitespace().next()
    };
    field(" n:")?;
    let pts = field(" pts:")?.parse().ok()?;
    let (w, h) = field(" s:")?.split_once('x')?;
    Some(Logged::Frame {
        pts,
        width: w.parse().ok()?,
        height: h.parse().ok()?,
    })
}

/// A running decoder: frames come from [`Decoder::next_frame`].
pub struct Decoder {
    input: Input,
    child: Arc<Mutex<Child>>,
    stdout: std::process::ChildStdout,
    logged: mpsc::Receiver<Logged>,
    /// The last lines FFmpeg logged that were not `showinfo`: its reason
    /// when it fails.
    tail: Arc<Mutex<VecDeque<String>>>,
    time_base: Option<f64>,
    size: (u32, u32),
    frames: u64,
}

impl Decoder {
    /// Starts FFmpeg on `input`, whose frames must be `size` (width, height)
    /// pixels, a live input's timestamps read on `clock`.
    pub fn spawn(
        input: Input,
        size: (u32, u32),
        clock: StreamClock,
    ) -> Result<Decoder, VideoError> {
        let mut cmd = Command::new(program());
        cmd.args(["-hide_banner", "-nostats", "-nostdin", "-loglevel", "info"])
            .args(input.args(clock))
            .args([
                "-an",
                "-sn",
                "-dn",
                "-vf",
                "format=rgb24,showinfo=checksum=0",
                // One output frame per decoded frame: no duplicates, no drops.
                "-fps_mode",
                "passthrough",
                "-f",
                "rawvideo",
                "-pix_fmt",
                "rgb24",
                "-",
            ])
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped());
        let mut child = cmd.spawn().map_err(|source| VideoError::Spawn {
            program: program(),
            source,
        })?;
        let stdout = child.stdout.take().expect("stdout was piped");
        let stderr = child.stderr.take().expect("stderr was piped");
        let (tx, logged) = mpsc::channel();
        let tail = Arc::new(Mutex::new(VecDeque::new()));
        let keep = Arc::clone(&tail);
        std::thread::spawn(move || {
            for line in BufReader::new(stderr).lines() {
                let Ok(line) = line else { break };
                match parse_line(&line) {
                    // The decoder is gone: nothing reads on.
                    Some(l) if tx.send(l).is_err() => break,
                    Some(_) => {}
                    None if !line.contains("Parsed_showinfo") => {
                        let mut tail = lock(&keep);
                        tail.push_back(line.trim().to_string());
                        if tail.len() > 3 {
                            tail.pop_front();
                        }
                    }
                    None => {}
                }
            }
        });
        Ok(Decoder {
            input,
            child: Arc::new(Mutex::new(child)),
            stdout,
            logged,
            tail,
            time_base: None,
            size,
            frames: 0,
        })
    }

    /// The input decoded.
    pub fn input(&self) -> &Input {
        &self.input
    }

    /// The next frame, `None` at the end of the video; an error when FFmpeg
    /// cannot open or decode it (with FFmpeg's own last words), or a frame of
    /// another size than expected.
    pub fn next_frame(&mut self) -> Option<Result<RawFrame, VideoError>> {
        loop {
            match self.logged.recv() {
                Ok(Logged::TimeBase(tb)) => self.time_base = Some(tb),
                Ok(Logged::Frame { pts, width, height }) => {
                    if (width, height) != self.size {
                        self.kill();
                        return Some(Err(VideoError::Size {
                            input: self.input.name(),
                            got: (width, height),
                            want: self.size,
                        }));
                    }
                    let mut buf = vec![0; width as usize * height as usize * 3];
                    if let Err(e) = self.stdout.read_exact(&mut buf) {
                        return Some(Err(self.failure(Some(e))));
                    }
                    self.frames += 1;
                    let image = RgbImage::from_raw(width, height, buf).expect("size checked");
                    return Some(Ok(RawFrame {
                        pts_s: pts as f64 * self.time_base.unwrap_or(1.0),
                        image,
                    }));
                }
                // FFmpeg closed stderr: it has ended.
                Err(_) => {
                    let status = lock(&self.child).wait();
                    return match status {
                        Ok(s) if s.success() && self.frames > 0 => None,
                        // A live stream that stops (its sender gone, a read
                        // timeout) has ended, not failed.
                        Ok(_) if self.input.is_live() && self.frames > 0 => None,
                        Ok(s) if s.success() => Some(Err(VideoError::NoFrames {
                            input: self.input.name(),
                        })),
                        _ => Some(Err(self.failure(None))),
                    };
                }
            }
        }
    }

    /// FFmpeg's failure on this input, with what it last logged.
    fn failure(&mut self, io: Option<std::io::Error>) -> VideoError {
        let _ = lock(&self.child).wait();
        let tail = lock(&self.tail);
        let mut message = tail.iter().cloned().collect::<Vec<_>>().join("; ");
        if let Some(e) = io {
            message = format!("{message} ({e})");
        }
        VideoError::Ffmpeg {
            input: self.input.name(),
            message,
        }
    }

    /// Stops FFmpeg at once (a live input can block it forever).
    pub fn kill(&mut self) {
        self.killer().kill();
    }

    /// A handle that stops this decoder's FFmpeg from another thread.
    pub fn killer(&self) -> Killer {
        Killer(Arc::clone(&self.child))
    }
}

/// Stops a [`Decoder`]'s FFmpeg from another thread: its reader then sees
/// the end of the video.
#[derive(Clone)]
pub struct Killer(Arc<Mutex<Child>>);

impl Killer {
    /// Kills FFmpeg (SIGKILL: a live input blocked on the network ignores
    /// gentler signals) and reaps it.
    pub fn kill(&self) {
        let mut child = lock(&self.0);
        let _ = child.kill();
        let _ = child.wait();
    }
}

fn lock<T>(m: &Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|e| e.into_inner())
}

impl Drop for Decoder {
    fn drop(&mut self) {
        self.kill();
    }
}

/// A running encoder: RGB frames in, a video file out.
pub struct Encoder {
    path: PathBuf,
    child: Child,
    stdin: Option<ChildStdin>,
    size: (u32, u32),
    frames: u64,
}

impl Encoder {
    /// Starts FFmpeg writing `path` (its extension picks the container:
    /// `.mp4`, `.mkv`, …) from `size` frames at `fps`, in H.264 (yuv420p, so
    /// that every player opens it).
    pub fn create(path: &Path, size: (u32, u32), fps: f64) -> Result<Encoder, VideoError> {
        let mut command = Command::new(program());
        command
            .args(["-hide_banner", "-nostats", "-loglevel", "error", "-y"])
            .args(["-f", "rawvideo", "-pix_fmt", "rgb24", "-s"])
            .arg(format!("{}x{}", size.0, size.1))
            .arg("-r")
            .arg(format!("{fps}"))
            .args(["-i", "-", "-an", "-c:v", "libx264", "-preset", "veryfast"])
            .args(["-crf", "20", "-pix_fmt", "yuv420p"])
            // H.264 in yuv420p needs even sizes.
            .args(["-vf", "pad=ceil(iw/2)*2:ceil(ih/2)*2"])
            .arg(path);
        Encoder::spawn(command, path.to_path_buf(), size)
    }

    /// Starts FFmpeg streaming `size` frames live to `url` (e.g.
    /// `udp://127.0.0.1:5600?pkt_size=1316`) as MPEG-TS H.264 for the
    /// lowest latency: x264's `ultrafast` preset tuned `zerolatency` (no
    /// look-ahead, no B-frames, slices), a keyframe every half second at
    /// `fps` so that a receiver joining late starts soon, no muxing delay,
    /// every packet flushed. Each frame is stamped with this machine's Unix
    /// time as FFmpeg reads it, which a receiver on
    /// [`StreamClock::Sender`] takes as its capture time.
    pub fn stream(url: &str, size: (u32, u32), fps: f64) -> Result<Encoder, VideoError> {
        let gop = (fps / 2.0).round().max(1.0);
        let mut command = Command::new(program());
        command
            .args(["-hide_banner", "-nostats", "-loglevel", "error", "-nostdin"])
            .args(["-f", "rawvideo", "-pix_fmt", "rgb24", "-s"])
            .arg(format!("{}x{}", size.0, size.1))
            .arg("-framerate")
            .arg(format!("{fps}"))
            .args(["-use_wallclock_as_timestamps", "1", "-i", "-", "-an"])
            .args([
                "-c:v",
                "libx264",
                "-preset",
                "ultrafast",
                "-tune",
                "zerolatency",
            ])
            .args(["-bf", "0", "-pix_fmt", "yuv420p", "-g"])
            .arg(format!("{gop}"))
            // The frames' own times, at 90 kHz: not rounded to a frame rate.
            .args([
                "-fps_mode",
                "passthrough",
                "-enc_time_base",
                "1/90000",
                "-copyts",
            ])
            .args(["-muxdelay", "0", "-muxpreload", "0", "-flush_packets", "1"])
            .args(["-f", "mpegts", url]);
        Encoder::spawn(command, PathBuf::from(url), size)
    }

    /// Starts `command` (FFmpeg reading raw RGB frames of `size` on its
    /// standard input) as the encoder of `path`.
    fn spawn(mut command: Command, path: PathBuf, size: (u32, u32)) -> Result<Encoder, VideoError> {
        let mut child = command
            .stdin(Stdio::piped())
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .map_err(|source| VideoError::Spawn {
                program: program(),
                source,
            })?;
        let stdin = child.stdin.take();
        Ok(Encoder {
            path,
            child,
            stdin,
            size,
            frames: 0,
        })
    }

    /// Appends one frame, of the size given at creation.
    pub fn write(&mut self, image: &RgbImage) -> Result<(), VideoError> {
        if image.dimensions() != self.size {
            return Err(VideoError::Size {
                input: self.path.display().to_string(),
                got: image.dimensions(),
                want: self.size,
            });
        }
        let stdin = self.stdin.as_mut().expect("open until finish");
        match stdin.write_all(image.as_raw()) {
            Ok(()) => {
                self.frames += 1;
                Ok(())
            }
            Err(_) => Err(self.failed()),
        }
    }

    /// Closes the input and waits for FFmpeg to finish the file; returns the
    /// number of frames written.
    pub fn finish(mut self) -> Result<u64, VideoError> {
        drop(self.stdin.take());
        match self.child.wait() {
            Ok(s) if s.success() => Ok(self.frames),
            _ => Err(self.failed()),
        }
    }

    fn failed(&mut self) -> VideoError {
        drop(self.stdin.take());
        let _ = self.child.wait();
        let mut message = String::new();
        if let Some(mut err) = self.child.stderr.take() {
            let _ = err.read_to_string(&mut message);
        }
        VideoError::Encode {
            path: self.path.clone(),
            message: message.trim().replace('\n', "; "),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn showinfo_lines_give_time_base_pts_and_size() {
        let tb = "[Parsed_showinfo_1 @ 0x55] config in time_base: 1/15360, frame_rate: 30/1";
        assert!(matches!(parse_line(tb), Some(Logged::TimeBase(t)) if t == 1.0 / 15360.0));
        let frame = "[Parsed_showinfo_1 @ 0x5651] n:   1 pts:    512 pts_time:0.0333333 \
                     pos:    75109 fmt:rgb24 sar:0/1 s:640x480 i:P iskey:0 type:B";
        assert!(matches!(
            parse_line(frame),
            Some(Logged::Frame {
                pts: 512,
                width: 640,
                height: 480
            })
        ));
        assert!(parse_line("  Stream #0:0: Video: h264, 640x480").is_none());
        assert!(parse_line("[Parsed_showinfo_1 @ 0x1] config out time_base: 0/0").is_none());
    }

    #[test]
    fn inputs_are_told_apart_by_their_names() {
        assert_eq!(
            Input::parse("rtsp://192.0.2.1/cam"),
            Input::Stream("rtsp://192.0.2.1/cam".into())
        );
        assert_eq!(
            Input::parse("/dev/video0"),
            Input::Device("/dev/video0".into())
        );
        assert_eq!(Input::parse("a.MKV"), Input::File("a.MKV".into()));
        let udp = Input::parse("udp://127.0.0.1:5600");
        let wallclock = "-use_wallclock_as_timestamps".to_string();
        assert!(udp.args(StreamClock::Reception).contains(&wallclock));
        assert!(!udp.args(StreamClock::Sender).contains(&wallclock));
        assert!(
            !Input::parse("a.mp4")
                .args(StreamClock::Reception)
                .contains(&"-fflags".to_string())
        );
        assert!(
            Input::parse("s.sdp")
                .args(StreamClock::Reception)
                .contains(&"file,udp,rtp".to_string())
        );
    }
}
