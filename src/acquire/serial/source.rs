//! The serial source: the thin edge between a port and the decoder.
//!
//! It owns the port (opened by a [`PortOpener`], the boundary trait, so
//! tests can hand in any `Read`), the blocking read loop on its own thread
//! with host receive timestamps, the reconnect loop after an unplug, block
//! batching, and the events (open, clock offset, parse errors, gap,
//! reconnect) that go out with the samples. Decoding is `lines`' job and
//! the offset estimate `clock`'s; this module must not write files.
//!
//! Timestamps: a row carries the device time when a time field is
//! configured, else the host receive time of the chunk that completed its
//! line (not interpolated within a chunk: rows of one chunk share a time).

use super::clock::{ClockOffset, OffsetReport};
use super::lines::{DecoderConfig, HeaderMode, LineDecoder, LineError, LineStats, Row, RowSink};
use crate::acquire::{Closed, SourceOutput, Stop, info_event};
use crate::recording::{ChannelGroup, ChannelInfo, EventKind, SampleBlock};
use crate::rig::{Channel, Origin, Rig, SourceKind, SourceSpec};
use std::io::{self, Read};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc as std_mpsc;
use std::time::{Duration, Instant};
use tokio::sync::mpsc;

/// Opens the byte stream of a device, again after it was lost.
pub trait PortOpener: Send + 'static {
    type Port: Read + Send + 'static;
    /// The port's name (its path), for messages.
    fn name(&self) -> &str;
    fn open(&mut self) -> io::Result<Self::Port>;
    /// False once the device is known to be gone (its path vanished),
    /// checked when a read times out.
    fn present(&self) -> bool {
        true
    }
}

/// A serial port by path (`/dev/ttyUSB0`, or a symlink to one).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct SerialOpener {
    pub path: String,
    pub baud: u32,
    /// How long one read waits; bounds how late a stop or a vanished path
    /// is noticed.
    pub read_timeout: Duration,
}

impl SerialOpener {
    pub fn new(path: &str, baud: u32) -> Self {
        SerialOpener {
            path: path.to_string(),
            baud,
            read_timeout: Duration::from_millis(100),
        }
    }
}

impl PortOpener for SerialOpener {
    type Port = Box<dyn serialport::SerialPort>;

    fn name(&self) -> &str {
        &self.path
    }

    fn open(&mut self) -> io::Result<Self::Port> {
        serialport::new(&self.path, self.baud)
            .timeout(self.read_timeout)
            .open()
            .map_err(io::Error::from)
    }

    fn present(&self) -> bool {
        std::path::Path::new(&self.path).exists()
    }
}

/// Batching, reporting and reconnect settings.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SourceOptions {
    /// A block goes out at this many rows...
    pub block_rows: usize,
    /// ...or when its first row is this old (host time).
    pub block_age: Duration,
    /// Parse errors are reported (aggregated) at most this often.
    pub report_every: Duration,
    pub backoff_initial: Duration,
    pub backoff_max: Duration,
    /// Clock offset: minimum of host - device over windows this long...
    pub offset_window: Duration,
    /// ...reported again when it moves by more than this.
    pub offset_threshold: Duration,
    pub chunk_bytes: usize,
    /// Chunks in flight between the reader thread and the decoder.
    pub queue_chunks: usize,
}

impl Default for SourceOptions {
    fn default() -> Self {
        SourceOptions {
            block_rows: 256,
            block_age: Duration::from_millis(50),
            report_every: Duration::from_secs(1),
            backoff_initial: Duration::from_millis(50),
            backoff_max: Duration::from_secs(2),
            offset_window: Duration::from_secs(1),
            offset_threshold: Duration::from_millis(1),
            chunk_bytes: 4096,
            queue_chunks: 64,
        }
    }
}

/// What a serial source did.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SerialStats {
    /// Line and parse-error counts (`value_errors` in `channel_names` order).
    pub lines: LineStats,
    pub channel_names: Vec<String>,
    pub reconnects: u64,
    pub rows_sent: u64,
    pub blocks_sent: u64,
    /// The last reported device clock offset (`host - device`).
    pub clock_offset_ns: Option<i64>,
}

#[derive(Debug, thiserror::Error)]
pub enum SerialError {
    #[error("source `{source_name}` ({origin}) is not a serial source")]
    NotSerial { source_name: String, origin: Origin },
    #[error("cannot open serial port {port}")]
    Open {
        port: String,
        #[source]
        source: io::Error,
    },
    #[error(transparent)]
    Layout(#[from] LineError),
    #[error("the reader thread of serial port {port} panicked")]
    ReaderPanicked { port: String },
}

/// The channels a serial (or CSV) source reads: those naming it in
/// `source`, and those naming no source that have a `field`.
pub fn serial_channels(rig: &Rig, spec: &SourceSpec) -> Vec<Channel> {
    rig.channels
        .iter()
        .filter(|c| match &c.source {
            Some(s) => *s == spec.name,
            None => c.mapping.field.is_some(),
        })
        .cloned()
        .collect()
}

/// The recording's group for these channels. Values are stored in
/// engineering units, `scale` and `offset` as applied.
pub fn channel_group(spec: &SourceSpec, channels: &[Channel]) -> ChannelGroup {
    ChannelGroup {
        name: spec.name.clone(),
        channels: channels
            .iter()
            .map(|c| ChannelInfo {
                name: c.name.clone(),
                quantity: c.quantity.clone(),
                unit: c.unit.clone(),
                scale: c.scale,
                offset: c.offset,
                description: c.description.clone(),
                labels: None,
            })
            .collect(),
    }
}

/// Read `spec`'s serial port until `stop`, sending blocks of `group`
/// through `out`. Fails only at start-up (no such port, a layout the first
/// line contradicts); afterwards losses are events and the port is
/// reopened.
pub async fn run_serial_source(
    spec: &SourceSpec,
    channels: &[Channel],
    group: u16,
    out: &mut SourceOutput,
    stop: Stop,
) -> Result<SerialStats, SerialError> {
    let SourceKind::Serial {
        port,
        baud,
        delimiter,
        header,
        time_field,
        time_unit,
    } = &spec.kind
    else {
        return Err(SerialError::NotSerial {
            source_name: spec.name.clone(),
            origin: spec.origin.clone(),
        });
    };
    let config = DecoderConfig {
        stream: port.clone(),
        origin: spec.origin.clone(),
        delimiter: *delimiter,
        header: if *header {
            HeaderMode::Present
        } else {
            HeaderMode::Absent
        },
        time_field: time_field.clone(),
        time_unit: *time_unit,
        // A headed stream starts with its header; otherwise the port may
        // open mid-line.
        resync_at_start: !*header,
    };
    let opener = SerialOpener::new(port, *baud);
    run_line_source(
        opener,
        config,
        channels,
        group,
        out,
        stop,
        SourceOptions::default(),
    )
    .await
}

/// [`run_serial_source`] over any [`PortOpener`].
pub async fn run_line_source<O: PortOpener>(
    opener: O,
    config: DecoderConfig,
    channels: &[Channel],
    group: u16,
    out: &mut SourceOutput,
    mut stop: Stop,
    options: SourceOptions,
) -> Result<SerialStats, SerialError> {
    let decoder = LineDecoder::new(config, channels)?;
    let port = opener.name().to_string();
    let (opener, opened) = tokio::task::spawn_blocking(move || {
        let mut opener = opener;
        let opened = opener.open();
        (opener, opened)
    })
    .await
    .map_err(|_| SerialError::ReaderPanicked { port: port.clone() })?;
    let device = opened.map_err(|source| SerialError::Open {
        port: port.clone(),
        source,
    })?;
    let (tx, mut rx) = mpsc::channel(options.queue_chunks.max(1));
    let (free_tx, free_rx) = std_mpsc::sync_channel(options.queue_chunks.max(1));
    let halt = Arc::new(AtomicBool::new(false));
    let reader = tokio::task::spawn_blocking({
        let halt = Arc::clone(&halt);
        move || read_port(opener, device, &tx, &free_rx, &halt, options)
    });
    let mut run = Run::new(decoder, group, port.clone(), out, free_tx, options);
    let result = run.pump(&mut rx, &mut stop).await;
    halt.store(true, Ordering::Relaxed);
    drop(rx);
    let joined = reader.await;
    let finished = match result {
        Ok(()) => run.finish().await,
        Err(e) => Err(e),
    };
    match finished {
        Err(Halt::Layout(e)) => return Err(SerialError::Layout(e)),
        Ok(()) | Err(Halt::Closed) => {}
    }
    joined.map_err(|_| SerialError::ReaderPanicked { port })?;
    Ok(run.stats())
}

/// What the reader thread reports.
#[derive(Debug)]
enum PortEvent {
    Data {
        bytes: Vec<u8>,
        t_host_ns: i64,
    },
    Lost {
        t_host_ns: i64,
        last_data_ns: i64,
        reason: String,
    },
    Back {
        t_host_ns: i64,
        attempts: u32,
        down_ns: i64,
    },
}

/// Why the decoding side stops early.
enum Halt {
    Closed,
    Layout(LineError),
}

impl From<Closed> for Halt {
    fn from(_: Closed) -> Self {
        Halt::Closed
    }
}

impl From<LineError> for Halt {
    fn from(e: LineError) -> Self {
        Halt::Layout(e)
    }
}

/// Host time, ns since the UNIX epoch.
pub fn now_ns() -> i64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| i64::try_from(d.as_nanos()).unwrap_or(i64::MAX))
}

fn ns(d: Duration) -> i64 {
    i64::try_from(d.as_nanos()).unwrap_or(i64::MAX)
}

/// The reader thread: read, and after a loss reopen with backoff, until
/// halted or the decoder is gone.
fn read_port<O: PortOpener>(
    mut opener: O,
    mut port: O::Port,
    tx: &mpsc::Sender<PortEvent>,
    free: &std_mpsc::Receiver<Vec<u8>>,
    halt: &AtomicBool,
    options: SourceOptions,
) {
    let mut last_data_ns = now_ns();
    loop {
        let Some(reason) = read_until_lost(
            &opener,
            &mut port,
            tx,
            free,
            halt,
            &mut last_data_ns,
            options.chunk_bytes,
        ) else {
            return;
        };
        drop(port);
        let lost_ns = now_ns();
        let lost = PortEvent::Lost {
            t_host_ns: lost_ns,
            last_data_ns,
            reason,
        };
        if tx.blocking_send(lost).is_err() {
            return;
        }
        let Some((reopened, attempts)) = reopen(&mut opener, halt, options) else {
            return;
        };
        port = reopened;
        let t_host_ns = now_ns();
        let back = PortEvent::Back {
            t_host_ns,
            attempts,
            down_ns: t_host_ns - lost_ns,
        };
        if tx.blocking_send(back).is_err() {
            return;
        }
        last_data_ns = t_host_ns;
    }
}

/// Read chunks until the port is lost (`Some(reason)`) or we are told to
/// stop (`None`).
fn read_until_lost<O: PortOpener>(
    opener: &O,
    port: &mut O::Port,
    tx: &mpsc::Sender<PortEvent>,
    free: &std_mpsc::Receiver<Vec<u8>>,
    halt: &AtomicBool,
    last_data_ns: &mut i64,
    chunk_bytes: usize,
) -> Option<String> {
    loop {
        if halt.load(Ordering::Relaxed) {
            return None;
        }
        let mut buf = free.try_recv().unwrap_or_default();
        buf.resize(chunk_bytes, 0);
        match port.read(&mut buf) {
            Ok(0) => return Some("end of stream".into()),
            Ok(n) => {
                let t_host_ns = now_ns();
                *last_data_ns = t_host_ns;
                buf.truncate(n);
                if tx
                    .blocking_send(PortEvent::Data {
                        bytes: buf,
                        t_host_ns,
                    })
                    .is_err()
                {
                    return None;
                }
            }
            Err(e)
                if matches!(
                    e.kind(),
                    io::ErrorKind::TimedOut | io::ErrorKind::WouldBlock
                ) =>
            {
                if !opener.present() {
                    return Some(format!("{} vanished", opener.name()));
                }
            }
            Err(e) if e.kind() == io::ErrorKind::Interrupted => {}
            Err(e) => return Some(e.to_string()),
        }
    }
}

/// Reopen with exponential backoff; `None` when halted first.
fn reopen<O: PortOpener>(
    opener: &mut O,
    halt: &AtomicBool,
    options: SourceOptions,
) -> Option<(O::Port, u32)> {
    let mut delay = options.backoff_initial;
    let mut attempts = 0u32;
    loop {
        if !sleep_unless_halted(delay, halt) {
            return None;
        }
        attempts = attempts.saturating_add(1);
        if let Ok(port) = opener.open() {
            return Some((port, attempts));
        }
        delay = (delay * 2).min(options.backoff_max);
    }
}

/// Sleep `d` in short steps; false when halted meanwhile.
fn sleep_unless_halted(d: Duration, halt: &AtomicBool) -> bool {
    let end = Instant::now() + d;
    loop {
        if halt.load(Ordering::Relaxed) {
            return false;
        }
        let left = end.saturating_duration_since(Instant::now());
        if left.is_zero() {
            return true;
        }
        std::thread::sleep(left.min(Duration::from_millis(20)));
    }
}

/// Rows into blocks; device times into the clock estimate.
struct Batch {
    block: SampleBlock,
    first_host_ns: i64,
    last_host_ns: i64,
    clock: ClockOffset,
    /// Offset reports not yet sent, with the host time they were made.
    reports: Vec<(i64, OffsetReport)>,
    rows_sent: u64,
    blocks_sent: u64,
}

impl RowSink for Batch {
    fn row(&mut self, row: Row<'_>) {
        let t_source_ns = match row.t_device_ns {
            Some(t_device_ns) => {
                if let Some(r) = self.clock.observe(row.t_host_ns, t_device_ns) {
                    self.reports.push((row.t_host_ns, r));
                }
                t_device_ns
            }
            None => row.t_host_ns,
        };
        if self.block.rows() == 0 {
            self.first_host_ns = row.t_host_ns;
        }
        self.last_host_ns = row.t_host_ns;
        self.block.push_row(t_source_ns, row.values);
    }
}

impl Batch {
    /// The filled block, replaced by an empty one that continues its
    /// sequence numbers.
    fn take(&mut self) -> Option<SampleBlock> {
        if self.block.rows() == 0 {
            return None;
        }
        let mut next = SampleBlock::new(self.block.group, self.block.next_seq(), 0);
        next.t_source_ns.reserve(self.block.t_source_ns.capacity());
        next.values.reserve(self.block.values.capacity());
        let mut block = std::mem::replace(&mut self.block, next);
        block.t_host_ns = self.last_host_ns;
        self.rows_sent += block.rows() as u64;
        self.blocks_sent += 1;
        Some(block)
    }
}

/// The decoding side of one source.
struct Run<'a> {
    decoder: LineDecoder,
    batch: Batch,
    group: u16,
    port: String,
    out: &'a mut SourceOutput,
    free: std_mpsc::SyncSender<Vec<u8>>,
    options: SourceOptions,
    /// Counts as of the last ParseError event.
    reported: LineStats,
    last_report_ns: i64,
    reconnects: u64,
}

impl<'a> Run<'a> {
    fn new(
        decoder: LineDecoder,
        group: u16,
        port: String,
        out: &'a mut SourceOutput,
        free: std_mpsc::SyncSender<Vec<u8>>,
        options: SourceOptions,
    ) -> Self {
        let reported = decoder.stats().clone();
        Run {
            decoder,
            batch: Batch {
                block: SampleBlock::new(group, 0, 0),
                first_host_ns: 0,
                last_host_ns: 0,
                clock: ClockOffset::new(ns(options.offset_window), ns(options.offset_threshold)),
                reports: Vec::new(),
                rows_sent: 0,
                blocks_sent: 0,
            },
            group,
            port,
            out,
            free,
            options,
            reported,
            last_report_ns: now_ns(),
            reconnects: 0,
        }
    }

    async fn pump(
        &mut self,
        rx: &mut mpsc::Receiver<PortEvent>,
        stop: &mut Stop,
    ) -> Result<(), Halt> {
        let opened = format!("serial port {} opened", self.port);
        self.info(now_ns(), EventKind::Info, 0, opened).await?;
        let mut tick = tokio::time::interval(self.options.block_age);
        tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
        loop {
            tokio::select! {
                biased;
                _ = stop.stopped() => return Ok(()),
                event = rx.recv() => match event {
                    Some(event) => self.handle(event).await?,
                    None => return Ok(()),
                },
                _ = tick.tick() => self.on_tick(now_ns()).await?,
            }
        }
    }

    async fn handle(&mut self, event: PortEvent) -> Result<(), Halt> {
        match event {
            PortEvent::Data { bytes, t_host_ns } => {
                self.decoder.feed(&bytes, t_host_ns, &mut self.batch)?;
                // The reader allocates when no buffer comes back.
                let _ = self.free.try_send(bytes);
                self.send_offset_reports().await?;
                let full = self.batch.block.rows() >= self.options.block_rows;
                if full || self.block_is_old(t_host_ns) {
                    self.flush_block().await?;
                }
                self.maybe_report_errors(t_host_ns, false).await
            }
            PortEvent::Lost {
                t_host_ns,
                last_data_ns,
                reason,
            } => {
                self.flush_block().await?;
                self.decoder.discard_partial(true);
                self.maybe_report_errors(t_host_ns, true).await?;
                let message = format!(
                    "serial port {} lost at {t_host_ns} ns ({reason}); last data at {last_data_ns} ns",
                    self.port
                );
                self.info(last_data_ns, EventKind::Gap, 0, message).await
            }
            PortEvent::Back {
                t_host_ns,
                attempts,
                down_ns,
            } => {
                self.reconnects += 1;
                let message = format!(
                    "serial port {} reopened after {:.0} ms ({attempts} attempts)",
                    self.port,
                    down_ns as f64 / 1e6
                );
                self.info(
                    t_host_ns,
                    EventKind::Reconnect,
                    u64::from(attempts),
                    message,
                )
                .await
            }
        }
    }

    async fn on_tick(&mut self, now: i64) -> Result<(), Halt> {
        if self.block_is_old(now) {
            self.flush_block().await?;
        }
        self.maybe_report_errors(now, false).await
    }

    /// Stop: send what is left. An unterminated line is dropped (counted).
    async fn finish(&mut self) -> Result<(), Halt> {
        self.flush_block().await?;
        self.decoder.discard_partial(false);
        self.maybe_report_errors(now_ns(), true).await?;
        self.out.finish().await?;
        Ok(())
    }

    fn stats(&self) -> SerialStats {
        SerialStats {
            lines: self.decoder.stats().clone(),
            channel_names: self.decoder.channel_names().map(str::to_string).collect(),
            reconnects: self.reconnects,
            rows_sent: self.batch.rows_sent,
            blocks_sent: self.batch.blocks_sent,
            clock_offset_ns: self.batch.clock.offset_ns(),
        }
    }

    fn block_is_old(&self, now: i64) -> bool {
        self.batch.block.rows() > 0
            && now.saturating_sub(self.batch.first_host_ns) >= ns(self.options.block_age)
    }

    async fn flush_block(&mut self) -> Result<(), Halt> {
        if let Some(block) = self.batch.take() {
            self.out.block(block).await?;
        }
        Ok(())
    }

    async fn send_offset_reports(&mut self) -> Result<(), Halt> {
        for (t_host_ns, r) in std::mem::take(&mut self.batch.reports) {
            let message = match r.drift_ns {
                None => format!(
                    "clock_offset_ns={} (host - device, minimum over {:?}) on {}",
                    r.offset_ns, self.options.offset_window, self.port
                ),
                Some(d) => format!(
                    "clock_offset_ns={} (drifted by {d} ns) on {}",
                    r.offset_ns, self.port
                ),
            };
            self.info(t_host_ns, EventKind::Info, 0, message).await?;
        }
        Ok(())
    }

    /// A ParseError event with the counts since the last one, at most once
    /// per `report_every` unless `now_or_never` (a gap, the stop).
    async fn maybe_report_errors(&mut self, now: i64, now_or_never: bool) -> Result<(), Halt> {
        if !now_or_never && now.saturating_sub(self.last_report_ns) < ns(self.options.report_every)
        {
            return Ok(());
        }
        self.last_report_ns = now;
        let (s, r) = (self.decoder.stats(), &self.reported);
        let count = s.error_lines() - r.error_lines();
        if count == 0 {
            return Ok(());
        }
        let per_channel: Vec<String> = self
            .decoder
            .channel_names()
            .zip(s.value_errors.iter().zip(&r.value_errors))
            .filter(|(_, (now, before))| now > before)
            .map(|(name, (now, before))| format!("{name} {}", now - before))
            .collect();
        let message = format!(
            "{count} lines skipped on {}: field count {}, not UTF-8 {}, too long {}, bad time {}, \
             bad values {} ({})",
            self.port,
            s.bad_field_count - r.bad_field_count,
            s.bad_utf8 - r.bad_utf8,
            s.too_long - r.too_long,
            s.bad_time - r.bad_time,
            s.lines_with_value_errors - r.lines_with_value_errors,
            per_channel.join(", "),
        );
        self.reported = s.clone();
        self.info(now, EventKind::ParseError, count, message).await
    }

    async fn info(
        &mut self,
        t_ns: i64,
        kind: EventKind,
        count: u64,
        message: String,
    ) -> Result<(), Halt> {
        let event = info_event(t_ns, Some(self.group), kind, count, message);
        Ok(self.out.event(event).await?)
    }
}

#[cfg(test)]
#[path = "source_tests.rs"]
mod tests;
