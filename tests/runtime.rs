//! The runtime without video: a counting source, real links, collecting sinks.

use std::sync::atomic::{AtomicUsize, Ordering};

use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use dtm_retarget::runtime::*;

#[derive(Clone, Debug)]
struct Tick {
    seq: u64,
    at: Instant,
    /// Stands for a frame's buffer.
    _payload: Arc<Vec<u8>>,
}

impl Item for Tick {
    fn seq(&self) -> u64 {
        self.seq
    }
    fn entered(&self) -> Instant {
        self.at
    }
}

struct Counter {
    n: u64,
    limit: u64,
    every: Duration,
}

impl Source<Tick> for Counter {
    fn next(&mut self) -> Result<Option<Tick>, BoxError> {
        if self.n >= self.limit {
            return Ok(None);
        }
        if !self.every.is_zero() {
            std::thread::sleep(self.every);
        }
        self.n += 1;
        Ok(Some(Tick {
            seq: self.n - 1,
            at: Instant::now(),
            _payload: Arc::new(vec![0; 1024]),
        }))
    }
    fn len_hint(&self) -> Option<u64> {
        Some(self.limit)
    }
}

#[derive(Clone, Default)]
struct Collected {
    seqs: Arc<Mutex<Vec<u64>>>,
    finished: Arc<AtomicUsize>,
}

struct Collect {
    c: Collected,
    delay: Duration,
    fail_at: Option<u64>,
}

impl Sink<Tick> for Collect {
    fn consume(&mut self, t: &Tick) -> Result<(), BoxError> {
        if Some(t.seq) == self.fail_at {
            return Err("disk full".into());
        }
        std::thread::sleep(self.delay);
        self.c.seqs.lock().unwrap().push(t.seq);
        Ok(())
    }
    fn finish(&mut self) -> Result<(), BoxError> {
        self.c.finished.fetch_add(1, Ordering::SeqCst);
        Ok(())
    }
}

/// Passes items on; can fail at one, and emit one more at flush.
struct Pass {
    fail_at: Option<u64>,
    flush_extra: bool,
    delay: Duration,
}

impl Stage<Tick> for Pass {
    fn process(&mut self, t: Tick, out: &mut Output<'_, Tick>) -> Result<(), BoxError> {
        if Some(t.seq) == self.fail_at {
            return Err(format!("bad frame {}", t.seq).into());
        }
        std::thread::sleep(self.delay);
        out.push(t);
        Ok(())
    }
    fn flush(&mut self, out: &mut Output<'_, Tick>) -> Result<(), BoxError> {
        if self.flush_extra {
            out.push(Tick {
                seq: 1_000_000,
                at: Instant::now(),
                _payload: Arc::new(vec![]),
            });
        }
        Ok(())
    }
}

fn spec(cap: usize, policy: LinkPolicy) -> LinkSpec {
    LinkSpec {
        capacity_frames: cap,
        policy,
    }
}

#[test]
fn block_with_a_slow_sink_loses_nothing_and_bounds_the_queue() {
    let c = Collected::default();
    let mut p = Pipeline::new(
        "source",
        Box::new(Counter {
            n: 0,
            limit: 200,
            every: Duration::ZERO,
        }),
    );
    p.stage(
        "pass",
        Box::new(Pass {
            fail_at: None,
            flush_extra: false,
            delay: Duration::ZERO,
        }),
        spec(3, LinkPolicy::Block),
    );
    p.sink(
        "slow",
        Box::new(Collect {
            c: c.clone(),
            delay: Duration::from_micros(300),
            fail_at: None,
        }),
        spec(2, LinkPolicy::Block),
    );
    let r = p.run(&StopToken::new()).unwrap();
    assert_eq!(*c.seqs.lock().unwrap(), (0..200).collect::<Vec<_>>());
    assert_eq!(r.frames, 200);
    for s in &r.stages {
        assert_eq!(s.dropped, 0, "{}", s.stage);
    }
    assert!(r.stage("pass").unwrap().queue_high_water <= 3);
    assert!(r.stage("slow").unwrap().queue_high_water <= 2);
    assert_eq!(r.stage("slow").unwrap().frames_out, 200);
    assert!(r.latency_ms.p95 > 0.0 && r.latency_ms.max >= r.latency_ms.p50);
}

#[test]
fn drop_oldest_keeps_the_newest_and_counts_drops() {
    let c = Collected::default();
    let mut p = Pipeline::new(
        "source",
        Box::new(Counter {
            n: 0,
            limit: 100,
            every: Duration::from_micros(200),
        }),
    );
    p.sink(
        "slow",
        Box::new(Collect {
            c: c.clone(),
            delay: Duration::from_millis(3),
            fail_at: None,
        }),
        spec(2, LinkPolicy::DropOldest),
    );
    let r = p.run(&StopToken::new()).unwrap();
    let got = c.seqs.lock().unwrap().clone();
    let st = r.stage("slow").unwrap();
    assert!(st.dropped > 0, "a slow sink behind drop_oldest must drop");
    assert_eq!(
        got.len() as u64 + st.dropped,
        100,
        "every frame is delivered or counted"
    );
    assert_eq!(*got.last().unwrap(), 99, "the newest frame survives");
    assert!(got.windows(2).all(|w| w[0] < w[1]), "order is kept");
    assert_eq!(st.drop_reasons.values().sum::<u64>(), st.dropped);
}

#[test]
fn end_of_stream_flushes_every_stage_and_sink() {
    let a = Collected::default();
    let b = Collected::default();
    let mut p = Pipeline::new(
        "source",
        Box::new(Counter {
            n: 0,
            limit: 10,
            every: Duration::ZERO,
        }),
    );
    p.stage(
        "one",
        Box::new(Pass {
            fail_at: None,
            flush_extra: true,
            delay: Duration::ZERO,
        }),
        LinkSpec::default(),
    );
    p.stage(
        "two",
        Box::new(Pass {
            fail_at: None,
            flush_extra: false,
            delay: Duration::ZERO,
        }),
        LinkSpec::default(),
    );
    p.sink(
        "a",
        Box::new(Collect {
            c: a.clone(),
            delay: Duration::ZERO,
            fail_at: None,
        }),
        LinkSpec::default(),
    );
    p.sink(
        "b",
        Box::new(Collect {
            c: b.clone(),
            delay: Duration::ZERO,
            fail_at: None,
        }),
        LinkSpec::default(),
    );
    let r = p.run(&StopToken::new()).unwrap();
    for c in [&a, &b] {
        let s = c.seqs.lock().unwrap();
        assert_eq!(
            s.len(),
            11,
            "10 items and the one emitted at flush reach every sink"
        );
        assert_eq!(*s.last().unwrap(), 1_000_000);
        assert_eq!(c.finished.load(Ordering::SeqCst), 1);
    }
    assert_eq!(r.stage("one").unwrap().frames_out, 11);
    assert_eq!(
        r.stages
            .iter()
            .map(|s| s.stage.as_str())
            .collect::<Vec<_>>(),
        ["source", "one", "two", "a", "b"]
    );
}

#[test]
fn an_error_in_a_middle_stage_stops_everything_and_names_it() {
    let c = Collected::default();
    let mut p = Pipeline::new(
        "source",
        Box::new(Counter {
            n: 0,
            limit: 1_000_000,
            every: Duration::ZERO,
        }),
    );
    p.stage(
        "ok",
        Box::new(Pass {
            fail_at: None,
            flush_extra: false,
            delay: Duration::ZERO,
        }),
        LinkSpec::default(),
    );
    p.stage(
        "flaky",
        Box::new(Pass {
            fail_at: Some(50),
            flush_extra: false,
            delay: Duration::ZERO,
        }),
        LinkSpec::default(),
    );
    p.sink(
        "out",
        Box::new(Collect {
            c: c.clone(),
            delay: Duration::ZERO,
            fail_at: None,
        }),
        LinkSpec::default(),
    );
    let t0 = Instant::now();
    let err = p.run(&StopToken::new()).unwrap_err();
    assert!(
        t0.elapsed() < Duration::from_secs(10),
        "the pipeline stopped"
    );
    assert_eq!(err.stage(), "flaky");
    assert!(err.to_string().contains("flaky"));
    let src = std::error::Error::source(&err).unwrap().to_string();
    assert!(src.contains("bad frame 50"), "{src}");
    // The sink still finalised what it had: frames 0..50.
    assert_eq!(*c.seqs.lock().unwrap(), (0..50).collect::<Vec<_>>());
    assert_eq!(c.finished.load(Ordering::SeqCst), 1);
}

#[test]
fn a_failing_sink_stops_the_source() {
    let c = Collected::default();
    let mut p = Pipeline::new(
        "source",
        Box::new(Counter {
            n: 0,
            limit: 1_000_000,
            every: Duration::ZERO,
        }),
    );
    p.sink(
        "disk",
        Box::new(Collect {
            c: c.clone(),
            delay: Duration::ZERO,
            fail_at: Some(5),
        }),
        LinkSpec::default(),
    );
    let err = p.run(&StopToken::new()).unwrap_err();
    assert_eq!(err.stage(), "disk");
}

#[test]
fn a_panicking_stage_is_reported_not_propagated() {
    struct Boom;
    impl Stage<Tick> for Boom {
        fn process(&mut self, _t: Tick, _o: &mut Output<'_, Tick>) -> Result<(), BoxError> {
            panic!("kaboom")
        }
    }
    let mut p = Pipeline::new(
        "source",
        Box::new(Counter {
            n: 0,
            limit: 10,
            every: Duration::ZERO,
        }),
    );
    p.stage("boom", Box::new(Boom), LinkSpec::default());
    let err = p.run(&StopToken::new()).unwrap_err();
    assert_eq!(err.stage(), "boom");
    assert!(err.to_string().contains("kaboom"));
}

#[test]
fn a_stop_request_drains_and_finalises() {
    let c = Collected::default();
    let mut p = Pipeline::new(
        "source",
        Box::new(Counter {
            n: 0,
            limit: u64::MAX,
            every: Duration::from_micros(100),
        }),
    );
    p.sink(
        "out",
        Box::new(Collect {
            c: c.clone(),
            delay: Duration::ZERO,
            fail_at: None,
        }),
        LinkSpec::default(),
    );
    let stop = StopToken::new();
    let s2 = stop.clone();
    std::thread::spawn(move || {
        std::thread::sleep(Duration::from_millis(100));
        s2.stop();
    });
    let r = p.run(&stop).unwrap();
    let n = c.seqs.lock().unwrap().len() as u64;
    assert!(
        n > 0 && n == r.frames,
        "everything the source produced reached the sink ({n} vs {})",
        r.frames
    );
    assert_eq!(c.finished.load(Ordering::SeqCst), 1);
}

#[test]
fn stats_json_has_the_documented_shape() {
    let mut p = Pipeline::new(
        "source",
        Box::new(Counter {
            n: 0,
            limit: 5,
            every: Duration::ZERO,
        }),
    );
    p.sink(
        "out",
        Box::new(Collect {
            c: Collected::default(),
            delay: Duration::ZERO,
            fail_at: None,
        }),
        LinkSpec::default(),
    );
    let r = p.run(&StopToken::new()).unwrap();
    let v: serde_json::Value = serde_json::to_value(&r).unwrap();
    for k in ["stages", "frames", "wall_s", "fps", "latency_ms"] {
        assert!(v.get(k).is_some(), "missing {k}");
    }
    for k in ["p50", "p95", "max"] {
        assert!(v["latency_ms"].get(k).is_some());
    }
    for k in [
        "stage",
        "frames_in",
        "frames_out",
        "dropped",
        "mean_ms",
        "p50_ms",
        "p95_ms",
        "max_ms",
        "cpu_mean_ms",
        "cpu_p95_ms",
        "queue_high_water",
    ] {
        assert!(v["stages"][0].get(k).is_some(), "missing stages[].{k}");
    }
}

/// Spins for `busy` per item (CPU time), then passes it on.
struct Spin {
    busy: Duration,
}

impl Stage<Tick> for Spin {
    fn process(&mut self, t: Tick, out: &mut Output<'_, Tick>) -> Result<(), BoxError> {
        let start = Instant::now();
        let mut x = 0u64;
        while start.elapsed() < self.busy {
            x = x.wrapping_mul(6364136223846793005).wrapping_add(1);
        }
        std::hint::black_box(x);
        out.push(t);
        Ok(())
    }
}

#[test]
fn cpu_time_per_stage_counts_work_and_not_sleep() {
    let mut p = Pipeline::new(
        "source",
        Box::new(Counter {
            n: 0,
            limit: 10,
            every: Duration::ZERO,
        }),
    );
    p.stage(
        "spin",
        Box::new(Spin {
            busy: Duration::from_millis(8),
        }),
        LinkSpec::default(),
    );
    p.stage(
        "sleep",
        Box::new(Pass {
            fail_at: None,
            flush_extra: false,
            delay: Duration::from_millis(8),
        }),
        LinkSpec::default(),
    );
    p.sink(
        "out",
        Box::new(Collect {
            c: Collected::default(),
            delay: Duration::ZERO,
            fail_at: None,
        }),
        LinkSpec::default(),
    );
    let r = p.run(&StopToken::new()).unwrap();
    let (spin, sleep) = (r.stage("spin").unwrap(), r.stage("sleep").unwrap());
    // Both take ≥ 8 ms of wall-clock time per item; only the spinning one uses CPU.
    assert!(
        spin.mean_ms >= 7.5 && sleep.mean_ms >= 7.5,
        "{spin:?} {sleep:?}"
    );
    assert!(
        spin.cpu_mean_ms >= 4.0,
        "spinning: {} ms of CPU per item",
        spin.cpu_mean_ms
    );
    assert!(
        sleep.cpu_mean_ms < 2.0,
        "sleeping: {} ms of CPU per item",
        sleep.cpu_mean_ms
    );
    assert!(r.table().contains("cpu ms"));
}
