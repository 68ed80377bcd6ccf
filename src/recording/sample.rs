//! The sample model: channel descriptions, groups of channels that share
//! timestamps, blocks of sample rows and out-of-band events. Plain values; no
//! I/O, no encoding (that is `proto`'s and `mcap_write`'s job).

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

/// One measured channel: what it measures, in which unit, and the linear
/// calibration `physical = raw * scale + offset` that was applied (or is to
/// be applied) to the values stored for it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ChannelInfo {
    pub name: String,
    /// `base_displacement`, `top_acceleration`, `voltage`, `current`,
    /// `force`, or free text.
    pub quantity: String,
    pub unit: String,
    pub scale: f64,
    pub offset: f64,
    pub description: String,
    /// Value labels (DBC `VAL_`): the recorded value as Rust prints it
    /// (`1`, `2.5`) to its label. Written as JSON in the channel metadata.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub labels: Option<BTreeMap<String, String>>,
}

impl ChannelInfo {
    /// A channel with unit calibration (`scale` 1, `offset` 0) and no
    /// description.
    pub fn new(name: &str, quantity: &str, unit: &str) -> Self {
        ChannelInfo {
            name: name.to_string(),
            quantity: quantity.to_string(),
            unit: unit.to_string(),
            scale: 1.0,
            offset: 0.0,
            description: String::new(),
            labels: None,
        }
    }
}

/// The channels of one source that share timestamps, e.g. "sim" or
/// "serial0". Its index in the recording's group list is the `group` of its
/// [`SampleBlock`]s.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ChannelGroup {
    pub name: String,
    pub channels: Vec<ChannelInfo>,
}

/// Consecutive sample rows of one group. Samples travel in blocks so that a
/// 10 kHz source costs a few allocations per second, not ten thousand.
#[derive(Clone, Debug, PartialEq)]
pub struct SampleBlock {
    /// Index of the channel group.
    pub group: u16,
    /// Sequence number of the first row in the block, counted per group.
    pub first_seq: u64,
    /// The source's own timestamps, one per row.
    pub t_source_ns: Vec<i64>,
    /// Host receive time of the block.
    pub t_host_ns: i64,
    /// Row-major: `rows()` rows of `channels` values each.
    pub values: Vec<f64>,
}

impl SampleBlock {
    /// An empty block for `group`, ready for [`push_row`](Self::push_row).
    pub fn new(group: u16, first_seq: u64, t_host_ns: i64) -> Self {
        SampleBlock {
            group,
            first_seq,
            t_source_ns: Vec::new(),
            t_host_ns,
            values: Vec::new(),
        }
    }

    pub fn rows(&self) -> usize {
        self.t_source_ns.len()
    }

    /// Number of values per row, or `None` when the block has no rows or its
    /// values do not divide evenly into rows.
    pub fn channels(&self) -> Option<usize> {
        let rows = self.rows();
        if rows == 0 || !self.values.len().is_multiple_of(rows) {
            return None;
        }
        Some(self.values.len() / rows)
    }

    /// Appends one row; `row` must have one value per channel of the group.
    pub fn push_row(&mut self, t_source_ns: i64, row: &[f64]) {
        self.t_source_ns.push(t_source_ns);
        self.values.extend_from_slice(row);
    }

    /// The values of row `index`, given the group's channel count.
    pub fn row(&self, index: usize, channels: usize) -> Option<&[f64]> {
        let start = index.checked_mul(channels)?;
        self.values.get(start..start.checked_add(channels)?)
    }

    /// The values of channel `channel` (of `channels`), one per row.
    pub fn column(&self, channel: usize, channels: usize) -> impl Iterator<Item = f64> + '_ {
        let take = if channel < channels { self.rows() } else { 0 };
        self.values
            .iter()
            .skip(channel)
            .step_by(channels.max(1))
            .take(take)
            .copied()
    }

    /// Sequence number one past the last row.
    pub fn next_seq(&self) -> u64 {
        self.first_seq.saturating_add(self.rows() as u64)
    }
}

/// What happened, out of band of the samples.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum EventKind {
    /// Samples were dropped (a queue was full); `count` says how many.
    Drop,
    /// The source's timestamps jumped.
    Gap,
    /// A line or frame from the source could not be parsed.
    ParseError,
    /// The source was lost and found again.
    Reconnect,
    /// Anything else worth keeping with the data.
    Info,
}

impl EventKind {
    pub const ALL: [EventKind; 5] = [
        EventKind::Drop,
        EventKind::Gap,
        EventKind::ParseError,
        EventKind::Reconnect,
        EventKind::Info,
    ];

    /// The protobuf enum number (see `proto`); 0 is reserved for "unknown".
    pub fn number(self) -> u64 {
        match self {
            EventKind::Drop => 1,
            EventKind::Gap => 2,
            EventKind::ParseError => 3,
            EventKind::Reconnect => 4,
            EventKind::Info => 5,
        }
    }

    pub fn from_number(n: u64) -> Option<Self> {
        EventKind::ALL.into_iter().find(|k| k.number() == n)
    }

    /// The protobuf enum value name.
    pub fn proto_name(self) -> &'static str {
        match self {
            EventKind::Drop => "DROP",
            EventKind::Gap => "GAP",
            EventKind::ParseError => "PARSE_ERROR",
            EventKind::Reconnect => "RECONNECT",
            EventKind::Info => "INFO",
        }
    }
}

/// An out-of-band event: dropped samples, a gap, a parse error, a
/// reconnect, or a note. For `Drop`, `count` is the number of samples lost
/// and `message` names the first and last lost sequence numbers.
#[derive(Clone, Debug, PartialEq)]
pub struct Event {
    pub t_ns: i64,
    pub kind: EventKind,
    /// The group the event concerns, if any.
    pub group: Option<u16>,
    pub count: u64,
    pub message: String,
}

impl Event {
    /// A `Drop` event for `count` samples of `group`, sequence numbers
    /// `first_seq..=last_seq`.
    pub fn drop(t_ns: i64, group: u16, first_seq: u64, last_seq: u64) -> Self {
        Event {
            t_ns,
            kind: EventKind::Drop,
            group: Some(group),
            count: last_seq.saturating_sub(first_seq).saturating_add(1),
            message: format!("dropped seq {first_seq}..={last_seq}"),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rows_columns_and_push_row() {
        let mut b = SampleBlock::new(0, 10, 99);
        b.push_row(1, &[1.0, 2.0, 3.0]);
        b.push_row(2, &[4.0, 5.0, 6.0]);
        assert_eq!(b.rows(), 2);
        assert_eq!(b.channels(), Some(3));
        assert_eq!(b.column(1, 3).collect::<Vec<_>>(), vec![2.0, 5.0]);
        assert_eq!(b.column(3, 3).count(), 0);
        assert_eq!(b.row(1, 3), Some(&[4.0, 5.0, 6.0][..]));
        assert_eq!(b.row(2, 3), None);
        assert_eq!(b.next_seq(), 12);
    }

    #[test]
    fn ragged_block_has_no_channel_count() {
        let b = SampleBlock {
            group: 0,
            first_seq: 0,
            t_source_ns: vec![0, 1],
            t_host_ns: 0,
            values: vec![1.0, 2.0, 3.0],
        };
        assert_eq!(b.channels(), None);
    }

    #[test]
    fn event_kind_numbers_round_trip() {
        for k in EventKind::ALL {
            assert_eq!(EventKind::from_number(k.number()), Some(k));
        }
        assert_eq!(EventKind::from_number(0), None);
        assert_eq!(Event::drop(0, 1, 5, 9).count, 5);
    }
}
