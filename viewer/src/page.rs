//! The page: `assets/replay.html` with the CSS, the vendored three.js
//! build, the replay's JSON and `assets/replay.js` inlined, so one file
//! opens from disk in any browser without a network.

use crate::model::load_scenario;
use crate::{build_replay, Replay, Result, ViewerError};
use scenario::Scenario;
use std::path::{Path, PathBuf};

/// The three.js release vendored in `assets/three/` (pinned in
/// `viewer/package.json` and its lock file).
pub const THREE_VERSION: &str = "0.185.0";

/// The page's default file name in a run folder.
pub const REPLAY_FILE: &str = "replay.html";

const TEMPLATE: &str = include_str!("../assets/replay.html");
const CSS: &str = include_str!("../assets/replay.css");
const APP: &str = include_str!("../assets/replay.js");
// three's module build imports its core from `./three.core.min.js`; the
// page imports both from blob URLs and rewrites that one specifier.
const THREE_CORE: &str = include_str!("../assets/three/three.core.min.js");
const THREE_MODULE: &str = include_str!("../assets/three/three.module.min.js");

/// The page for `replay`: the template with every `{{NAME}}` replaced in
/// one pass (inserted text is never scanned again, so a task named
/// `{{DATA}}` stays a name).
pub fn render_html(replay: &Replay) -> Result<String> {
    render(replay, "null")
}

/// The page of the live view (`cbba-report live`): [`render_html`] of
/// `replay` that, once loaded, connects to the server's `/events` stream.
pub fn render_live_html(replay: &Replay) -> Result<String> {
    render(replay, r#"{"events":"/events"}"#)
}

fn render(replay: &Replay, live: &str) -> Result<String> {
    let json = serde_json::to_string(replay).map_err(|e| ViewerError::Usage(e.to_string()))?;
    // `<` only occurs inside JSON strings, where `\u003c` means the same:
    // the data can then never close its <script> element.
    let data = json.replace('<', "\\u003c");
    let title = escape_html(&format!("replay: {}", replay.mission));
    let mut out = String::with_capacity(TEMPLATE.len() + data.len() + THREE_CORE.len() * 2);
    let mut rest = TEMPLATE;
    while let Some(open) = rest.find("{{") {
        let close = rest[open..]
            .find("}}")
            .map(|c| open + c)
            .ok_or_else(|| ViewerError::Usage("replay.html: unclosed {{".into()))?;
        out.push_str(&rest[..open]);
        out.push_str(match &rest[open + 2..close] {
            "TITLE" => &title,
            "CSS" => CSS,
            "THREE_CORE" => THREE_CORE,
            "THREE_MODULE" => THREE_MODULE,
            "THREE_VERSION" => THREE_VERSION,
            "DATA" => &data,
            "LIVE" => live,
            "APP" => APP,
            other => {
                return Err(ViewerError::Usage(format!(
                    "replay.html: unknown placeholder {{{{{other}}}}}"
                )))
            }
        });
        rest = &rest[close + 2..];
    }
    out.push_str(rest);
    Ok(out)
}

fn escape_html(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// Builds the replay of run folder `dir` and writes it to `out` (default
/// `dir/replay.html`) via a temporary file and a rename; returns the path.
pub fn write_replay(scenario: &Scenario, dir: &Path, out: Option<&Path>) -> Result<PathBuf> {
    let html = render_html(&build_replay(scenario, dir)?)?;
    let path = out.map_or_else(|| dir.join(REPLAY_FILE), Path::to_path_buf);
    write_file(&path, html.as_bytes())?;
    Ok(path)
}

/// Writes `bytes` to `path` via a temporary file beside it and a rename, so
/// a reader never sees half a file.
pub(crate) fn write_file(path: &Path, bytes: &[u8]) -> Result<()> {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let tmp = path.with_file_name(format!(".{name}.{}.tmp", std::process::id()));
    std::fs::write(&tmp, bytes)
        .and_then(|()| std::fs::rename(&tmp, path))
        .map_err(|source| ViewerError::Io {
            path: path.to_path_buf(),
            source,
        })
}

/// `cbba-report replay DIR [--config F] [--out FILE]`: loads the scenario
/// (`config`, or [`default_config`](crate::default_config)) and writes the page.
pub fn replay_dir(dir: &Path, config: Option<&Path>, out: Option<&Path>) -> Result<PathBuf> {
    write_replay(&load_scenario(dir, config)?, dir, out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ReplayTask;

    #[test]
    fn inlined_assets_never_close_their_script_element() {
        for (name, text) in [
            ("three.core.min.js", THREE_CORE),
            ("three.module.min.js", THREE_MODULE),
            ("replay.js", APP),
        ] {
            assert!(
                !text.to_ascii_lowercase().contains("</script"),
                "{name} contains </script"
            );
        }
    }

    #[test]
    fn the_vendored_build_is_the_pinned_version() {
        let revision = THREE_VERSION.split('.').nth(1).unwrap();
        assert!(THREE_CORE.contains(&format!("=\"{revision}\"")));
        let pkg = include_str!("../package.json");
        let lock = include_str!("../package-lock.json");
        let pin = format!("\"three\": \"{THREE_VERSION}\"");
        assert!(pkg.contains(&pin), "package.json does not pin {pin}");
        assert!(lock.contains(&format!("\"version\": \"{THREE_VERSION}\"")));
        // The page rewrites this import (see replay.js, loadThree).
        assert!(THREE_MODULE.contains("\"./three.core.min.js\""));
    }

    #[test]
    fn placeholders_are_replaced_once() {
        let scenario = Scenario::from_toml(
            r#"
[mission]
name = "m"
horizon = 10
[world]
min = [0, 0, 0]
max = [10, 10, 10]
[agent_defaults]
max_speed = 1
capacity = 1
radius = 0.1
[[agents]]
name = "a"
start = [1, 1, 1]
[[tasks]]
name = "{{DATA}}</script>"
position = [5, 5, 5]
reward = 1
"#,
            "inline",
        )
        .unwrap();
        let task = ReplayTask {
            spec: scenario.tasks[0].clone(),
            winner: None,
            bid: None,
            served_at: None,
            conflict: false,
        };
        let replay = Replay {
            mission: "<m>".into(),
            horizon: 10.0,
            duration: 1.0,
            world: scenario.world.clone(),
            agents: Vec::new(),
            tasks: vec![task],
            partitions: Vec::new(),
        };
        let html = render_html(&replay).unwrap();
        assert!(html.contains("<title>replay: &lt;m&gt;</title>"));
        // The name is data: neither substituted nor able to end the script.
        assert!(html.contains(r#""name":"{{DATA}}\u003c/script>""#));
        // three's core and module builds, the data, the live settings, the app.
        assert_eq!(html.matches("</script>").count(), 5);
        assert!(html.contains(r#"<script type="application/json" id="live-config">null</script>"#));
        let live = render_live_html(&replay).unwrap();
        assert!(live.contains(r#"id="live-config">{"events":"/events"}</script>"#));
    }
}
