//! A clip's audio re-encoded to AAC, for a container that cannot hold its own codec
//! (PCM from a camera's `.avi` or `.mov` into `.mp4`, say).

use std::path::Path;

use ff::Rescale;
use ffmpeg_next as ff;

use super::MediaError;

/// AAC's bit rate per channel.
const BIT_RATE_PER_CHANNEL: usize = 96_000;

/// The audio stream `index` of `input` as AAC packets (time base `1 / sample rate`,
/// the first at the stream's first timestamp), with the stream's parameters.
pub(crate) struct Encoded {
    pub packets: Vec<ff::Packet>,
    pub parameters: ff::codec::Parameters,
    pub time_base: ff::Rational,
}

/// Decodes stream `index` of `input` (the file `path`, for messages) and encodes it
/// to AAC; `global_header`: the output container wants the codec's header apart.
pub(crate) fn encode(
    input: &mut ff::format::context::Input,
    index: usize,
    path: &Path,
    global_header: bool,
) -> Result<Encoded, MediaError> {
    let err = |what: &'static str| {
        let path = path.to_path_buf();
        move |source| MediaError::Ffmpeg {
            path,
            what: what.into(),
            source,
        }
    };
    let stream = input
        .stream(index)
        .ok_or(ff::Error::StreamNotFound)
        .map_err(err("no audio stream"))?;
    let in_tb = stream.time_base();
    let mut dec = ff::codec::context::Context::from_parameters(stream.parameters())
        .and_then(|c| c.decoder().audio())
        .map_err(err("cannot decode its audio"))?;
    let rate = dec.rate().max(1);
    let layout = if dec.channel_layout().channels() > 0 {
        dec.channel_layout()
    } else {
        ff::ChannelLayout::default(i32::from(dec.channels().max(1)))
    };
    dec.set_channel_layout(layout);
    let codec = ff::encoder::find(ff::codec::Id::AAC)
        .ok_or(ff::Error::EncoderNotFound)
        .map_err(err("no AAC encoder"))?;
    let mut enc = ff::codec::context::Context::new_with_codec(codec)
        .encoder()
        .audio()
        .map_err(err("cannot set up the AAC encoder"))?;
    let format = ff::format::Sample::F32(ff::format::sample::Type::Planar);
    enc.set_rate(rate as i32);
    enc.set_channel_layout(layout);
    enc.set_format(format);
    enc.set_bit_rate(BIT_RATE_PER_CHANNEL * layout.channels().max(1) as usize);
    enc.set_time_base(ff::Rational::new(1, rate as i32));
    if global_header {
        enc.set_flags(ff::codec::Flags::GLOBAL_HEADER);
    }
    let enc = enc
        .open_as(codec)
        .map_err(err("cannot open the AAC encoder"))?;
    let resampler =
        ff::software::resampling::Context::get(dec.format(), layout, rate, format, layout, rate)
            .map_err(err("cannot convert its audio's samples"))?;
    let mut job = Job {
        frame_size: (enc.frame_size() as usize).max(1),
        enc,
        resampler,
        fifo: vec![Vec::new(); layout.channels().max(1) as usize],
        next_pts: None,
        packets: Vec::new(),
        layout,
        format,
        rate,
    };
    let packets: Vec<ff::Packet> = input
        .packets()
        .filter(|(s, _)| s.index() == index)
        .map(|(_, p)| p)
        .collect();
    let mut frame = ff::frame::Audio::empty();
    for p in &packets {
        dec.send_packet(p).map_err(err("cannot decode its audio"))?;
        while dec.receive_frame(&mut frame).is_ok() {
            job.push(&frame, in_tb).map_err(err("cannot encode AAC"))?;
        }
    }
    dec.send_eof().map_err(err("cannot decode its audio"))?;
    while dec.receive_frame(&mut frame).is_ok() {
        job.push(&frame, in_tb).map_err(err("cannot encode AAC"))?;
    }
    job.finish().map_err(err("cannot encode AAC"))?;
    Ok(Encoded {
        parameters: ff::codec::Parameters::from(&job.enc),
        time_base: ff::Rational::new(1, rate as i32),
        packets: job.packets,
    })
}

/// The encoding under way: decoded frames converted, cut into the encoder's frame size.
struct Job {
    enc: ff::encoder::audio::Encoder,
    resampler: ff::software::resampling::Context,
    /// Converted samples not yet encoded, per channel.
    fifo: Vec<Vec<f32>>,
    frame_size: usize,
    /// The next frame's timestamp, in samples.
    next_pts: Option<i64>,
    packets: Vec<ff::Packet>,
    layout: ff::ChannelLayout,
    format: ff::format::Sample,
    rate: u32,
}

impl Job {
    /// Converts one decoded frame and encodes every whole frame it completes.
    fn push(&mut self, frame: &ff::frame::Audio, in_tb: ff::Rational) -> Result<(), ff::Error> {
        if self.next_pts.is_none() {
            let start = frame.pts().unwrap_or(0);
            let out_tb = ff::Rational::new(1, self.rate as i32);
            self.next_pts = Some(start.rescale(in_tb, out_tb));
        }
        let mut converted = ff::frame::Audio::empty();
        self.resampler.run(frame, &mut converted)?;
        self.queue(&converted);
        self.encode_whole(false)
    }

    fn queue(&mut self, converted: &ff::frame::Audio) {
        let n = converted.samples();
        if n == 0 {
            return;
        }
        for (c, q) in self.fifo.iter_mut().enumerate() {
            q.extend_from_slice(&converted.plane::<f32>(c)[..n]);
        }
    }

    /// Encodes the queued samples in frames of the encoder's size (`last`: the rest
    /// too, as a shorter frame).
    fn encode_whole(&mut self, last: bool) -> Result<(), ff::Error> {
        loop {
            let queued = self.fifo[0].len();
            let n = if queued >= self.frame_size {
                self.frame_size
            } else if last && queued > 0 {
                queued
            } else {
                return Ok(());
            };
            let mut f = ff::frame::Audio::new(self.format, n, self.layout);
            f.set_rate(self.rate);
            for (c, q) in self.fifo.iter_mut().enumerate() {
                f.plane_mut::<f32>(c)[..n].copy_from_slice(&q[..n]);
                q.drain(..n);
            }
            let pts = self.next_pts.unwrap_or(0);
            f.set_pts(Some(pts));
            self.next_pts = Some(pts + n as i64);
            self.enc.send_frame(&f)?;
            self.drain()?;
        }
    }

    fn drain(&mut self) -> Result<(), ff::Error> {
        let mut p = ff::Packet::empty();
        while self.enc.receive_packet(&mut p).is_ok() {
            self.packets.push(p.clone());
        }
        Ok(())
    }

    /// Encodes the rest and flushes the encoder. (The converter keeps no samples back:
    /// it changes the sample format only, not the rate.)
    fn finish(&mut self) -> Result<(), ff::Error> {
        self.encode_whole(true)?;
        self.enc.send_eof()?;
        self.drain()
    }
}
