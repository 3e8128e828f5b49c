//! `live`: a file standing in for a camera at real-time pace, live links that drop the
//! oldest frame, SIGINT, live config edits, the window under Xvfb, device errors, and
//! the camera / virtual-camera paths through the real links with fake devices.

mod common;

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use common::*;
use dtm_retarget::camera::fake::{typical_webcam, FakeCamera, FakeOutput};
use dtm_retarget::camera::{CameraConfig, CameraSource, VirtualCamera, VirtualFormat};
use dtm_retarget::config::Config;
use dtm_retarget::pipeline::{
    self, BuildOptions, Frame, LiveOutputs, SubjectSpec, VirtualCameraSink,
};
use dtm_retarget::runtime::{BoxError, LinkSpec, Sink, StopToken};
use dtm_retarget::scene::{Motion, Scene, SceneConfig};

fn scene(frames: u32) -> Scene {
    Scene::new(SceneConfig {
        frames,
        motion: Motion::Wave,
        ..SceneConfig::small_test()
    })
}

/// A 320×240 H.264 performer clip at 30 fps and a 240×270 subject still with alpha.
fn inputs(dir: &Path, frames: u32) -> (PathBuf, PathBuf) {
    let sc = scene(frames);
    let clip = dir.join("performer.mp4");
    write_frames(
        &clip,
        30,
        false,
        (0..sc.frame_count()).map(|i| sc.render(i).0),
    );
    let still = dir.join("subject.png");
    write_subject(&still);
    (clip, still)
}

fn stats(path: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

fn total_dropped(st: &serde_json::Value) -> u64 {
    st["stages"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s["dropped"].as_u64().unwrap())
        .sum()
}

fn stage<'a>(st: &'a serde_json::Value, name: &str) -> &'a serde_json::Value {
    st["stages"]
        .as_array()
        .unwrap()
        .iter()
        .find(|s| s["stage"] == name)
        .unwrap_or_else(|| panic!("no stage {name} in {st}"))
}

/// Packet timestamps of the first video stream, in seconds.
fn packet_times(path: &Path) -> Vec<f64> {
    let out = Command::new("ffprobe")
        .args(["-v", "error", "-select_streams", "v:0"])
        .args(["-show_entries", "packet=pts_time", "-of", "csv=p=0"])
        .arg(path)
        .output()
        .unwrap();
    let mut v: Vec<f64> = String::from_utf8_lossy(&out.stdout)
        .lines()
        .filter_map(|l| l.trim().parse().ok())
        .collect();
    v.sort_by(f64::total_cmp);
    v
}

fn live_cmd(clip: &Path, still: &Path) -> Command {
    let mut c = bin();
    c.args([
        "live",
        "--device",
        s(clip),
        "--subject",
        s(still),
        "--quiet",
    ]);
    c
}

#[test]
fn a_file_standing_in_for_a_camera_plays_at_its_own_rate() {
    let d = tmpdir("live-paced");
    let (clip, still) = inputs(&d, 60);
    let out = d.join("rec.mkv");
    let st = d.join("stats.json");
    let t0 = Instant::now();
    let o = live_cmd(&clip, &still)
        .args(["--realtime", "--output", s(&out), "--stats-json", s(&st)])
        .output()
        .unwrap();
    let wall = t0.elapsed().as_secs_f64();
    assert!(o.status.success(), "{}", stderr(&o));
    // 60 frames at 30 fps: two seconds of real time, not as fast as possible.
    assert!(wall >= 1.9, "ran in {wall:.2} s");
    let st = stats(&st);
    assert_eq!(st["frames"], 60);
    let lat = &st["latency_ms"];
    let (p50, p95) = (lat["p50"].as_f64().unwrap(), lat["p95"].as_f64().unwrap());
    assert!(p50 > 0.0 && p95 >= p50, "latency {lat}");
    for s in st["stages"].as_array().unwrap() {
        assert!(s["dropped"].is_u64() && s["p95_ms"].is_number(), "{s}");
    }
    // What reached the recording is in the file, with increasing timestamps.
    let recorded = stage(&st, "output")["frames_out"].as_u64().unwrap();
    let (frames, _, _) = ffprobe(&out);
    assert_eq!(frames, recorded);
    assert!(recorded >= 50, "only {recorded} of 60 frames recorded");
    let t = packet_times(&out);
    assert_eq!(t.len() as u64, frames);
    assert!(t.windows(2).all(|w| w[1] > w[0]), "{t:?}");
    assert!(t[t.len() - 1] > 1.8, "last frame at {} s", t[t.len() - 1]);
}

#[test]
fn a_slow_stage_drops_frames_while_latency_stays_bounded() {
    let d = tmpdir("live-slow");
    let (clip, still) = inputs(&d, 90);
    let run = |policy: &str| {
        let st = d.join(format!("stats-{policy}.json"));
        let out = d.join(format!("rec-{policy}.mkv"));
        let o = live_cmd(&clip, &still)
            .args(["--realtime", "--output", s(&out), "--stats-json", s(&st)])
            .args(["--set", &format!("live.link_policy={policy}")])
            .env("DTM_TEST_SLOW_STAGE", "warp:100")
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", stderr(&o));
        let (frames, _, _) = ffprobe(&out);
        assert!(frames > 0);
        stats(&st)
    };
    let live = run("drop_oldest");
    let blocking = run("block");
    let lat = |st: &serde_json::Value| st["latency_ms"]["p95"].as_f64().unwrap();
    // The warp stage manages 10 frames/s of the camera's 30: two frames in three are
    // dropped, counted, and the frames shown stay fresh.
    let dropped = total_dropped(&live);
    assert!(dropped >= 30, "only {dropped} drops: {live}");
    assert!(lat(&live) < 800.0, "p95 latency {} ms", lat(&live));
    // With backpressure instead, nothing is dropped and frames grow stale.
    assert_eq!(total_dropped(&blocking), 0);
    assert!(
        lat(&blocking) > 2.0 * lat(&live),
        "blocking p95 {} ms vs dropping {} ms",
        lat(&blocking),
        lat(&live)
    );
}

#[test]
fn sigint_ends_a_looped_run_with_a_playable_recording() {
    let d = tmpdir("live-sigint");
    let (clip, still) = inputs(&d, 30);
    let out = d.join("rec.mp4");
    let child = live_cmd(&clip, &still)
        .args(["--realtime", "--loop", "--output", s(&out)])
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // Three loops of a one-second clip; the headless controls by signal on the way.
    let kill = |sig: &str| {
        let _ = Command::new("kill")
            .args([sig, &child.id().to_string()])
            .status();
    };
    std::thread::sleep(Duration::from_millis(1500));
    kill("-USR2");
    std::thread::sleep(Duration::from_millis(500));
    kill("-USR1");
    std::thread::sleep(Duration::from_millis(1000));
    kill("-INT");
    let o = child.wait_with_output().unwrap();
    let err = stderr(&o);
    assert!(o.status.success(), "{err}");
    assert!(
        err.contains("control: re-capturing the reference pose"),
        "{err}"
    );
    assert!(err.contains("control: re-learning the background"), "{err}");
    let (frames, _, duration) = ffprobe(&out);
    assert!(frames > 40, "{frames} frames");
    assert!(duration > 1.4, "{duration} s");
    let t = packet_times(&out);
    assert!(
        t.windows(2).all(|w| w[1] > w[0]),
        "timestamps go back across loops"
    );
}

/// The colour of the output's top-left pixel (outside the subject: the background).
fn corner(png: &Path) -> [u8; 3] {
    let img = image::open(png).unwrap().into_rgb8();
    img.get_pixel(1, 1).0
}

#[test]
fn config_edits_reach_the_running_stages_and_bad_ones_are_rejected() {
    let d = tmpdir("live-watch");
    let (clip, still) = inputs(&d, 120);
    let cfg = d.join("live.toml");
    let write = |text: &str| std::fs::write(&cfg, text).unwrap();
    write("[output]\nbackground = \"color\"\nbackground_rgb = [255, 0, 0]\n");
    let frames = d.join("out");
    let child = live_cmd(&clip, &still)
        .args(["--realtime", "--watch-config", "--config", s(&cfg)])
        .args(["--output", &format!("{}/%04d.png", s(&frames))])
        .args(["--set", "live.watch_interval_ms=50"])
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_millis(1300));
    write("[output]\nbackground = \"color\"\nbackground_rgb = [0, 0, 255]\n");
    std::thread::sleep(Duration::from_millis(1200));
    // Out of range: the whole edit is refused and blue stays.
    write("[output]\nbackground = \"color\"\nbackground_rgb = [0, 255, 0]\n[dtm]\nsearch_radius_frac_size = 50.0\n");
    let o = child.wait_with_output().unwrap();
    let err = stderr(&o);
    assert!(o.status.success(), "{err}");
    assert!(
        err.contains("config: applied output.background_rgb"),
        "{err}"
    );
    assert!(
        err.contains("rejected") && err.contains("dtm.search_radius_frac_size"),
        "{err}"
    );
    let mut pngs: Vec<PathBuf> = std::fs::read_dir(&frames)
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    pngs.sort();
    assert!(pngs.len() > 60, "{} frames", pngs.len());
    assert_eq!(corner(&pngs[0]), [255, 0, 0]);
    assert_eq!(corner(&pngs[pngs.len() - 1]), [0, 0, 255]);
    assert!(
        pngs.iter().all(|p| corner(p) != [0, 255, 0]),
        "the rejected edit was applied"
    );
}

fn xvfb_display() -> Option<(std::process::Child, String)> {
    // A display nobody holds: no lock file and no socket. A server killed before it
    // could clean up leaves both behind; taking its number, the new server would fail
    // and the old socket would pass for it.
    let start = std::process::id() % 100;
    let free = |n: &u32| {
        !Path::new(&format!("/tmp/.X{n}-lock")).exists()
            && !Path::new(&format!("/tmp/.X11-unix/X{n}")).exists()
    };
    let n = (0..100).map(|i| 90 + (start + i) % 100).find(free)?;
    let disp = format!(":{n}");
    let mut child = Command::new("Xvfb")
        .args([&disp, "-screen", "0", "1024x768x24", "-nolisten", "tcp"])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .ok()?;
    // Wait for the server's socket (while the server runs).
    let sock = format!("/tmp/.X11-unix/X{n}");
    for _ in 0..50 {
        if Path::new(&sock).exists() || child.try_wait().ok().flatten().is_some() {
            break;
        }
        std::thread::sleep(Duration::from_millis(100));
    }
    Some((child, disp))
}

/// Stops Xvfb with SIGTERM, so that it removes its lock file and socket.
fn stop_xvfb(mut xvfb: std::process::Child) {
    let _ = Command::new("kill")
        .args(["-TERM", &xvfb.id().to_string()])
        .status();
    let _ = xvfb.wait();
}

#[test]
fn the_window_shows_the_animated_subject_under_xvfb() {
    let Some((xvfb, disp)) = xvfb_display() else {
        panic!("Xvfb is not installed: scripts/setup-debian.sh installs it (package xvfb)");
    };
    let d = tmpdir("live-window");
    let (clip, still) = inputs(&d, 60);
    let child = live_cmd(&clip, &still)
        .args(["--realtime", "--loop", "--window"])
        .env("DISPLAY", &disp)
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_millis(3000));
    let shot = d.join("shot.png");
    let grab = Command::new("ffmpeg")
        .args([
            "-v",
            "error",
            "-y",
            "-f",
            "x11grab",
            "-video_size",
            "1024x768",
        ])
        .args(["-i", &disp, "-frames:v", "1"])
        .arg(&shot)
        .status()
        .unwrap();
    let _ = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status();
    let o = child.wait_with_output().unwrap();
    stop_xvfb(xvfb);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(grab.success(), "screenshot failed");
    let img = image::open(&shot).unwrap().into_rgb8();
    // The window (the subject still's 240×270 at least) shows a picture, not a blank.
    let lit = img.pixels().filter(|p| p.0.iter().any(|&c| c > 40)).count();
    let colours: std::collections::HashSet<[u8; 3]> = img.pixels().map(|p| p.0).collect();
    assert!(lit > 240 * 270 / 2, "{lit} lit pixels");
    assert!(colours.len() > 200, "{} colours", colours.len());
}

fn one_line_error(o: &Output, code: i32, needle: &str) {
    let err = stderr(o);
    assert_eq!(o.status.code(), Some(code), "{err}");
    let lines: Vec<&str> = err.lines().collect();
    assert_eq!(lines.len(), 1, "{err}");
    assert!(
        lines[0].starts_with("error: ") && lines[0].contains(needle),
        "{err}"
    );
}

#[test]
fn device_errors_are_one_clear_line() {
    let d = tmpdir("live-errors");
    let (clip, still) = inputs(&d, 10);
    let out = d.join("o.mp4");
    let o = bin()
        .args([
            "live",
            "--device",
            "/dev/video-none-42",
            "--subject",
            s(&still),
        ])
        .args(["--output", s(&out)])
        .output()
        .unwrap();
    one_line_error(&o, 2, "/dev/video-none-42: no such device");
    let o = bin()
        .args(["live", "--device", "/dev/null", "--subject", s(&still)])
        .args(["--output", s(&out)])
        .output()
        .unwrap();
    one_line_error(&o, 2, "/dev/null: not a V4L2 video device");
    let o = live_cmd(&clip, &still)
        .args(["--virtual-camera", "/dev/null"])
        .output()
        .unwrap();
    one_line_error(&o, 2, "/dev/null: not a V4L2 video device");
    let o = live_cmd(&clip, &still).output().unwrap();
    one_line_error(&o, 2, "--window, --virtual-camera");
    let o = live_cmd(&clip, &still)
        .args(["--window"])
        .env_remove("DISPLAY")
        .output()
        .unwrap();
    one_line_error(&o, 2, "cannot open the preview window");
}

#[test]
fn devices_lists_what_there_is() {
    let o = bin().arg("devices").output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(
        text.starts_with("/dev/video") || text.contains("no V4L2 devices found"),
        "{text}"
    );
}

/// A typical webcam (see `typical_webcam`) showing `sc`, negotiated with `cfg`.
fn fake_camera(path: &str, cfg: &CameraConfig, sc: Scene) -> FakeCamera {
    FakeCamera::open(
        path,
        &typical_webcam(),
        cfg,
        Box::new(move |i| sc.render(i as u32).0),
    )
    .unwrap()
}

/// Keeps what reaches it: (index, pts, output size).
struct Collect(Arc<Mutex<Vec<(u64, i64, (u32, u32))>>>);

impl Sink<Frame> for Collect {
    fn consume(&mut self, f: &Frame) -> Result<(), BoxError> {
        let size = f.output.as_ref().map_or((0, 0), |o| o.dimensions());
        self.0
            .lock()
            .unwrap()
            .push((f.timing.index, f.timing.pts, size));
        Ok(())
    }
}

fn fake_spec(still: &Path, outputs: &LiveOutputs) -> pipeline::PipelineSpec {
    pipeline::live_spec(
        "fake-camera",
        false,
        false,
        SubjectSpec {
            image: s(still).into(),
            mask: None,
            background: None,
        },
        outputs,
    )
}

#[test]
fn a_fake_camera_feeds_the_real_links_into_a_virtual_camera() {
    let d = tmpdir("live-fake-yuyv");
    let (_, still) = inputs(&d, 2);
    let sc = scene(45);
    let cfg = CameraConfig {
        width_px: 320,
        height_px: 240,
        ..CameraConfig::default()
    };
    // 320×240 at 30 fps → YUYV (MJPEG is for VGA and up).
    let cam = fake_camera("/dev/video7", &cfg, sc)
        .unplug_after(45)
        .paced();
    let src = CameraSource::new(Box::new(cam));
    assert_eq!(src.mode().width, 320);
    let config = Config::default();
    let (mut p, info) = pipeline::build_with(
        &fake_spec(&still, &LiveOutputs::default()),
        &config,
        BuildOptions {
            source: Some(Box::new(src)),
            ..BuildOptions::default()
        },
    )
    .unwrap();
    assert_eq!(info.output_size, Some((240, 270)));
    let seen = Arc::new(Mutex::new(Vec::new()));
    p.sink(
        "collect",
        Box::new(Collect(seen.clone())),
        config.live.link(),
    );
    let (dev, received) = FakeOutput::new("/dev/video10");
    let vcam = VirtualCamera::new(Box::new(dev), VirtualFormat::Yuyv, 240, 270);
    p.sink(
        "virtual_camera",
        Box::new(VirtualCameraSink::new(vcam)),
        LinkSpec {
            capacity_frames: 2,
            policy: dtm_retarget::runtime::LinkPolicy::DropOldest,
        },
    );
    let (report, err) = p.run_report(&StopToken::new(), |_| {});
    // The camera was unplugged after 45 frames: a clear error from the source.
    let err = err.expect("unplugging is an error");
    let mut msg = err.to_string();
    let mut src = std::error::Error::source(&err);
    while let Some(c) = src {
        msg.push_str(&format!(": {c}"));
        src = c.source();
    }
    let err = msg;
    assert!(
        err.contains("decode") && err.contains("stopped delivering frames"),
        "{err}"
    );
    assert_eq!(report.frames, 45);
    let seen = seen.lock().unwrap();
    let vcam_stats = report
        .stages
        .iter()
        .find(|s| s.stage == "virtual_camera")
        .unwrap();
    let dropped: u64 = report.stages.iter().map(|s| s.dropped).sum();
    assert!(seen.len() as u64 + dropped >= 45, "{} seen", seen.len());
    assert!(seen.windows(2).all(|w| w[1].0 > w[0].0 && w[1].1 > w[0].1));
    assert!(seen.iter().all(|f| f.2 == (240, 270)));
    let frames = received.lock().unwrap();
    assert_eq!(frames.len() as u64, vcam_stats.frames_out);
    assert!(
        frames.len() > 20,
        "{} frames reached the virtual camera",
        frames.len()
    );
    assert!(frames.iter().all(|f| f.len() == 240 * 270 * 2));
}

#[test]
fn an_unplugged_mjpeg_camera_still_leaves_a_playable_recording() {
    let d = tmpdir("live-fake-mjpeg");
    let (_, still) = inputs(&d, 2);
    let sc = Scene::new(SceneConfig {
        width: 640,
        height: 480,
        frames: 30,
        ..SceneConfig::small_test()
    });
    let cam = fake_camera("/dev/video3", &CameraConfig::default(), sc).unplug_after(20);
    let src = CameraSource::new(Box::new(cam));
    assert_eq!(src.mode().format, dtm_retarget::camera::PixelFormat::Mjpeg);
    let rec = d.join("rec.mp4");
    let spec = fake_spec(
        &still,
        &LiveOutputs {
            output: Some(s(&rec).into()),
            ..LiveOutputs::default()
        },
    );
    let mut config = Config::default();
    config.live.link_policy = dtm_retarget::runtime::LinkPolicy::Block;
    let (p, _) = pipeline::build_with(
        &spec,
        &config,
        BuildOptions {
            source: Some(Box::new(src)),
            ..BuildOptions::default()
        },
    )
    .unwrap();
    let (report, err) = p.run_report(&StopToken::new(), |_| {});
    assert!(err.is_some());
    assert_eq!(report.frames, 20);
    let (frames, _, _) = ffprobe(&rec);
    assert_eq!(frames, 20, "every captured frame is in the recording");
}

#[test]
fn the_webcam_pipelines_are_valid_and_fail_clearly_without_hardware() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let d = tmpdir("live-pipelines");
    let (clip, still) = inputs(&d, 10);
    for name in ["webcam-mirror.toml", "webcam-virtual-camera.toml"] {
        let p = root.join("pipelines").join(name);
        let o = bin().arg("validate").arg(&p).output().unwrap();
        assert!(o.status.success(), "{name}: {}", stderr(&o));
    }
    let run = |name: &str, display: bool| {
        let mut c = bin();
        c.arg("run")
            .arg(root.join("pipelines").join(name))
            .args(["--set", &format!("source.device={}", s(&clip))])
            .args(["--set", &format!("subject.image={}", s(&still))])
            .arg("--quiet");
        if !display {
            c.env_remove("DISPLAY");
        }
        c.output().unwrap()
    };
    // No loopback module on these machines: the virtual camera's device is missing.
    let o = run("webcam-virtual-camera.toml", true);
    one_line_error(&o, 2, "/dev/video10");
    // No display: the window cannot open (everything before it was built).
    let o = run("webcam-mirror.toml", false);
    one_line_error(&o, 2, "cannot open the preview window");
}

/// Per frame: (index, is the reference frame, has a silhouette, has a subject pose).
type Tracked = (u64, bool, bool, bool);

/// Keeps [`Tracked`] for every frame that reaches it.
struct Track(Arc<Mutex<Vec<Tracked>>>);

impl Sink<Frame> for Track {
    fn consume(&mut self, f: &Frame) -> Result<(), BoxError> {
        let reference = f.dtm.as_ref().is_some_and(|d| d.is_reference);
        self.0.lock().unwrap().push((
            f.timing.index,
            reference,
            f.silhouette.is_some(),
            f.subject_pose.is_some(),
        ));
        Ok(())
    }
}

#[test]
fn controls_relearn_the_background_and_recapture_the_reference() {
    let d = tmpdir("live-controls");
    let (_, still) = inputs(&d, 2);
    // The room is empty for longer than the background model learns (30 frames), so
    // the performer is seen whole, not as fragments left by learning it in.
    let sc = Scene::new(SceneConfig {
        frames: 150,
        motion: Motion::Wave,
        empty_frames: 35,
        ..SceneConfig::small_test()
    });
    let cfg = CameraConfig {
        width_px: 320,
        height_px: 240,
        ..CameraConfig::default()
    };
    let cam = fake_camera("/dev/video7", &cfg, sc).unplug_after(150);
    let mut config = Config::default();
    config.live.link_policy = dtm_retarget::runtime::LinkPolicy::Block;
    let (mut p, info) = pipeline::build_with(
        &fake_spec(&still, &LiveOutputs::default()),
        &config,
        BuildOptions {
            source: Some(Box::new(CameraSource::new(Box::new(cam)))),
            ..BuildOptions::default()
        },
    )
    .unwrap();
    let seen = Arc::new(Mutex::new(Vec::new()));
    p.sink("track", Box::new(Track(seen.clone())), config.live.link());
    let controls = info.controls.clone();
    let progress = p.progress();
    let mut asked = (false, false);
    let (_, _err) = p.run_report(&StopToken::new(), |_| {
        // Ask for a new reference once tracking has gone on a while, then for a new
        // background.
        let done = progress.done();
        if done >= 70 && !asked.0 {
            controls.recapture_reference();
            asked.0 = true;
        }
        if done >= 110 && !asked.1 {
            controls.relearn_background();
            asked.1 = true;
        }
    });
    assert!(asked.0 && asked.1);
    let seen = seen.lock().unwrap();
    let refs: Vec<u64> = seen.iter().filter(|f| f.1).map(|f| f.0).collect();
    assert!(refs.len() >= 2, "reference frames {refs:?}");
    assert!(refs[1] >= 70, "reference frames {refs:?}");
    // Re-learning: a run of frames without a silhouette after frame 110 while the
    // model learns the scene again (with the performer in view it learns them too).
    let gap: Vec<u64> = seen
        .iter()
        .filter(|f| f.0 > 110 && !f.2)
        .map(|f| f.0)
        .collect();
    assert!(
        gap.len() as u32 >= config.background.learn_frames / 2,
        "frames without silhouette after the re-learn: {gap:?}"
    );
    assert!(seen.iter().filter(|f| f.0 < 110 && f.0 > 40).all(|f| f.2));
}

/// A live run (a fake camera at 30 fps, links that block so that nothing is dropped) with
/// `live.reference_off_thread` as given: each frame's [`Tracked`].
fn posed_frames(still: &Path, off_thread: bool) -> Vec<Tracked> {
    let sc = Scene::new(SceneConfig {
        frames: 90,
        motion: Motion::Wave,
        empty_frames: 35,
        ..SceneConfig::small_test()
    });
    let cfg = CameraConfig {
        width_px: 320,
        height_px: 240,
        ..CameraConfig::default()
    };
    // At the camera's 30 fps.
    let cam = fake_camera("/dev/video7", &cfg, sc)
        .unplug_after(90)
        .paced();
    let mut config = Config::default();
    config.live.link_policy = dtm_retarget::runtime::LinkPolicy::Block;
    config.live.reference_off_thread = off_thread;
    let (mut p, _) = pipeline::build_with(
        &fake_spec(still, &LiveOutputs::default()),
        &config,
        BuildOptions {
            source: Some(Box::new(CameraSource::new(Box::new(cam)))),
            ..BuildOptions::default()
        },
    )
    .unwrap();
    let seen = Arc::new(Mutex::new(Vec::new()));
    p.sink("track", Box::new(Track(seen.clone())), config.live.link());
    let _ = p.run_report(&StopToken::new(), |_| {});
    let v = seen.lock().unwrap().clone();
    v
}

/// Built in the stage, the reference frame is posed at once; built off the stage's
/// thread, the reference frame goes on unposed (the still unchanged: nothing to hold
/// yet) and the pose follows later (how much later depends on the machine's load: at
/// least the last 20 of the 90 frames are posed), then stays on every frame as in the
/// stage.
#[test]
fn the_reference_built_off_the_thread_lets_the_frames_go_on() {
    let d = tmpdir("live-reference-thread");
    let (_, still) = inputs(&d, 2);
    let first_posed = |v: &[Tracked]| v.iter().find(|f| f.3).map(|f| f.0);
    let inline = posed_frames(&still, false);
    let aside = posed_frames(&still, true);
    for v in [&inline, &aside] {
        assert_eq!(v.len(), 90, "every frame comes out");
    }
    let r = inline.iter().find(|f| f.1).expect("a reference frame").0;
    assert_eq!(aside.iter().find(|f| f.1).map(|f| f.0), Some(r));
    assert_eq!(first_posed(&inline), Some(r));
    let late = first_posed(&aside).expect("a pose once the reference is built");
    assert!(
        late > r && late <= 70,
        "reference at {r}, first pose at {late}"
    );
    assert!(aside.iter().filter(|f| f.0 >= late).all(|f| f.3));
    assert!(inline.iter().filter(|f| f.0 >= late).all(|f| f.3));
}
