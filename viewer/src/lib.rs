//! # viewer: the mission replay page (issue 29, docs/replay.md)
//!
//! `cbba-report replay DIR` turns a run folder (the scenario and every
//! agent's `agent-<id>.json`) into one self-contained HTML file,
//! `DIR/replay.html`: the vendored three.js build ([`THREE_VERSION`]), the
//! page's script and CSS and the mission's data are inlined, so it opens
//! from disk in any browser without a network.
//!
//! The page shows a 3D scene (buildings and no-fly zones, moving obstacles
//! and moving tasks where they are at the current time, agents with their
//! trails and their committed paths ahead, tasks coloured by winner, solid
//! once served), a timeline (play, pause, speed, scrub), details of an agent
//! or a task on hover and click, and the auction over wall-clock time as the
//! result files record it: first bundle, last change, agreement, messages,
//! dead peers and kills. The agents do not record their bundle changes one
//! by one yet; the page says so.
//!
//! [`build_replay`] gathers the data ([`Replay`], embedded as JSON; the page
//! evaluates the Bezier trajectories itself), [`render_html`] makes the
//! page, [`write_replay`] and [`replay_dir`] write it. For tests the page
//! exposes `window.replay` (`ready`, `time`, `setTime(t)`,
//! `project(agentId)`, `frame()`): see `assets/replay.js`.
//!
//! `cbba-report live --config F --keys DIR` is the live view of a running
//! mission ([`LiveServer`]): it joins the mission's zenoh network as the
//! read-only observer and streams every agent's state messages,
//! liveliness and committed plan to the same page over Server-Sent Events
//! (`window.live` for tests).
//!
//! `cbba-report mcap DIR` exports the same mission as MCAP for Foxglove and
//! Lichtblick ([`mcap_dir`], [`write_mcap`]; topics in docs/mcap.md): the
//! world, paths and bodies once, the agents' poses, the moving tasks and
//! obstacles at a fixed rate of mission time, the tasks' state at every
//! service.

mod error;
mod foxglove;
mod live;
mod model;
mod page;

pub use error::{Result, ViewerError};
pub use foxglove::{
    agent_frame, frame_transform_schema, log_time, mcap_dir, pose_topic, scene_update_schema,
    task_states_schema, tick_times, write_mcap, McapSettings, MCAP_EPOCH_NS, MCAP_FILE,
    POSITION_ROUNDING, TOPIC_AGENTS, TOPIC_MOVING_TASKS, TOPIC_OBSTACLES, TOPIC_PATHS, TOPIC_TASKS,
    TOPIC_TASK_STATES, TOPIC_WORLD, WORLD_FRAME,
};
pub use live::{
    agreed, decode_plan, live_replay, winners, LiveAgent, LiveOptions, LiveServer, LiveSnapshot,
    LiveState,
};
pub use model::{
    agent_colour, build_replay, default_config, Replay, ReplayAgent, ReplayTask, AGENT_COLOURS,
    ROUNDING,
};
pub use page::{
    render_html, render_live_html, replay_dir, write_replay, REPLAY_FILE, THREE_VERSION,
};
