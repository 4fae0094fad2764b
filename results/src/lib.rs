//! What a `cbba-agent` process reports, as plain data: the result file
//! `<out>/agent-<id>.json` ([`AgentResult`]), how to write and read it, and
//! the free-port finder every local mission runner uses.
//!
//! This crate has no zenoh, solver or tokio inside, so the mission report
//! (`cbba-report`) and the scripts' helpers build without them.

mod error;
mod file;
mod ports;
mod trajectory;
mod types;

pub use error::{Result, ResultsError};
pub use file::{duplicate_result_path, read_result, result_path, write_result, write_result_at};
pub use ports::{free_ports, listen_port_range};
pub use trajectory::{bezier, Trajectory};
pub use types::{
    AgentResult, AgentStatus, BundleChange, Counters, DeclineReason, DeclinedTask, LegResult,
    TaskView, TransportKind, MAX_BUNDLE_CHANGES,
};
