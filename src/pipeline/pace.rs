//! Pacing by source time: the one stop-aware wait every paced source uses
//! (simulated rig, WAV, CSV, replay), so a stop during a long wait (a gap
//! in a recording, a slow rate) ends it at once instead of after the wait.
//! It owns the clock arithmetic only; it must not read or send samples.

use crate::acquire::Stop;
use std::time::Duration;
use tokio::time::Instant;

/// Source time mapped onto the host clock: source time `origin_ns` is the
/// moment the pace was made, and `speed` seconds of source time pass per
/// second.
#[derive(Clone, Copy, Debug)]
pub struct Pace {
    start: Instant,
    origin_ns: Option<i64>,
    speed: f64,
}

impl Pace {
    /// `speed` times real time (must be > 0); the first [`origin`] or
    /// [`until`] fixes which source time is now.
    ///
    /// [`origin`]: Self::origin
    /// [`until`]: Self::until
    pub fn new(speed: f64) -> Pace {
        Pace {
            start: Instant::now(),
            origin_ns: None,
            speed,
        }
    }

    /// Source time `origin_ns` is the start, unless already fixed.
    pub fn origin(&mut self, origin_ns: i64) -> &mut Pace {
        self.origin_ns.get_or_insert(origin_ns);
        self
    }

    /// Wait until source time `t_ns` is due; false when `stop` fired
    /// first (or had fired already).
    pub async fn until(&mut self, t_ns: i64, stop: &mut Stop) -> bool {
        let origin = *self.origin_ns.get_or_insert(t_ns);
        let due_s = t_ns.saturating_sub(origin).max(0) as f64 / 1e9 / self.speed;
        // A due time past any run (or not a number) waits for the stop.
        let far = Duration::from_secs(u64::from(u32::MAX));
        let due = Duration::try_from_secs_f64(due_s).map_or(far, |d| d.min(far));
        wait_until(self.start + due, stop).await
    }
}

/// Sleep until `deadline` unless `stop` fires first; false when stopped.
pub async fn wait_until(deadline: Instant, stop: &mut Stop) -> bool {
    if stop.is_stopped() {
        return false;
    }
    tokio::select! {
        biased;
        () = stop.stopped() => false,
        () = tokio::time::sleep_until(deadline) => !stop.is_stopped(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[tokio::test]
    async fn a_stop_ends_a_long_wait() {
        let (tx, mut stop) = Stop::new();
        let mut pace = Pace::new(1.0);
        assert!(
            pace.until(0, &mut stop).await,
            "source time 0 is due at once"
        );
        let waiter = tokio::spawn(async move {
            // A day of source time: only the stop can end this.
            pace.until(86_400_000_000_000, &mut stop).await
        });
        tx.send(true).unwrap();
        // A guard against a hang, not a speed check.
        let stopped = tokio::time::timeout(Duration::from_secs(60), waiter).await;
        assert!(!stopped.expect("the stop did not end the wait").unwrap());
    }
}
