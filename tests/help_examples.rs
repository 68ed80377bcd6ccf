//! Every example in every `--help` page runs as printed.
//!
//! The examples are read from the real binary's help output at 80 columns
//! (a line wrapped by clap in the middle of a command fails the layout
//! check), then run in order through `bash` in a scratch directory holding
//! copies of the repository's `rigs/` and `recordings/`, with `rigscope` on
//! PATH and no Rerun viewer (so `--viewer spawn` saves an `.rrd`). Examples
//! of one page may use what an earlier one wrote. Two adjustments only:
//! the commands that run at real time (`demo`, `record`) get a short
//! `--duration-s`, and an example whose comment says `# needs ...` (a board
//! on a serial port, a CAN bus) is only parsed, by running it with `--help`
//! appended, which fails on an unknown flag or a bad value before the help.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

const BIN: &str = env!("CARGO_BIN_EXE_rigscope");
/// Help is checked at this width: a common terminal.
const COLUMNS: usize = 80;
/// Seconds of data a real-time example records.
const LIVE_DURATION_S: &str = "2";
/// A guard against a hang, not a speed assertion.
const TIMEOUT: Duration = Duration::from_secs(600);

/// One example as printed, its continuation lines joined.
#[derive(Debug)]
struct Example {
    printed: String,
    command: String,
    /// The `# needs ...` comment: parsed only.
    needs: Option<String>,
}

fn help(page: &[&str]) -> String {
    let out = Command::new(BIN)
        .args(page)
        .arg("--help")
        .env("COLUMNS", COLUMNS.to_string())
        .env("LINES", "50")
        .output()
        .expect("run rigscope --help");
    assert!(out.status.success(), "{page:?} --help failed");
    String::from_utf8(out.stdout).expect("help is UTF-8")
}

/// The subcommands `rigscope --help` lists.
fn subcommands() -> Vec<String> {
    let text = help(&[]);
    let list = text
        .split("Commands:\n")
        .nth(1)
        .expect("a Commands: section");
    list.lines()
        .take_while(|l| !l.trim().is_empty())
        // Clap indents a wrapped description further: not a name.
        .filter_map(|l| l.strip_prefix("  ").filter(|r| !r.starts_with(' ')))
        .filter_map(|l| l.split_whitespace().next())
        .filter(|name| !name.starts_with('-') && *name != "help")
        .map(str::to_string)
        .collect()
}

/// The lines after `Examples:` up to the first blank line, checked for
/// layout: each starts a command (`  rigscope `) or continues one that
/// ends in `\`, and none is wider than the terminal.
fn examples(page: &str, text: &str) -> Vec<Example> {
    let block = text
        .split("\nExamples:\n")
        .nth(1)
        .unwrap_or_else(|| panic!("`{page} --help` has no Examples: section"));
    let mut found: Vec<Example> = Vec::new();
    let mut continues = false;
    for line in block.lines().take_while(|l| !l.trim().is_empty()) {
        assert!(
            line.chars().count() <= COLUMNS,
            "`{page} --help`: example line wider than {COLUMNS} columns: {line:?}"
        );
        // A comment line between examples says what the next one does.
        if !continues && line.starts_with("  # ") {
            continue;
        }
        let (code, comment) = split_comment(line);
        if continues {
            let last = found.last_mut().expect("a command to continue");
            last.printed.push('\n');
            last.printed.push_str(line);
            last.command.push(' ');
            last.command
                .push_str(code.trim().trim_end_matches('\\').trim());
            last.needs = last.needs.take().or(needs(comment));
        } else {
            assert!(
                line.starts_with("  rigscope "),
                "`{page} --help`: an example line that neither starts a command nor \
                 continues one (wrapped by clap?): {line:?}"
            );
            found.push(Example {
                printed: line.to_string(),
                command: code.trim().trim_end_matches('\\').trim().to_string(),
                needs: needs(comment),
            });
        }
        continues = code.trim_end().ends_with('\\');
    }
    assert!(!continues, "`{page} --help`: the last example ends in `\\`");
    found
}

/// Split a line at a shell comment (` #` after the command).
fn split_comment(line: &str) -> (&str, &str) {
    match line.find(" # ") {
        Some(at) => (&line[..at], &line[at + 3..]),
        None => (line, ""),
    }
}

fn needs(comment: &str) -> Option<String> {
    let comment = comment.trim();
    comment.starts_with("needs").then(|| comment.to_string())
}

/// The command as run: real-time commands get a short duration.
fn as_run(example: &Example) -> String {
    if example.needs.is_some() {
        return format!("{} --help", example.command);
    }
    let words: Vec<&str> = example.command.split(' ').collect();
    let demo = words.get(1) == Some(&"demo");
    let live = demo || words.get(1) == Some(&"record");
    if !live {
        return example.command.clone();
    }
    let mut out: Vec<String> = Vec::new();
    let mut has_duration = false;
    let mut words = words.into_iter();
    while let Some(w) = words.next() {
        out.push(w.to_string());
        if w == "--duration-s" {
            words.next();
            out.push(LIVE_DURATION_S.to_string());
            has_duration = true;
        }
    }
    // `record` without a duration reads a file source to its end; the
    // demo runs 30 s by default.
    if !has_duration && demo {
        out.push(format!("--duration-s {LIVE_DURATION_S}"));
    }
    out.join(" ")
}

fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for entry in std::fs::read_dir(from).unwrap() {
        let entry = entry.unwrap();
        let target = to.join(entry.file_name());
        if entry.file_type().unwrap().is_dir() {
            copy_dir(&entry.path(), &target);
        } else {
            std::fs::copy(entry.path(), &target).unwrap();
        }
    }
}

/// A scratch directory with the rigs and recordings, and a PATH directory
/// holding only `rigscope`.
fn scratch(page: &str) -> (PathBuf, String) {
    let dir = std::env::temp_dir().join(format!(
        "rigscope-help-examples-{}/{}",
        std::process::id(),
        if page.is_empty() { "main" } else { page }
    ));
    let _ = std::fs::remove_dir_all(&dir);
    let repo = Path::new(env!("CARGO_MANIFEST_DIR"));
    copy_dir(&repo.join("rigs"), &dir.join("rigs"));
    copy_dir(&repo.join("recordings"), &dir.join("recordings"));
    let bin = dir.join("bin");
    std::fs::create_dir_all(&bin).unwrap();
    std::os::unix::fs::symlink(BIN, bin.join("rigscope")).unwrap();
    // No `rerun` on this PATH: the examples never open a window.
    (dir, format!("{}:/usr/bin:/bin", bin.display()))
}

fn run_in(dir: &Path, path: &str, command: &str) -> (bool, String) {
    let log = dir.join("example.log");
    let file = std::fs::File::create(&log).unwrap();
    let mut child = Command::new("bash")
        .args(["-o", "pipefail", "-c", command])
        .current_dir(dir)
        .env("PATH", path)
        .stdin(Stdio::null())
        .stdout(file.try_clone().unwrap())
        .stderr(file)
        .spawn()
        .expect("run bash");
    let start = Instant::now();
    let status = loop {
        if let Some(status) = child.try_wait().unwrap() {
            break Some(status);
        }
        if start.elapsed() > TIMEOUT {
            let _ = child.kill();
            let _ = child.wait();
            break None;
        }
        std::thread::sleep(Duration::from_millis(50));
    };
    let output = std::fs::read_to_string(&log).unwrap_or_default();
    match status {
        Some(s) => (s.success(), format!("{s}\n{output}")),
        None => (false, format!("timed out after {TIMEOUT:?}\n{output}")),
    }
}

/// Run every example of one help page in order; `page` is "" for the
/// top-level help.
fn run_page(page: &str) {
    // "study sweep": a subcommand's own subcommand.
    let args: Vec<&str> = page.split_whitespace().collect();
    let text = help(&args);
    let found = examples(page, &text);
    assert!(!found.is_empty(), "`{page} --help` shows no examples");
    let (dir, path) = scratch(page);
    for example in &found {
        let command = as_run(example);
        eprintln!("$ {command}");
        let (ok, output) = run_in(&dir, &path, &command);
        assert!(
            ok,
            "`{page} --help` example failed:\n{}\nran as: {command}\n{output}",
            example.printed
        );
        if example.needs.is_some() {
            assert!(output.contains("Usage:"), "{command}: no help\n{output}");
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// The pages tested below: a new subcommand must be added here.
const PAGES: &[&str] = &[
    "demo", "frf", "simulate", "identify", "record", "convert", "replay", "info", "recover",
    "report", "bench", "study", "ports",
];

#[test]
fn every_subcommand_is_covered() {
    assert_eq!(subcommands(), PAGES);
}

#[test]
fn wrapping_is_checked_at_80_columns() {
    // The layout check itself: a long example printed at 40 columns is
    // wrapped by clap, and `examples` refuses it.
    let narrow = Command::new(BIN)
        .args(["identify", "--help"])
        .env("COLUMNS", "40")
        .env("LINES", "50")
        .output()
        .unwrap();
    let text = String::from_utf8(narrow.stdout).unwrap();
    let caught = std::panic::catch_unwind(|| examples("identify", &text));
    assert!(caught.is_err(), "a wrapped example went unnoticed:\n{text}");
}

#[test]
fn comments_mark_examples_that_need_hardware() {
    let line = "  rigscope record --rig r.toml --out run.mcap   # needs the board\n";
    let found = examples("record", &format!("x\nExamples:\n{line}\n"));
    assert_eq!(found.len(), 1);
    assert_eq!(
        found[0].command,
        "rigscope record --rig r.toml --out run.mcap"
    );
    assert_eq!(found[0].needs.as_deref(), Some("needs the board"));
    assert_eq!(
        as_run(&found[0]),
        "rigscope record --rig r.toml --out run.mcap --help"
    );
    let text = "x\nExamples:\n  rigscope demo --excitation \\\n      sine:freq_hz=6\n\n";
    let found = examples("demo", text);
    assert_eq!(
        found[0].command,
        "rigscope demo --excitation sine:freq_hz=6"
    );
    assert_eq!(
        as_run(&found[0]),
        "rigscope demo --excitation sine:freq_hz=6 --duration-s 2"
    );
}

macro_rules! page_test {
    ($name:ident, $page:expr) => {
        #[test]
        fn $name() {
            run_page($page);
        }
    };
}

page_test!(main_help_examples_run, "");
page_test!(demo_help_examples_run, "demo");
page_test!(report_help_examples_run, "report");
page_test!(study_sweep_help_examples_run, "study sweep");
page_test!(study_optimize_help_examples_run, "study optimize");
page_test!(study_montecarlo_help_examples_run, "study montecarlo");
page_test!(study_taguchi_help_examples_run, "study taguchi");
page_test!(study_road_help_examples_run, "study road");
page_test!(frf_help_examples_run, "frf");
page_test!(simulate_help_examples_run, "simulate");
page_test!(identify_help_examples_run, "identify");
page_test!(record_help_examples_run, "record");
page_test!(convert_help_examples_run, "convert");
page_test!(replay_help_examples_run, "replay");
page_test!(info_help_examples_run, "info");
page_test!(recover_help_examples_run, "recover");
page_test!(bench_help_examples_run, "bench");
page_test!(ports_help_examples_run, "ports");
