//! # fopd — the realtime grasp force optimization daemon
//!
//! Controllers register a grasp once over iceoryx2 request-response (shared memory, zero
//! copy) and then stream wrenches; the daemon keeps one warm-started `fop::Solver` per client
//! and answers with forces, the certified bound, Newton steps and solve time. Every request
//! and response is logged to MCAP (JSON + JSON Schema, with a Foxglove scene) by a writer
//! thread fed through a lock-free queue; `fop replay` checks a log and re-solves it with the
//! current library. The work of one request is bounded (a Newton step cap), one daemon owns a
//! service name, and log write failures are reported and counted (see [`server`], [`log`]).
//!
//! Modules: [`msg`] (wire types and byte layout), [`config`], [`server`] (the daemon),
//! [`alloc`] (the recycling allocator that keeps a client's steady state off `malloc`),
//! [`client`] (the Rust client library), [`access`] (who may use the iceoryx2 directories,
//! and what a permission error means), [`log`] (the MCAP writer thread), [`live`] (the
//! log's topics live over the Foxglove WebSocket protocol, fed by the writer thread, safe
//! against hostile viewers), [`demo`]. The log format, its reader, the request validation
//! the daemon shares with `fop replay`, the replay and the exports are the `fop_log` crate's.

#![warn(missing_docs)]

pub mod access;
pub mod alloc;
pub mod client;
pub mod config;
pub mod demo;
pub mod live;
pub mod log;
pub mod msg;
pub mod server;

pub use client::{Client, ClientError, ClientOptions, WaitMode};
pub use config::{Config, ServerMode};
pub use msg::{Code, ContactMsg, MAX_CONTACTS, Request, Response};
pub use server::{Daemon, RunSummary, ServerError, StopHandle};
