//! Coordinator-free integration tests: every test spawns real `cbba-agent`
//! processes on free localhost ports (see the crate docs of
//! `coordinator_free_tests` for the harness) and checks the distributed
//! outcome from the agents' own result files. One test binary, so the
//! harness's mission semaphore bounds the agent processes on the machine.

mod missions {
    pub mod bad_input;
    pub mod common;
    pub mod crash;
    pub mod deconfliction;
    pub mod faults;
    pub mod flood;
    pub mod forgery;
    pub mod harness;
    pub mod identity;
    pub mod paper;
    pub mod partition;
    pub mod rogue;
    pub mod slow;
    pub mod tls;
    pub mod topology;
}
