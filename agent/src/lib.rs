//! The agent process (skeleton; built in issue 4).
mod result;
pub use result::*;
