//! Running totals of a recording's blocks and events, as `rigscope info`
//! shows them: rows, time span, median step, gaps and longest step per
//! group, and the drop events. The writer keeps them while it writes and
//! stores them at the end as the `rigscope.stats` metadata record, so
//! `info` on a complete file reads them instead of every chunk; `info` on
//! any other file computes the same totals in a streaming pass. Memory is
//! bounded: the median is fixed from the first [`MEDIAN_STEPS`] steps.

use std::collections::{BTreeMap, HashMap};

use serde::{Deserialize, Serialize};

use super::sample::{Event, EventKind, SampleBlock};

/// Gap detection uses the median of the first this many time steps of a
/// group, so memory stays bounded however long the recording.
pub const MEDIAN_STEPS: usize = 1 << 16;

/// Name of the metadata record holding [`Totals`] (key `totals`, JSON).
pub const META_STATS: &str = "rigscope.stats";

/// One group's totals, final.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct GroupTotals {
    pub rows: u64,
    pub first_time_ns: Option<i64>,
    pub last_time_ns: Option<i64>,
    pub median_step_ns: Option<i64>,
    /// Time steps longer than 1.5 times the median step.
    pub gaps: u64,
    pub longest_step_ns: Option<i64>,
}

/// A recording's totals, final.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Totals {
    /// By group index.
    pub groups: Vec<GroupTotals>,
    pub events: u64,
    pub drop_events: u64,
    /// Samples reported dropped by `Drop` events, by group (`None`: events
    /// without a group), summed.
    pub dropped_by_group: BTreeMap<u16, u64>,
    pub dropped_samples: u64,
}

impl Totals {
    pub fn to_metadata(&self) -> BTreeMap<String, String> {
        let json = serde_json::to_string(self).unwrap_or_default();
        BTreeMap::from([("totals".to_string(), json)])
    }

    pub fn from_metadata(m: &BTreeMap<String, String>) -> Option<Totals> {
        serde_json::from_str(m.get("totals")?).ok()
    }
}

#[derive(Clone, Default)]
struct GroupStats {
    rows: u64,
    first: Option<i64>,
    last: Option<i64>,
    steps: Vec<i64>,
    median: Option<i64>,
    gaps: u64,
    longest: Option<i64>,
}

impl GroupStats {
    fn add(&mut self, b: &SampleBlock) {
        self.rows += b.rows() as u64;
        for &t in &b.t_source_ns {
            if let Some(prev) = self.last {
                self.step(t.saturating_sub(prev));
            }
            self.first.get_or_insert(t);
            self.last = Some(t);
        }
    }

    fn step(&mut self, step: i64) {
        self.longest = self.longest.max(Some(step));
        match self.median {
            Some(m) => self.gaps += u64::from(is_gap(step, m)),
            None => {
                self.steps.push(step);
                if self.steps.len() == MEDIAN_STEPS {
                    self.settle();
                }
            }
        }
    }

    /// Fixes the median from the buffered steps and counts their gaps.
    fn settle(&mut self) {
        if self.steps.is_empty() {
            return;
        }
        let mid = self.steps.len() / 2;
        let (_, &mut m, _) = self.steps.select_nth_unstable(mid);
        self.median = Some(m);
        self.gaps += self.steps.iter().filter(|&&s| is_gap(s, m)).count() as u64;
        self.steps = Vec::new();
    }

    fn totals(&self) -> GroupTotals {
        let mut s = self.clone();
        s.settle();
        GroupTotals {
            rows: s.rows,
            first_time_ns: s.first,
            last_time_ns: s.last,
            median_step_ns: s.median,
            gaps: s.gaps,
            longest_step_ns: s.longest,
        }
    }
}

fn is_gap(step: i64, median: i64) -> bool {
    median > 0 && step as f64 > 1.5 * median as f64
}

/// Accumulates [`Totals`] block by block and event by event.
#[derive(Clone, Default)]
pub struct Tally {
    groups: HashMap<u16, GroupStats>,
    drops: HashMap<Option<u16>, u64>,
    events: u64,
    drop_events: u64,
}

impl Tally {
    pub fn block(&mut self, b: &SampleBlock) {
        self.groups.entry(b.group).or_default().add(b);
    }

    pub fn event(&mut self, e: &Event) {
        self.events += 1;
        if e.kind == EventKind::Drop {
            self.drop_events += 1;
            *self.drops.entry(e.group).or_default() += e.count;
        }
    }

    /// The totals for `groups` groups.
    pub fn totals(&self, groups: usize) -> Totals {
        Totals {
            groups: (0..groups)
                .map(|g| {
                    self.groups
                        .get(&(g as u16))
                        .map(GroupStats::totals)
                        .unwrap_or_default()
                })
                .collect(),
            events: self.events,
            drop_events: self.drop_events,
            dropped_by_group: self
                .drops
                .iter()
                .filter_map(|(g, n)| Some(((*g)?, *n)))
                .collect(),
            dropped_samples: self.drops.values().sum(),
        }
    }
}
