//! The `--netem` spec string.
//!
//! Comma-separated `key=value` items (spaces around items are ignored):
//!
//! | key | value | field |
//! |---|---|---|
//! | `delay` | duration | `delay_ms` |
//! | `jitter` | duration | `jitter_ms` |
//! | `loss` | probability | `loss` |
//! | `dup`, `duplicate` | probability | `duplicate` |
//! | `reorder` | probability | `reorder` |
//! | `reorder_delay`, `reorder_ms` | duration | `reorder_ms` |
//! | `ge` | `p_gb/p_bg[/loss_bad[/loss_good]]` | `gilbert_elliott` (loss_bad default 1, loss_good 0) |
//!
//! Durations: `100ms`, `0.1s`, `250us`, or a bare number of milliseconds.
//! Probabilities: `0.3` or `30%`. The single word `none` (or `off`) clears
//! every fault field; partitions always come from the scenario file.

use crate::{NetemError, Result};
use scenario::{GilbertElliott, NetemConfig};
use std::str::FromStr;

/// A parsed spec: the fields it names, each `None` when not given.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct NetemSpec {
    /// `none`/`off`: reset every fault field before applying the others.
    pub clear: bool,
    /// `delay` (ms).
    pub delay_ms: Option<f64>,
    /// `jitter` (ms).
    pub jitter_ms: Option<f64>,
    /// `loss`.
    pub loss: Option<f64>,
    /// `dup` / `duplicate`.
    pub duplicate: Option<f64>,
    /// `reorder`.
    pub reorder: Option<f64>,
    /// `reorder_delay` / `reorder_ms` (ms).
    pub reorder_ms: Option<f64>,
    /// `ge`.
    pub gilbert_elliott: Option<GilbertElliott>,
}

impl NetemSpec {
    /// Parses a spec string; errors name the offending item.
    pub fn parse(text: &str) -> Result<NetemSpec> {
        let mut spec = NetemSpec::default();
        for item in text.split(',').map(str::trim).filter(|s| !s.is_empty()) {
            let err = |message: &str| NetemError::Spec {
                item: item.to_string(),
                message: message.to_string(),
            };
            if item.eq_ignore_ascii_case("none") || item.eq_ignore_ascii_case("off") {
                spec.clear = true;
                continue;
            }
            let (key, value) = item
                .split_once('=')
                .ok_or_else(|| err("expected key=value (e.g. delay=100ms) or `none`"))?;
            let (key, value) = (key.trim(), value.trim());
            match key {
                "delay" => spec.delay_ms = Some(duration_ms(value).map_err(|m| err(&m))?),
                "jitter" => spec.jitter_ms = Some(duration_ms(value).map_err(|m| err(&m))?),
                "reorder_delay" | "reorder_ms" => {
                    spec.reorder_ms = Some(duration_ms(value).map_err(|m| err(&m))?)
                }
                "loss" => spec.loss = Some(probability(value).map_err(|m| err(&m))?),
                "dup" | "duplicate" => {
                    spec.duplicate = Some(probability(value).map_err(|m| err(&m))?)
                }
                "reorder" => spec.reorder = Some(probability(value).map_err(|m| err(&m))?),
                "ge" => {
                    let parts: Vec<&str> = value.split('/').map(str::trim).collect();
                    if !(2..=4).contains(&parts.len()) {
                        return Err(err("expected ge=p_gb/p_bg[/loss_bad[/loss_good]]"));
                    }
                    let p: Vec<f64> = parts
                        .iter()
                        .map(|v| probability(v))
                        .collect::<std::result::Result<_, _>>()
                        .map_err(|m| err(&m))?;
                    spec.gilbert_elliott = Some(GilbertElliott {
                        p_good_bad: p[0],
                        p_bad_good: p[1],
                        loss_bad: p.get(2).copied().unwrap_or(1.0),
                        loss_good: p.get(3).copied().unwrap_or(0.0),
                    });
                }
                _ => return Err(err(
                    "unknown key: expected delay, jitter, loss, dup, reorder, reorder_delay or ge",
                )),
            }
        }
        Ok(spec)
    }

    /// Merges the spec over the scenario's `[netem]` table (or perfect
    /// links when absent): named fields replace, the others and the
    /// partitions stay. The result is validated.
    pub fn apply(&self, base: Option<&NetemConfig>) -> Result<NetemConfig> {
        let mut c = base.cloned().unwrap_or_default();
        if self.clear {
            c = NetemConfig {
                partitions: std::mem::take(&mut c.partitions),
                ..NetemConfig::default()
            };
        }
        if let Some(v) = self.delay_ms {
            c.delay_ms = v;
        }
        if let Some(v) = self.jitter_ms {
            c.jitter_ms = v;
        }
        if let Some(v) = self.loss {
            c.loss = v;
        }
        if let Some(v) = self.duplicate {
            c.duplicate = v;
        }
        if let Some(v) = self.reorder {
            c.reorder = v;
        }
        if let Some(v) = self.reorder_ms {
            c.reorder_ms = v;
        }
        if let Some(v) = self.gilbert_elliott {
            c.gilbert_elliott = Some(v);
        }
        crate::validate(&c)?;
        Ok(c)
    }
}

impl FromStr for NetemSpec {
    type Err = NetemError;
    fn from_str(s: &str) -> Result<Self> {
        NetemSpec::parse(s)
    }
}

fn duration_ms(v: &str) -> std::result::Result<f64, String> {
    let (num, scale) = if let Some(n) = v.strip_suffix("ms") {
        (n, 1.0)
    } else if let Some(n) = v.strip_suffix("us") {
        (n, 1e-3)
    } else if let Some(n) = v.strip_suffix('s') {
        (n, 1000.0)
    } else {
        (v, 1.0)
    };
    let x: f64 = num
        .trim()
        .parse()
        .map_err(|_| format!("`{v}` is not a duration (e.g. 100ms, 0.1s)"))?;
    let ms = x * scale;
    if !ms.is_finite() || !(0.0..=3_600_000.0).contains(&ms) {
        return Err(format!("`{v}` must be between 0 and 1 h"));
    }
    Ok(ms)
}

fn probability(v: &str) -> std::result::Result<f64, String> {
    let (num, scale) = match v.strip_suffix('%') {
        Some(n) => (n, 0.01),
        None => (v, 1.0),
    };
    let x: f64 = num
        .trim()
        .parse()
        .map_err(|_| format!("`{v}` is not a probability (e.g. 0.3 or 30%)"))?;
    let p = x * scale;
    if !p.is_finite() || !(0.0..=1.0).contains(&p) {
        return Err(format!("`{v}` must be a probability in [0, 1]"));
    }
    Ok(p)
}

#[cfg(test)]
mod tests {
    use super::*;
    use scenario::Partition;

    #[test]
    fn parses_the_design_example() {
        let s = NetemSpec::parse("delay=100ms,jitter=50ms,loss=0.3,dup=0.05").unwrap();
        assert_eq!(s.delay_ms, Some(100.0));
        assert_eq!(s.jitter_ms, Some(50.0));
        assert_eq!(s.loss, Some(0.3));
        assert_eq!(s.duplicate, Some(0.05));
        assert_eq!(s.reorder, None);
    }

    #[test]
    fn units_percentages_and_ge() {
        let s = NetemSpec::parse(
            " delay=0.2s , jitter=500us, loss=5%, reorder=0.1, reorder_delay=30, ge=0.01/0.3/0.9 ",
        )
        .unwrap();
        assert_eq!(s.delay_ms, Some(200.0));
        assert_eq!(s.jitter_ms, Some(0.5));
        assert!((s.loss.unwrap() - 0.05).abs() < 1e-12);
        assert_eq!(s.reorder_ms, Some(30.0));
        let ge = s.gilbert_elliott.unwrap();
        assert_eq!(
            (ge.p_good_bad, ge.p_bad_good, ge.loss_bad, ge.loss_good),
            (0.01, 0.3, 0.9, 0.0)
        );
    }

    #[test]
    fn errors_name_the_item() {
        for (text, needle) in [
            ("loss=1.5", "loss=1.5"),
            ("delay=fast", "delay=fast"),
            ("delay=-3ms", "delay=-3ms"),
            ("speed=3", "unknown key"),
            ("loss", "key=value"),
            ("ge=0.1", "p_gb/p_bg"),
            ("loss=NaN", "loss=NaN"),
        ] {
            let e = NetemSpec::parse(text).unwrap_err().to_string();
            assert!(e.contains(needle), "{text}: {e}");
            assert!(!e.contains('\n'));
        }
    }

    #[test]
    fn spec_overrides_config_field_by_field_and_keeps_partitions() {
        let base = NetemConfig {
            delay_ms: 10.0,
            loss: 0.1,
            duplicate: 0.2,
            partitions: vec![Partition {
                start_ms: 0,
                end_ms: None,
                groups: vec![vec![0], vec![1]],
            }],
            ..NetemConfig::default()
        };
        let merged = NetemSpec::parse("loss=0.3")
            .unwrap()
            .apply(Some(&base))
            .unwrap();
        assert_eq!(merged.loss, 0.3);
        assert_eq!(merged.delay_ms, 10.0);
        assert_eq!(merged.duplicate, 0.2);
        assert_eq!(merged.partitions.len(), 1);
        let cleared = NetemSpec::parse("none,jitter=5")
            .unwrap()
            .apply(Some(&base))
            .unwrap();
        assert_eq!(cleared.loss, 0.0);
        assert_eq!(cleared.delay_ms, 0.0);
        assert_eq!(cleared.jitter_ms, 5.0);
        assert_eq!(cleared.partitions.len(), 1);
        assert_eq!(
            NetemSpec::default().apply(None).unwrap(),
            NetemConfig::default()
        );
    }

    #[test]
    fn merged_config_is_validated() {
        let bad = NetemConfig {
            loss: 2.0,
            ..NetemConfig::default()
        };
        let e = NetemSpec::default()
            .apply(Some(&bad))
            .unwrap_err()
            .to_string();
        assert!(e.contains("loss"), "{e}");
    }
}
