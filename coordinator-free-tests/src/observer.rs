//! A listening zenoh peer (not an agent): subscribes to every agent's state
//! key and keeps each agent's latest valid [`StateMessage`], so a test can
//! wait for facts on the wire ("agent 3 has published bids", "nobody holds
//! a task of agent 3 any more") instead of reading log lines. Every call is
//! bounded by a timeout.

use crate::HarnessError;
use agent::{Keys, StateMessage};
use scenario::Scenario;
use std::future::IntoFuture;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use tokio::runtime::Runtime;

/// Latest message of each agent, and when it came.
type Latest = Arc<Mutex<Vec<Option<(StateMessage, Instant)>>>>;

/// An open peer session subscribed to `cbba/<mission>/state/*`.
pub struct Observer {
    rt: Runtime,
    session: Option<zenoh::Session>,
    latest: Latest,
    _sub: Option<zenoh::pubsub::Subscriber<()>>,
}

const LIMIT: Duration = Duration::from_secs(10);

impl Observer {
    /// Connects to `endpoints` (the agents' listen endpoints), presenting
    /// `cred` (the mission's `observer` certificate over TLS: the agents'
    /// access control lets it subscribe and nothing else), and listens.
    pub fn connect(
        scenario: &Scenario,
        endpoints: &[String],
        cred: &crate::Credentials,
    ) -> Result<Observer, HarnessError> {
        let rt = tokio::runtime::Builder::new_multi_thread()
            .worker_threads(1)
            .enable_all()
            .build()
            .map_err(HarnessError::Runtime)?;
        let c = crate::rogue::client_config(endpoints, cred).map_err(HarnessError::Zenoh)?;
        let n = scenario.agents.len();
        let (hash, tasks) = (scenario.mission_hash(), scenario.tasks.len());
        let keys = Keys::new(&scenario.mission.name);
        let latest: Latest = Arc::new(Mutex::new(vec![None; n]));
        let sink = latest.clone();
        let (session, sub) = rt.block_on(async {
            let session = tokio::time::timeout(LIMIT, zenoh::open(c))
                .await
                .map_err(|_| HarnessError::Timeout("open"))?
                .map_err(|e| HarnessError::Zenoh(e.to_string()))?;
            let k = keys.clone();
            let sub = tokio::time::timeout(
                LIMIT,
                session
                    .declare_subscriber(keys.state_all())
                    .callback(move |sample| {
                        let Some(id) = k.id_of("state", sample.key_expr().as_str()) else {
                            return;
                        };
                        let bytes = sample.payload().to_bytes();
                        if let Ok(m) = StateMessage::decode(&bytes, id, hash, n, tasks) {
                            let mut l = sink.lock().unwrap_or_else(|e| e.into_inner());
                            let newer = l[id]
                                .as_ref()
                                .is_none_or(|(old, _)| m.cbba.counter > old.cbba.counter);
                            if newer {
                                l[id] = Some((m, Instant::now()));
                            }
                        }
                    })
                    .into_future(),
            )
            .await
            .map_err(|_| HarnessError::Timeout("subscribe"))?
            .map_err(|e| HarnessError::Zenoh(e.to_string()))?;
            Ok::<_, HarnessError>((session, sub))
        })?;
        Ok(Observer {
            rt,
            session: Some(session),
            latest,
            _sub: Some(sub),
        })
    }

    /// Agent `id`'s latest message, if any came.
    pub fn latest(&self, id: usize) -> Option<StateMessage> {
        let l = self.latest.lock().unwrap_or_else(|e| e.into_inner());
        l.get(id).and_then(|m| m.as_ref().map(|(m, _)| m.clone()))
    }

    /// Waits (at most `limit`) until `pred` holds for the latest messages
    /// (indexed by agent id); returns whether it did.
    pub fn wait_until(
        &self,
        limit: Duration,
        pred: impl Fn(&[Option<StateMessage>]) -> bool,
    ) -> bool {
        let deadline = Instant::now() + limit;
        loop {
            let now: Vec<Option<StateMessage>> = {
                let l = self.latest.lock().unwrap_or_else(|e| e.into_inner());
                l.iter()
                    .map(|m| m.as_ref().map(|(m, _)| m.clone()))
                    .collect()
            };
            if pred(&now) {
                return true;
            }
            if Instant::now() >= deadline {
                return false;
            }
            std::thread::sleep(Duration::from_millis(20));
        }
    }

    /// Waits until agent `id` published bids of its own (a finished build,
    /// not bidding, holding at least one task); returns the task ids it held.
    pub fn wait_for_bids(&self, id: usize, limit: Duration) -> Option<Vec<usize>> {
        let held = |m: &StateMessage| -> Vec<usize> {
            (0..m.cbba.z.len())
                .filter(|&j| m.cbba.z[j] == Some(id))
                .collect()
        };
        let ok = self.wait_until(limit, |l| {
            l[id]
                .as_ref()
                .is_some_and(|m| !m.bidding && !held(m).is_empty())
        });
        ok.then(|| self.latest(id).map(|m| held(&m)))?
    }
}

impl Drop for Observer {
    fn drop(&mut self) {
        self._sub.take();
        if let Some(s) = self.session.take() {
            let _ = self
                .rt
                .block_on(async { tokio::time::timeout(LIMIT, s.close().into_future()).await });
        }
    }
}
