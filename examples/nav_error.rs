//! A custom consumer of a live strapsim run, on `strapsim-protocol` (the samples and topic
//! names), `strapsim-nav` (the Earth's radii) and iceoryx2: prints the navigation error against
//! the truth as the run goes. It calls `strapsim_bus::init` first, as every process of a run
//! does: iceoryx2 catches the job-control signals, and without it Ctrl-Z would not stop it.
//!
//!     strapsim run demo --name flight1 --rate 1000 &
//!     cargo run --release --example nav_error -- flight1
//!
//! It is a tap: when it falls behind, samples are dropped for it alone (the chain never waits
//! for it), and it reports each loss as a gap in the sequence numbers. With `--lossless` its
//! subscribers are named `lossless/nav_error`, and the chain waits for it (up to its stall limit).

use std::collections::BTreeMap;
use std::time::Duration;

use iceoryx2::node::NodeWaitFailure;
use iceoryx2::prelude::*;
use iceoryx2::service::port_factory::PortFactory as _;
use iceoryx2::service::port_factory::publish_subscribe::PortFactory;
use strapsim_nav::earth::{Radii, radii};
use strapsim_protocol::{NavSample, NavState, Sample, Topic, TruthSample, service_name};

fn main() -> Result<(), Box<dyn core::error::Error>> {
    let run = std::env::args().nth(1).ok_or("usage: nav_error RUN [--lossless]")?;
    let port = PortName::new(if std::env::args().any(|a| a == "--lossless") {
        "lossless/nav_error"
    } else {
        "nav_error"
    })?;
    // iceoryx2's logging quieted, and Ctrl-Z (SIGTSTP) and Ctrl-\ (SIGQUIT) given back their
    // default, before iceoryx2 installs its signal handlers (Ctrl-C still ends `node.wait`).
    strapsim_bus::init();
    let node = NodeBuilder::new().create::<ipc::Service>()?;
    println!("waiting for run {run}");
    // Every iceoryx2 sample is a block of protocol samples (a slice): up to 32 of them as fast as
    // possible, one in real time. 128 blocks is the largest buffer a run's topics allow.
    let truth = open::<TruthSample>(&node, &run, Topic::TRUTH)?
        .subscriber_builder()
        .name(&port)
        .buffer_size(128)
        .create()?;
    let nav_service = open::<NavSample>(&node, &run, Topic::NAV)?;
    let nav = nav_service.subscriber_builder().name(&port).buffer_size(128).create()?;
    // Truth by time; nav samples to report whose truth has not arrived yet.
    let (mut truth_at, mut waiting) = (BTreeMap::new(), BTreeMap::new());
    let (mut next_seq, mut n, mut lost, mut gaps) = (None::<u64>, 0u64, 0u64, 0u64);
    loop {
        nap(&node, 1)?;
        while let Some(block) = truth.receive()? {
            for s in block.payload().iter().filter(|s| !s.header.is_end_of_stream()) {
                match waiting.remove(&s.header.sim_time_ns) {
                    Some(nav) => report(s.header.time_s(), &nav, &s.state),
                    None => drop(truth_at.insert(s.header.sim_time_ns, s.state)),
                }
            }
        }
        while let Some(block) = nav.receive()? {
            for s in block.payload() {
                let h = s.header;
                match next_seq {
                    None => println!("joined at seq {}", h.seq),
                    Some(k) if h.seq > k => {
                        println!("lost {} samples at seq {k}..{}", h.seq - k, h.seq);
                        (lost, gaps) = (lost + h.seq - k, gaps + 1);
                    }
                    _ => {}
                }
                next_seq = Some(h.seq + 1);
                if h.is_end_of_stream() {
                    println!("nav samples: {n}, lost: {lost} in {gaps} gaps");
                    return Ok(());
                }
                n += 1;
                if h.seq % 1000 == 0 {
                    match truth_at.remove(&h.sim_time_ns) {
                        Some(t) => report(h.time_s(), &s.state, &t),
                        None => drop(waiting.insert(h.sim_time_ns, s.state)),
                    }
                }
                truth_at = truth_at.split_off(&(h.sim_time_ns + 1));
            }
        }
        if nav_service.dynamic_config().number_of_publishers() == 0 && !nav.has_samples()? {
            // A tap that fell behind may lose the end-of-stream marker too.
            println!("nav samples: {n}, lost: {lost} in {gaps} gaps (the end of the stream was lost)");
            return Ok(());
        }
    }
}

fn report(t_s: f64, nav: &NavState, truth: &NavState) {
    let Radii { meridian_m: r_m, prime_vertical_m: r_n } = radii(truth.lat_rad);
    let north = (nav.lat_rad - truth.lat_rad) * (r_m + truth.alt_m);
    let east = (nav.lon_rad - truth.lon_rad) * (r_n + truth.alt_m) * truth.lat_rad.cos();
    let up = nav.alt_m - truth.alt_m;
    println!("t = {t_s:9.3} s  horizontal error {:.3e} m  vertical {up:.3e} m", north.hypot(east));
}

/// Opens `topic` of `run` once it has a publisher (a subscriber created before would miss the
/// publisher's first samples). `open`, not `open_or_create`: the run creates its services.
fn open<T: Sample>(
    node: &Node<ipc::Service>,
    run: &str,
    topic: Topic,
) -> Result<PortFactory<ipc::Service, [T], ()>, Box<dyn core::error::Error>> {
    let name = ServiceName::new(&service_name(run, topic))?;
    loop {
        if let Ok(service) = node.service_builder(&name).publish_subscribe::<[T]>().open()
            && service.dynamic_config().number_of_publishers() > 0
        {
            return Ok(service);
        }
        nap(node, 10)?;
    }
}

/// `node.wait` for `ms`, through a signal: iceoryx2's handlers end a wait early on any signal,
/// with `Interrupt` for a SIGCONT (`fg` after Ctrl-Z) or a SIGUSR1, which are no reason to stop;
/// a Ctrl-C or SIGTERM is a `TerminationRequest` (from the next wait on), returned as the error.
fn nap(node: &Node<ipc::Service>, ms: u64) -> Result<(), NodeWaitFailure> {
    match node.wait(Duration::from_millis(ms)) {
        Err(NodeWaitFailure::Interrupt) => Ok(()),
        other => other,
    }
}
