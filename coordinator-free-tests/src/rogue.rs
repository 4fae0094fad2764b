//! A rogue zenoh peer: a separate session (not an agent) that publishes
//! arbitrary bytes on the agents' key expressions. Every call is bounded by
//! a timeout so a misbehaving network cannot hang a test.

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

/// A zenoh peer that only connects (to `endpoints`): multicast scouting
/// off, no listener, fast retries. Shared by the rogue and the observer.
pub(crate) fn client_config(endpoints: &[String]) -> Result<zenoh::Config, String> {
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
    Ok(c)
}

impl RoguePublisher {
    /// Opens a peer session (multicast scouting off, no listener) that
    /// connects to `endpoints`.
    pub fn connect(endpoints: &[String]) -> Result<RoguePublisher, HarnessError> {
        let rt = tokio::runtime::Builder::new_multi_thread()
            .worker_threads(2)
            .enable_all()
            .build()
            .map_err(HarnessError::Runtime)?;
        let c = client_config(endpoints).map_err(HarnessError::Zenoh)?;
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
