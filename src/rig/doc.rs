//! The raw rig document: TOML values with the origin of each, and `--set`
//! overrides. Owned by the rig parser; nothing here knows key meanings.
//!
//! [`Document::read`] turns TOML text into a small tree of [`Node`]s, each
//! carrying the [`Origin`] (file, 1-based line and column) it came from;
//! [`Document::apply`] lays an [`Override`] on top, so values from `--set`
//! carry their argument as origin. Key meanings, defaults and checks live in
//! `parse`.

use super::parse::RigError;
use std::fmt;
use toml::Spanned;
use toml::de::{DeTable, DeValue};

/// Where a value came from, for error messages.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Origin {
    /// A position in a rig file (1-based line and column).
    File {
        origin: String,
        line: usize,
        column: usize,
    },
    /// A `--set key=value` command-line argument.
    Override { argument: String },
    /// Made from another command-line argument, e.g. the file `convert`
    /// reads (a source the rig file does not declare): shown as written,
    /// e.g. `convert daq.csv`.
    Argument { argument: String },
}

impl fmt::Display for Origin {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Origin::File {
                origin,
                line,
                column,
            } => write!(f, "{origin}:{line}:{column}"),
            Origin::Override { argument } => write!(f, "--set {argument}"),
            Origin::Argument { argument } => write!(f, "{argument}"),
        }
    }
}

impl Origin {
    /// True for values given with `--set` (they win over derived forms in
    /// the file, see `parse`).
    pub fn is_override(&self) -> bool {
        matches!(self, Origin::Override { .. })
    }
}

/// One `--set key=value` override: a dotted key and a TOML value text.
#[derive(Clone, Debug, PartialEq)]
pub struct Override {
    /// Dotted key, e.g. `harvester.bl_tm`.
    pub key: String,
    /// The value as TOML text, e.g. `86.8` or `"direct"`.
    pub value: String,
}

impl Override {
    /// Parse `key=value` as given on the command line. A value that is not
    /// valid TOML (a bare word such as `direct`) is taken as a string.
    pub fn parse(argument: &str) -> Result<Override, String> {
        let (key, value) = argument.split_once('=').ok_or_else(|| {
            format!("--set {argument}: expected key=value, e.g. harvester.bl_tm=86.8")
        })?;
        let key = key.trim();
        if key.is_empty() {
            return Err(format!("--set {argument}: the key before '=' is empty"));
        }
        Ok(Override {
            key: key.to_string(),
            value: value.trim().to_string(),
        })
    }

    /// A numeric override, as identification uses.
    pub fn number(key: &str, value: f64) -> Override {
        Override {
            key: key.to_string(),
            value: format!("{value:?}"),
        }
    }

    /// The argument as the user would have typed it, for [`Origin`].
    pub fn argument(&self) -> String {
        format!("{}={}", self.key, self.value)
    }
}

/// A value with where it came from.
#[derive(Clone, Debug, PartialEq)]
pub(super) struct Node {
    pub origin: Origin,
    pub value: Value,
}

/// A TOML value, reduced to what the rig parser needs.
#[derive(Clone, Debug, PartialEq)]
pub(super) enum Value {
    String(String),
    Integer(f64),
    Float(f64),
    Boolean(bool),
    Datetime(String),
    Array(Vec<Node>),
    Table(Table),
}

impl Value {
    /// The TOML type name, for "expected X, found Y" messages.
    pub fn type_name(&self) -> &'static str {
        match self {
            Value::String(_) => "string",
            Value::Integer(_) => "integer",
            Value::Float(_) => "float",
            Value::Boolean(_) => "boolean",
            Value::Datetime(_) => "datetime",
            Value::Array(_) => "array",
            Value::Table(_) => "table",
        }
    }

    /// A short description for error messages, e.g. `string "heavy"`.
    pub fn describe(&self) -> String {
        match self {
            Value::String(s) => format!("string {s:?}"),
            Value::Integer(v) | Value::Float(v) => format!("{} {v}", self.type_name()),
            Value::Boolean(b) => format!("boolean {b}"),
            Value::Datetime(d) => format!("datetime {d}"),
            Value::Array(_) | Value::Table(_) => self.type_name().to_string(),
        }
    }
}

/// One `key = value` of a table, in file order.
#[derive(Clone, Debug, PartialEq)]
pub(super) struct Entry {
    pub key: String,
    /// Where the key itself is written (for unknown-key errors).
    pub key_origin: Origin,
    pub node: Node,
}

/// A TOML table: its entries in the order they appear in the file.
#[derive(Clone, Debug, Default, PartialEq)]
pub(super) struct Table {
    pub entries: Vec<Entry>,
}

impl Table {
    pub fn get(&self, key: &str) -> Option<&Entry> {
        self.entries.iter().find(|e| e.key == key)
    }

    fn get_mut(&mut self, key: &str) -> Option<&mut Entry> {
        self.entries.iter_mut().find(|e| e.key == key)
    }
}

/// A parsed rig file with overrides applied.
#[derive(Clone, Debug, PartialEq)]
pub(super) struct Document {
    /// The file's name in messages (usually its path).
    pub origin: String,
    pub root: Table,
}

impl Document {
    /// Parse TOML text; a syntax error names file, line and column.
    pub fn read(text: &str, origin: &str) -> Result<Document, RigError> {
        let locator = Locator::File(Lines::new(text, origin));
        match DeTable::parse(text) {
            Ok(root) => Ok(Document {
                origin: origin.to_string(),
                root: locator.table(root.get_ref()),
            }),
            Err(error) => Err(RigError::Syntax {
                origin: locator.at(error.span().map_or(0, |s| s.start)),
                message: error.message().trim().to_string(),
            }),
        }
    }

    /// Lay one `--set` override on top: intermediate tables are created as
    /// needed, an existing value is replaced.
    pub fn apply(&mut self, set: &Override) -> Result<(), RigError> {
        let origin = Origin::Override {
            argument: set.argument(),
        };
        let path: Vec<&str> = set.key.split('.').map(str::trim).collect();
        if path.iter().any(|p| p.is_empty()) {
            return Err(RigError::BadOverride {
                origin,
                problem: format!("the key `{}` has an empty part", set.key),
            });
        }
        let node = override_value(&set.value, &origin);
        insert(&mut self.root, &path, node, &origin)
    }
}

/// Parse an override's value text; a bare word is a string. `NaN` (what
/// `Override::number` writes for a NaN) is kept a number so the range check,
/// not the type check, reports it.
fn override_value(text: &str, origin: &Origin) -> Node {
    let fixed = Locator::Fixed(origin.clone());
    match DeValue::parse(text) {
        Ok(value) => fixed.node(&value),
        Err(_) if text == "NaN" => Node {
            origin: origin.clone(),
            value: Value::Float(f64::NAN),
        },
        Err(_) => Node {
            origin: origin.clone(),
            value: Value::String(text.to_string()),
        },
    }
}

fn insert(table: &mut Table, path: &[&str], node: Node, origin: &Origin) -> Result<(), RigError> {
    let (first, rest) = path.split_first().expect("split('.') yields one part");
    if rest.is_empty() {
        match table.get_mut(first) {
            Some(entry) => {
                entry.key_origin = origin.clone();
                entry.node = node;
            }
            None => table.entries.push(Entry {
                key: first.to_string(),
                key_origin: origin.clone(),
                node,
            }),
        }
        return Ok(());
    }
    if table.get(first).is_none() {
        table.entries.push(Entry {
            key: first.to_string(),
            key_origin: origin.clone(),
            node: Node {
                origin: origin.clone(),
                value: Value::Table(Table::default()),
            },
        });
    }
    let entry = table.get_mut(first).expect("just ensured");
    let at = entry.node.origin.clone();
    match &mut entry.node.value {
        // A lone `[source]` table is reached as `source.NAME.KEY` or
        // `source.0.KEY` too, as if it were the array's one element.
        Value::Table(inner) if rest.len() > 1 && is_lone_element(inner, rest[0]) => {
            insert(inner, &rest[1..], node, origin)
        }
        Value::Table(inner) => insert(inner, rest, node, origin),
        Value::Array(items) => {
            let inner = element(items, first, rest, &at, origin)?;
            insert(inner, &rest[1..], node, origin)
        }
        other => Err(RigError::BadOverride {
            origin: origin.clone(),
            problem: format!(
                "`{first}` is {} {} ({}), not a table",
                article(other.type_name()),
                other.type_name(),
                entry.node.origin
            ),
        }),
    }
}

/// The table of an array of tables (`[[source]]`) that `rest[0]` picks,
/// by its `name` or by its 0-based index, with a key left to set inside it
/// (`source.daq.port`, `source.0.port`).
fn element<'a>(
    items: &'a mut [Node],
    first: &str,
    rest: &[&str],
    at: &Origin,
    origin: &Origin,
) -> Result<&'a mut Table, RigError> {
    let wanted = rest[0];
    let names = element_names(items);
    let found = match wanted.parse::<usize>() {
        Ok(index) => (index < items.len()).then_some(index),
        Err(_) => names.iter().position(|n| n == wanted),
    };
    let problem = match found {
        Some(index) if rest.len() > 1 => match &mut items[index].value {
            Value::Table(table) => return Ok(table),
            other => format!(
                "`{first}.{index}` is {} {}, not a table",
                article(other.type_name()),
                other.type_name()
            ),
        },
        Some(_) => format!("`{first}.{wanted}` is a whole table: name a key inside it"),
        None => {
            let key = rest.last().expect("rest is not empty");
            format!(
                "`{first}` is an array ({at}): pick one of its {} tables by name or index, \
                 e.g. `{first}.{}.{key}` or `{first}.0.{key}` (names: {})",
                items.len(),
                names.first().map_or("NAME", String::as_str),
                names.join(", ")
            )
        }
    };
    Err(RigError::BadOverride {
        origin: origin.clone(),
        problem,
    })
}

/// Whether `part` names a lone table itself (its `name`, or index 0)
/// rather than a key inside it.
fn is_lone_element(table: &Table, part: &str) -> bool {
    if table.get(part).is_some() {
        return false;
    }
    let lone = Node {
        origin: Origin::Argument {
            argument: String::new(),
        },
        value: Value::Table(table.clone()),
    };
    part == "0" || element_names(std::slice::from_ref(&lone))[0] == part
}

/// The array elements' names, for lookup and messages: each one's `name`,
/// else the name the source parser gives an unnamed `[[source]]`: its
/// `kind`, then `kind2`, `kind3`, ... for later ones of the same kind
/// (`parse::sources::default_name`); else its index.
fn element_names(items: &[Node]) -> Vec<String> {
    let word = |node: &Node, key: &str| match &node.value {
        Value::Table(table) => table.get(key).and_then(|e| match &e.node.value {
            Value::String(s) => Some(s.clone()),
            _ => None,
        }),
        _ => None,
    };
    let kinds: Vec<Option<String>> = items.iter().map(|n| word(n, "kind")).collect();
    let names = items.iter().enumerate().map(|(index, node)| {
        word(node, "name").unwrap_or_else(|| match &kinds[index] {
            Some(kind) => match kinds[..index]
                .iter()
                .filter(|k| k.as_ref() == Some(kind))
                .count()
            {
                0 => kind.clone(),
                n => format!("{kind}{}", n + 1),
            },
            None => index.to_string(),
        })
    });
    names.collect()
}

fn article(word: &str) -> &'static str {
    match word.starts_with(['a', 'e', 'i', 'o', 'u']) {
        true => "an",
        false => "a",
    }
}

/// Byte offsets to 1-based line and column (in characters).
#[derive(Debug)]
struct Lines<'t> {
    text: &'t str,
    origin: &'t str,
    /// Byte offset of the start of each line.
    starts: Vec<usize>,
}

impl<'t> Lines<'t> {
    fn new(text: &'t str, origin: &'t str) -> Self {
        let starts = std::iter::once(0)
            .chain(text.match_indices('\n').map(|(i, _)| i + 1))
            .collect();
        Lines {
            text,
            origin,
            starts,
        }
    }

    fn at(&self, offset: usize) -> Origin {
        let offset = offset.min(self.text.len());
        let line = self.starts.partition_point(|&s| s <= offset) - 1;
        let start = self.starts[line];
        let column = self
            .text
            .get(start..offset)
            .map_or(offset - start, |s| s.chars().count());
        Origin::File {
            origin: self.origin.to_string(),
            line: line + 1,
            column: column + 1,
        }
    }
}

/// Gives every converted value its origin: a file position, or one fixed
/// origin for everything inside an override's value.
enum Locator<'t> {
    File(Lines<'t>),
    Fixed(Origin),
}

impl Locator<'_> {
    fn at(&self, offset: usize) -> Origin {
        match self {
            Locator::File(lines) => lines.at(offset),
            Locator::Fixed(origin) => origin.clone(),
        }
    }

    fn table(&self, table: &DeTable<'_>) -> Table {
        let mut entries: Vec<Entry> = table
            .iter()
            .map(|(key, value)| Entry {
                key: key.get_ref().to_string(),
                key_origin: self.at(key.span().start),
                node: self.node(value),
            })
            .collect();
        // The TOML map is sorted by key; errors read better in file order.
        let position = |e: &Entry| match &e.key_origin {
            Origin::File { line, column, .. } => (*line, *column),
            Origin::Override { .. } | Origin::Argument { .. } => (usize::MAX, 0),
        };
        entries.sort_by_key(position);
        Table { entries }
    }

    fn node(&self, value: &Spanned<DeValue<'_>>) -> Node {
        let converted = match value.get_ref() {
            DeValue::String(s) => Value::String(s.to_string()),
            DeValue::Integer(i) => Value::Integer(integer(i.as_str(), i.radix())),
            DeValue::Float(f) => Value::Float(float(f.as_str())),
            DeValue::Boolean(b) => Value::Boolean(*b),
            DeValue::Datetime(d) => Value::Datetime(d.to_string()),
            DeValue::Array(items) => Value::Array(items.iter().map(|v| self.node(v)).collect()),
            DeValue::Table(t) => Value::Table(self.table(t)),
        };
        Node {
            origin: self.at(value.span().start),
            value: converted,
        }
    }
}

/// A TOML integer as f64 (every rig quantity is a real number).
fn integer(digits: &str, radix: u32) -> f64 {
    let (negative, digits) = match digits.strip_prefix('-') {
        Some(rest) => (true, rest),
        None => (false, digits.strip_prefix('+').unwrap_or(digits)),
    };
    let digits = digits.replace('_', "");
    let magnitude = u128::from_str_radix(&digits, radix).map_or(f64::NAN, |m| m as f64);
    if negative { -magnitude } else { magnitude }
}

/// A TOML float (`1_000.5`, `inf`, `-nan`, ...) as f64.
fn float(text: &str) -> f64 {
    text.replace('_', "").parse().unwrap_or(f64::NAN)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn doc(text: &str) -> Document {
        Document::read(text, "t.toml").unwrap()
    }

    fn position(origin: &Origin) -> (usize, usize) {
        match origin {
            Origin::File { line, column, .. } => (*line, *column),
            Origin::Override { .. } | Origin::Argument { .. } => {
                panic!("expected a file origin, got {origin}")
            }
        }
    }

    #[test]
    fn keys_and_values_carry_line_and_column() {
        let d = doc("name = \"x\"\n\n[model]\n  m1_kg = 3.99\n");
        let model = d.root.get("model").unwrap();
        assert_eq!(position(&model.node.origin), (3, 1));
        let Value::Table(t) = &model.node.value else {
            panic!("model is not a table")
        };
        let m1 = t.get("m1_kg").unwrap();
        assert_eq!(position(&m1.key_origin), (4, 3));
        assert_eq!(position(&m1.node.origin), (4, 11));
        assert_eq!(m1.node.value, Value::Float(3.99));
    }

    #[test]
    fn columns_count_characters_not_bytes() {
        let text = "a = 1\nx = \"µµ\" # c\n";
        let hash = text.find('#').unwrap();
        let Origin::File { line, column, .. } = Lines::new(text, "t").at(hash) else {
            panic!()
        };
        assert_eq!((line, column), (2, 10));
    }

    #[test]
    fn entries_keep_file_order() {
        let d = doc("zeta = 1\nalpha = 2\n");
        let keys: Vec<&str> = d.root.entries.iter().map(|e| e.key.as_str()).collect();
        assert_eq!(keys, ["zeta", "alpha"]);
    }

    #[test]
    fn numbers_in_every_toml_spelling() {
        assert_eq!(integer("f_f", 16), 255.0);
        assert_eq!(integer("-1_000", 10), -1000.0);
        assert_eq!(float("1_000.5"), 1000.5);
        assert_eq!(float("-inf"), f64::NEG_INFINITY);
        assert!(float("nan").is_nan());
        let d = doc("a = 0x10\nb = 1e3\nc = +inf\n");
        let get = |k: &str| d.root.get(k).unwrap().node.value.clone();
        assert_eq!(get("a"), Value::Integer(16.0));
        assert_eq!(get("b"), Value::Float(1000.0));
        assert_eq!(get("c"), Value::Float(f64::INFINITY));
    }

    #[test]
    fn syntax_error_names_line_and_column() {
        let err = Document::read("name = \"x\"\n[model\n", "t.toml").unwrap_err();
        let RigError::Syntax { origin, .. } = &err else {
            panic!("not a syntax error: {err}")
        };
        assert_eq!(position(origin).0, 2);
        assert!(err.to_string().starts_with("t.toml:2:"), "{err}");
    }

    #[test]
    fn override_creates_tables_and_replaces_values() {
        let mut d = doc("[harvester]\nbl_tm = 2.8\n");
        d.apply(&Override::parse("harvester.bl_tm=86.8").unwrap())
            .unwrap();
        d.apply(&Override::parse("model.drive=direct").unwrap())
            .unwrap();
        let Value::Table(h) = &d.root.get("harvester").unwrap().node.value else {
            panic!()
        };
        let bl = &h.get("bl_tm").unwrap().node;
        assert_eq!(bl.value, Value::Float(86.8));
        assert_eq!(bl.origin.to_string(), "--set harvester.bl_tm=86.8");
        let Value::Table(m) = &d.root.get("model").unwrap().node.value else {
            panic!()
        };
        let drive = &m.get("drive").unwrap().node.value;
        assert_eq!(drive, &Value::String("direct".into()));
    }

    #[test]
    fn override_through_a_value_is_an_error() {
        let mut d = doc("name = \"x\"\n");
        let err = d
            .apply(&Override::parse("name.first=1").unwrap())
            .unwrap_err();
        let text = err.to_string();
        assert!(text.starts_with("--set name.first=1: "), "{text}");
        assert!(text.contains("t.toml:1:8"), "{text}");
    }

    #[test]
    fn nan_override_stays_a_number() {
        let node = override_value(
            &Override::number("k", f64::NAN).value,
            &Origin::Override {
                argument: "k=NaN".into(),
            },
        );
        assert!(matches!(node.value, Value::Float(v) if v.is_nan()));
    }
}
