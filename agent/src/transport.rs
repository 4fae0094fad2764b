//! The zenoh side: one peer session, publishers for state and plan, a
//! subscriber on every agent's state, a liveliness token and a liveliness
//! subscriber. State samples go raw into the [`Inbox`] (latest per
//! sender), liveliness changes to the runtime loop.

use crate::inbox::Inbox;
use crate::wire::{Keys, MAX_MESSAGE_BYTES};
use crate::{AgentConfig, AgentError, Result, Security};
use tokio::sync::mpsc;
use zenoh::liveliness::LivelinessToken;
use zenoh::pubsub::{Publisher, Subscriber};
use zenoh::qos::CongestionControl;
use zenoh::sample::{Locality, SampleKind};
use zenoh::Session;

/// Longest wait for each step of [`Transport::close`].
pub const CLOSE_LIMIT: std::time::Duration = std::time::Duration::from_millis(25);

/// Room for zenoh's own headers above [`MAX_MESSAGE_BYTES`] in its
/// defragmentation limit.
const ZENOH_HEADROOM: usize = 4096;

/// What the transport hands to the loop besides state samples.
#[derive(Debug, Clone, PartialEq)]
pub enum Inbound {
    /// A liveliness token appeared (`present`) or vanished.
    Alive { id: usize, present: bool },
    /// A liveliness token of another mission appeared (`cbba/<mission>/alive/<id>`).
    Foreign { mission: String, id: usize },
}

/// How long one publication may block on a slow peer (zenoh's
/// `block/wait_before_close`: that peer's link is closed after it, and the
/// peer reconnects): the heartbeat, within 100 ms..1 s.
pub fn publish_limit(heartbeat_ms: u64) -> std::time::Duration {
    std::time::Duration::from_millis(heartbeat_ms.clamp(100, 1000))
}

/// The open session and its declared entities.
pub struct Transport {
    session: Session,
    state_pub: Publisher<'static>,
    plan_pub: Publisher<'static>,
    token: Option<LivelinessToken>,
    _state_sub: Subscriber<()>,
    _plan_sub: Subscriber<()>,
    _alive_sub: Subscriber<()>,
}

fn zerr(what: &str, e: impl std::fmt::Display) -> AgentError {
    AgentError::Zenoh(format!("{what}: {}", clean(e)))
}

/// Zenoh errors end with the source location of their origin: not for users.
pub(crate) fn clean(e: impl std::fmt::Display) -> String {
    let s = e.to_string();
    match s.find(" at /") {
        Some(i) => s[..i].trim_end_matches('.').to_string(),
        None => s,
    }
}

/// The zenoh configuration of an agent: peer mode, multicast scouting off,
/// explicit endpoints, no start-up wait, fast connect retries (peers start
/// at different times), messages above the codec's limit dropped by zenoh
/// (`transport/link/rx/max_message_size`, default 1 GiB), and a blocked
/// publication bounded by [`publish_limit`] (put is synchronous in zenoh
/// 1.x, so a tokio timeout around it could not cut it). With
/// [`Security::Tls`]: mTLS from the keys folder and zenoh's access control
/// ([`crate::access_control`]), checked on every link against the remote
/// certificate's common name.
pub fn zenoh_config(cfg: &AgentConfig) -> Result<zenoh::Config> {
    let mut c = zenoh::Config::default();
    let json = |v: &Vec<String>| serde_json::to_string(v).unwrap_or_else(|_| "[]".into());
    for (key, value) in [
        ("mode", "\"peer\"".to_string()),
        ("scouting/multicast/enabled", "false".to_string()),
        // Do not wait in `open` for peers that are not up yet: heartbeats
        // cover what is published before they are.
        ("scouting/delay", "0".to_string()),
        ("listen/endpoints", json(&vec![cfg.listen.clone()])),
        ("connect/endpoints", json(&cfg.connect)),
        (
            "connect/retry",
            "{period_init_ms: 100, period_max_ms: 1000, period_increase_factor: 2}".to_string(),
        ),
        (
            "transport/link/rx/max_message_size",
            (MAX_MESSAGE_BYTES + ZENOH_HEADROOM).to_string(),
        ),
        (
            "transport/link/tx/queue/congestion_control/block/wait_before_close",
            publish_limit(cfg.scenario.comms.heartbeat_ms)
                .as_micros()
                .to_string(),
        ),
    ] {
        c.insert_json5(key, &value)
            .map_err(|e| zerr(&format!("config {key} = {value}"), e))?;
    }
    if let Security::Tls(files) = &cfg.security {
        crate::keys::insert_tls(&mut c, files).map_err(|e| zerr("config", e))?;
        let acl = crate::keys::access_control(
            &Keys::new(&cfg.scenario.mission.name),
            cfg.scenario.agents.len(),
        );
        c.insert_json5("access_control", &acl.to_string())
            .map_err(|e| zerr("config access_control", e))?;
    }
    Ok(c)
}

impl Transport {
    /// Opens the session and declares everything; state samples go to
    /// `inbox`, plan books to `plans` (also latest per sender), liveliness
    /// changes to `tx`.
    pub async fn open(
        cfg: &AgentConfig,
        keys: &Keys,
        inbox: Inbox,
        plans: Inbox,
        tx: mpsc::UnboundedSender<Inbound>,
    ) -> Result<Transport> {
        let me = cfg.id;
        let session = zenoh::open(zenoh_config(cfg)?).await.map_err(|e| {
            zerr(
                &format!("cannot open a session listening on {}", cfg.listen),
                e,
            )
        })?;
        let state_pub = session
            .declare_publisher(keys.state(me))
            .congestion_control(CongestionControl::Block)
            // Our own messages never loop back to our subscriber, so
            // anything on our key comes from another session.
            .allowed_destination(Locality::Remote)
            .await
            .map_err(|e| zerr("declare state publisher", e))?;
        let plan_pub = session
            .declare_publisher(keys.plan(me))
            .congestion_control(CongestionControl::Block)
            .allowed_destination(Locality::Remote)
            .await
            .map_err(|e| zerr("declare plan publisher", e))?;
        let k = keys.clone();
        let state_sub = session
            .declare_subscriber(keys.state_all())
            .callback(move |sample| {
                let key = sample.key_expr().as_str();
                match k.id_of("state", key) {
                    // Not even copied: the inbox only counts it.
                    Some(_) if sample.payload().len() > MAX_MESSAGE_BYTES => inbox.reject(),
                    Some(key_id) => inbox.put(key_id, sample.payload().to_bytes().into_owned()),
                    None => {
                        tracing::debug!(%key, "state sample on a key without an agent id");
                        inbox.reject();
                    }
                }
            })
            .await
            .map_err(|e| zerr("declare state subscriber", e))?;
        let k = keys.clone();
        let plan_sub = session
            .declare_subscriber(keys.plan_all())
            .callback(move |sample| {
                let key = sample.key_expr().as_str();
                match k.id_of("plan", key) {
                    Some(_) if sample.payload().len() > MAX_MESSAGE_BYTES => plans.reject(),
                    Some(key_id) => plans.put(key_id, sample.payload().to_bytes().into_owned()),
                    None => plans.reject(),
                }
            })
            .await
            .map_err(|e| zerr("declare plan subscriber", e))?;
        let k = keys.clone();
        let alive_sub = session
            .liveliness()
            // Every mission's tokens: peers of another mission are seen too.
            .declare_subscriber(Keys::alive_any())
            .history(true)
            .callback(move |sample| {
                let key = sample.key_expr().as_str();
                let present = sample.kind() == SampleKind::Put;
                if let Some(id) = k.id_of("alive", key) {
                    if id != me {
                        let _ = tx.send(Inbound::Alive { id, present });
                    }
                } else if let Some((mission, id)) = Keys::parse_alive(key) {
                    if present {
                        let _ = tx.send(Inbound::Foreign { mission, id });
                    }
                }
            })
            .await
            .map_err(|e| zerr("declare liveliness subscriber", e))?;
        let token = session
            .liveliness()
            .declare_token(keys.alive(me))
            .await
            .map_err(|e| zerr("declare liveliness token", e))?;
        Ok(Transport {
            session,
            state_pub,
            plan_pub,
            token: Some(token),
            _state_sub: state_sub,
            _plan_sub: plan_sub,
            _alive_sub: alive_sub,
        })
    }

    /// Publishes an encoded state message.
    pub async fn publish_state(&self, bytes: Vec<u8>) -> Result<()> {
        self.state_pub
            .put(bytes)
            .await
            .map_err(|e| zerr("publish state", e))
    }

    /// Publishes an encoded plan book.
    pub async fn publish_plan(&self, bytes: Vec<u8>) -> Result<()> {
        self.plan_pub
            .put(bytes)
            .await
            .map_err(|e| zerr("publish plan", e))
    }

    /// Withdraws the liveliness token, then closes the session, each
    /// bounded by [`CLOSE_LIMIT`] (the process exits right after; a peer
    /// notices a link that went without a goodbye anyway).
    pub async fn close(mut self) {
        use std::future::IntoFuture;
        if let Some(token) = self.token.take() {
            match tokio::time::timeout(CLOSE_LIMIT, token.undeclare().into_future()).await {
                Ok(Err(e)) => tracing::warn!("undeclare liveliness token: {e}"),
                Err(_) => tracing::warn!("undeclare liveliness token: timed out"),
                Ok(Ok(())) => {}
            }
        }
        match tokio::time::timeout(CLOSE_LIMIT, self.session.close().into_future()).await {
            Ok(Err(e)) => tracing::warn!("close zenoh session: {e}"),
            Err(_) => tracing::debug!("close zenoh session: timed out"),
            Ok(Ok(())) => {}
        }
    }
}
