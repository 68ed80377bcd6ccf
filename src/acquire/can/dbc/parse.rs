//! DBC tokens to the [`Dbc`] model: the statement grammar of cantools'
//! `DbcParser.grammar`, then the assembly its `_load_*` functions do (ids
//! checked, `VAL_`, `SIG_VALTYPE_`, `BA_` and `SG_MUL_VAL_` attached to
//! their messages and signals, multiplexing resolved). Pure.

use std::collections::{BTreeMap, HashMap};

use super::lex::{Kind, LexError, Token, tokenize};
use super::{
    AttrObject, AttrValue, AttributeDefinition, Dbc, DbcError, ExtendedMux, Message, MuxIndicator,
    Signal, ValueType,
};
use crate::acquire::report::excerpt;
use crate::rig::ByteOrder;

/// cantools' keyword set: words that start (or are part of) statements.
const KEYWORDS: &[&str] = &[
    "BA_",
    "BA_DEF_",
    "BA_DEF_DEF_",
    "BA_DEF_DEF_REL_",
    "BA_DEF_REL_",
    "BA_DEF_SGTYPE_",
    "BA_REL_",
    "BA_SGTYPE_",
    "BO_",
    "BO_TX_BU_",
    "BS_",
    "BU_",
    "BU_BO_REL_",
    "BU_EV_REL_",
    "BU_SG_REL_",
    "CAT_",
    "CAT_DEF_",
    "CM_",
    "ENVVAR_DATA_",
    "EV_",
    "EV_DATA_",
    "FILTER",
    "NS_",
    "NS_DESC_",
    "SG_",
    "SG_MUL_VAL_",
    "SGTYPE_",
    "SGTYPE_VAL_",
    "SIG_GROUP_",
    "SIG_TYPE_REF_",
    "SIG_VALTYPE_",
    "SIGTYPE_VALTYPE_",
    "VAL_",
    "VAL_TABLE_",
    "VERSION",
];

/// Statements read only to be skipped: up to and including their `;`.
const SKIPPED: &[&str] = &[
    "CM_",
    "BA_REL_",
    "BA_DEF_REL_",
    "BA_DEF_DEF_REL_",
    "BO_TX_BU_",
    "SIG_GROUP_",
    "EV_",
    "ENVVAR_DATA_",
    "EV_DATA_",
    "SGTYPE_",
    "SGTYPE_VAL_",
    "BA_DEF_SGTYPE_",
    "BA_SGTYPE_",
    "SIG_TYPE_REF_",
    "SIGTYPE_VALTYPE_",
    "CAT_DEF_",
    "CAT_",
    "FILTER",
    "NS_DESC_",
    "BU_SG_REL_",
    "BU_EV_REL_",
    "BU_BO_REL_",
];

fn is_keyword(t: &Token) -> bool {
    t.kind == Kind::Word && KEYWORDS.contains(&t.text.as_str())
}

/// A message as read, before the file-wide statements are attached.
struct RawMessage {
    dbc_id: u64,
    name: String,
    size: u32,
    transmitter: String,
    signals: Vec<Signal>,
    line: u32,
    id_token: Token,
}

/// Everything the statements say, keyed as the file keys it.
#[derive(Default)]
struct Raw {
    messages: Vec<RawMessage>,
    nodes: Vec<String>,
    value_tables: Vec<(String, Vec<(i64, String)>)>,
    definitions: Vec<AttributeDefinition>,
    defaults: HashMap<String, AttrValue>,
    network_attrs: BTreeMap<String, AttrValue>,
    message_attrs: HashMap<u64, BTreeMap<String, AttrValue>>,
    signal_attrs: HashMap<(u64, String), BTreeMap<String, AttrValue>>,
    choices: HashMap<(u64, String), Vec<(i64, String)>>,
    value_types: HashMap<(u64, String), u32>,
    extended_mux: HashMap<u64, Vec<ExtendedMux>>,
}

struct Parser<'a> {
    tokens: Vec<Token>,
    i: usize,
    file: &'a str,
    lines: Vec<&'a str>,
}

type R<T> = Result<T, DbcError>;

pub(super) fn parse(text: &str, file: &str) -> R<Dbc> {
    let lines: Vec<&str> = text.lines().collect();
    let tokens = tokenize(text).map_err(|LexError { line, column, what }| DbcError::Syntax {
        file: file.to_string(),
        line,
        column,
        what,
        excerpt: excerpt_of(&lines, line),
    })?;
    let mut p = Parser {
        tokens,
        i: 0,
        file,
        lines,
    };
    let mut raw = Raw::default();
    while p.i < p.tokens.len() {
        p.statement(&mut raw)?;
    }
    p.assemble(raw)
}

fn excerpt_of(lines: &[&str], line: u32) -> String {
    let text = lines
        .get((line as usize).saturating_sub(1))
        .copied()
        .unwrap_or("");
    excerpt(text.trim().as_bytes())
}

impl Parser<'_> {
    fn peek(&self) -> Option<&Token> {
        self.tokens.get(self.i)
    }

    fn peek_at(&self, k: usize) -> Option<&Token> {
        self.tokens.get(self.i + k)
    }

    fn next(&mut self, what: &str) -> R<Token> {
        match self.tokens.get(self.i) {
            Some(t) => {
                self.i += 1;
                Ok(t.clone())
            }
            None => Err(self.at_end(what)),
        }
    }

    fn at_end(&self, what: &str) -> DbcError {
        let line = self.tokens.last().map_or(1, |t| t.line);
        DbcError::Syntax {
            file: self.file.to_string(),
            line,
            column: 0,
            what: format!("the file ends where {what} should follow"),
            excerpt: excerpt_of(&self.lines, line),
        }
    }

    fn error_at(&self, t: &Token, what: String) -> DbcError {
        DbcError::Syntax {
            file: self.file.to_string(),
            line: t.line,
            column: t.column,
            what,
            excerpt: excerpt_of(&self.lines, t.line),
        }
    }

    fn expect(&mut self, kind: Kind, what: &str) -> R<Token> {
        let t = self.next(what)?;
        if t.kind == kind && !(kind == Kind::Word && is_keyword(&t)) {
            Ok(t)
        } else {
            Err(self.error_at(&t, format!("expected {what}, found `{}`", t.text)))
        }
    }

    fn punct(&mut self, c: char) -> R<Token> {
        self.expect(Kind::Punct(c), &format!("`{c}`"))
    }

    fn eat_punct(&mut self, c: char) -> bool {
        let hit = self.peek().is_some_and(|t| t.is_punct(c));
        self.i += usize::from(hit);
        hit
    }

    fn number(&mut self, what: &str) -> R<Token> {
        self.expect(Kind::Number, what)
    }

    /// An integer token (`+` allowed, no fraction), as cantools' `int()`.
    fn integer(&mut self, what: &str) -> R<(i128, Token)> {
        let t = self.number(what)?;
        let digits = t.text.strip_prefix('+').unwrap_or(&t.text);
        match digits.parse::<i128>() {
            Ok(v) => Ok((v, t)),
            Err(_) => {
                Err(self.error_at(&t, format!("{what} must be an integer, not `{}`", t.text)))
            }
        }
    }

    fn unsigned(&mut self, what: &str, max: u64) -> R<u64> {
        let (v, t) = self.integer(what)?;
        u64::try_from(v)
            .ok()
            .filter(|&v| v <= max)
            .ok_or_else(|| self.error_at(&t, format!("{what} {} is out of range", t.text)))
    }

    fn float(&mut self, what: &str) -> R<f64> {
        let t = self.number(what)?;
        t.text
            .parse::<f64>()
            .ok()
            .filter(|v| v.is_finite())
            .ok_or_else(|| self.error_at(&t, format!("{what} `{}` is not a number", t.text)))
    }

    /// Skips to just past the next `;`.
    fn skip_statement(&mut self, start: &Token) -> R<()> {
        while let Some(t) = self.peek() {
            let end = t.is_punct(';');
            self.i += 1;
            if end {
                return Ok(());
            }
        }
        Err(self.error_at(
            start,
            format!("`{}` statement without its closing `;`", start.text),
        ))
    }

    fn statement(&mut self, raw: &mut Raw) -> R<()> {
        let t = self.next("a statement")?;
        if t.kind != Kind::Word || !is_keyword(&t) {
            return Err(self.error_at(&t, format!("expected a DBC keyword, found `{}`", t.text)));
        }
        match t.text.as_str() {
            "VERSION" => self.expect(Kind::Str, "the version string").map(drop),
            "NS_" => {
                self.punct(':')?;
                // cantools: anything up to the first token followed by ':'.
                while self.peek().is_some() && !self.peek_at(1).is_some_and(|t| t.is_punct(':')) {
                    self.i += 1;
                }
                Ok(())
            }
            "BS_" => {
                self.punct(':')?;
                while self.peek().is_some_and(|t| !is_keyword(t)) {
                    self.i += 1;
                }
                Ok(())
            }
            "BU_" => {
                self.punct(':')?;
                while let Some(t) = self
                    .peek()
                    .filter(|t| t.kind == Kind::Word && !is_keyword(t))
                {
                    raw.nodes.push(t.text.clone());
                    self.i += 1;
                }
                Ok(())
            }
            "BO_" => {
                let m = self.message(&t)?;
                raw.messages.push(m);
                Ok(())
            }
            "SG_" => Err(self.error_at(&t, "a signal (`SG_`) outside a message (`BO_`)".into())),
            "VAL_TABLE_" => self.value_table(raw),
            "VAL_" => self.choices(raw),
            "SIG_VALTYPE_" => self.value_type(raw),
            "SG_MUL_VAL_" => self.extended_mux(raw),
            "BA_DEF_" => self.attribute_definition(raw),
            "BA_DEF_DEF_" => self.attribute_default(raw),
            "BA_" => self.attribute(raw),
            word if SKIPPED.contains(&word) => self.skip_statement(&t),
            _ => Err(self.error_at(&t, format!("`{}` cannot start a statement", t.text))),
        }
    }

    fn message(&mut self, start: &Token) -> R<RawMessage> {
        let (id, id_token) = self.integer("a message id")?;
        let name = self.expect(Kind::Word, "a message name")?.text;
        self.punct(':')?;
        let size = self.unsigned("a message size", 64)? as u32;
        let transmitter = match self.peek() {
            Some(t) if t.kind == Kind::Word && !is_keyword(t) => {
                let w = t.text.clone();
                self.i += 1;
                w
            }
            _ => String::new(),
        };
        let dbc_id = u64::try_from(id).map_err(|_| {
            self.error_at(
                &id_token,
                format!("message id {} is negative", id_token.text),
            )
        })?;
        let mut signals = Vec::new();
        while self.peek().is_some_and(|t| t.is_word("SG_")) {
            self.i += 1;
            signals.push(self.signal()?);
        }
        Ok(RawMessage {
            dbc_id,
            name,
            size,
            transmitter,
            signals,
            line: start.line,
            id_token,
        })
    }

    fn signal(&mut self) -> R<Signal> {
        let name_token = self.expect(Kind::Word, "a signal name")?;
        let line = name_token.line;
        let mux = if self.peek().is_some_and(|t| t.kind == Kind::Word) {
            let t = self.expect(Kind::Word, "a multiplexer indicator")?;
            mux_indicator(&t.text).ok_or_else(|| {
                self.error_at(
                    &t,
                    format!("`{}` is not a multiplexer indicator (M, mN or mNM)", t.text),
                )
            })?
        } else {
            MuxIndicator::None
        };
        self.punct(':')?;
        let start_bit = self.unsigned("a start bit", 4095)? as u32;
        self.punct('|')?;
        let length = self.unsigned("a signal length", 4095)? as u32;
        self.punct('@')?;
        let order = self.number("a byte order (0 or 1)")?;
        let byte_order = match order.text.as_str() {
            "0" => ByteOrder::BigEndian,
            "1" => ByteOrder::LittleEndian,
            _ => {
                return Err(
                    self.error_at(&order, format!("byte order `{}` is not 0 or 1", order.text))
                );
            }
        };
        let sign = self.next("a sign (+ or -)")?;
        let signed = match sign.kind {
            Kind::Punct('-') => true,
            Kind::Punct('+') => false,
            _ => {
                return Err(self.error_at(
                    &sign,
                    format!("expected a sign (+ or -), found `{}`", sign.text),
                ));
            }
        };
        self.punct('(')?;
        let factor = self.float("a factor")?;
        self.punct(',')?;
        let offset = self.float("an offset")?;
        self.punct(')')?;
        self.punct('[')?;
        let min_text = self.peek().map(|t| t.text.clone());
        let min = self.float("a minimum")?;
        self.punct('|')?;
        let max_text = self.peek().map(|t| t.text.clone());
        let max = self.float("a maximum")?;
        self.punct(']')?;
        let unit = self.expect(Kind::Str, "a unit string")?.text;
        let mut receivers = Vec::new();
        loop {
            match self.peek() {
                Some(t) if t.kind == Kind::Word && !is_keyword(t) => {
                    receivers.push(t.text.clone());
                    self.i += 1;
                }
                Some(t) if t.is_punct(',') => self.i += 1,
                _ => break,
            }
        }
        // cantools: the text "[0|0]" means no range.
        let no_range = min_text.as_deref() == Some("0") && max_text.as_deref() == Some("0");
        Ok(Signal {
            name: name_token.text,
            start_bit,
            length,
            byte_order,
            signed,
            value_type: ValueType::Integer,
            factor,
            offset,
            min: (!no_range).then_some(min),
            max: (!no_range).then_some(max),
            unit,
            mux,
            receivers,
            choices: Vec::new(),
            attributes: BTreeMap::new(),
            multiplexer: None,
            multiplexer_ids: Vec::new(),
            line,
        })
    }

    /// `(NUMBER STRING)* ;`
    fn pairs(&mut self) -> R<Vec<(i64, String)>> {
        let mut out = Vec::new();
        loop {
            if self.eat_punct(';') {
                return Ok(out);
            }
            let (v, t) = self.integer("a value")?;
            let v = i64::try_from(v)
                .map_err(|_| self.error_at(&t, format!("value {} is out of range", t.text)))?;
            let label = self.expect(Kind::Str, "a label string")?.text;
            out.push((v, label));
        }
    }

    fn value_table(&mut self, raw: &mut Raw) -> R<()> {
        let name = self.expect(Kind::Word, "a value table name")?.text;
        let pairs = self.pairs()?;
        raw.value_tables.push((name, pairs));
        Ok(())
    }

    fn choices(&mut self, raw: &mut Raw) -> R<()> {
        if !self.peek().is_some_and(|t| t.kind == Kind::Number) {
            // `VAL_ envvar ...;`: an environment variable's labels.
            self.expect(Kind::Word, "a name")?;
            return self.pairs().map(drop);
        }
        let id = self.unsigned("a message id", u64::MAX)?;
        let signal = self.expect(Kind::Word, "a signal name")?.text;
        let pairs = self.pairs()?;
        if !pairs.is_empty() {
            raw.choices.insert((id, signal), pairs);
        }
        Ok(())
    }

    fn value_type(&mut self, raw: &mut Raw) -> R<()> {
        let id = self.unsigned("a message id", u64::MAX)?;
        let signal = self.expect(Kind::Word, "a signal name")?.text;
        self.punct(':')?;
        let kind = self.unsigned("a value type (0, 1 or 2)", 3)? as u32;
        self.punct(';')?;
        raw.value_types.insert((id, signal), kind);
        Ok(())
    }

    fn extended_mux(&mut self, raw: &mut Raw) -> R<()> {
        let id = self.unsigned("a message id", u64::MAX)?;
        let signal = self.expect(Kind::Word, "a signal name")?;
        let switch = self.expect(Kind::Word, "a multiplexer switch name")?.text;
        let mut ranges = Vec::new();
        loop {
            let lo = self.unsigned("a range start", u64::MAX)?;
            // `3-5` is the numbers `3` and `-5`; `3 - 5` is also taken.
            let t = self.next("a range end")?;
            let hi_text = match t.kind {
                Kind::Number if t.text.starts_with('-') => t.text[1..].to_string(),
                Kind::Punct('-') => self.number("a range end")?.text,
                _ => {
                    return Err(self.error_at(&t, format!("expected `-end`, found `{}`", t.text)));
                }
            };
            let hi: u64 = hi_text.parse().map_err(|_| {
                self.error_at(&t, format!("range end `{hi_text}` is not an integer"))
            })?;
            if hi < lo {
                return Err(self.error_at(&t, format!("range {lo}-{hi} is empty")));
            }
            ranges.push((lo, hi));
            if self.eat_punct(',') {
                continue;
            }
            self.punct(';')?;
            break;
        }
        raw.extended_mux.entry(id).or_default().push(ExtendedMux {
            signal: signal.text,
            switch,
            ranges,
            line: signal.line,
        });
        Ok(())
    }

    fn attribute_definition(&mut self, raw: &mut Raw) -> R<()> {
        let object = match self
            .peek()
            .filter(|t| t.kind == Kind::Word)
            .map(|t| t.text.as_str())
        {
            Some("SG_") => AttrObject::Signal,
            Some("BO_") => AttrObject::Message,
            Some("BU_") => AttrObject::Node,
            Some("EV_") => AttrObject::EnvVar,
            _ => AttrObject::Network,
        };
        if object != AttrObject::Network {
            self.i += 1;
        }
        let start = self.expect(Kind::Str, "an attribute name")?;
        let type_name = self.expect(Kind::Word, "an attribute type")?.text;
        let mut choices = Vec::new();
        loop {
            let t = self.next("`;`")?;
            match t.kind {
                Kind::Punct(';') => break,
                Kind::Str => choices.push(t.text),
                Kind::Number | Kind::Punct(',') => {}
                _ => {
                    return Err(self.error_at(
                        &t,
                        format!("unexpected `{}` in attribute {}", t.text, start.text),
                    ));
                }
            }
        }
        raw.definitions.push(AttributeDefinition {
            name: start.text,
            object,
            type_name,
            choices,
            default: None,
        });
        Ok(())
    }

    fn value(&mut self) -> R<AttrValue> {
        let t = self.next("an attribute value")?;
        let v = match t.kind {
            Kind::Str => AttrValue::Text(t.text),
            Kind::Number => match t.text.parse::<f64>() {
                Ok(n) => AttrValue::Number(n),
                Err(_) => return Err(self.error_at(&t, format!("`{}` is not a number", t.text))),
            },
            _ => {
                return Err(self.error_at(
                    &t,
                    format!("expected an attribute value, found `{}`", t.text),
                ));
            }
        };
        self.punct(';')?;
        Ok(v)
    }

    fn attribute_default(&mut self, raw: &mut Raw) -> R<()> {
        let name = self.expect(Kind::Str, "an attribute name")?.text;
        let v = self.value()?;
        raw.defaults.insert(name, v);
        Ok(())
    }

    fn attribute(&mut self, raw: &mut Raw) -> R<()> {
        let name = self.expect(Kind::Str, "an attribute name")?.text;
        let target = self
            .peek()
            .filter(|t| t.kind == Kind::Word)
            .map(|t| t.text.clone());
        match target.as_deref() {
            Some("BO_") => {
                self.i += 1;
                let id = self.unsigned("a message id", u64::MAX)?;
                let v = self.value()?;
                raw.message_attrs.entry(id).or_default().insert(name, v);
            }
            Some("SG_") => {
                self.i += 1;
                let id = self.unsigned("a message id", u64::MAX)?;
                let signal = self.expect(Kind::Word, "a signal name")?.text;
                let v = self.value()?;
                raw.signal_attrs
                    .entry((id, signal))
                    .or_default()
                    .insert(name, v);
            }
            Some("BU_" | "EV_") => {
                self.i += 1;
                self.expect(Kind::Word, "a name")?;
                self.value()?;
            }
            _ => {
                let v = self.value()?;
                raw.network_attrs.insert(name, v);
            }
        }
        Ok(())
    }

    fn assemble(&self, mut raw: Raw) -> R<Dbc> {
        let mut messages = Vec::with_capacity(raw.messages.len());
        for m in std::mem::take(&mut raw.messages) {
            // cantools discards this pseudo message (signals of no message).
            if m.name == "VECTOR__INDEPENDENT_SIG_MSG" {
                continue;
            }
            messages.push(self.assemble_message(m, &mut raw)?);
        }
        let mut definitions = raw.definitions;
        for d in &mut definitions {
            d.default = raw.defaults.remove(&d.name);
        }
        Ok(Dbc {
            messages,
            nodes: raw.nodes,
            value_tables: raw.value_tables,
            attribute_definitions: definitions,
            attributes: raw.network_attrs,
            encoding: None,
        })
    }

    fn assemble_message(&self, m: RawMessage, raw: &mut Raw) -> R<Message> {
        let (id, extended) = self.check_id(&m)?;
        let extended_mux = raw.extended_mux.remove(&m.dbc_id).unwrap_or_default();
        let mut signals = m.signals;
        for s in &mut signals {
            let key = (m.dbc_id, s.name.clone());
            if let Some(c) = raw.choices.remove(&key) {
                s.choices = c;
            }
            s.value_type = match raw.value_types.get(&key) {
                Some(1) => ValueType::Float32,
                Some(2) => ValueType::Float64,
                _ => ValueType::Integer,
            };
            if let Some(a) = raw.signal_attrs.remove(&key) {
                s.attributes = a;
            }
        }
        resolve_mux(&mut signals, &extended_mux);
        long_signal_names(&mut signals);
        let attributes = raw.message_attrs.remove(&m.dbc_id).unwrap_or_default();
        // cantools: names longer than 32 characters live in an attribute.
        let name = match attributes.get("SystemMessageLongSymbol") {
            Some(AttrValue::Text(long)) if !long.is_empty() => long.clone(),
            _ => m.name,
        };
        Ok(Message {
            id,
            extended,
            dbc_id: m.dbc_id,
            name,
            size: m.size,
            transmitter: m.transmitter,
            signals,
            attributes,
            extended_mux,
            line: m.line,
        })
    }

    /// Bit 31 flags an extended (29-bit) id; without it the id is a
    /// standard (11-bit) one. cantools refuses every other id, and so do we.
    fn check_id(&self, m: &RawMessage) -> R<(u32, bool)> {
        let bad = |reason: &'static str| DbcError::BadId {
            file: self.file.to_string(),
            line: m.id_token.line,
            message: m.name.clone(),
            id: format!("{} (0x{:X})", m.dbc_id, m.dbc_id),
            reason,
            excerpt: excerpt_of(&self.lines, m.id_token.line),
        };
        let Ok(word) = u32::try_from(m.dbc_id) else {
            return Err(bad("does not fit 32 bits"));
        };
        let extended = word & 0x8000_0000 != 0;
        let id = word & 0x7FFF_FFFF;
        if extended && id > 0x1FFF_FFFF {
            return Err(bad(
                "has the extended flag (bit 31) but more than 29 bits of id",
            ));
        }
        if !extended && id > 0x7FF {
            return Err(bad(
                "is more than 11 bits without the extended flag (bit 31; add 0x80000000 for a 29-bit id)",
            ));
        }
        Ok((id, extended))
    }
}

/// cantools: a signal's `SystemSignalLongSymbol` attribute is its name
/// (also where another signal names it as its multiplexor).
fn long_signal_names(signals: &mut [Signal]) {
    let renames: HashMap<String, String> = signals
        .iter()
        .filter_map(|s| match s.attributes.get("SystemSignalLongSymbol") {
            Some(AttrValue::Text(long)) if !long.is_empty() => Some((s.name.clone(), long.clone())),
            _ => None,
        })
        .collect();
    if renames.is_empty() {
        return;
    }
    for s in signals.iter_mut() {
        if let Some(long) = renames.get(&s.name) {
            s.name = long.clone();
        }
        if let Some(long) = s.multiplexer.as_ref().and_then(|p| renames.get(p)) {
            s.multiplexer = Some(long.clone());
        }
    }
}

fn mux_indicator(text: &str) -> Option<MuxIndicator> {
    if text == "M" {
        return Some(MuxIndicator::Multiplexor);
    }
    let rest = text.strip_prefix('m')?;
    let (digits, both) = match rest.strip_suffix('M') {
        Some(d) => (d, true),
        None => (rest, false),
    };
    if digits.is_empty() || !digits.bytes().all(|b| b.is_ascii_digit()) {
        return None;
    }
    let n: u64 = digits.parse().ok()?;
    Some(if both {
        MuxIndicator::MultiplexedMultiplexor(n)
    } else {
        MuxIndicator::Multiplexed(n)
    })
}

/// cantools' `_load_signals` multiplexing: with exactly one multiplexor
/// (`M` or `mNM`) in the message, every other marked signal is switched by
/// it (its `mN` value plus any `SG_MUL_VAL_` ranges under it); otherwise a
/// marked signal is switched by the switch its `SG_MUL_VAL_` names (the
/// last one given), and a marked signal that no `SG_MUL_VAL_` names is
/// always present.
fn resolve_mux(signals: &mut [Signal], extended: &[ExtendedMux]) {
    let mut switch_of: HashMap<&str, &str> = HashMap::new();
    let mut ranges: HashMap<(&str, &str), &[(u64, u64)]> = HashMap::new();
    for e in extended {
        switch_of.insert(&e.signal, &e.switch);
        ranges.insert((&e.switch, &e.signal), &e.ranges);
    }
    let mut muxes = signals.iter().filter(|s| s.mux.is_multiplexor());
    let message_mux = match (muxes.next(), muxes.next()) {
        (Some(m), None) => Some(m.name.clone()),
        _ => None,
    };
    let mut resolved = Vec::with_capacity(signals.len());
    for s in signals.iter() {
        let parent = match (&s.mux, &message_mux) {
            (MuxIndicator::None, _) => None,
            (_, None) => switch_of.get(s.name.as_str()).map(|w| w.to_string()),
            (_, Some(m)) if *m != s.name => Some(m.clone()),
            _ => None,
        };
        let mut ids: Vec<(u64, u64)> = Vec::new();
        let switch = match &message_mux {
            Some(m) => {
                if let MuxIndicator::Multiplexed(n) = s.mux {
                    ids.push((n, n));
                }
                Some(m.as_str())
            }
            None => switch_of.get(s.name.as_str()).copied(),
        };
        if let Some(r) = switch.and_then(|w| ranges.get(&(w, s.name.as_str()))) {
            ids.extend_from_slice(r);
        }
        resolved.push((parent, merge(ids)));
    }
    for (s, (parent, ids)) in signals.iter_mut().zip(resolved) {
        s.multiplexer_ids = if parent.is_some() { ids } else { Vec::new() };
        s.multiplexer = parent;
    }
}

/// Sorted, overlapping and adjacent ranges joined.
fn merge(mut ids: Vec<(u64, u64)>) -> Vec<(u64, u64)> {
    ids.sort_unstable();
    let mut out: Vec<(u64, u64)> = Vec::with_capacity(ids.len());
    for (lo, hi) in ids {
        match out.last_mut() {
            Some(last) if lo <= last.1.saturating_add(1) => last.1 = last.1.max(hi),
            _ => out.push((lo, hi)),
        }
    }
    out
}
