//! The device-to-host clock offset of a source with its own timestamps.
//!
//! Pure: fed (host receive time, device time) pairs, it answers with the
//! offset `host - device` to report. Every sample reaches the host some
//! latency after the device stamped it, so `host - device` is the true
//! offset plus a latency >= 0; its minimum over a window is the tightest
//! estimate, biased late by the smallest latency seen. Windows tumble (one
//! minimum per window), which needs no buffer.

/// Minimum of `host - device` per window; reports the first estimate and
/// every later one that moved by more than the threshold.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ClockOffset {
    window_ns: i64,
    threshold_ns: i64,
    window_start_ns: Option<i64>,
    window_min_ns: i64,
    reported_ns: Option<i64>,
}

/// A new offset estimate worth recording.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct OffsetReport {
    /// `host - device`, ns: add it to a device time to get host time.
    pub offset_ns: i64,
    /// The change since the last report (`None` for the first).
    pub drift_ns: Option<i64>,
}

impl ClockOffset {
    /// Windows of `window_ns` host time; report changes over `threshold_ns`.
    pub fn new(window_ns: i64, threshold_ns: i64) -> Self {
        ClockOffset {
            window_ns,
            threshold_ns,
            window_start_ns: None,
            window_min_ns: i64::MAX,
            reported_ns: None,
        }
    }

    /// The last reported offset.
    pub fn offset_ns(&self) -> Option<i64> {
        self.reported_ns
    }

    /// One sample; `Some` when a window closes with a reportable estimate.
    pub fn observe(&mut self, t_host_ns: i64, t_device_ns: i64) -> Option<OffsetReport> {
        let start = *self.window_start_ns.get_or_insert(t_host_ns);
        self.window_min_ns = self
            .window_min_ns
            .min(t_host_ns.saturating_sub(t_device_ns));
        if t_host_ns.saturating_sub(start) < self.window_ns {
            return None;
        }
        let estimate = self.window_min_ns;
        self.window_start_ns = None;
        self.window_min_ns = i64::MAX;
        let drift_ns = self.reported_ns.map(|r| estimate - r);
        if drift_ns.is_some_and(|d| d.abs() <= self.threshold_ns) {
            return None;
        }
        self.reported_ns = Some(estimate);
        Some(OffsetReport {
            offset_ns: estimate,
            drift_ns,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn minimum_over_the_window_bounds_the_latency() {
        let mut c = ClockOffset::new(1000, 10);
        // True offset 500; latencies 7, 3, 9; the window closes at host 1000.
        assert_eq!(c.observe(0, -507), None);
        assert_eq!(c.observe(400, -103), None);
        let r = c.observe(1000, 491).unwrap();
        assert_eq!(r.offset_ns, 503);
        assert_eq!(r.drift_ns, None);
        // Next window: within the threshold, nothing to report.
        c.observe(1100, 1100 - 505);
        assert_eq!(c.observe(2100, 2100 - 510), None);
        // A drift of 50 is reported with its size.
        c.observe(2200, 2200 - 560);
        let r = c.observe(3200, 3200 - 553).unwrap();
        assert_eq!((r.offset_ns, r.drift_ns), (553, Some(50)));
        assert_eq!(c.offset_ns(), Some(553));
    }
}
