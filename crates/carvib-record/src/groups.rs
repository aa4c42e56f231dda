//! Scalar channels grouped per subsystem: all channels whose topics share the first path
//! segment (`/accel/…`, `/excitation/…`, `/friction/…`) are one MCAP channel (`/accel`)
//! with one protobuf message per time step, a `double` field per channel. One message
//! instead of one per channel: the message index (16 bytes a message, more than a
//! compressed sample) and the per-message record header are paid once per group.
//!
//! Beside each group, `<group>/envelope` holds the minimum and maximum of every channel
//! over windows of [`ENVELOPE_WINDOW_NS`]: a few thousand points for a full-range plot of
//! an hour-long run, where the samples are millions.

use crate::{proto, RecordError, Result, ScalarChannel};
use std::collections::BTreeMap;

/// Window of the envelope topics [ns of simulation time]: 10 envelope messages a second.
pub const ENVELOPE_WINDOW_NS: u64 = 100_000_000;
/// Channel metadata key of a group channel: a JSON array of its channels (`field`,
/// `name`, `index` = position among all the recording's scalars, `topic`, `unit`,
/// `description`), in field order.
pub const CHANNELS_KEY: &str = "carvib.channels";
/// Channel metadata key of an envelope channel: the topic of its group.
pub const ENVELOPE_OF_KEY: &str = "carvib.envelope_of";
/// Suffix of the envelope topic of a group.
pub const ENVELOPE_SUFFIX: &str = "/envelope";

/// The group topic and the field name a scalar topic is recorded under:
/// `/accel/body_front_right` → (`/accel`, `body_front_right`); `/friction/fl/stuck` →
/// (`/friction`, `fl_stuck`); a one-segment topic `/x` → (`/x`, `value`). Characters that
/// cannot be in a protobuf field name become `_`.
pub fn group_of(topic: &str) -> (String, String) {
    let rest = topic.strip_prefix('/').unwrap_or(topic);
    let (group, field) = match rest.split_once('/') {
        Some((g, f)) => (g, f),
        None => (rest, "value"),
    };
    (format!("/{group}"), identifier(field))
}

/// The Foxglove message path that plots a scalar topic: `/accel.body_front_right`.
pub fn plot_path(topic: &str) -> String {
    let (g, f) = group_of(topic);
    format!("{g}.{f}")
}

/// The Foxglove message paths of the minimum and maximum envelope of a scalar topic:
/// `/accel/envelope.body_front_right_min` and `…_max`.
pub fn envelope_paths(topic: &str) -> [String; 2] {
    let (g, f) = group_of(topic);
    [
        format!("{g}{ENVELOPE_SUFFIX}.{f}_min"),
        format!("{g}{ENVELOPE_SUFFIX}.{f}_max"),
    ]
}

fn identifier(s: &str) -> String {
    let mut id: String = s
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '_' {
                c
            } else {
                '_'
            }
        })
        .collect();
    if id.is_empty() || id.starts_with(|c: char| c.is_ascii_digit()) {
        id.insert(0, '_');
    }
    id
}

/// `accel` → `Accel`, `road_input` → `RoadInput`.
fn message_name(group: &str) -> String {
    identifier(group.trim_start_matches('/'))
        .split('_')
        .filter(|p| !p.is_empty())
        .map(|p| {
            let mut c = p.chars();
            c.next()
                .map(|f| f.to_ascii_uppercase().to_string() + c.as_str())
                .unwrap_or_default()
        })
        .collect::<String>()
}

/// One group: its topic, protobuf message name, fields and which of the setup's scalars
/// (indexes into `RecordingSetup::scalars`) fill them, in field order.
#[derive(Debug, Clone)]
pub(crate) struct Group {
    pub topic: String,
    pub message: String,
    pub fields: Vec<String>,
    pub members: Vec<usize>,
}

/// The groups of `scalars`, in the order of their first channel; fields in setup order.
pub(crate) fn groups(scalars: &[ScalarChannel]) -> Result<Vec<Group>> {
    let mut out: Vec<Group> = Vec::new();
    for (i, s) in scalars.iter().enumerate() {
        let (topic, field) = group_of(&s.topic);
        let g = match out.iter().position(|g| g.topic == topic) {
            Some(k) => &mut out[k],
            None => {
                let mut message = message_name(&topic);
                if message.is_empty() || out.iter().any(|g| g.message == message) {
                    message = format!("Group{}{message}", out.len() + 1);
                }
                out.push(Group {
                    topic,
                    message,
                    fields: Vec::new(),
                    members: Vec::new(),
                });
                out.last_mut().expect("just pushed")
            }
        };
        if g.fields.contains(&field) {
            return Err(RecordError::Usage(format!(
                "scalar topic `{}` is recorded as field `{field}` of `{}`, which another topic of the setup already is (topics may differ only in characters other than letters, digits and `_`)",
                s.topic, g.topic
            )));
        }
        g.fields.push(field);
        g.members.push(i);
    }
    Ok(out)
}

/// The metadata of a group's channel: [`CHANNELS_KEY`] and a human line.
pub(crate) fn group_metadata(g: &Group, scalars: &[ScalarChannel]) -> BTreeMap<String, String> {
    let list: Vec<serde_json::Value> = g
        .members
        .iter()
        .zip(&g.fields)
        .enumerate()
        .map(|(k, (&i, f))| {
            serde_json::json!({"field": k + 1, "name": f, "index": i, "topic": scalars[i].topic,
                               "unit": scalars[i].unit, "description": scalars[i].description})
        })
        .collect();
    let units: Vec<String> = g
        .members
        .iter()
        .zip(&g.fields)
        .map(|(&i, f)| format!("{f} [{}]", scalars[i].unit))
        .collect();
    BTreeMap::from([
        (
            CHANNELS_KEY.to_string(),
            serde_json::Value::Array(list).to_string(),
        ),
        ("units".to_string(), units.join(", ")),
    ])
}

/// The envelope's fields: `<field>_min`, `<field>_max` for every field of the group.
pub(crate) fn envelope_fields(g: &Group) -> Vec<String> {
    g.fields
        .iter()
        .flat_map(|f| [format!("{f}_min"), format!("{f}_max")])
        .collect()
}

/// Running minimum and maximum of every scalar over the current envelope window.
#[derive(Debug, Clone)]
pub(crate) struct Envelope {
    /// Window index (simulation time / [`ENVELOPE_WINDOW_NS`]) of the samples held.
    pub window: Option<u64>,
    pub min: Vec<f64>,
    pub max: Vec<f64>,
}

impl Envelope {
    pub fn new(n: usize) -> Self {
        Envelope {
            window: None,
            min: vec![f64::INFINITY; n],
            max: vec![f64::NEG_INFINITY; n],
        }
    }

    /// Adds a sample row; a NaN does not enter the envelope (`f64::min` keeps the other).
    pub fn add(&mut self, window: u64, values: &[f64]) {
        self.window = Some(window);
        for ((lo, hi), &v) in self.min.iter_mut().zip(&mut self.max).zip(values) {
            *lo = lo.min(v);
            *hi = hi.max(v);
        }
    }

    /// The envelope message of group `g`: min, max of each member, then reset.
    pub fn take(&mut self, g: &Group, out: &mut Vec<u8>) {
        let vals: Vec<f64> = g
            .members
            .iter()
            .flat_map(|&i| [self.min[i], self.max[i]])
            .map(|v| if v.is_finite() { v } else { f64::NAN })
            .collect();
        proto::encode_doubles(out, &vals);
    }

    pub fn reset(&mut self) {
        self.window = None;
        self.min.iter_mut().for_each(|v| *v = f64::INFINITY);
        self.max.iter_mut().for_each(|v| *v = f64::NEG_INFINITY);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    #[test]
    fn names() {
        assert_eq!(
            group_of("/accel/body_front_right"),
            ("/accel".into(), "body_front_right".into())
        );
        assert_eq!(
            group_of("/friction/fl/stuck"),
            ("/friction".into(), "fl_stuck".into())
        );
        assert_eq!(group_of("/mac"), ("/mac".into(), "value".into()));
        assert_eq!(group_of("/x/2-b"), ("/x".into(), "_2_b".into()));
        assert_eq!(plot_path("/excitation/frequency"), "/excitation.frequency");
        assert_eq!(message_name("/road_input"), "RoadInput");
        let ch = |t: &str| ScalarChannel {
            topic: t.into(),
            unit: "1".into(),
            description: String::new(),
        };
        let g = groups(&[ch("/a/x"), ch("/b/y"), ch("/a/z")]).unwrap();
        assert_eq!(g.len(), 2);
        assert_eq!(g[0].members, vec![0, 2]);
        assert!(groups(&[ch("/a/x-y"), ch("/a/x_y")]).is_err());
    }
}
