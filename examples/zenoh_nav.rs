//! A remote consumer of a strapsim run over Zenoh, on `strapsim-bridge` (keys, encoding, frame
//! decoding, gap accounting) and `strapsim-protocol`: prints the navigation solution every
//! second of simulation time and reports every gap in the sequence numbers.
//!
//!     strapsim run demo --name flight1 --bridge nav --listen tcp/127.0.0.1:7447 &
//!     cargo run --release --example zenoh_nav -- flight1 tcp/127.0.0.1:7447
//!
//! Its session is a peer that connects to the one endpoint (no multicast scouting, no gossip,
//! listening nowhere): `strapsim_bridge::Link::Connect`. It ends with an error when the
//! bridge goes away before the end of the stream (its liveliness token is gone) or when nav
//! stays silent for 30 s once it flowed (`strapsim_bridge::DEFAULT_IDLE_LIMIT`).

use std::time::Duration;

use strapsim_bridge::{Arrival, DEFAULT_IDLE_LIMIT, GapCounter, Intake, Link, Received};
use strapsim_protocol::{NavSample, Sample, Topic};

fn main() -> std::process::ExitCode {
    match follow() {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            // The error's message (which key, which token, the last seq), not its Debug form.
            eprintln!("zenoh_nav: {e}");
            std::process::ExitCode::FAILURE
        }
    }
}

fn follow() -> Result<(), Box<dyn core::error::Error>> {
    let mut args = std::env::args().skip(1);
    let (Some(run), Some(endpoint)) = (args.next(), args.next()) else {
        return Err("usage: zenoh_nav RUN tcp/HOST:PORT".into());
    };
    let session = Link::Connect(vec![endpoint]).open()?;
    let mut intake = Intake::declare(&session, &run, &[Topic::NAV])?;
    println!("following {}", intake.key(0));
    let mut gaps = GapCounter::from_any();
    let mut next_print_ns = 0;
    'frames: loop {
        let Some(Received::Frame(frame)) = intake.next(Duration::from_millis(200), DEFAULT_IDLE_LIMIT)?
        else {
            continue;
        };
        for any in frame.samples? {
            let nav = NavSample::from_any(&any).ok_or("a nav key carries nav samples")?;
            let h = nav.header();
            if let Arrival::After(gap) = gaps.observe(h.seq) {
                println!("{gap}");
            }
            if h.is_end_of_stream() {
                break 'frames;
            }
            if h.sim_time_ns >= next_print_ns {
                next_print_ns = h.sim_time_ns + 1_000_000_000;
                let s = &nav.state;
                println!(
                    "t = {:8.3} s  lat {:.6}°  lon {:.6}°  alt {:.1} m",
                    h.time_s(),
                    s.lat_rad.to_degrees(),
                    s.lon_rad.to_degrees(),
                    s.alt_m
                );
            }
        }
    }
    println!("nav samples: {}, lost: {} in {} gaps", gaps.received.saturating_sub(1), gaps.lost, gaps.gaps);
    // The sender learns that this receiver got everything only if the confirmation was declared.
    intake.finish()?;
    strapsim_bridge::close(session)?;
    Ok(())
}
