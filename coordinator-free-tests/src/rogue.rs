//! A rogue zenoh peer: a separate session (not an agent) that publishes
//! arbitrary bytes on the agents' key expressions, with whatever
//! [`Credentials`] the attacker has. Every call is bounded by a timeout so
//! a misbehaving network cannot hang a test.

use crate::HarnessError;
use std::future::IntoFuture;
use std::time::Duration;
use tokio::runtime::Runtime;

/// An open peer session connected to the given endpoints.
pub struct RoguePublisher {
    rt: Runtime,
    session: Option<zenoh::Session>,
}

const LIMIT: Duration = Duration::from_secs(10);

/// What a session outside the team presents on a `tls/` link.
#[derive(Debug, Clone)]
pub enum Credentials {
    /// Nothing (plain TCP links, or a TLS client with no trust at all).
    None,
    /// Trusts the mission CA (`ca.pem`, public) but has no certificate of
    /// its own: what any local process could have.
    CaOnly(std::path::PathBuf),
    /// A certificate of the mission (an agent's, stolen or misused, or the
    /// observer's).
    Identity(agent::KeyFiles),
}

/// A zenoh peer that only connects (to `endpoints`): multicast scouting
/// off, no listener, fast retries, TLS settings from `cred`. Shared by the
/// rogue and the observer.
pub(crate) fn client_config(
    endpoints: &[String],
    cred: &Credentials,
) -> Result<zenoh::Config, String> {
    let mut c = zenoh::Config::default();
    let eps = serde_json::to_string(endpoints).unwrap_or_else(|_| "[]".into());
    for (k, v) in [
        ("mode", "\"peer\"".to_string()),
        ("scouting/multicast/enabled", "false".to_string()),
        ("listen/endpoints", "[]".to_string()),
        ("connect/endpoints", eps),
        (
            "connect/retry",
            "{period_init_ms: 100, period_max_ms: 500, period_increase_factor: 2}".to_string(),
        ),
    ] {
        c.insert_json5(k, &v)
            .map_err(|e| format!("{k} = {v}: {e}"))?;
    }
    match cred {
        Credentials::None => {}
        Credentials::CaOnly(ca) => {
            let v = serde_json::to_string(&ca.display().to_string()).unwrap_or_default();
            c.insert_json5("transport/link/tls/root_ca_certificate", &v)
                .map_err(|e| format!("root_ca_certificate = {v}: {e}"))?;
        }
        Credentials::Identity(files) => agent::insert_tls(&mut c, files)?,
    }
    Ok(c)
}

impl RoguePublisher {
    /// Opens a peer session (multicast scouting off, no listener) that
    /// connects to `endpoints` without credentials.
    pub fn connect(endpoints: &[String]) -> Result<RoguePublisher, HarnessError> {
        Self::connect_as(endpoints, &Credentials::None)
    }

    /// [`RoguePublisher::connect`] presenting `cred`. Opening succeeds
    /// even when no link comes up (see [`RoguePublisher::peers`]).
    pub fn connect_as(
        endpoints: &[String],
        cred: &Credentials,
    ) -> Result<RoguePublisher, HarnessError> {
        let rt = tokio::runtime::Builder::new_multi_thread()
            .worker_threads(2)
            .enable_all()
            .build()
            .map_err(HarnessError::Runtime)?;
        let c = client_config(endpoints, cred).map_err(HarnessError::Zenoh)?;
        let session = rt.block_on(async {
            tokio::time::timeout(LIMIT, zenoh::open(c))
                .await
                .map_err(|_| HarnessError::Timeout("open"))?
                .map_err(|e| HarnessError::Zenoh(e.to_string()))
        })?;
        Ok(RoguePublisher {
            rt,
            session: Some(session),
        })
    }

    /// How many peers (agents) its session has a link with now.
    pub fn peers(&self) -> Result<usize, HarnessError> {
        let Some(s) = self.session.as_ref() else {
            return Err(HarnessError::Zenoh("closed".into()));
        };
        self.rt.block_on(async {
            tokio::time::timeout(LIMIT, async { s.info().peers_zid().await.count() })
                .await
                .map_err(|_| HarnessError::Timeout("peers"))
        })
    }

    /// Publishes `bytes` on `key`.
    pub fn put(&self, key: &str, bytes: Vec<u8>) -> Result<(), HarnessError> {
        let Some(s) = self.session.as_ref() else {
            return Err(HarnessError::Zenoh("closed".into()));
        };
        self.rt.block_on(async {
            tokio::time::timeout(LIMIT, s.put(key, bytes).into_future())
                .await
                .map_err(|_| HarnessError::Timeout("put"))?
                .map_err(|e| HarnessError::Zenoh(e.to_string()))
        })
    }

    /// Declares a liveliness token on `key`, alive until the returned
    /// token is dropped (before this session).
    pub fn declare_token(
        &self,
        key: &str,
    ) -> Result<zenoh::liveliness::LivelinessToken, HarnessError> {
        let Some(s) = self.session.as_ref() else {
            return Err(HarnessError::Zenoh("closed".into()));
        };
        self.rt.block_on(async {
            tokio::time::timeout(LIMIT, s.liveliness().declare_token(key).into_future())
                .await
                .map_err(|_| HarnessError::Timeout("declare token"))?
                .map_err(|e| HarnessError::Zenoh(e.to_string()))
        })
    }
}

impl Drop for RoguePublisher {
    fn drop(&mut self) {
        if let Some(s) = self.session.take() {
            let _ = self
                .rt
                .block_on(async { tokio::time::timeout(LIMIT, s.close().into_future()).await });
        }
    }
}
