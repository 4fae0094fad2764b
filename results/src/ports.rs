//! Listen ports for local missions, below the ephemeral range.

use crate::{Result, ResultsError};
use std::net::TcpListener;
use std::sync::Mutex;

/// `n` distinct TCP ports on 127.0.0.1 that were free a moment ago, never
/// handed out twice by this process.
///
/// They are taken *below* the kernel's ephemeral range
/// (`/proc/sys/net/ipv4/ip_local_port_range`), not by binding port 0: an
/// agent's outgoing connection attempts (zenoh retries to peers that are
/// not listening yet) take ephemeral source ports, and one of them could
/// grab a listen port handed out a moment earlier. Below that range only
/// explicit binds compete, and each candidate is probed by binding it (all
/// `n` are held together while probing, so they are distinct).
pub fn free_ports(n: usize) -> Result<Vec<u16>> {
    static CURSOR: Mutex<Option<u32>> = Mutex::new(None);
    let (lo, hi) = listen_port_range();
    let span = hi - lo;
    let mut cursor = CURSOR.lock().unwrap_or_else(|e| e.into_inner());
    // Different processes start at different places (then walk on).
    let mut next = cursor.unwrap_or_else(|| (std::process::id().wrapping_mul(7919)) % span);
    let mut ports = Vec::with_capacity(n);
    let mut held = Vec::with_capacity(n);
    for _ in 0..span {
        if ports.len() == n {
            break;
        }
        let p = (lo + next % span) as u16;
        next = (next + 1) % span;
        if let Ok(l) = TcpListener::bind(("127.0.0.1", p)) {
            held.push(l);
            ports.push(p);
        }
    }
    *cursor = Some(next);
    if ports.len() < n {
        return Err(ResultsError::NoPorts { wanted: n, lo, hi });
    }
    Ok(ports)
}

/// The range listen ports come from: 20000 up to the start of the
/// ephemeral range (20000..30000 when it cannot be read or leaves too
/// little room).
pub fn listen_port_range() -> (u32, u32) {
    let eph_lo = std::fs::read_to_string("/proc/sys/net/ipv4/ip_local_port_range")
        .ok()
        .and_then(|s| s.split_whitespace().next()?.parse::<u32>().ok());
    match eph_lo {
        Some(e) if e >= 21000 => (20000, e),
        _ => (20000, 30000),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ports_are_distinct_bindable_and_below_the_ephemeral_range() {
        let (lo, hi) = listen_port_range();
        let a = free_ports(5).expect("ports");
        let b = free_ports(5).expect("ports");
        let mut all: Vec<u16> = a.iter().chain(&b).copied().collect();
        for &p in &all {
            assert!((lo..hi).contains(&(p as u32)), "{p} outside {lo}..{hi}");
            TcpListener::bind(("127.0.0.1", p)).expect("still free");
        }
        all.sort();
        all.dedup();
        assert_eq!(all.len(), 10, "a port was handed out twice");
    }
}
