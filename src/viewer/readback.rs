//! Test helper: read what the sink sent back out of rerun's own messages
//! (the memory sink's, or an `.rrd` file decoded with `re_log_encoding`),
//! into plain maps the tests can compare with what went in.

use super::layout::TIME;
use rerun::archetypes::{LineStrips2D, Scalars, SeriesLines, TextLog};
use rerun::log::{Chunk, LogMsg};
use rerun::{StoreKind, TimelineName};
use std::collections::BTreeMap;

#[derive(Debug, Default)]
pub struct Readback {
    /// Per entity: (time, value) of every scalar on the `time` timeline.
    pub series: BTreeMap<String, Vec<(i64, f64)>>,
    /// Per entity: its static series name.
    pub names: BTreeMap<String, String>,
    /// Events log lines: (time, text).
    pub texts: Vec<(i64, String)>,
    /// Per plot (`spectra/<ch>`, `frf/<ch>`): how many were logged.
    pub spectra: BTreeMap<String, usize>,
    /// Timelines seen on data chunks.
    pub timelines: Vec<String>,
    pub blueprint_chunks: usize,
}

impl Readback {
    pub fn from_msgs(msgs: impl IntoIterator<Item = LogMsg>) -> Self {
        let mut r = Readback::default();
        for msg in msgs {
            let LogMsg::ArrowMsg(store, arrow) = msg else {
                continue;
            };
            if store.kind() == StoreKind::Blueprint {
                r.blueprint_chunks += 1;
                continue;
            }
            let chunk = Chunk::from_arrow_msg(&arrow).expect("chunk from arrow");
            r.add(&chunk);
        }
        for s in r.series.values_mut() {
            s.sort_by_key(|p| p.0);
        }
        r.texts.sort_by_key(|p| p.0);
        r
    }

    pub fn from_rrd(path: &std::path::Path) -> Self {
        let file = std::fs::File::open(path).expect("open rrd");
        let decoder = rerun::external::re_log_encoding::DecoderApp::decode_lazy(
            std::io::BufReader::new(file),
        );
        Self::from_msgs(decoder.map(|m| m.expect("decode rrd message")))
    }

    fn add(&mut self, chunk: &Chunk) {
        let entity = chunk.entity_path().to_string();
        for name in chunk.timelines().keys() {
            if !self.timelines.contains(&name.to_string()) {
                self.timelines.push(name.to_string());
            }
        }
        let times: Vec<i64> = chunk
            .timelines()
            .get(&TimelineName::from(TIME))
            .map(|c| c.times_raw().to_vec())
            .unwrap_or_default();
        let scalars = Scalars::descriptor_scalars().component;
        for (row, values) in chunk.iter_slices::<f64>(scalars).enumerate() {
            let t = times.get(row).copied().unwrap_or(i64::MIN);
            let s = self.series.entry(entity.clone()).or_default();
            s.extend(values.iter().map(|&v| (t, v)));
        }
        for names in chunk.iter_slices::<String>(SeriesLines::descriptor_names().component) {
            if let Some(n) = names.first() {
                self.names.insert(entity.clone(), n.to_string());
            }
        }
        let texts = chunk.iter_slices::<String>(TextLog::descriptor_text().component);
        for (row, text) in texts.enumerate() {
            let t = times.get(row).copied().unwrap_or(i64::MIN);
            self.texts.extend(text.iter().map(|s| (t, s.to_string())));
        }
        if chunk
            .components()
            .contains_component(LineStrips2D::descriptor_strips().component)
        {
            let plot = entity.strip_suffix("/lines").unwrap_or(&entity).to_string();
            *self.spectra.entry(plot).or_default() += chunk.num_rows();
        }
    }
}
