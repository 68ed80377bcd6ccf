//! Output files that never clobber: written under a temporary name beside
//! the target and renamed into place only when complete.

use anyhow::{Context, Result, bail};
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

/// A file being written; `finish` renames it into place.
pub struct OutputFile {
    path: PathBuf,
    temp: PathBuf,
    writer: Option<BufWriter<File>>,
    bytes: u64,
}

impl OutputFile {
    /// Refuse to overwrite `path` unless `force`.
    pub fn create(path: &Path, force: bool) -> Result<OutputFile> {
        if path.exists() && !force {
            bail!(
                "{} already exists; pass --force to overwrite it",
                path.display()
            );
        }
        let name = path
            .file_name()
            .with_context(|| format!("{} is not a file name", path.display()))?;
        let temp = path.with_file_name(format!(".{}.partial", name.to_string_lossy()));
        let file =
            File::create(&temp).with_context(|| format!("cannot create {}", temp.display()))?;
        Ok(OutputFile {
            path: path.to_path_buf(),
            temp,
            writer: Some(BufWriter::with_capacity(1 << 20, file)),
            bytes: 0,
        })
    }

    pub fn write_all(&mut self, data: &[u8]) -> Result<()> {
        let w = self.writer.as_mut().expect("not finished");
        w.write_all(data).with_context(|| {
            format!(
                "writing {} failed after {} bytes (partial file kept at {})",
                self.path.display(),
                self.bytes,
                self.temp.display()
            )
        })?;
        self.bytes += data.len() as u64;
        Ok(())
    }

    /// The file itself, for writers that seek (an MCAP writer goes back to
    /// fill in lengths). Bytes written through it are not counted.
    pub fn seekable(&mut self) -> &mut BufWriter<File> {
        self.writer.as_mut().expect("not finished")
    }

    /// Flush, sync and rename into place.
    pub fn finish(mut self) -> Result<u64> {
        let w = self.writer.take().expect("finish once");
        let file = w
            .into_inner()
            .map_err(|e| e.into_error())
            .with_context(|| format!("flushing {}", self.temp.display()))?;
        file.sync_all()
            .with_context(|| format!("syncing {}", self.temp.display()))?;
        std::fs::rename(&self.temp, &self.path).with_context(|| {
            format!(
                "renaming {} to {}",
                self.temp.display(),
                self.path.display()
            )
        })?;
        Ok(self.bytes)
    }
}
