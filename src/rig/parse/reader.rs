//! The table reader: takes typed, range-checked values out of one table of
//! the raw document, marking each key it takes, and reports the keys nobody
//! took. Knows TOML types and numeric rules, not what a rig is (that is
//! `schema`). New tables are added by opening a reader with their accepted
//! keys and taking them.

use super::RigError;
use crate::rig::FieldRef;
use crate::rig::doc::{Entry, Node, Origin, Table, Value};

/// What a number must satisfy, and how to say it.
#[derive(Clone, Copy, Debug)]
pub(super) struct Rule {
    /// The quantity, e.g. "a mass".
    what: &'static str,
    bound: Bound,
}

#[derive(Clone, Copy, Debug)]
enum Bound {
    Positive,
    NonNegative,
    /// (0, 1]
    Fraction,
    /// Any finite number.
    Finite,
    /// Any finite number but 0 (a scale factor).
    NonZero,
    /// In [min, max] of a unit, with the reason for the bounds.
    Within {
        min: f64,
        max: f64,
        unit: &'static str,
        why: &'static str,
    },
}

impl Rule {
    pub const fn positive(what: &'static str) -> Rule {
        Rule {
            what,
            bound: Bound::Positive,
        }
    }

    pub const fn non_negative(what: &'static str) -> Rule {
        Rule {
            what,
            bound: Bound::NonNegative,
        }
    }

    pub const fn fraction(what: &'static str) -> Rule {
        Rule {
            what,
            bound: Bound::Fraction,
        }
    }

    pub const fn finite(what: &'static str) -> Rule {
        Rule {
            what,
            bound: Bound::Finite,
        }
    }

    pub const fn non_zero(what: &'static str) -> Rule {
        Rule {
            what,
            bound: Bound::NonZero,
        }
    }

    pub const fn within(
        what: &'static str,
        (min, max): (f64, f64),
        unit: &'static str,
        why: &'static str,
    ) -> Rule {
        Rule {
            what,
            bound: Bound::Within {
                min,
                max,
                unit,
                why,
            },
        }
    }

    /// `None` when `value` is allowed, else the rule it breaks.
    fn broken_by(self, value: f64) -> Option<String> {
        let (holds, bound) = match self.bound {
            Bound::Positive => (value > 0.0, "> 0".to_string()),
            Bound::NonNegative => (value >= 0.0, ">= 0".to_string()),
            Bound::Fraction => (value > 0.0 && value <= 1.0, "in (0, 1]".to_string()),
            Bound::Finite => (true, "finite".to_string()),
            Bound::NonZero => (value != 0.0, "nonzero".to_string()),
            Bound::Within {
                min,
                max,
                unit,
                why,
            } => (
                (min..=max).contains(&value),
                format!("between {min} and {max} {unit} ({why})"),
            ),
        };
        if !value.is_finite() {
            Some(format!("{} must be a finite number", self.what))
        } else if !holds {
            Some(format!("{} must be {bound}", self.what))
        } else {
            None
        }
    }
}

/// A checked number with where it came from.
#[derive(Clone, Debug)]
pub(super) struct Number<'a> {
    pub value: f64,
    pub origin: &'a Origin,
    /// The dotted key, for messages.
    pub key: String,
}

/// Reads one table. Opening it rejects keys it does not accept; `take_*`
/// mark keys consumed; [`Reader::finish`] reports any key left over.
#[derive(Debug)]
pub(super) struct Reader<'a> {
    /// The rig file's name, for errors about things that are absent.
    file: &'a str,
    /// Dotted path of this table, "" for the top level; an element of an
    /// array of tables has its 0-based index: `channel[1]`.
    path: String,
    /// The table as messages name it: `[model]`, `[[channel]]`, "" for the
    /// top level; the same spelling as [`Home`] gives.
    label: String,
    /// Where the table was opened (its `[header]`), if it exists.
    header: Option<&'a Origin>,
    entries: &'a [Entry],
    taken: Vec<bool>,
    accepted: &'static [&'static str],
    /// The table where a key belongs, for keys written in the wrong one.
    home: Home,
}

/// Which table accepts a key, if any, spelled as its header (`[model]`,
/// `[[channel]]`; "" for the top level).
pub(super) type Home = fn(&str) -> Option<&'static str>;

/// Values at or below this are integers that an f64 holds exactly (the
/// document keeps TOML integers as f64); integer keys stay within it.
pub(super) const MAX_EXACT_INTEGER: u64 = 1 << 53;

impl<'a> Reader<'a> {
    /// The top-level table of a document.
    pub fn root(
        file: &'a str,
        table: &'a Table,
        accepted: &'static [&'static str],
        home: Home,
    ) -> Result<Self, RigError> {
        let place = (String::new(), String::new(), None);
        Reader::open(file, place, table, (accepted, home))
    }

    /// `place` is (path, label, header).
    fn open(
        file: &'a str,
        (path, label, header): (String, String, Option<&'a Origin>),
        table: &'a Table,
        (accepted, home): (&'static [&'static str], Home),
    ) -> Result<Self, RigError> {
        let reader = Reader {
            file,
            path,
            label,
            header,
            entries: &table.entries,
            taken: vec![false; table.entries.len()],
            accepted,
            home,
        };
        match reader
            .entries
            .iter()
            .find(|e| !accepted.contains(&e.key.as_str()))
        {
            Some(entry) => Err(reader.unknown(entry, None)),
            None => Ok(reader),
        }
    }

    /// A table that is absent from the file: every key takes its default.
    pub fn absent(&self, key: &str, accepted: &'static [&'static str]) -> Reader<'a> {
        Reader {
            file: self.file,
            path: self.dotted(key),
            label: table_label(&self.dotted(key)),
            header: None,
            entries: &[],
            taken: Vec::new(),
            accepted,
            home: self.home,
        }
    }

    /// Narrow the accepted keys to `valid` once a selector (e.g.
    /// `model.layout`) is known; a key that only another choice accepts is
    /// an unknown key that says which choice needs it.
    pub fn only(
        &mut self,
        valid: &'static [&'static str],
        selector: &str,
        choices: &[(&str, &[&str])],
    ) -> Result<(), RigError> {
        self.accepted = valid;
        let Some(entry) = self
            .entries
            .iter()
            .find(|e| !valid.contains(&e.key.as_str()))
        else {
            return Ok(());
        };
        let needed_by: Vec<String> = choices
            .iter()
            .filter(|(_, keys)| keys.contains(&entry.key.as_str()))
            .map(|(name, _)| format!("{selector} = \"{name}\""))
            .collect();
        let note = (!needed_by.is_empty()).then(|| format!("it needs {}", needed_by.join(" or ")));
        Err(self.unknown(entry, note))
    }

    /// Report the first key nobody took.
    pub fn finish(self) -> Result<(), RigError> {
        match self
            .entries
            .iter()
            .zip(&self.taken)
            .find(|(_, taken)| !**taken)
        {
            Some((entry, _)) => Err(self.unknown(entry, None)),
            None => Ok(()),
        }
    }

    /// `path.key`, as errors and `Rig::value` spell it.
    pub fn dotted(&self, key: &str) -> String {
        if self.path.is_empty() {
            key.to_string()
        } else {
            format!("{}.{key}", self.path)
        }
    }

    fn take(&mut self, key: &str) -> Option<&'a Node> {
        debug_assert!(self.accepted.contains(&key), "{key} taken but not accepted");
        let index = self.entries.iter().position(|e| e.key == key)?;
        self.taken[index] = true;
        Some(&self.entries[index].node)
    }

    /// An optional number (integers accepted), checked against `rule`.
    pub fn number(&mut self, key: &str, rule: Rule) -> Result<Option<Number<'a>>, RigError> {
        let Some(node) = self.take(key) else {
            return Ok(None);
        };
        let value = match node.value {
            Value::Float(v) | Value::Integer(v) => v,
            _ => return Err(self.wrong_type(key, node, "a number")),
        };
        if let Some(rule) = rule.broken_by(value) {
            return Err(RigError::Invalid {
                origin: node.origin.clone(),
                key: self.dotted(key),
                value,
                rule,
            });
        }
        Ok(Some(Number {
            value,
            origin: &node.origin,
            key: self.dotted(key),
        }))
    }

    pub fn required(&mut self, key: &str, rule: Rule) -> Result<f64, RigError> {
        match self.number(key, rule)? {
            Some(n) => Ok(n.value),
            None => Err(self.missing(key, None)),
        }
    }

    pub fn optional(&mut self, key: &str, rule: Rule, default: f64) -> Result<f64, RigError> {
        Ok(self.number(key, rule)?.map_or(default, |n| n.value))
    }

    /// An optional string.
    pub fn string(&mut self, key: &str) -> Result<Option<(&'a str, &'a Origin)>, RigError> {
        let Some(node) = self.take(key) else {
            return Ok(None);
        };
        match &node.value {
            Value::String(s) => Ok(Some((s, &node.origin))),
            _ => Err(self.wrong_type(key, node, "a string")),
        }
    }

    pub fn required_string(&mut self, key: &str) -> Result<&'a str, RigError> {
        match self.string(key)? {
            Some((s, _)) => Ok(s),
            None => Err(self.missing(key, None)),
        }
    }

    /// An optional string that must not be empty (a port, a path, a name).
    pub fn word(&mut self, key: &str) -> Result<Option<(&'a str, &'a Origin)>, RigError> {
        let Some(node) = self.take(key) else {
            return Ok(None);
        };
        match &node.value {
            Value::String(s) if !s.is_empty() => Ok(Some((s, &node.origin))),
            _ => Err(self.wrong_type(key, node, "a non-empty string")),
        }
    }

    pub fn required_word(&mut self, key: &str) -> Result<(&'a str, &'a Origin), RigError> {
        self.word(key)?.ok_or_else(|| self.missing(key, None))
    }

    /// An optional array of non-empty strings (at least one).
    pub fn strings(&mut self, key: &str) -> Result<Option<(Vec<String>, &'a Origin)>, RigError> {
        let Some(node) = self.take(key) else {
            return Ok(None);
        };
        let Value::Array(items) = &node.value else {
            return Err(self.wrong_type(key, node, "an array of strings"));
        };
        let mut out = Vec::with_capacity(items.len());
        for item in items {
            match &item.value {
                Value::String(s) if !s.is_empty() => out.push(s.clone()),
                _ => return Err(self.wrong_type(key, item, "a non-empty string")),
            }
        }
        if out.is_empty() {
            return Err(self.wrong_type(key, node, "a non-empty array of strings"));
        }
        Ok(Some((out, &node.origin)))
    }

    /// An optional boolean.
    pub fn boolean(&mut self, key: &str) -> Result<Option<bool>, RigError> {
        let Some(node) = self.take(key) else {
            return Ok(None);
        };
        match node.value {
            Value::Boolean(b) => Ok(Some(b)),
            _ => Err(self.wrong_type(key, node, "a boolean (true or false)")),
        }
    }

    /// An optional integer in `range` (within [`MAX_EXACT_INTEGER`]); `what`
    /// names it in the rule, e.g. "a start bit".
    pub fn integer(
        &mut self,
        key: &str,
        what: &str,
        range: std::ops::RangeInclusive<u64>,
    ) -> Result<Option<(u64, &'a Origin)>, RigError> {
        debug_assert!(*range.end() <= MAX_EXACT_INTEGER);
        let Some(node) = self.take(key) else {
            return Ok(None);
        };
        self.integer_value(key, node, what, range).map(Some)
    }

    fn integer_value(
        &self,
        key: &str,
        node: &'a Node,
        what: &str,
        range: std::ops::RangeInclusive<u64>,
    ) -> Result<(u64, &'a Origin), RigError> {
        let Value::Integer(value) = node.value else {
            return Err(self.wrong_type(key, node, "an integer"));
        };
        let (low, high) = (*range.start() as f64, *range.end() as f64);
        if !(low..=high).contains(&value) {
            return Err(RigError::Invalid {
                origin: node.origin.clone(),
                key: self.dotted(key),
                value,
                rule: format!(
                    "{what} must be an integer in {}..={}",
                    range.start(),
                    range.end()
                ),
            });
        }
        Ok((value as u64, &node.origin))
    }

    /// A field of a delimited line: a 0-based index (`3`) or a header name
    /// (`"accel_z"`).
    pub fn field(&mut self, key: &str) -> Result<Option<FieldRef>, RigError> {
        let Some(node) = self.take(key) else {
            return Ok(None);
        };
        match &node.value {
            Value::String(name) if !name.is_empty() => Ok(Some(FieldRef::Name(name.clone()))),
            Value::Integer(_) => {
                let (index, _) =
                    self.integer_value(key, node, "a field index", 0..=MAX_EXACT_INTEGER)?;
                Ok(Some(FieldRef::Index(index as usize)))
            }
            _ => Err(self.wrong_type(
                key,
                node,
                "a 0-based field index or a non-empty header name",
            )),
        }
    }

    /// A required string that must be one of `names`; gives the value at
    /// the same index.
    pub fn choice<T: Copy>(
        &mut self,
        key: &str,
        names: &'static [&'static str],
        values: &[T],
    ) -> Result<T, RigError> {
        self.choice_or(key, names, values)?
            .ok_or_else(|| self.missing(key, None))
    }

    /// An optional string that must be one of `names`.
    pub fn choice_or<T: Copy>(
        &mut self,
        key: &str,
        names: &'static [&'static str],
        values: &[T],
    ) -> Result<Option<T>, RigError> {
        debug_assert_eq!(names.len(), values.len());
        let Some((text, origin)) = self.string(key)? else {
            return Ok(None);
        };
        if let Some(index) = names.iter().position(|name| *name == text) {
            return Ok(Some(values[index]));
        }
        Err(RigError::UnknownChoice {
            origin: origin.clone(),
            key: self.dotted(key),
            value: text.to_string(),
            suggestion: nearest(text, names),
            accepted: names,
        })
    }

    /// An optional sub-table, opened with its accepted keys.
    pub fn table(
        &mut self,
        key: &str,
        accepted: &'static [&'static str],
    ) -> Result<Option<Reader<'a>>, RigError> {
        let Some(node) = self.take(key) else {
            return Ok(None);
        };
        let Value::Table(table) = &node.value else {
            return Err(self.wrong_type(key, node, "a table"));
        };
        let path = self.dotted(key);
        let place = (path.clone(), table_label(&path), Some(&node.origin));
        Reader::open(self.file, place, table, (accepted, self.home)).map(Some)
    }

    /// An array of tables (`[[key]]`, or an array of inline tables), each
    /// element opened with `accepted` as `key[i]`; with `lone_table`, a
    /// plain `[key]` table is read as an array of one (named `key`). Absent:
    /// no elements.
    pub fn tables(
        &mut self,
        key: &str,
        accepted: &'static [&'static str],
        lone_table: bool,
    ) -> Result<Vec<Reader<'a>>, RigError> {
        let Some(node) = self.take(key) else {
            return Ok(Vec::new());
        };
        let keys = (accepted, self.home);
        let path = self.dotted(key);
        let items = match &node.value {
            Value::Table(table) if lone_table => {
                let place = (path.clone(), table_label(&path), Some(&node.origin));
                return Ok(vec![Reader::open(self.file, place, table, keys)?]);
            }
            Value::Array(items) => items,
            _ => {
                let expected = match lone_table {
                    true => "a table or an array of tables",
                    false => "an array of tables",
                };
                return Err(self.wrong_type(key, node, expected));
            }
        };
        let mut readers = Vec::with_capacity(items.len());
        for (index, item) in items.iter().enumerate() {
            let element = format!("{key}[{index}]");
            let Value::Table(table) = &item.value else {
                return Err(self.wrong_type(&element, item, "a table"));
            };
            let place = (
                self.dotted(&element),
                format!("[[{path}]]"),
                Some(&item.origin),
            );
            readers.push(Reader::open(self.file, place, table, keys)?);
        }
        Ok(readers)
    }

    /// Where this table starts: its `[header]`, or the `{` of an inline
    /// table (what `Channel::origin` records).
    pub fn origin(&self) -> Option<&'a Origin> {
        self.header
    }

    pub fn required_table(
        &mut self,
        key: &str,
        accepted: &'static [&'static str],
    ) -> Result<Reader<'a>, RigError> {
        self.table(key, accepted)?
            .ok_or_else(|| self.missing_table(key, accepted))
    }

    /// A required table is absent; `keys` are what it would hold.
    pub fn missing_table(&self, key: &str, keys: &[&str]) -> RigError {
        RigError::MissingTable {
            location: self.file.to_string(),
            table: self.dotted(key),
            keys: keys.iter().map(|k| k.to_string()).collect(),
        }
    }

    /// A required key is absent; `alternative` is another key that would do.
    pub fn missing(&self, key: &str, alternative: Option<&str>) -> RigError {
        RigError::MissingKey {
            location: self
                .header
                .map_or_else(|| self.file.to_string(), Origin::to_string),
            key: self.dotted(key),
            table: if self.label.is_empty() {
                "the top level".to_string()
            } else {
                self.label.clone()
            },
            alternative: alternative.map(|a| self.dotted(a)),
        }
    }

    fn wrong_type(&self, key: &str, node: &Node, expected: &'static str) -> RigError {
        RigError::WrongType {
            origin: node.origin.clone(),
            key: self.dotted(key),
            expected,
            found: node.value.describe(),
        }
    }

    fn unknown(&self, entry: &Entry, note: Option<String>) -> RigError {
        // A key that is spelled right but in the wrong table is the likelier
        // slip than a near miss of a key of this table.
        let note = note.or_else(|| self.elsewhere(&entry.key));
        let suggestion = match note {
            Some(_) => None,
            None => nearest(&entry.key, self.accepted),
        };
        RigError::UnknownKey {
            origin: entry.key_origin.clone(),
            key: self.dotted(&entry.key),
            suggestion,
            accepted: self.accepted,
            note,
        }
    }

    /// "it belongs in [harvester]" for a known key in the wrong table.
    fn elsewhere(&self, key: &str) -> Option<String> {
        match (self.home)(key)? {
            home if home == self.label => None,
            "" => Some("it belongs at the top level".to_string()),
            home => Some(format!("it belongs in {home}")),
        }
    }
}

/// `[model.front]`; a table inside an array element has no header of its
/// own to show, so it is named by its dotted path: `` `channel[0].can` ``.
fn table_label(path: &str) -> String {
    match path.contains('[') {
        true => format!("`{path}`"),
        false => format!("[{path}]"),
    }
}

/// The candidate closest to `word`, if any is close enough to be the one
/// meant (a typo, a dropped unit suffix, a prefix).
pub(super) fn nearest<'k>(word: &str, candidates: &[&'k str]) -> Option<&'k str> {
    let score = |c: &str| strsim::jaro_winkler(word, c);
    let close = |c: &str| {
        strsim::normalized_damerau_levenshtein(word, c) >= 0.6
            || score(c) >= 0.85
            || (word.len() >= 2 && c.starts_with(word))
    };
    candidates
        .iter()
        .copied()
        .filter(|c| close(c))
        .max_by(|a, b| score(a).total_cmp(&score(b)))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nearest_finds_typos_and_prefixes_but_not_noise() {
        let keys = ["bl_tm", "coil_resistance_ohm", "coil_inductance_h"];
        assert_eq!(nearest("bl_t", &keys), Some("bl_tm"));
        assert_eq!(
            nearest("coil_resistance", &keys),
            Some("coil_resistance_ohm")
        );
        assert_eq!(
            nearest("coil_inductnace_h", &keys),
            Some("coil_inductance_h")
        );
        assert_eq!(nearest("colour", &keys), None);
        let layouts = ["quarter-car", "half-car", "full-car"];
        assert_eq!(nearest("quater-car", &layouts), Some("quarter-car"));
        assert_eq!(nearest("full", &layouts), Some("full-car"));
    }

    #[test]
    fn rules_say_what_is_broken() {
        let mass = Rule::positive("a mass");
        assert_eq!(mass.broken_by(1.0), None);
        assert_eq!(mass.broken_by(0.0).unwrap(), "a mass must be > 0");
        assert_eq!(
            mass.broken_by(f64::INFINITY).unwrap(),
            "a mass must be a finite number"
        );
        let damping = Rule::non_negative("a damping coefficient");
        assert_eq!(damping.broken_by(0.0), None);
        assert!(damping.broken_by(-1e-9).is_some());
        assert!(damping.broken_by(f64::NAN).is_some());
        let efficiency = Rule::fraction("an efficiency");
        assert_eq!(efficiency.broken_by(1.0), None);
        assert_eq!(
            efficiency.broken_by(1.01).unwrap(),
            "an efficiency must be in (0, 1]"
        );
        assert!(efficiency.broken_by(0.0).is_some());
    }
}
