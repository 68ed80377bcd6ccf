//! One group's blocks in a time slice of a recording, the slice in seconds
//! from the group's first sample (`--from-s`/`--to-s`). They are read
//! through the chunk index: only the chunks that can hold the slice are
//! decoded, so memory is bounded by the slice and the group, not by the
//! file. This module owns the seconds-to-window step; which chunks can
//! hold a window is the reader's (`stream`).

use std::io::{Read, Seek};

use super::error::RecordingError;
use super::sample::SampleBlock;
use super::stream::{Item, RecordingReader, Window};

/// A slice, seconds from a group's first sample; `None`: from the start,
/// to the end.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Slice {
    pub from_s: Option<f64>,
    pub to_s: Option<f64>,
}

impl Slice {
    /// Source-time bounds of the slice for a group starting at `t0_ns`,
    /// as the fits and analyses cut it (`t0 + (s * 1e9) as i64`).
    pub fn window(&self, t0_ns: i64) -> Window {
        let at = |s: f64| t0_ns + (s * 1e9) as i64;
        Window {
            from_ns: self.from_s.map(at),
            to_ns: self.to_s.map(at),
        }
    }
}

/// What [`RecordingReader::read_group_slice`] read.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct GroupSlice {
    /// The group's first sample in the whole recording, which the slice
    /// counts from (`None`: the group holds no samples).
    pub t0_ns: Option<i64>,
    /// The group's blocks that can hold samples of the slice, whole and
    /// in time order (cutting them to the slice is the caller's).
    pub blocks: Vec<SampleBlock>,
    /// Chunks decoded for them (finding the first sample decodes one more).
    pub chunks_read: usize,
}

impl<R: Read + Seek> RecordingReader<R> {
    /// The blocks of `group` that can hold `slice`, read chunk by chunk
    /// through the index.
    pub fn read_group_slice(
        mut self,
        group: u16,
        slice: Slice,
    ) -> Result<GroupSlice, RecordingError> {
        let Some(t0) = self.first_sample_ns(Some(group))? else {
            return Ok(GroupSlice::default());
        };
        let mut items = self.read(slice.window(t0));
        let mut blocks = Vec::new();
        for item in items.by_ref() {
            if let Item::Block(b) = item?
                && b.group == group
            {
                blocks.push(b);
            }
        }
        Ok(GroupSlice {
            t0_ns: Some(t0),
            blocks,
            chunks_read: items.chunks_read(),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::recording::testutil;
    use std::io::Cursor;

    /// 60 s at 1 kHz in 10-row blocks: 100 ms chunks, hundreds of them.
    fn minute() -> (Vec<u8>, Vec<SampleBlock>) {
        let blocks = testutil::sim_blocks(60.0, 10, 1_000_000_000);
        let bytes = testutil::write(&blocks, &[], Default::default());
        (bytes, blocks)
    }

    /// Before, `identify --modal --from-s 30 --to-s 31` read the whole
    /// file into memory (`read_all`: every chunk, here over 500) to keep
    /// one second of it; the slice decodes only the chunks around it.
    #[test]
    fn a_slice_decodes_only_the_chunks_it_overlaps() {
        let (bytes, all) = minute();
        let reader = RecordingReader::open(Cursor::new(bytes)).unwrap();
        let chunks = reader.index().chunks.len();
        assert!(chunks > 500, "{chunks} chunks");
        let slice = Slice {
            from_s: Some(30.0),
            to_s: Some(31.0),
        };
        let got = reader.read_group_slice(0, slice).unwrap();
        assert_eq!(got.t0_ns, Some(1_000_000_000));
        // One second is ten 100 ms chunks, and one on either side at most.
        assert!(got.chunks_read <= 12, "read {} chunks", got.chunks_read);
        // Every block with a sample in [31 s, 32 s) of source time came,
        // in order, and few others.
        let (lo, hi) = (31_000_000_000, 32_000_000_000);
        let want: Vec<&SampleBlock> = all
            .iter()
            .filter(|b| b.t_source_ns.iter().any(|t| (lo..hi).contains(t)))
            .collect();
        for b in &want {
            assert!(
                got.blocks.contains(b),
                "block at {} missing",
                b.t_source_ns[0]
            );
        }
        assert!(got.blocks.len() <= want.len() + 30, "{}", got.blocks.len());
        assert!(
            got.blocks
                .windows(2)
                .all(|w| w[0].t_source_ns[0] < w[1].t_source_ns[0])
        );
    }

    #[test]
    fn no_slice_reads_the_whole_group_and_an_empty_group_nothing() {
        let (bytes, all) = minute();
        let got = RecordingReader::open(Cursor::new(bytes.clone()))
            .unwrap()
            .read_group_slice(0, Slice::default())
            .unwrap();
        assert_eq!(got.blocks, all);
        let none = RecordingReader::open(Cursor::new(bytes))
            .unwrap()
            .read_group_slice(1, Slice::default())
            .unwrap();
        assert_eq!(none, GroupSlice::default());
    }
}
