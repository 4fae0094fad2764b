//! The agent process of cbba-stgcs (docs/DESIGN.md §6): one OS process per agent,
//! local CBBA bidding with ST-GCS (or straight-line) bids, y/z/s exchanged
//! over zenoh pub/sub through the [`netem`] fault layer, no coordinator.
//!
//! # Model
//!
//! Each agent i holds CBBA state (bᵢ, pᵢ, yᵢ, zᵢ, sᵢ) and repeats: bid
//! (bundle building), publish, merge every neighbour's message with the
//! consensus table, rebuild, re-publish on change and on a heartbeat. It is
//! converged when its state has been quiet for `quiet_ms` and every
//! neighbour's latest digest of (y, z) equals its own, and done when gossip
//! shows every live agent converged on that digest. The decisions
//! (membership: dead, finished, restarted, unreachable peers; convergence,
//! done, linger, when to publish and to rebuild) are the pure [`Node`];
//! [`run`] is the driver that gives it messages, liveliness and time, and
//! runs bundle builds on a worker thread so the loop never goes deaf.
//! The committed trajectory comes from the scorer's cache, so the arrival
//! times it was bid with are the ones committed.
//!
//! Wire: key expressions `cbba/<mission>/state/<id>`, `.../plan/<id>`,
//! liveliness `.../alive/<id>` (agents watch `cbba/*/alive/*`, every
//! mission's); state messages are bincode 2 of [`StateMessage`] (version,
//! mission hash and name, incarnation, CBBA message, digest, gossip),
//! size-limited and validated; rejects are counted, never fatal.
//!
//! Transport: zenoh `tls/` links with client certificates of the mission
//! CA and zenoh access control by certificate common name ([`KeyFiles`],
//! [`access_control`], `cbba-agent keys` writes the files); plain TCP only
//! with `--insecure` ([`Security`]).
//!
//! The committed plan is published once, as JSON of `Vec<LegResult>`, on
//! `cbba/<mission>/plan/<id>`, and written with the final state to
//! `<out>/agent-<id>.json` ([`AgentResult`]); logs go to
//! `<out>/agent-<id>.log` (`RUST_LOG`, default `info,zenoh=warn`).
//! Exit codes of `cbba-agent`: 0 done or split, 1 environment (zenoh,
//! files), 2 bad arguments or config (also found at run time: status
//! `wrong_mission`, peers of another mission or scenario only; status
//! `duplicate_id`, an older process has this id), 3 timeout, 130
//! interrupted.
//!
//! Netem: the scenario's `[netem]` table is the default of every link and
//! `--netem SPEC` overrides it field by field (partitions always come from
//! the file); see [`netem::NetemSpec`].

mod config;
mod error;
mod guard;
mod inbox;
mod keys;
mod node;
mod runtime;
mod transport;
mod wire;
mod worker;

pub use cbba_results::{
    read_result, result_path, write_result, AgentResult, AgentStatus, Counters, DeclineReason,
    LegResult, TaskView, TransportKind,
};
pub use config::{AgentConfig, Args, KeysArgs, Security};
pub use error::{AgentError, Result};
pub use guard::{max_bid, InputLimits, DEFAULT_CLOCK_SLACK_MS};
pub use inbox::{Inbox, InboxStats};
pub use keys::{access_control, insert_tls, write_mission_keys, Identity, KeyFiles};
pub use node::{Action, Duplicate, Event, Mismatch, Node, NodeConfig, NodeCounters, ReserveJob};
pub use runtime::run;
pub use transport::{publish_limit, zenoh_config, Inbound, Transport};
pub use wire::{
    short_mission_name, Gossip, Incarnation, Keys, PlanBook, PlanEntry, Reject, StateMessage,
    MAX_MESSAGE_BYTES, MAX_MISSION_NAME, MAX_PLAN_POINTS, WIRE_VERSION,
};
pub use worker::plan_points;
