//! What a source could not read, in one shape for every reader: how many
//! lines, rows or frames it read, how many it rejected, and the first
//! rejected one with where it was and a short printable excerpt, plus the
//! input format it assumed and the ones it tried. The pipeline's
//! [`crate::pipeline::SourceReport`] carries it to the command, which
//! decides from it whether a run that decoded nothing, or mostly garbage,
//! may still exit 0 (it may not). Pure values: no I/O here.

/// Longest excerpt of a bad line quoted in a message, in characters.
pub const EXCERPT_CHARS: usize = 60;

/// One rejected line, row or frame.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct RejectedItem {
    /// Where it was: "line 12", "frame 3 (byte 4096)", "byte 4096".
    pub location: String,
    /// At most [`EXCERPT_CHARS`] printable characters of it ([`excerpt`]).
    pub excerpt: String,
    /// Why it was rejected.
    pub reason: String,
}

/// A reader's input accounting.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct InputReport {
    /// The format it read the input as ("candump", "asc", "csv", ...);
    /// empty for sources that are not files.
    pub format: String,
    /// How the format was chosen: "from the rig's `format`", "from the
    /// extension .log", "from the content" (empty when not a file).
    pub format_from: String,
    /// The formats that were tried before this one, when it was recognised
    /// from the content.
    pub tried: Vec<String>,
    /// Lines, rows or frames read (good and bad; headers and comments not
    /// counted).
    pub read: u64,
    /// Of them, rejected: counted and written as events, never decoded.
    pub rejected: u64,
    /// The first rejected one.
    pub first_rejected: Option<RejectedItem>,
}

impl InputReport {
    /// Count one rejected item, keeping the first.
    pub fn reject(&mut self, location: impl Into<String>, text: &[u8], reason: impl Into<String>) {
        self.rejected += 1;
        if self.first_rejected.is_none() {
            self.first_rejected = Some(RejectedItem {
                location: location.into(),
                excerpt: excerpt(text),
                reason: reason.into(),
            });
        }
    }

    /// More than half of what was read was rejected.
    pub fn mostly_rejected(&self) -> bool {
        self.read > 0 && self.rejected * 2 > self.read
    }
}

/// A short, printable excerpt of raw input for an error message: invalid
/// UTF-8 and control characters become `\xNN`, and the text is cut at
/// [`EXCERPT_CHARS`] characters with an ellipsis.
pub fn excerpt(text: &[u8]) -> String {
    let mut out = String::new();
    let mut chars = 0;
    for chunk in text.utf8_chunks() {
        for c in chunk.valid().chars() {
            if chars >= EXCERPT_CHARS {
                out.push_str("...");
                return out;
            }
            if c.is_control() {
                out.push_str(&format!("\\x{:02X}", c as u32 & 0xFF));
            } else {
                out.push(c);
            }
            chars += 1;
        }
        for b in chunk.invalid() {
            if chars >= EXCERPT_CHARS {
                out.push_str("...");
                return out;
            }
            out.push_str(&format!("\\x{b:02X}"));
            chars += 1;
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn excerpts_are_short_and_printable() {
        assert_eq!(excerpt(b"1.0,2.0"), "1.0,2.0");
        assert_eq!(excerpt(b"a\tb\x00\xff"), "a\\x09b\\x00\\xFF");
        let long = [b'x'; 200];
        let e = excerpt(&long);
        assert_eq!(e.len(), EXCERPT_CHARS + 3);
        assert!(e.ends_with("..."));
    }

    #[test]
    fn keeps_the_first_rejected_and_counts_all() {
        let mut r = InputReport {
            read: 3,
            ..Default::default()
        };
        r.reject("line 2", b"garbage", "not a number");
        r.reject("line 3", b"more", "not a number");
        assert_eq!(r.rejected, 2);
        assert_eq!(r.first_rejected.as_ref().unwrap().location, "line 2");
        assert!(r.mostly_rejected());
    }
}
