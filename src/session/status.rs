//! The live status line of a run on stderr (rows per second per group,
//! drops, parse errors, reconnects), once a second while the run goes on,
//! and only when stderr is a terminal. It reads the router's counters; it
//! must not touch samples or sinks.

use crate::acquire::Stop;
use crate::pipeline::LiveStats;
use std::io::IsTerminal;
use std::sync::Arc;
use std::sync::atomic::Ordering;

/// Start the line for `groups` (their names, in the pipeline's order);
/// None when stderr is not a terminal. It ends when `done` fires.
pub(super) fn start(
    groups: Vec<String>,
    stats: Arc<LiveStats>,
    mut done: Stop,
) -> Option<tokio::task::JoinHandle<()>> {
    if !std::io::stderr().is_terminal() {
        return None;
    }
    Some(tokio::spawn(async move {
        let start = tokio::time::Instant::now();
        let mut last = vec![0u64; groups.len()];
        let mut tick = tokio::time::interval(std::time::Duration::from_secs(1));
        loop {
            tokio::select! {
                _ = tick.tick() => {}
                _ = done.stopped() => break,
            }
            eprint!(
                "\r{:>6.1} s  {}  drops {}  parse errors {}  reconnects {}   ",
                start.elapsed().as_secs_f64(),
                rates(&groups, &stats.rows(), &mut last),
                stats.dropped_rows.load(Ordering::Relaxed),
                stats.parse_errors.load(Ordering::Relaxed),
                stats.reconnects.load(Ordering::Relaxed)
            );
        }
    }))
}

/// "name N rows/s (total)" per group, since the `last` totals (updated).
fn rates(groups: &[String], rows: &[u64], last: &mut [u64]) -> String {
    let rates: Vec<String> = groups
        .iter()
        .enumerate()
        .map(|(g, name)| {
            let n = rows.get(g).copied().unwrap_or(0);
            let rate = n - last.get(g).copied().unwrap_or(0);
            if let Some(l) = last.get_mut(g) {
                *l = n;
            }
            format!("{name} {rate} rows/s ({n})")
        })
        .collect();
    rates.join(", ")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rates_are_per_second_since_the_last_line() {
        let groups = vec!["a".to_string(), "b".to_string()];
        let mut last = vec![0, 0];
        assert_eq!(
            rates(&groups, &[10, 4], &mut last),
            "a 10 rows/s (10), b 4 rows/s (4)"
        );
        assert_eq!(
            rates(&groups, &[25, 4], &mut last),
            "a 15 rows/s (25), b 0 rows/s (4)"
        );
    }
}
