//! Network emulation for cbba-stgcs agents (docs/DESIGN.md §7), applied on
//! receive, per directed link `src → dst`.
//!
//! ## Model
//!
//! Every message that arrives on a link at time `t` (milliseconds since the
//! receiving agent started) goes through, in this order:
//!
//! 1. **Partitions**: if a [`scenario::Partition`] is active at `t` and `src`
//!    and `dst` are not in the same group, the message is dropped.
//! 2. **Bernoulli loss** with probability `loss`.
//! 3. **Gilbert-Elliott loss**: a two-state Markov chain (good/bad) stepped
//!    once per message: the message is lost with `loss_good` or `loss_bad`
//!    according to the current state, then the state moves (good→bad with
//!    `p_good_bad`, bad→good with `p_bad_good`).
//! 4. **Delay**: `delay + U[0, jitter]` (jitter alone reorders messages).
//! 5. **Reordering**: with probability `reorder` the message is held back by
//!    an extra `reorder_ms` (default `2·delay + jitter`, at least 10 ms).
//! 6. **Duplication**: with probability `duplicate` a second copy is
//!    delivered with its own delay draw.
//!
//! The model ([`LinkModel::decide`]) is a pure function of (rng state,
//! time) → [`Decision`]: it draws the same number of random numbers for every
//! message whatever the outcome, so a link's decisions depend only on the
//! seed and on how many messages came before. The rng of link `src → dst` is
//! ChaCha8 seeded from (mission seed, src, dst): the same run twice drops the
//! same messages. [`Netem`] is the thin tokio layer on top: it asks the
//! model, sleeps on tokio timers and forwards to a channel, counting
//! everything it dropped, delayed or duplicated ([`NetemStats`]). Without
//! jitter a link delivers in order (one queue per link), as a fixed delay
//! should; only copies held back by `reorder` overtake or fall behind.
//!
//! ## Configuration
//!
//! The scenario's `[netem]` table ([`scenario::NetemConfig`]) gives the
//! defaults of every link; a CLI spec string ([`NetemSpec`], e.g.
//! `delay=100ms,jitter=50ms,loss=0.3,dup=0.05`) **overrides field by field**
//! the fields it names and keeps the others, including the config's
//! partitions ([`NetemSpec::apply`]). `none` / `off` clears every fault
//! except partitions.

mod link;
mod spec;
mod stats;
mod tokio_layer;

pub use link::{link_seed, Decision, DropReason, LinkModel};
pub use spec::NetemSpec;
pub use stats::{NetemStats, StatsSnapshot};
pub use tokio_layer::Netem;

/// Errors of this crate: all are bad user input (spec strings, settings).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum NetemError {
    /// One item of a `--netem` spec string is malformed.
    #[error("--netem: bad item `{item}`: {message}")]
    Spec { item: String, message: String },
    /// A setting is out of range (after merging config and spec).
    #[error("netem: {field} = {value}: {message}")]
    Invalid {
        field: String,
        value: String,
        message: String,
    },
}

pub type Result<T, E = NetemError> = std::result::Result<T, E>;

/// Checks a merged configuration: probabilities in [0, 1], delays finite
/// and non-negative.
pub fn validate(cfg: &scenario::NetemConfig) -> Result<()> {
    let prob = |field: &str, v: f64| -> Result<()> {
        if v.is_finite() && (0.0..=1.0).contains(&v) {
            Ok(())
        } else {
            Err(NetemError::Invalid {
                field: field.into(),
                value: v.to_string(),
                message: "must be a probability in [0, 1]".into(),
            })
        }
    };
    let ms = |field: &str, v: f64| -> Result<()> {
        if v.is_finite() && (0.0..=3_600_000.0).contains(&v) {
            Ok(())
        } else {
            Err(NetemError::Invalid {
                field: field.into(),
                value: v.to_string(),
                message: "must be a duration in [0, 1 h] (ms)".into(),
            })
        }
    };
    ms("delay_ms", cfg.delay_ms)?;
    ms("jitter_ms", cfg.jitter_ms)?;
    ms("reorder_ms", cfg.reorder_ms)?;
    prob("loss", cfg.loss)?;
    prob("duplicate", cfg.duplicate)?;
    prob("reorder", cfg.reorder)?;
    if let Some(ge) = &cfg.gilbert_elliott {
        prob("gilbert_elliott.p_good_bad", ge.p_good_bad)?;
        prob("gilbert_elliott.p_bad_good", ge.p_bad_good)?;
        prob("gilbert_elliott.loss_good", ge.loss_good)?;
        prob("gilbert_elliott.loss_bad", ge.loss_bad)?;
    }
    Ok(())
}
