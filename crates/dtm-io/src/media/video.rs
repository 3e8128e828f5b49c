//! Video files in and out through the system FFmpeg (ffmpeg-next).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Once;

use ff::format::Pixel;
use ff::software::scaling;
use ffmpeg_next as ff;
use image::RgbImage;

use super::{
    EncoderConfig, FrameSource, FrameWriter, InputConfig, MediaError, MkvCodec, Picture, Rational,
    StreamInfo, Timing,
};

static INIT: Once = Once::new();

/// Initialises FFmpeg once and keeps its log quiet (errors only).
pub(crate) fn init() {
    INIT.call_once(|| {
        let _ = ff::init();
        // DTM_FFMPEG_LOG=1 shows FFmpeg's own messages, for debugging.
        let level = if std::env::var_os("DTM_FFMPEG_LOG").is_some() {
            ff::log::Level::Info
        } else {
            ff::log::Level::Fatal
        };
        ff::log::set_level(level);
    });
}

fn is_eagain(e: &ff::Error) -> bool {
    matches!(e, ff::Error::Other { errno } if *errno == ff::error::EAGAIN)
}

/// A swscale context moved into the thread that uses it.
struct Scaler {
    ctx: scaling::Context,
    src: (Pixel, u32, u32),
}

// SAFETY: a SwsContext holds no thread-affine state; it is only ever used by one
// thread at a time (the stage that owns it), which is all `Send` requires.
unsafe impl Send for Scaler {}

impl Scaler {
    fn get(
        slot: &mut Option<Scaler>,
        src: (Pixel, u32, u32),
        dst: (Pixel, u32, u32),
    ) -> Result<&mut Scaler, ff::Error> {
        if slot.as_ref().map(|s| s.src) != Some(src) {
            let ctx = scaling::Context::get(
                src.0,
                src.1,
                src.2,
                dst.0,
                dst.1,
                dst.2,
                scaling::Flags::BILINEAR,
            )?;
            *slot = Some(Scaler { ctx, src });
        }
        Ok(slot.as_mut().expect("just set"))
    }
}

/// Decodes the best video stream of a file to RGB frames.
pub struct VideoFileSource {
    path: PathBuf,
    ictx: ff::format::context::Input,
    stream_index: usize,
    decoder: ff::decoder::Video,
    info: StreamInfo,
    scaler: Option<Scaler>,
    decoded: ff::frame::Video,
    rgb: ff::frame::Video,
    eof_sent: bool,
    done: bool,
    index: u64,
    skipped: u64,
    /// Packets the decoder accepted, and frames it reported as undecodable: at the end,
    /// packets that yielded no frame and no error (a decoder that drops damaged frames
    /// silently, as H.264 does until the next keyframe) are counted as skipped too.
    sent: u64,
    frame_errors: u64,
    /// Frames decoded at another size than the stream's first (scaled to it), and the
    /// first such change: (frame index, decoded size).
    resized: u64,
    first_resize: Option<(u64, (u32, u32))>,
    read_errors: u32,
    last_pts: Option<i64>,
    nominal_duration: i64,
    peeked: Option<(Timing, RgbImage)>,
    /// The stream's coded size, before `turn`.
    coded: (u32, u32),
    /// Clockwise quarter turns that make the frames upright (the display matrix).
    turn: u32,
}

// SAFETY: all FFmpeg objects inside are owned exclusively by this value and used from
// one thread at a time (format contexts, decoders and frames are `Send` in ffmpeg-next;
// the scaler is wrapped above).
unsafe impl Send for VideoFileSource {}

impl VideoFileSource {
    /// Opens `path` and its decoder, and decodes the first frame, so that a file with
    /// no decodable frame is an input error found before processing.
    pub fn open(path: &Path, cfg: &InputConfig) -> Result<Self, MediaError> {
        init();
        if !path.exists() {
            return Err(MediaError::NotFound(path.to_path_buf()));
        }
        let ictx = ff::format::input(&path).map_err(|source| match source {
            // A container that ends before its first packet: a video with no frames.
            ff::Error::Eof => MediaError::NoFrames(path.to_path_buf()),
            source => MediaError::Open {
                path: path.to_path_buf(),
                source,
            },
        })?;
        let stream = ictx
            .streams()
            .best(ff::media::Type::Video)
            .ok_or_else(|| MediaError::NoVideoStream(path.to_path_buf()))?;
        let stream_index = stream.index();
        let tb = stream.time_base();
        let mut rate = stream.avg_frame_rate();
        if rate.numerator() <= 0 || rate.denominator() <= 0 {
            rate = stream.rate();
        }
        if rate.numerator() <= 0 || rate.denominator() <= 0 {
            rate = ff::Rational::new(25, 1);
        }
        let frames = (stream.frames() > 0).then_some(stream.frames() as u64);
        let mut ctx = ff::codec::context::Context::from_parameters(stream.parameters()).map_err(
            |source| MediaError::Open {
                path: path.to_path_buf(),
                source,
            },
        )?;
        ctx.set_threading(ff::threading::Config {
            kind: ff::threading::Type::Frame,
            count: cfg.decoder_threads as usize,
            ..Default::default()
        });
        let decoder = ctx.decoder().video().map_err(|source| MediaError::Open {
            path: path.to_path_buf(),
            source,
        })?;
        if decoder.width() == 0 || decoder.height() == 0 {
            return Err(MediaError::NoVideoStream(path.to_path_buf()));
        }
        let coded = (decoder.width(), decoder.height());
        let turn = quarter_turns(&stream);
        let (width, height) = if turn % 2 == 1 {
            (coded.1, coded.0)
        } else {
            coded
        };
        let info = StreamInfo {
            width,
            height,
            time_base: Rational::new(tb.numerator(), tb.denominator()),
            frame_rate: Rational::new(rate.numerator(), rate.denominator()),
            frames,
        };
        // One frame's nominal duration in time-base units.
        let nominal = (f64::from(tb.denominator()) * f64::from(rate.denominator())
            / (f64::from(tb.numerator()) * f64::from(rate.numerator())))
        .round()
        .max(1.0) as i64;
        let mut s = Self {
            path: path.to_path_buf(),
            ictx,
            stream_index,
            decoder,
            info,
            scaler: None,
            decoded: ff::frame::Video::empty(),
            rgb: ff::frame::Video::empty(),
            eof_sent: false,
            done: false,
            index: 0,
            skipped: 0,
            sent: 0,
            frame_errors: 0,
            resized: 0,
            first_resize: None,
            read_errors: 0,
            last_pts: None,
            nominal_duration: nominal,
            peeked: None,
            coded,
            turn,
        };
        s.peeked = s.decode_next()?;
        if s.peeked.is_none() {
            return Err(MediaError::NoFrames(path.to_path_buf()));
        }
        Ok(s)
    }

    fn convert(&mut self) -> Result<(Timing, RgbImage), MediaError> {
        let (w, h) = self.coded;
        let src = (
            self.decoded.format(),
            self.decoded.width(),
            self.decoded.height(),
        );
        if (src.1, src.2) != (w, h) {
            self.resized += 1;
            self.first_resize
                .get_or_insert((self.index, (src.1, src.2)));
        }
        let path = self.path.clone();
        let ffe = |what: &str| {
            let path = path.clone();
            let what = what.to_string();
            move |source| MediaError::Ffmpeg { path, what, source }
        };
        let scaler = Scaler::get(&mut self.scaler, src, (Pixel::RGB24, w, h))
            .map_err(ffe("cannot convert to RGB"))?;
        scaler
            .ctx
            .run(&self.decoded, &mut self.rgb)
            .map_err(ffe("cannot convert to RGB"))?;
        let stride = self.rgb.stride(0);
        let img = upright(self.rgb.data(0), stride, (w, h), self.turn);
        let pts = match self.decoded.timestamp().or(self.decoded.pts()) {
            Some(p) if self.last_pts.is_none_or(|l| p > l) => p,
            _ => self.last_pts.map_or(0, |l| l + self.nominal_duration),
        };
        self.last_pts = Some(pts);
        let d = self.decoded.packet().duration;
        let duration = if d > 0 { d } else { self.nominal_duration };
        let timing = Timing {
            index: self.index,
            pts,
            duration,
            time_base: self.info.time_base,
        };
        self.index += 1;
        Ok((timing, img))
    }
}

/// Clockwise quarter turns (0–3) that show `stream`'s frames upright, from its display
/// matrix, as FFmpeg's own players turn them; 0 without one.
fn quarter_turns(stream: &ff::format::stream::Stream) -> u32 {
    for sd in stream.side_data() {
        if sd.kind() != ff::codec::packet::side_data::Type::DisplayMatrix || sd.data().len() < 36 {
            continue;
        }
        let m: Vec<i32> = sd
            .data()
            .chunks_exact(4)
            .take(9)
            .map(|c| i32::from_ne_bytes([c[0], c[1], c[2], c[3]]))
            .collect();
        // SAFETY: `m` holds the nine 32-bit values av_display_rotation_get reads.
        let ccw = unsafe { ff::ffi::av_display_rotation_get(m.as_ptr()) };
        if !ccw.is_finite() {
            return 0;
        }
        // Turned clockwise by −ccw degrees, as FFmpeg's autorotate does.
        let cw = (-ccw).rem_euclid(360.0);
        return ((cw / 90.0).round() as u32) % 4;
    }
    0
}

/// The packed RGB rows `data` (`stride` bytes apart, `size` pixels) turned `turn`
/// quarter turns clockwise, as an image.
fn upright(data: &[u8], stride: usize, size: (u32, u32), turn: u32) -> RgbImage {
    let (w, h) = (size.0 as usize, size.1 as usize);
    let px = |x: usize, y: usize| {
        let i = y * stride + 3 * x;
        [data[i], data[i + 1], data[i + 2]]
    };
    match turn % 4 {
        0 => {
            let mut img = RgbImage::new(size.0, size.1);
            for (y, out) in img.chunks_exact_mut(w * 3).enumerate() {
                out.copy_from_slice(&data[y * stride..y * stride + w * 3]);
            }
            img
        }
        1 => RgbImage::from_fn(size.1, size.0, |x, y| {
            image::Rgb(px(y as usize, h - 1 - x as usize))
        }),
        2 => RgbImage::from_fn(size.0, size.1, |x, y| {
            image::Rgb(px(w - 1 - x as usize, h - 1 - y as usize))
        }),
        _ => RgbImage::from_fn(size.1, size.0, |x, y| {
            image::Rgb(px(w - 1 - y as usize, x as usize))
        }),
    }
}

impl VideoFileSource {
    /// Frames so far that were decoded at another size than the stream's first and
    /// scaled to it (a resolution change mid-stream), and the first change: the frame
    /// index and the decoded size. For the `warning:` line (through
    /// [`FrameSource::resized`]).
    pub fn resized_frames(&self) -> (u64, Option<(u64, (u32, u32))>) {
        (self.resized, self.first_resize)
    }
}

impl FrameSource for VideoFileSource {
    fn info(&self) -> &StreamInfo {
        &self.info
    }

    fn resized(&self) -> (u64, Option<(u64, (u32, u32))>) {
        self.resized_frames()
    }

    fn skipped(&self) -> u64 {
        self.skipped
    }

    fn next_frame(&mut self) -> Result<Option<(Timing, RgbImage)>, MediaError> {
        if let Some(f) = self.peeked.take() {
            return Ok(Some(f));
        }
        self.decode_next()
    }
}

impl VideoFileSource {
    fn decode_next(&mut self) -> Result<Option<(Timing, RgbImage)>, MediaError> {
        loop {
            if self.done {
                return Ok(None);
            }
            match self.decoder.receive_frame(&mut self.decoded) {
                Ok(()) => return self.convert().map(Some),
                Err(ff::Error::Eof) => {
                    self.done = true;
                    // One frame per packet for video codecs: the shortfall was lost.
                    self.skipped += self.sent.saturating_sub(self.index + self.frame_errors);
                    if self.index == 0 {
                        return Err(MediaError::NoFrames(self.path.clone()));
                    }
                    return Ok(None);
                }
                Err(e) if is_eagain(&e) => {}
                Err(_) => {
                    // A corrupt frame: skip it, count it, keep going.
                    self.skipped += 1;
                    self.frame_errors += 1;
                    continue;
                }
            }
            if self.eof_sent {
                // The decoder wants input after EOF: nothing more will come.
                self.done = true;
                continue;
            }
            let mut pkt = ff::Packet::empty();
            match pkt.read(&mut self.ictx) {
                Ok(()) => {
                    if pkt.stream() != self.stream_index {
                        continue;
                    }
                    match self.decoder.send_packet(&pkt) {
                        Ok(()) => self.sent += 1,
                        Err(e) if !is_eagain(&e) => self.skipped += 1,
                        Err(_) => {}
                    }
                }
                Err(ff::Error::Eof) => {
                    let _ = self.decoder.send_eof();
                    self.eof_sent = true;
                }
                Err(_) => {
                    self.read_errors += 1;
                    self.skipped += 1;
                    if self.read_errors > 1000 {
                        let _ = self.decoder.send_eof();
                        self.eof_sent = true;
                    }
                }
            }
        }
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Codec {
    H264,
    Ffv1,
}

/// The encoded size of a `w × h` picture: 4:2:0 needs even sizes (padded by repeating
/// the last column/row); FFV1 takes any size.
fn padded(codec: Codec, w: u32, h: u32) -> (u32, u32) {
    match codec {
        Codec::H264 => (w.saturating_add(1) & !1, h.saturating_add(1) & !1),
        Codec::Ffv1 => (w, h),
    }
}

struct Opened {
    encoder: ff::encoder::Video,
    stream: usize,
    stream_tb: ff::Rational,
    enc_tb: ff::Rational,
    size: (u32, u32),
    pix: Pixel,
}

/// Encodes frames to a video file chosen by extension: `.mp4`/`.mov` → H.264 (yuv420p,
/// faststart); `.mkv` → H.264 or FFV1 (lossless RGB, exact) by config.
///
/// Frames keep their timestamps; every packet gets its frame's duration, so the output
/// has the input's frame count, rate and duration. Odd sizes are padded to even for
/// 4:2:0 by repeating the last column/row.
pub struct VideoFileWriter {
    path: PathBuf,
    staged: super::staged::StagedPath,
    octx: Option<ff::format::context::Output>,
    codec: Codec,
    mp4: bool,
    cfg: EncoderConfig,
    rate: ff::Rational,
    time_base: ff::Rational,
    opened: Option<Opened>,
    scaler: Option<Scaler>,
    src: ff::frame::Video,
    dst: ff::frame::Video,
    durations: BTreeMap<i64, i64>,
    frames: u64,
    last_pts: Option<i64>,
    finished: bool,
}

// SAFETY: see `VideoFileSource`; everything is owned and used by one thread at a time.
unsafe impl Send for VideoFileWriter {}

impl VideoFileWriter {
    /// Creates the output file now (so an unwritable path fails before processing);
    /// the encoder opens at the first frame, when the size is known.
    pub fn create(
        path: &Path,
        cfg: &EncoderConfig,
        rate: Rational,
        time_base: Rational,
    ) -> Result<Self, MediaError> {
        init();
        let ext = path
            .extension()
            .and_then(|e| e.to_str())
            .unwrap_or("")
            .to_ascii_lowercase();
        let (codec, mp4) = match ext.as_str() {
            "mp4" | "mov" | "m4v" => (Codec::H264, true),
            "mkv" => (
                if cfg.mkv_codec == MkvCodec::Ffv1 {
                    Codec::Ffv1
                } else {
                    Codec::H264
                },
                false,
            ),
            _ => return Err(MediaError::UnsupportedOutput(path.to_path_buf())),
        };
        // A missing folder is created, as for PNG patterns and the DTM log.
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(|source| MediaError::Create {
                path: path.to_path_buf(),
                source,
            })?;
        }
        // Written beside the target and renamed when finished: an input or a good
        // earlier output at `path` is never truncated by a run that does not finish.
        let staged = super::staged::StagedPath::new(path);
        let octx = ff::format::output(&staged.temp()).map_err(|source| MediaError::Ffmpeg {
            path: path.to_path_buf(),
            what: "cannot create output".into(),
            source,
        })?;
        let rate = if rate.num > 0 && rate.den > 0 {
            ff::Rational::new(rate.num, rate.den)
        } else {
            ff::Rational::new(25, 1)
        };
        let time_base = if time_base.num > 0 && time_base.den > 0 {
            ff::Rational::new(time_base.num, time_base.den)
        } else {
            rate.invert()
        };
        Ok(Self {
            path: path.to_path_buf(),
            staged,
            octx: Some(octx),
            codec,
            mp4,
            cfg: cfg.clone(),
            rate,
            time_base,
            opened: None,
            scaler: None,
            src: ff::frame::Video::empty(),
            dst: ff::frame::Video::empty(),
            durations: BTreeMap::new(),
            frames: 0,
            last_pts: None,
            finished: false,
        })
    }

    fn err(&self, what: &str) -> impl Fn(ff::Error) -> MediaError {
        let path = self.path.clone();
        let what = what.to_string();
        move |source| MediaError::Ffmpeg {
            path: path.clone(),
            what: what.clone(),
            source,
        }
    }

    fn open(&mut self, w: u32, h: u32) -> Result<(), MediaError> {
        let octx = self.octx.as_mut().expect("open before finish");
        let (codec, pix, size) = match self.codec {
            Codec::H264 => {
                let c = ff::encoder::find_by_name("libx264")
                    .or_else(|| ff::encoder::find(ff::codec::Id::H264));
                (c, Pixel::YUV420P, padded(Codec::H264, w, h))
            }
            // FFV1 takes 8-bit RGB only packed (bgr0); planar 8-bit GBR is not among its formats.
            Codec::Ffv1 => (
                ff::encoder::find(ff::codec::Id::FFV1),
                Pixel::BGRZ,
                padded(Codec::Ffv1, w, h),
            ),
        };
        let path = self.path.clone();
        let mk = |what: &str| {
            let path = path.clone();
            let what = what.to_string();
            move |source| MediaError::Ffmpeg { path, what, source }
        };
        let codec = codec.ok_or_else(|| {
            mk("no H.264/FFV1 encoder in this FFmpeg")(ff::Error::EncoderNotFound)
        })?;
        let global = octx
            .format()
            .flags()
            .contains(ff::format::Flags::GLOBAL_HEADER);
        let stream = octx
            .add_stream(codec)
            .map_err(mk("cannot add a video stream"))?
            .index();
        let mut enc = ff::codec::context::Context::new_with_codec(codec)
            .encoder()
            .video()
            .map_err(mk("cannot create the encoder"))?;
        enc.set_width(size.0);
        enc.set_height(size.1);
        enc.set_format(pix);
        enc.set_time_base(self.time_base);
        enc.set_frame_rate(Some(self.rate));
        if global {
            enc.set_flags(ff::codec::Flags::GLOBAL_HEADER);
        }
        let mut opts = ff::Dictionary::new();
        match self.codec {
            Codec::H264 => {
                opts.set("preset", &self.cfg.preset);
                opts.set("crf", &self.cfg.crf.to_string());
                if !self.cfg.tune.is_empty() {
                    opts.set("tune", &self.cfg.tune);
                }
            }
            Codec::Ffv1 => {
                opts.set("level", "3");
            }
        }
        if self.cfg.threads > 0 {
            opts.set("threads", &self.cfg.threads.to_string());
        }
        let encoder = enc.open_with(opts).map_err(mk("cannot open the encoder"))?;
        {
            let mut st = octx.stream_mut(stream).expect("stream just added");
            st.set_parameters(&encoder);
            st.set_time_base(self.time_base);
            st.set_rate(self.rate);
            st.set_avg_frame_rate(self.rate);
        }
        let mut hopts = ff::Dictionary::new();
        if self.mp4 {
            hopts.set("movflags", "+faststart");
        }
        octx.write_header_with(hopts)
            .map_err(mk("cannot write the header"))?;
        let stream_tb = octx.stream(stream).expect("stream").time_base();
        self.src = ff::frame::Video::new(Pixel::RGB24, size.0, size.1);
        self.dst = ff::frame::Video::new(pix, size.0, size.1);
        self.opened = Some(Opened {
            encoder,
            stream,
            stream_tb,
            enc_tb: self.time_base,
            size,
            pix,
        });
        Ok(())
    }

    fn drain(&mut self) -> Result<(), MediaError> {
        let err = self.err("cannot encode");
        let (Some(o), Some(octx)) = (self.opened.as_mut(), self.octx.as_mut()) else {
            return Ok(());
        };
        let mut pkt = ff::Packet::empty();
        loop {
            match o.encoder.receive_packet(&mut pkt) {
                Ok(()) => {
                    let d = pkt
                        .pts()
                        .and_then(|p| self.durations.remove(&p))
                        .unwrap_or(1);
                    pkt.set_duration(d);
                    pkt.set_stream(o.stream);
                    pkt.rescale_ts(o.enc_tb, o.stream_tb);
                    pkt.write_interleaved(octx).map_err(&err)?;
                }
                Err(e) if is_eagain(&e) => return Ok(()),
                Err(ff::Error::Eof) => return Ok(()),
                Err(e) => return Err(err(e)),
            }
        }
    }
}

impl FrameWriter for VideoFileWriter {
    fn write(&mut self, timing: &Timing, picture: Picture<'_>) -> Result<(), MediaError> {
        let (w, h) = picture.dimensions();
        if self.opened.is_none() {
            self.open(w, h)?;
        }
        let (size, pix) = {
            let o = self.opened.as_ref().expect("opened");
            (o.size, o.pix)
        };
        if padded(self.codec, w, h) != size {
            return Err(MediaError::FrameSize {
                path: self.path.clone(),
                got: (w, h),
                want: size,
            });
        }
        // RGB into the (possibly padded) source frame, row by row.
        let stride = self.src.stride(0);
        let data = self.src.data_mut(0);
        let (sw, sh) = (size.0 as usize, size.1 as usize);
        let (w, h) = (w as usize, h as usize);
        for y in 0..sh {
            let sy = y.min(h - 1);
            let out = &mut data[y * stride..y * stride + sw * 3];
            match picture {
                Picture::Rgb(img) => {
                    let row = &img.as_raw()[sy * w * 3..(sy + 1) * w * 3];
                    out[..w * 3].copy_from_slice(row);
                }
                Picture::Rgba(img) | Picture::Opaque(img) => {
                    let row = &img.as_raw()[sy * w * 4..(sy + 1) * w * 4];
                    for (o, i) in out[..w * 3].chunks_exact_mut(3).zip(row.chunks_exact(4)) {
                        o.copy_from_slice(&i[..3]);
                    }
                }
                Picture::Gray(img) => {
                    let row = &img.as_raw()[sy * w..(sy + 1) * w];
                    for (o, &g) in out[..w * 3].chunks_exact_mut(3).zip(row) {
                        o.fill(g);
                    }
                }
            }
            if sw > w {
                let last = [out[(w - 1) * 3], out[(w - 1) * 3 + 1], out[(w - 1) * 3 + 2]];
                for px in out[w * 3..].chunks_exact_mut(3) {
                    px.copy_from_slice(&last);
                }
            }
        }
        let err = self.err("cannot convert for the encoder");
        let scaler = Scaler::get(
            &mut self.scaler,
            (Pixel::RGB24, size.0, size.1),
            (pix, size.0, size.1),
        )
        .map_err(&err)?;
        scaler.ctx.run(&self.src, &mut self.dst).map_err(&err)?;
        // Timestamps in the encoder's time base, strictly increasing.
        let tb = ff::Rational::new(timing.time_base.num.max(1), timing.time_base.den.max(1));
        let enc_tb = self.opened.as_ref().expect("opened").enc_tb;
        use ff::Rescale;
        let mut pts = timing.pts.rescale(tb, enc_tb);
        if let Some(l) = self.last_pts {
            if pts <= l {
                pts = l + 1;
            }
        }
        let dur = timing.duration.rescale(tb, enc_tb).max(1);
        self.last_pts = Some(pts);
        self.durations.insert(pts, dur);
        self.dst.set_pts(Some(pts));
        let e2 = self.err("cannot encode");
        self.opened
            .as_mut()
            .expect("opened")
            .encoder
            .send_frame(&self.dst)
            .map_err(&e2)?;
        self.frames += 1;
        self.drain()
    }

    fn finish(&mut self) -> Result<(), MediaError> {
        if self.finalise()? {
            self.staged.commit().map_err(|source| MediaError::Create {
                path: self.path.clone(),
                source,
            })?;
        }
        Ok(())
    }

    fn abandon(&mut self) -> Result<(), MediaError> {
        if self.finalise()? {
            self.staged.abandon().map_err(|source| MediaError::Create {
                path: self.path.clone(),
                source,
            })?;
        }
        Ok(())
    }
}

impl VideoFileWriter {
    /// Drains the encoder and writes the trailer into the temporary file; false when
    /// there is nothing to keep (no frame written, already finished, or it failed).
    fn finalise(&mut self) -> Result<bool, MediaError> {
        if self.finished {
            return Ok(false);
        }
        self.finished = true;
        if self.opened.is_none() {
            // Nothing was written: leave no empty, unplayable file behind.
            self.octx = None;
            self.staged.discard();
            return Ok(false);
        }
        let r = self.drain_and_close();
        if r.is_err() {
            self.staged.discard();
        }
        r.map(|()| true)
    }

    fn drain_and_close(&mut self) -> Result<(), MediaError> {
        let err = self.err("cannot finish encoding");
        self.opened
            .as_mut()
            .expect("opened")
            .encoder
            .send_eof()
            .map_err(&err)?;
        self.drain()?;
        let octx = self.octx.as_mut().expect("octx");
        octx.write_trailer()
            .map_err(self.err("cannot write the trailer"))?;
        self.octx = None;
        Ok(())
    }
}

impl Drop for VideoFileWriter {
    fn drop(&mut self) {
        let _ = self.finish();
    }
}

/// A stream of packets with its time base and the output stream's.
type Packets<'a> = (
    &'a mut dyn Iterator<Item = ff::Packet>,
    ff::Rational,
    ff::Rational,
);

/// Writes the video packets (output stream 0) and the audio packets (stream 1) in
/// time order, up to the video's end.
fn interleave(
    octx: &mut ff::format::context::Output,
    (vp, v_tb, o_vtb): Packets<'_>,
    (ap, a_tb, o_atb): Packets<'_>,
) -> Result<(), ff::Error> {
    let secs = |p: &ff::Packet, tb: ff::Rational| {
        p.dts().or(p.pts()).unwrap_or(0) as f64 * f64::from(tb.numerator())
            / f64::from(tb.denominator().max(1))
    };
    let (mut nv, mut na) = (vp.next(), ap.next());
    // Packets without a duration (the MP4 muxer leaves it out) get the gap to the next
    // one of their stream, the last one its predecessor's: so the last frame keeps its
    // length.
    let mut last_dur = [0i64; 2];
    // Audio past the video's end (a run stopped early) is left out.
    let mut video_end = f64::NEG_INFINITY;
    loop {
        let video_first = match (&nv, &na) {
            (None, None) => break,
            (Some(_), None) => true,
            (None, Some(a)) if secs(a, a_tb) >= video_end => break,
            (None, Some(_)) => false,
            (Some(v), Some(a)) => secs(v, v_tb) <= secs(a, a_tb),
        };
        let (mut p, stream, from, to) = if video_first {
            (nv.take().expect("a packet"), 0usize, v_tb, o_vtb)
        } else {
            (na.take().expect("a packet"), 1usize, a_tb, o_atb)
        };
        let next = if video_first { vp.next() } else { ap.next() };
        if p.duration() <= 0 {
            let gap = match (&next, p.pts()) {
                (Some(n), Some(t)) => n.pts().map(|u| u - t).filter(|d| *d > 0),
                _ => None,
            };
            p.set_duration(gap.unwrap_or(last_dur[stream]));
        }
        last_dur[stream] = p.duration();
        if video_first {
            let end = p.pts().unwrap_or(0) + p.duration();
            video_end = video_end.max(
                end as f64 * f64::from(from.numerator()) / f64::from(from.denominator().max(1)),
            );
        }
        p.rescale_ts(from, to);
        p.set_position(-1);
        p.set_stream(stream);
        p.write_interleaved(octx)?;
        if video_first {
            nv = next;
        } else {
            na = next;
        }
    }
    Ok(())
}

/// What [`add_audio`] did.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum AudioOutcome {
    /// The input has no audio stream.
    NoAudio,
    /// The input's audio stream was copied into the output (its codec's name).
    Copied(String),
    /// The output's container cannot hold the input's audio codec (its name): the
    /// audio was re-encoded to AAC.
    Encoded(String),
    /// The output's container holds neither the input's audio codec nor AAC; the
    /// output is left without audio.
    Unsupported(String),
}

/// Copies `input`'s best audio stream, packet for packet and with its own timestamps,
/// into the finished video file `video` (whose video timestamps are the input's, so
/// the two stay in sync), up to the video's end. The result replaces `video` only when
/// complete.
pub fn add_audio(input: &Path, video: &Path) -> Result<AudioOutcome, MediaError> {
    init();
    let open = |p: &Path| {
        ff::format::input(&p).map_err(|source| MediaError::Ffmpeg {
            path: p.to_path_buf(),
            what: "cannot open".into(),
            source,
        })
    };
    let mut actx = open(input)?;
    let Some(ast) = actx.streams().best(ff::media::Type::Audio) else {
        return Ok(AudioOutcome::NoAudio);
    };
    let (a_index, a_tb, a_par) = (ast.index(), ast.time_base(), ast.parameters());
    let name = a_par.id().name().to_string();
    let mut vctx = open(video)?;
    let Some(vst) = vctx.streams().best(ff::media::Type::Video) else {
        return Ok(AudioOutcome::NoAudio);
    };
    let (v_index, v_tb, v_par) = (vst.index(), vst.time_base(), vst.parameters());
    let staged = super::staged::StagedPath::new(video);
    let err = |what: &str| {
        let path = video.to_path_buf();
        let what = what.to_string();
        move |source| MediaError::Ffmpeg { path, what, source }
    };
    let mut octx = ff::format::output(&staged.temp()).map_err(err("cannot create output"))?;
    let takes = |id: ff::codec::Id| {
        // SAFETY: the output format and the codec id are valid for the call.
        unsafe {
            ff::ffi::avformat_query_codec(
                octx.format().as_ptr(),
                id.into(),
                ff::ffi::FF_COMPLIANCE_NORMAL,
            ) == 1
        }
    };
    let encoded = if takes(a_par.id()) {
        None
    } else if takes(ff::codec::Id::AAC) {
        let global = octx
            .format()
            .flags()
            .contains(ff::format::Flags::GLOBAL_HEADER);
        Some(super::aac::encode(&mut actx, a_index, input, global)?)
    } else {
        return Ok(AudioOutcome::Unsupported(name));
    };
    let (a_tb, a_par) = match &encoded {
        Some(e) => (e.time_base, e.parameters.clone()),
        None => (a_tb, a_par),
    };
    for par in [v_par, a_par] {
        let mut ost = octx
            .add_stream(ff::encoder::find(ff::codec::Id::None))
            .map_err(err("cannot add a stream"))?;
        ost.set_parameters(par);
        // SAFETY: the stream's parameters were just set and are owned by `octx`.
        unsafe {
            (*ost.parameters().as_mut_ptr()).codec_tag = 0;
        }
    }
    octx.write_header()
        .map_err(err("cannot write the header"))?;
    let (o_vtb, o_atb) = (
        octx.stream(0).map(|s| s.time_base()).unwrap_or(v_tb),
        octx.stream(1).map(|s| s.time_base()).unwrap_or(a_tb),
    );
    let mut vp = vctx
        .packets()
        .filter(|(s, _)| s.index() == v_index)
        .map(|(_, p)| p);
    let is_encoded = encoded.is_some();
    let mut ap: Box<dyn Iterator<Item = ff::Packet>> = match encoded {
        Some(e) => Box::new(e.packets.into_iter()),
        None => Box::new(
            actx.packets()
                .filter(move |(s, _)| s.index() == a_index)
                .map(|(_, p)| p),
        ),
    };
    interleave(&mut octx, (&mut vp, v_tb, o_vtb), (&mut ap, a_tb, o_atb))
        .map_err(err("cannot write a packet"))?;
    octx.write_trailer()
        .map_err(err("cannot write the trailer"))?;
    drop(octx);
    let mut staged = staged;
    staged.commit().map_err(|source| MediaError::Create {
        path: video.to_path_buf(),
        source,
    })?;
    Ok(if is_encoded {
        AudioOutcome::Encoded(name)
    } else {
        AudioOutcome::Copied(name)
    })
}
