//! DBC text to tokens, with line and column, following the token rules of
//! cantools' `DbcParser.tokenize` (`formats/dbc.py`): whitespace and
//! `//` comments are skipped, a NUMBER is `[-+]?\d+\.?\d*([eE][+-]?\d+)?`
//! and is tried before a WORD `[A-Za-z0-9_]+` (so `2017_5` is the number
//! `2017` then the word `_5`), a STRING is `"..."` with `\"` escaping a
//! quote and may span lines, keywords are words, and the punctuation
//! `( ) [ ] , | @ ; :` and a lone sign `+`/`-` are tokens of their own.
//! Anything else is an error at its line and column. Also owns the byte
//! decoding (UTF-8, else Windows-1252). Pure; no I/O.

/// What a token is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kind {
    Number,
    Word,
    /// A quoted string; `text` is its content with `\"` unescaped.
    Str,
    /// One of `( ) [ ] , | @ ; :` or a lone `+` / `-`.
    Punct(char),
}

/// One token. `line` and `column` are 1-based (column in characters).
#[derive(Clone, Debug, PartialEq)]
pub struct Token {
    pub kind: Kind,
    pub text: String,
    pub line: u32,
    pub column: u32,
}

impl Token {
    pub fn is_word(&self, w: &str) -> bool {
        self.kind == Kind::Word && self.text == w
    }
    pub fn is_punct(&self, c: char) -> bool {
        self.kind == Kind::Punct(c)
    }
}

/// A character the grammar has no token for, or an unterminated string.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct LexError {
    pub line: u32,
    pub column: u32,
    pub what: String,
}

/// Windows-1252 for 0x80..=0x9F; the five bytes it leaves undefined map to
/// the C1 control of the same value (as the WHATWG encoding standard does).
const CP1252_HIGH: [char; 32] = [
    '\u{20AC}', '\u{81}', '\u{201A}', '\u{0192}', '\u{201E}', '\u{2026}', '\u{2020}', '\u{2021}',
    '\u{02C6}', '\u{2030}', '\u{0160}', '\u{2039}', '\u{0152}', '\u{8D}', '\u{017D}', '\u{8F}',
    '\u{90}', '\u{2018}', '\u{2019}', '\u{201C}', '\u{201D}', '\u{2022}', '\u{2013}', '\u{2014}',
    '\u{02DC}', '\u{2122}', '\u{0161}', '\u{203A}', '\u{0153}', '\u{9D}', '\u{017E}', '\u{0178}',
];

/// Which encoding the bytes were read as.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Encoding {
    Utf8,
    Windows1252,
}

/// The text of a DBC file: UTF-8 when it is valid UTF-8 (a byte-order mark
/// is dropped), else Windows-1252, the default of Vector's tools.
pub fn decode_text(bytes: &[u8]) -> (String, Encoding) {
    let bytes = bytes.strip_prefix(b"\xEF\xBB\xBF").unwrap_or(bytes);
    match std::str::from_utf8(bytes) {
        Ok(s) => (s.to_string(), Encoding::Utf8),
        Err(_) => {
            let s = bytes
                .iter()
                .map(|&b| match b {
                    0x80..=0x9F => CP1252_HIGH[usize::from(b - 0x80)],
                    _ => char::from(b),
                })
                .collect();
            (s, Encoding::Windows1252)
        }
    }
}

struct Cursor<'a> {
    chars: std::iter::Peekable<std::str::CharIndices<'a>>,
    text: &'a str,
    line: u32,
    column: u32,
}

impl Cursor<'_> {
    fn peek(&mut self) -> Option<char> {
        self.chars.peek().map(|&(_, c)| c)
    }
    /// The character after the next one.
    fn peek2(&self) -> Option<char> {
        let (i, c) = *self.chars.clone().peek()?;
        self.text[i + c.len_utf8()..].chars().next()
    }
    fn bump(&mut self) -> Option<char> {
        let (_, c) = self.chars.next()?;
        if c == '\n' {
            self.line += 1;
            self.column = 1;
        } else {
            self.column += 1;
        }
        Some(c)
    }
    fn take_digits(&mut self, out: &mut String) {
        while let Some(c) = self.peek().filter(char::is_ascii_digit) {
            out.push(c);
            self.bump();
        }
    }
}

fn is_word_char(c: char) -> bool {
    c.is_ascii_alphanumeric() || c == '_'
}

/// All tokens of `text`.
pub fn tokenize(text: &str) -> Result<Vec<Token>, LexError> {
    let mut cur = Cursor {
        chars: text.char_indices().peekable(),
        text,
        line: 1,
        column: 1,
    };
    let mut tokens = Vec::new();
    while let Some(c) = cur.peek() {
        let (line, column) = (cur.line, cur.column);
        let token = |kind, text| Token {
            kind,
            text,
            line,
            column,
        };
        if c.is_whitespace() {
            cur.bump();
        } else if c == '/' && cur.peek2() == Some('/') {
            while cur.peek().is_some_and(|c| c != '\n') {
                cur.bump();
            }
        } else if c.is_ascii_digit()
            || ((c == '+' || c == '-') && cur.peek2().is_some_and(|d| d.is_ascii_digit()))
        {
            tokens.push(token(Kind::Number, number(&mut cur)));
        } else if is_word_char(c) {
            let mut w = String::new();
            while let Some(c) = cur.peek().filter(|&c| is_word_char(c)) {
                w.push(c);
                cur.bump();
            }
            tokens.push(token(Kind::Word, w));
        } else if c == '"' {
            tokens.push(token(Kind::Str, string(&mut cur, line, column)?));
        } else if "()[],|@;:+-".contains(c) {
            cur.bump();
            tokens.push(token(Kind::Punct(c), c.to_string()));
        } else {
            return Err(LexError {
                line,
                column,
                what: format!("unexpected character {c:?}"),
            });
        }
    }
    Ok(tokens)
}

/// `[-+]?\d+\.?\d*([eE][+-]?\d+)?`; the cursor is at a sign or digit.
fn number(cur: &mut Cursor<'_>) -> String {
    let mut s = String::new();
    if let Some(c) = cur.peek().filter(|&c| c == '+' || c == '-') {
        s.push(c);
        cur.bump();
    }
    cur.take_digits(&mut s);
    if cur.peek() == Some('.') {
        s.push('.');
        cur.bump();
        cur.take_digits(&mut s);
    }
    if let Some(e) = cur.peek().filter(|&c| c == 'e' || c == 'E') {
        let next = cur.peek2();
        let exponent = match next {
            Some(d) if d.is_ascii_digit() => true,
            Some('+' | '-') => {
                let mut ahead = cur.chars.clone();
                ahead.next();
                ahead.next();
                ahead.peek().is_some_and(|&(_, d)| d.is_ascii_digit())
            }
            _ => false,
        };
        if exponent {
            s.push(e);
            cur.bump();
            if let Some(sign) = cur.peek().filter(|&c| c == '+' || c == '-') {
                s.push(sign);
                cur.bump();
            }
            cur.take_digits(&mut s);
        }
    }
    s
}

/// A quoted string (the cursor is at its opening quote), unescaped.
fn string(cur: &mut Cursor<'_>, line: u32, column: u32) -> Result<String, LexError> {
    cur.bump();
    let mut s = String::new();
    loop {
        match cur.bump() {
            None => {
                return Err(LexError {
                    line,
                    column,
                    what: "a string that is never closed".to_string(),
                });
            }
            Some('"') => return Ok(s),
            Some('\\') if cur.peek() == Some('"') => {
                cur.bump();
                s.push('"');
            }
            Some(c) => s.push(c),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn kinds(text: &str) -> Vec<(Kind, String)> {
        tokenize(text)
            .unwrap()
            .into_iter()
            .map(|t| (t.kind, t.text))
            .collect()
    }

    #[test]
    fn numbers_before_words_as_cantools() {
        let k = kinds("BO_ 1275 2017_5: 8 XXX");
        assert_eq!(k[1], (Kind::Number, "1275".into()));
        assert_eq!(k[2], (Kind::Number, "2017".into()));
        assert_eq!(k[3], (Kind::Word, "_5".into()));
        let k = kinds("(1e-3,-40) [0|1.5E+2] 0-5 +");
        assert_eq!(k[1], (Kind::Number, "1e-3".into()));
        assert_eq!(k[3], (Kind::Number, "-40".into()));
        assert_eq!(k[8], (Kind::Number, "1.5E+2".into()));
        assert_eq!(k[10], (Kind::Number, "0".into()));
        assert_eq!(k[11], (Kind::Number, "-5".into()));
        assert_eq!(k[12], (Kind::Punct('+'), "+".into()));
    }

    #[test]
    fn strings_span_lines_and_unescape() {
        let t = tokenize("CM_ \"a\\\"b\nc\";\n// note\nX").unwrap();
        assert_eq!(t[1].text, "a\"b\nc");
        assert_eq!((t[2].line, t[2].column), (2, 3));
        assert_eq!((t[3].line, t[3].text.as_str()), (4, "X"));
    }

    #[test]
    fn stray_characters_and_open_strings_are_errors() {
        let e = tokenize("BO_ 1 A: 8 X\n SG_ s : 0|8@1+ (1,0) [0|0] \"u\" X ?").unwrap_err();
        assert_eq!((e.line, e.column), (2, 35));
        let e = tokenize("\n CM_ \"open").unwrap_err();
        assert_eq!((e.line, e.column), (2, 6));
    }

    #[test]
    fn windows_1252_and_bom() {
        let (s, enc) = decode_text(b"\xEF\xBB\xBF\"\xC2\xB0/s\"");
        assert_eq!((s.as_str(), enc), ("\"°/s\"", Encoding::Utf8));
        let (s, enc) = decode_text(b"\"\xB0/s \x80 \x9F \x81\"");
        assert_eq!(enc, Encoding::Windows1252);
        assert_eq!(s, "\"°/s € Ÿ \u{81}\"");
    }
}
