//! The outermost layer: a recording on disk. [`create_recording`] refuses to
//! overwrite an existing file unless forced, writes to a hidden partial file
//! in the same directory (`.run.mcap.partial` for `run.mcap`) and renames it
//! into place only when [`RecordingFile::finish`] succeeds. On any failure,
//! a full disk included, the error names the file and how much was written,
//! and the partial file is left for `rigscope recover`.

use std::fs::{self, File, OpenOptions};
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use super::error::RecordingError;
use super::mcap_write::{RecordingMeta, RecordingOptions, RecordingWriter, WriteStats};
use super::sample::{ChannelGroup, Event, SampleBlock};
use super::sink::Sink;

/// The hidden name a recording is written under until it is finished.
pub fn partial_path(path: &Path) -> PathBuf {
    let name = path.file_name().map_or_else(
        || "recording.mcap".into(),
        |n| n.to_string_lossy().into_owned(),
    );
    path.with_file_name(format!(".{name}.partial"))
}

/// A recording being written to disk.
pub struct RecordingFile {
    writer: RecordingWriter<BufWriter<File>>,
    path: PathBuf,
    partial: PathBuf,
    force: bool,
}

/// A recording that was finished and renamed into place.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct FinishedFile {
    pub path: PathBuf,
    pub stats: WriteStats,
}

fn io_error(path: &Path) -> impl FnOnce(std::io::Error) -> RecordingError + '_ {
    move |source| RecordingError::Io {
        path: path.to_path_buf(),
        source,
    }
}

/// Creates `path` (via its partial file). Without `force`, an existing
/// `path` or a partial file left by an earlier run (which may hold data to
/// recover) is an error.
pub fn create_recording(
    path: &Path,
    force: bool,
    groups: &[ChannelGroup],
    meta: &RecordingMeta,
    options: RecordingOptions,
) -> Result<RecordingFile, RecordingError> {
    // Even with --force: a directory is never replaced by a recording, and
    // finding that out at the rename would cost the whole run.
    if path.is_dir() {
        return Err(RecordingError::IsDirectory {
            path: path.to_path_buf(),
        });
    }
    if !force && path.exists() {
        return Err(RecordingError::Exists {
            path: path.to_path_buf(),
        });
    }
    let partial = partial_path(path);
    let mut open = OpenOptions::new();
    open.write(true);
    if force {
        open.create(true).truncate(true);
    } else {
        open.create_new(true);
    }
    let file = open.open(&partial).map_err(|e| {
        if e.kind() == std::io::ErrorKind::AlreadyExists {
            RecordingError::Exists {
                path: partial.clone(),
            }
        } else {
            io_error(&partial)(e)
        }
    })?;
    let out = BufWriter::with_capacity(1 << 20, file);
    let writer =
        RecordingWriter::new(out, groups, meta, options).map_err(|e| RecordingError::File {
            path: partial.clone(),
            bytes_written: 0,
            samples_written: 0,
            source: Box::new(e),
        })?;
    Ok(RecordingFile {
        writer,
        path: path.to_path_buf(),
        partial,
        force,
    })
}

impl RecordingFile {
    pub fn path(&self) -> &Path {
        &self.path
    }

    pub fn partial_path(&self) -> &Path {
        &self.partial
    }

    pub fn stats(&self) -> WriteStats {
        self.writer.stats()
    }

    fn wrap(&self, e: RecordingError) -> RecordingError {
        let stats = self.writer.stats();
        RecordingError::File {
            path: self.partial.clone(),
            bytes_written: stats.bytes,
            samples_written: stats.samples_written,
            source: Box::new(e),
        }
    }

    /// See [`RecordingWriter::close_chunk`].
    pub fn close_chunk(&mut self) -> Result<(), RecordingError> {
        self.writer.close_chunk().map_err(|e| self.wrap(e))
    }

    /// See [`RecordingWriter::write_metadata`].
    pub fn write_metadata(
        &mut self,
        name: &str,
        metadata: std::collections::BTreeMap<String, String>,
    ) -> Result<(), RecordingError> {
        self.writer
            .write_metadata(name, metadata)
            .map_err(|e| self.wrap(e))
    }

    /// Finishes the file, syncs it to disk and renames it into place.
    pub fn finish(self) -> Result<FinishedFile, RecordingError> {
        let before = self.writer.stats();
        let wrap = |e: RecordingError, stats: WriteStats| RecordingError::File {
            path: self.partial.clone(),
            bytes_written: stats.bytes,
            samples_written: stats.samples_written,
            source: Box::new(e),
        };
        let (out, stats) = self
            .writer
            .finish_with_stats()
            .map_err(|e| wrap(e, before))?;
        let file = out
            .into_inner()
            .map_err(|e| wrap(io_error(&self.partial)(e.into_error()), stats))?;
        file.sync_all()
            .map_err(|e| wrap(io_error(&self.partial)(e), stats))?;
        // Checked again: the path may have appeared while we recorded.
        if !self.force && self.path.exists() {
            return Err(RecordingError::Exists { path: self.path });
        }
        fs::rename(&self.partial, &self.path).map_err(|source| RecordingError::Rename {
            partial: self.partial.clone(),
            path: self.path.clone(),
            source,
        })?;
        Ok(FinishedFile {
            path: self.path,
            stats,
        })
    }
}

impl Sink for RecordingFile {
    type Error = RecordingError;

    fn write_block(&mut self, block: &SampleBlock) -> Result<(), RecordingError> {
        self.writer.write_block(block).map_err(|e| self.wrap(e))
    }

    fn write_event(&mut self, event: &Event) -> Result<(), RecordingError> {
        self.writer.write_event(event).map_err(|e| self.wrap(e))
    }

    fn finish(self: Box<Self>) -> Result<String, RecordingError> {
        let done = RecordingFile::finish(*self)?;
        let s = done.stats;
        Ok(format!(
            "wrote recording {}: {} rows, {} samples, {} events, {} bytes",
            done.path.display(),
            s.rows_written,
            s.samples_written,
            s.events,
            s.bytes
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::recording::mcap_read::read_recording;
    use crate::recording::testutil;

    /// A fresh directory under the system temp dir, removed on drop.
    struct TempDir(PathBuf);

    impl TempDir {
        fn new(tag: &str) -> Self {
            let nanos = std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map_or(0, |d| d.as_nanos());
            let dir =
                std::env::temp_dir().join(format!("rigscope-{tag}-{}-{nanos}", std::process::id()));
            fs::create_dir_all(&dir).unwrap();
            TempDir(dir)
        }
    }

    impl Drop for TempDir {
        fn drop(&mut self) {
            let _ = fs::remove_dir_all(&self.0);
        }
    }

    fn record(path: &Path, force: bool) -> Result<FinishedFile, RecordingError> {
        let options = RecordingOptions::default();
        let mut f = create_recording(path, force, &testutil::groups(), &testutil::meta(), options)?;
        for b in testutil::sim_blocks(0.1, 10, 0) {
            f.write_block(&b)?;
        }
        assert!(f.partial_path().exists());
        assert!(!path.exists() || force);
        f.finish()
    }

    #[test]
    fn finish_renames_and_existing_files_need_force() {
        let dir = TempDir::new("file");
        let path = dir.0.join("run.mcap");
        let done = record(&path, false).unwrap();
        assert_eq!(done.stats.rows_written, 100);
        assert!(!partial_path(&path).exists());
        let bytes = fs::read(&path).unwrap();
        assert_eq!(bytes.len() as u64, done.stats.bytes);
        assert_eq!(read_recording(&bytes).unwrap().blocks.len(), 10);

        let err = record(&path, false).unwrap_err();
        assert!(
            matches!(&err, RecordingError::Exists { path: p } if p == &path),
            "{err}"
        );
        assert_eq!(fs::read(&path).unwrap(), bytes, "refused, so untouched");
        record(&path, true).unwrap();
    }

    #[test]
    fn leftover_partial_file_is_not_clobbered() {
        let dir = TempDir::new("partial");
        let path = dir.0.join("crash.mcap");
        fs::write(partial_path(&path), b"data from a crashed run").unwrap();
        let err = record(&path, false).unwrap_err();
        assert!(matches!(err, RecordingError::Exists { .. }), "{err}");
        assert_eq!(
            fs::read(partial_path(&path)).unwrap(),
            b"data from a crashed run"
        );
    }

    #[test]
    fn write_errors_name_the_file_and_what_was_written() {
        let e = RecordingError::File {
            path: "/data/.run.mcap.partial".into(),
            bytes_written: 4096,
            samples_written: 300,
            source: Box::new(RecordingError::Write(std::io::Error::from_raw_os_error(28))),
        };
        let text = e.to_string();
        assert!(text.contains("/data/.run.mcap.partial"), "{text}");
        assert!(text.contains("4096 bytes and 300 samples"), "{text}");
        // ENOSPC's OS message comes through.
        assert!(text.contains("os error 28"), "{text}");
        assert_eq!(
            partial_path(Path::new("/a/b.mcap")),
            Path::new("/a/.b.mcap.partial")
        );
    }
}
