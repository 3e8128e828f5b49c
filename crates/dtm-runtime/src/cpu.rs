//! The calling thread's CPU time (Linux `CLOCK_THREAD_CPUTIME_ID`), for the per-stage
//! `cpu_*_ms` figures: what a stage's own thread spent computing, whatever else the
//! machine was doing. Threads the stage's work starts elsewhere (an encoder's or a
//! decoder's own threads) are not counted.

/// CPU time consumed by the calling thread so far, milliseconds (0 if unavailable).
pub(crate) fn thread_cpu_ms() -> f64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: `ts` is a valid, writable timespec; the clock id is a constant the
    // kernel knows; the call has no other effect.
    let r = unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut ts) };
    if r != 0 {
        return 0.0;
    }
    ts.tv_sec as f64 * 1e3 + ts.tv_nsec as f64 * 1e-6
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn busy_work_takes_cpu_time_and_sleeping_does_not() {
        let t0 = thread_cpu_ms();
        let mut x = 0u64;
        let start = std::time::Instant::now();
        while start.elapsed() < std::time::Duration::from_millis(30) {
            x = x.wrapping_mul(6364136223846793005).wrapping_add(1);
        }
        std::hint::black_box(x);
        let t1 = thread_cpu_ms();
        std::thread::sleep(std::time::Duration::from_millis(50));
        let t2 = thread_cpu_ms();
        assert!(t1 - t0 >= 10.0, "30 ms of busy work: {} ms of CPU", t1 - t0);
        assert!(t2 - t1 < 10.0, "50 ms asleep: {} ms of CPU", t2 - t1);
    }
}
