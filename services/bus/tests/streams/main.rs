//! The bus tests that raise and deliver no signal, in one test binary (each binary compiles
//! iceoryx2's generics again). The tests that send signals keep a process each.

mod ended_inlet;
mod events;
mod no_publisher;
mod replaced_subscriber;
mod upstream;
