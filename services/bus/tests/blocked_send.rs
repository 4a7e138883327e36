//! A send that waits for the full buffer of a chain subscriber sleeps in iceoryx2's adaptive
//! wait, whose `clock_nanosleep` a signal with a handler (SIGCONT, after a stop and continue)
//! interrupts; iceoryx2 0.10 then fails the send with `SendError::InternalError`. The bus
//! defers such signals while a send waits, so the send goes on until the subscriber reads.

#[allow(dead_code)]
mod support;

use std::sync::Arc;
use std::sync::atomic::{AtomicI32, AtomicU64, Ordering};
use std::time::{Duration, Instant};

use strapsim_bus::{BLOCK, Bus, BusError, SUBSCRIBER_BUFFER, chain_port};
use strapsim_protocol::{ImuSample, SampleHeader, Topic};
use support::{Signaller, assert_interrupts, chain, thread_id};

fn sample(k: u64) -> ImuSample {
    let header = SampleHeader::new(k, (k as i64 + 1) * 10_000_000);
    ImuSample { header, gyro_rad_s: [0.0; 3], accel_m_s2: [0.0; 3], temperature_c: 25.0 }
}

#[test]
fn a_send_waiting_for_a_full_chain_buffer_goes_on_through_sigcont() {
    let run = format!("test-blocked-send-{}", std::process::id());
    // One more buffer-full than the subscriber holds: the last blocks wait for it to read.
    let total = ((SUBSCRIBER_BUFFER + 4) * BLOCK) as u64;
    let tid = Arc::new(AtomicI32::new(0));
    let sent = Arc::new(AtomicU64::new(0));
    let sender = {
        let (run, tid, sent) = (run.clone(), tid.clone(), sent.clone());
        std::thread::spawn(move || -> Result<(), String> {
            let bus = Bus::new(&run, "sender").map_err(|e| chain(&e))?;
            let mut publisher =
                bus.publisher::<ImuSample>(Topic::IMU_RAW, BLOCK as u32).map_err(|e| chain(&e))?;
            publisher.wait_for_subscribers(1, Some(Duration::from_secs(60))).map_err(|e| chain(&e))?;
            tid.store(thread_id(), Ordering::Relaxed);
            for k in 0..total {
                publisher.send(sample(k)).map_err(|e| format!("sample {k}: {}", chain(&e)))?;
                sent.store(k + 1, Ordering::Relaxed);
            }
            publisher.flush().map_err(|e| chain(&e))
        })
    };
    let bus = Bus::new(&run, "reader").unwrap();
    let subscriber = bus.subscriber::<ImuSample>(Topic::IMU_RAW, &chain_port("test")).unwrap();
    assert_interrupts(libc::SIGCONT);
    let start = Instant::now();
    while tid.load(Ordering::Relaxed) == 0 {
        assert!(start.elapsed() < Duration::from_secs(60), "the sender never found its subscriber");
        std::thread::sleep(Duration::from_millis(1));
    }
    // Wait until the sender is blocked (it stops advancing short of the total), then signal it
    // for 2 s each time it sleeps: past iceoryx2's first 10 000 yields, its waits are 10 ms
    // sleeps.
    let mut last = (u64::MAX, Instant::now());
    loop {
        let s = sent.load(Ordering::Relaxed);
        if s != last.0 {
            last = (s, Instant::now());
        } else if last.1.elapsed() > Duration::from_millis(200) {
            break;
        }
        assert!(s < total, "the sender never waited for the subscriber");
        assert!(start.elapsed() < Duration::from_secs(60), "the sender did not stop at a full buffer");
        std::thread::sleep(Duration::from_millis(5));
    }
    let signalling = Instant::now();
    let signaller = Signaller::start(
        tid.load(Ordering::Relaxed),
        libc::SIGCONT,
        move || signalling.elapsed() > Duration::from_secs(2),
        (),
    );
    while !sender.is_finished() && signalling.elapsed() < Duration::from_secs(2) {
        std::thread::sleep(Duration::from_millis(10));
    }
    let signals = signaller.stop();
    // Now read everything: the sender finishes, unless a signal made its send fail.
    let mut received = 0;
    while !sender.is_finished() || subscriber.has_samples().unwrap() {
        let (n, _) = subscriber.drain(|_| Ok::<_, BusError>(false)).unwrap();
        received += n;
        assert!(start.elapsed() < Duration::from_secs(120), "the sender never finished");
        std::thread::sleep(Duration::from_millis(1));
    }
    let result = sender.join().unwrap();
    assert!(signals > 0, "no SIGCONT was sent while the sender waited");
    if let Err(e) = result {
        panic!("after {signals} SIGCONT: {e}");
    }
    assert_eq!(received, total, "every sample arrives once");
}
