//! The live status line of a run on stderr (rows per second per group,
//! drops, parse errors, reconnects), once a second while the run goes on,
//! and only when stderr is a terminal. It reads the router's counters; it
//! must not touch samples or sinks.

use crate::acquire::Stop;
use crate::pipeline::LiveStats;
use std::io::IsTerminal;
use std::sync::Arc;
use std::sync::atomic::Ordering;

/// Extra text for the line, read once a second (it must not block).
pub type Note = Arc<dyn Fn() -> Option<String> + Send + Sync>;

/// Start the line for `groups` (their names, in the pipeline's order);
/// None when stderr is not a terminal. It ends when `done` fires.
pub(super) fn start(
    groups: Vec<String>,
    stats: Arc<LiveStats>,
    note: Option<Note>,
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
            let extra = note.as_ref().and_then(|n| n()).map(|n| format!("  {n}"));
            // Parse errors and reconnects appear once there are any, so the
            // line keeps room for the note.
            let mut line = format!(
                "{:>6.1} s  {}  drops {}",
                start.elapsed().as_secs_f64(),
                rates(&groups, &stats.rows(), &mut last),
                stats.dropped_rows.load(Ordering::Relaxed),
            );
            for (what, n) in [
                ("parse errors", stats.parse_errors.load(Ordering::Relaxed)),
                ("reconnects", stats.reconnects.load(Ordering::Relaxed)),
            ] {
                if n > 0 {
                    line.push_str(&format!("  {what} {n}"));
                }
            }
            line.push_str(&extra.unwrap_or_default());
            eprint!("\r{}", fit_width(&line, WIDTH));
        }
    }))
}

/// The line's width: one line of an 80-column terminal, so `\r` redraws
/// it in place instead of wrapping.
const WIDTH: usize = 79;

/// `line` cut to `width` characters (ending in "..." when cut), or padded
/// with spaces to it so a shorter line clears the previous one.
fn fit_width(line: &str, width: usize) -> String {
    let n = line.chars().count();
    if n <= width {
        format!("{line}{}", " ".repeat(width - n))
    } else {
        let kept: String = line.chars().take(width.saturating_sub(3)).collect();
        format!("{kept}...")
    }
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
    fn the_line_fits_one_terminal_row() {
        assert_eq!(fit_width("abc", 5), "abc  ");
        assert_eq!(fit_width("abcdefgh", 6), "abc...");
        assert_eq!(fit_width("abcdef", 6), "abcdef");
        let long = "x".repeat(200);
        assert_eq!(fit_width(&long, WIDTH).chars().count(), WIDTH);
    }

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
