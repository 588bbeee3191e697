//! Stereo video as a [`FrameSource`]: two sources (left and right) paired
//! by presentation timestamp, or one side-by-side or top-bottom source split
//! in two.
//!
//! Each FFmpeg decoder runs on its own thread into a bounded queue. A
//! recording blocks its decoder when the queue is full (every frame is
//! tracked); a live source drops its oldest frame instead, and the tracker
//! always takes the newest pair, so latency stays bounded by the queue
//! whatever the tracker's speed. Dropped and unpaired frames are counted in
//! [`SourceCounters`].
//!
//! Two recordings are paired in timestamp order: the heads of both queues
//! pair when their timestamps differ by at most the tolerance, otherwise the
//! earlier one is unpaired and skipped. Live, the newest pair within the
//! tolerance is taken and everything older is dropped.

use std::collections::VecDeque;
use std::sync::{Arc, Condvar, Mutex, MutexGuard};
use std::time::{Instant, SystemTime, UNIX_EPOCH};

use image::RgbImage;
use image::imageops::crop_imm;
use seadock_core::camera::{Side, StereoRig};
use seadock_core::sequence::{
    FrameSource, FrameTiming, SequenceFrame, SourceCounters, SourcedFrame,
};

use crate::error::VideoError;
use crate::ffmpeg::{Decoder, Input, Killer, RawFrame, StreamClock, unwrap_sender_time};

/// How one source packs both cameras' images into a frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Layout {
    /// Left image on the left half, right image on the right half (`sbs`).
    SideBySide,
    /// Left image on the top half, right image on the bottom half (`tb`).
    TopBottom,
}

/// Where the stereo frames come from.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum StereoInput {
    /// One source per camera.
    Pair {
        /// The left camera's video.
        left: Input,
        /// The right camera's video.
        right: Input,
    },
    /// One source carrying both images.
    Packed {
        /// The video.
        input: Input,
        /// How the two images are packed.
        layout: Layout,
    },
}

impl StereoInput {
    /// Whether the input arrives in real time.
    pub fn is_live(&self) -> bool {
        match self {
            StereoInput::Pair { left, right } => left.is_live() || right.is_live(),
            StereoInput::Packed { input, .. } => input.is_live(),
        }
    }
}

/// How frames are paired and queued.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VideoOptions {
    /// The largest difference of presentation timestamps, seconds, at which
    /// a left and a right frame are one pair. 15 ms by default: under half
    /// the 33 ms period of a 30 fps camera, so that each frame's nearest
    /// partner is the only one within the tolerance.
    pub tolerance_s: f64,
    /// Frames kept per decoder before a live source drops its oldest (or a
    /// recording's decoder waits).
    pub queue: usize,
    /// Whose clock a live source's timestamps are on (this machine's at
    /// reception by default).
    pub clock: StreamClock,
}

impl Default for VideoOptions {
    fn default() -> Self {
        VideoOptions {
            tolerance_s: 0.015,
            queue: 4,
            clock: StreamClock::Reception,
        }
    }
}

/// One decoder's queue.
#[derive(Default)]
struct Queue {
    frames: VecDeque<RawFrame>,
    /// `Some` once the decoder has ended: `Ok` at the end of the video.
    end: Option<Result<(), VideoError>>,
    /// Frames dropped because the queue was full (live).
    dropped: u64,
}

struct State {
    queues: Vec<Queue>,
    /// The consumer is gone: readers stop.
    stopped: bool,
}

struct Shared {
    state: Mutex<State>,
    changed: Condvar,
}

impl Shared {
    fn lock(&self) -> MutexGuard<'_, State> {
        self.state.lock().unwrap_or_else(|e| e.into_inner())
    }
}

/// Stereo frames decoded from video, a [`FrameSource`].
pub struct VideoStereo {
    shared: Arc<Shared>,
    killers: Vec<Killer>,
    layout: Option<Layout>,
    /// Each camera's size, for splitting a packed frame.
    sizes: [(u32, u32); 2],
    live: bool,
    clock: StreamClock,
    tolerance_s: f64,
    index: usize,
    /// The first pair's timestamp: live times count from it.
    t0: Option<f64>,
    unpaired: [u64; 2],
    skipped: u64,
}

impl VideoStereo {
    /// Starts decoding `input`; each camera's frames must have its size in
    /// `rig` (a packed frame both, side by side or one above the other).
    pub fn open(
        input: &StereoInput,
        rig: &StereoRig,
        options: VideoOptions,
    ) -> Result<VideoStereo, VideoError> {
        let size = |s: Side| (rig.camera(s).width(), rig.camera(s).height());
        let sizes = [size(Side::Left), size(Side::Right)];
        let (decoders, layout) = match input {
            StereoInput::Pair { left, right } => (
                vec![
                    Decoder::spawn(left.clone(), sizes[0], options.clock)?,
                    Decoder::spawn(right.clone(), sizes[1], options.clock)?,
                ],
                None,
            ),
            StereoInput::Packed { input, layout } => {
                let [(wl, hl), (wr, hr)] = sizes;
                let packed = match layout {
                    Layout::SideBySide => (wl + wr, hl.max(hr)),
                    Layout::TopBottom => (wl.max(wr), hl + hr),
                };
                (
                    vec![Decoder::spawn(input.clone(), packed, options.clock)?],
                    Some(*layout),
                )
            }
        };
        let live = input.is_live();
        let shared = Arc::new(Shared {
            state: Mutex::new(State {
                queues: decoders.iter().map(|_| Queue::default()).collect(),
                stopped: false,
            }),
            changed: Condvar::new(),
        });
        let killers = decoders.iter().map(Decoder::killer).collect();
        let capacity = options.queue.max(1);
        for (i, decoder) in decoders.into_iter().enumerate() {
            let shared = Arc::clone(&shared);
            std::thread::spawn(move || read(decoder, i, capacity, live, &shared));
        }
        Ok(VideoStereo {
            shared,
            killers,
            layout,
            sizes,
            live,
            clock: options.clock,
            tolerance_s: options.tolerance_s,
            index: 0,
            t0: None,
            unpaired: [0; 2],
            skipped: 0,
        })
    }

    /// The next pair of raw frames, or the end, or a decoder's error.
    fn next_raw(&mut self) -> Option<Result<(RawFrame, Option<RawFrame>), VideoError>> {
        let shared = Arc::clone(&self.shared);
        let mut state = shared.lock();
        loop {
            // A decoder's error is reported once its frames are used up.
            for q in &mut state.queues {
                if q.frames.is_empty() && matches!(q.end, Some(Err(_))) {
                    return q.end.replace(Ok(())).and_then(Result::err).map(Err);
                }
            }
            let ready = state.queues.iter().all(|q| !q.frames.is_empty());
            let ended = state
                .queues
                .iter()
                .any(|q| q.frames.is_empty() && q.end.is_some());
            if ready {
                if let Some(pair) = self.take(&mut state.queues) {
                    return Some(Ok(pair));
                }
                if !self.live {
                    // An unpaired frame was skipped: look at the next heads.
                    continue;
                }
                if state.queues.iter().any(|q| q.end.is_some()) {
                    // No partner will come for what is left.
                    return None;
                }
            } else if ended {
                // The other side's frames have no partner left.
                if let [l, r] = &state.queues[..] {
                    self.unpaired[0] += l.frames.len() as u64;
                    self.unpaired[1] += r.frames.len() as u64;
                }
                return None;
            }
            state = shared
                .changed
                .wait(state)
                .unwrap_or_else(|e| e.into_inner());
        }
    }

    /// The pair to track from non-empty queues, `None` to wait for more.
    fn take(&mut self, queues: &mut [Queue]) -> Option<(RawFrame, Option<RawFrame>)> {
        let pop = |q: &mut Queue| q.frames.pop_front().expect("not empty");
        let result = match queues {
            [q] => {
                if self.live {
                    // The newest frame; the older ones are dropped.
                    self.skipped += q.frames.len() as u64 - 1;
                    q.frames.drain(..q.frames.len() - 1);
                }
                Some((pop(q), None))
            }
            [l, r] if self.live => {
                let mut best = None;
                'newest: for (i, lf) in l.frames.iter().enumerate().rev() {
                    for (j, rf) in r.frames.iter().enumerate().rev() {
                        if (lf.pts_s - rf.pts_s).abs() <= self.tolerance_s {
                            best = Some((i, j));
                            break 'newest;
                        }
                    }
                }
                let (i, j) = best?;
                self.skipped += (i + j) as u64;
                l.frames.drain(..i);
                r.frames.drain(..j);
                Some((pop(l), Some(pop(r))))
            }
            [l, r] => {
                let (lt, rt) = (l.frames[0].pts_s, r.frames[0].pts_s);
                if (lt - rt).abs() <= self.tolerance_s {
                    Some((pop(l), Some(pop(r))))
                } else {
                    // The earlier frame can no longer find a partner.
                    let (side, q) = if lt < rt { (0, l) } else { (1, r) };
                    pop(q);
                    self.unpaired[side] += 1;
                    None
                }
            }
            _ => unreachable!("one or two decoders"),
        };
        self.shared.changed.notify_all();
        result
    }

    /// Splits a packed frame into the two cameras' images.
    fn split(&self, image: &RgbImage, layout: Layout) -> (RgbImage, RgbImage) {
        let [(wl, hl), (wr, hr)] = self.sizes;
        let left = crop_imm(image, 0, 0, wl, hl).to_image();
        let right = match layout {
            Layout::SideBySide => crop_imm(image, wl, 0, wr, hr),
            Layout::TopBottom => crop_imm(image, 0, hl, wr, hr),
        }
        .to_image();
        (left, right)
    }
}

/// A decoder's thread: frames into queue `i` until the end, an error, or
/// the consumer's going.
fn read(mut decoder: Decoder, i: usize, capacity: usize, live: bool, shared: &Shared) {
    loop {
        let next = decoder.next_frame();
        let mut state = shared.lock();
        match next {
            Some(Ok(frame)) => {
                if live {
                    let q = &mut state.queues[i];
                    if q.frames.len() >= capacity {
                        q.frames.pop_front();
                        q.dropped += 1;
                    }
                } else {
                    while state.queues[i].frames.len() >= capacity && !state.stopped {
                        state = shared
                            .changed
                            .wait(state)
                            .unwrap_or_else(|e| e.into_inner());
                    }
                }
                if state.stopped {
                    return;
                }
                state.queues[i].frames.push_back(frame);
            }
            Some(Err(e)) => {
                state.queues[i].end = Some(Err(e));
                shared.changed.notify_all();
                return;
            }
            None => {
                state.queues[i].end = Some(Ok(()));
                shared.changed.notify_all();
                return;
            }
        }
        shared.changed.notify_all();
    }
}

impl FrameSource for VideoStereo {
    type Error = VideoError;

    fn next_frame(&mut self) -> Option<Result<SourcedFrame, VideoError>> {
        let (first, second) = match self.next_raw()? {
            Ok(pair) => pair,
            Err(e) => return Some(Err(e)),
        };
        let decoded = Instant::now();
        let now = SystemTime::now();
        let pts = match self.clock {
            StreamClock::Sender if self.live => {
                let now_s = now.duration_since(UNIX_EPOCH).unwrap_or_default();
                unwrap_sender_time(first.pts_s, now_s.as_secs_f64())
            }
            _ => first.pts_s,
        };
        let (left, right) = match (second, self.layout) {
            (Some(right), _) => (first.image, right.image),
            (None, Some(layout)) => self.split(&first.image, layout),
            (None, None) => unreachable!("one decoder is a packed layout"),
        };
        // Live timestamps are this machine's clock at reception (the
        // capture time as seen here) or the sender's capture time on a
        // shared clock. Recordings keep their own timeline.
        let (t_s, capture_to_decoded) = if self.live {
            let t0 = *self.t0.get_or_insert(pts);
            let captured = UNIX_EPOCH + std::time::Duration::from_secs_f64(pts.max(0.0));
            let age = now.duration_since(captured).unwrap_or_default();
            (pts - t0, Some(age))
        } else {
            (pts, None)
        };
        let index = self.index;
        self.index += 1;
        Some(Ok(SourcedFrame {
            frame: SequenceFrame {
                index,
                t_s,
                left,
                right,
                truth: None,
            },
            timing: Some(FrameTiming {
                decoded,
                capture_to_decoded,
            }),
        }))
    }

    fn remaining(&self) -> Option<usize> {
        None
    }

    fn counters(&self) -> SourceCounters {
        let dropped: u64 = self.shared.lock().queues.iter().map(|q| q.dropped).sum();
        SourceCounters {
            unpaired_left: self.unpaired[0],
            unpaired_right: self.unpaired[1],
            dropped: dropped + self.skipped,
        }
    }
}

impl Drop for VideoStereo {
    fn drop(&mut self) {
        self.shared.lock().stopped = true;
        self.shared.changed.notify_all();
        for k in &self.killers {
            k.kill();
        }
    }
}
