//! The effective rig text: the rig file with its `--set` overrides written
//! into it, as TOML that parses, with no overrides, to the same rig. A
//! recording stores it, so that `replay` and `identify` of a recording made
//! with `--set` use the parameters it was made with. It edits the text with
//! `toml_edit` (comments and layout kept) and follows `doc::Document::apply`
//! in how a dotted key reaches a value (tables, a lone `[source]` table by
//! its name or `0`, an array of tables by name or index); where `parse`
//! lets an override win over a derived form in the file (`bl_tm` over the
//! generator constant, ...), the beaten keys are removed. It then parses
//! the result and checks it gives the same rig. Nothing here reads files.

use toml_edit::{DocumentMut, Item, Table};

use super::parse::{RigError, beaten_by_override};
use super::{Origin, Override, Rig};

impl Rig {
    /// The rig as TOML with its overrides applied (the text as read when
    /// there are none). An error says which override could not be written
    /// back, or that the result parses to a different rig.
    pub fn effective_toml(&self) -> Result<String, RigError> {
        if self.overrides.is_empty() {
            return Ok(self.text.clone());
        }
        let mut doc: DocumentMut =
            self.text
                .parse()
                .map_err(|e: toml_edit::TomlError| RigError::BadOverride {
                    origin: Origin::Argument {
                        argument: self.origin.clone(),
                    },
                    problem: format!("cannot re-read the rig text: {e}"),
                })?;
        for o in &self.overrides {
            apply(doc.as_table_mut(), o).map_err(|problem| RigError::BadOverride {
                origin: Origin::Override {
                    argument: o.argument(),
                },
                problem: format!("cannot be written into the recorded rig: {problem}"),
            })?;
        }
        let text = doc.to_string();
        let back = Rig::parse(&text, &self.origin, &[])?;
        if !same_rig(self, &back) {
            return Err(RigError::BadOverride {
                origin: Origin::Argument {
                    argument: self.origin.clone(),
                },
                problem: "the rig text with the overrides written in parses to a different rig"
                    .into(),
            });
        }
        Ok(text)
    }
}

/// The same rig but for where its values came from.
fn same_rig(a: &Rig, b: &Rig) -> bool {
    let blank = || Origin::Argument {
        argument: String::new(),
    };
    let strip = |r: &Rig| {
        let mut r = r.clone();
        r.text.clear();
        r.origin.clear();
        r.overrides.clear();
        r.channels.iter_mut().for_each(|c| c.origin = blank());
        r.sources.iter_mut().for_each(|s| s.origin = blank());
        r
    };
    strip(a) == strip(b)
}

/// The TOML value of an override's text: a bare word is a string (as
/// `doc` takes it); `NaN` stays a number.
fn value_of(text: &str) -> toml_edit::Value {
    match text.parse::<toml_edit::Value>() {
        Ok(v) => v,
        Err(_) if text == "NaN" => toml_edit::Value::from(f64::NAN),
        Err(_) => toml_edit::Value::from(text),
    }
}

fn apply(root: &mut Table, o: &Override) -> Result<(), String> {
    let path: Vec<&str> = o.key.split('.').map(str::trim).collect();
    let (last, tables) = path.split_last().ok_or("empty key")?;
    let table = descend(root, tables)?;
    table.insert(last, Item::Value(value_of(&o.value)));
    for beaten in beaten_by_override(last) {
        table.remove(beaten);
    }
    Ok(())
}

/// The table `path` names below `table`, created as needed.
fn descend<'a>(table: &'a mut Table, path: &[&str]) -> Result<&'a mut Table, String> {
    let Some((first, rest)) = path.split_first() else {
        return Ok(table);
    };
    if !table.contains_key(first) {
        let mut t = Table::new();
        t.set_implicit(true);
        table.insert(first, Item::Table(t));
    }
    let lone = match table.get(first) {
        Some(Item::Table(inner)) => !rest.is_empty() && is_lone_element(inner, rest[0]),
        _ => false,
    };
    match table.get_mut(first).expect("just ensured") {
        Item::Table(inner) => descend(inner, if lone { &rest[1..] } else { rest }),
        Item::ArrayOfTables(items) => {
            let wanted = rest.first().ok_or("an array of tables is not a key")?;
            let index = match wanted.parse::<usize>() {
                Ok(i) => Some(i),
                Err(_) => items.iter().position(|t| element_name(t) == Some(wanted)),
            };
            let inner = index
                .and_then(|i| items.get_mut(i))
                .ok_or_else(|| format!("`{first}` has no element `{wanted}`"))?;
            descend(inner, &rest[1..])
        }
        _ => Err(format!("`{first}` is not a table")),
    }
}

fn element_name(t: &Table) -> Option<&str> {
    t.get("name").and_then(Item::as_str)
}

/// Whether `part` names a lone table itself (its `name`, `0`, or the
/// source kind a `[source]` is named after by default) rather than a key
/// in it.
fn is_lone_element(table: &Table, part: &str) -> bool {
    if table.contains_key(part) {
        return false;
    }
    let name = element_name(table).or_else(|| table.get("kind").and_then(Item::as_str));
    part == "0" || name == Some(part)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn overrides(sets: &[&str]) -> Vec<Override> {
        sets.iter().map(|s| Override::parse(s).unwrap()).collect()
    }

    /// Every rig in `rigs/`, with overrides of every numeric key it has
    /// (one at a time, and all at once): the effective text parses, with
    /// no overrides, to the rig the overrides made.
    #[test]
    fn every_numeric_override_of_every_rig_round_trips() {
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("rigs");
        let mut checked = 0;
        for entry in std::fs::read_dir(dir).unwrap() {
            let path = entry.unwrap().path();
            let base = Rig::load(&path, &[]).unwrap();
            let keys = base.numeric_keys();
            let mut all = Vec::new();
            for key in &keys {
                let value = base.value(key).unwrap() * 1.25 + 0.5;
                let o = Override::number(key, value);
                let Ok(rig) = Rig::parse(&base.text, &base.origin, std::slice::from_ref(&o)) else {
                    continue; // out of range for this key
                };
                let text = rig
                    .effective_toml()
                    .unwrap_or_else(|e| panic!("{}: {key}: {e}", path.display()));
                let back = Rig::parse(&text, &base.origin, &[]).unwrap();
                assert!(same_rig(&rig, &back), "{}: {key}", path.display());
                assert_eq!(back.value(key), Some(value), "{}: {key}", path.display());
                all.push(o);
                checked += 1;
            }
            if let Ok(rig) = Rig::parse(&base.text, &base.origin, &all) {
                let back = Rig::parse(&rig.effective_toml().unwrap(), &base.origin, &[]).unwrap();
                assert!(same_rig(&rig, &back), "{}: all keys", path.display());
            }
        }
        assert!(checked > 50, "only {checked} overrides checked");
    }

    fn rig_file(name: &str) -> Rig {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("rigs")
            .join(name);
        Rig::load(&path, &[]).unwrap()
    }

    #[test]
    fn a_string_with_spaces_is_written_back() {
        let base = rig_file("thesis-2dof-halbach.toml");
        let sets = overrides(&["description=a rig with spaces", "harvester.bl_tm=80"]);
        let rig = Rig::parse(&base.text, &base.origin, &sets).unwrap();
        let back = Rig::parse(&rig.effective_toml().unwrap(), &base.origin, &[]).unwrap();
        assert_eq!(back.description, "a rig with spaces");
        assert_eq!(back.value("harvester.bl_tm"), Some(80.0));
        assert!(same_rig(&rig, &back));
        // Without overrides the text is kept byte for byte.
        assert_eq!(base.effective_toml().unwrap(), base.text);
    }

    /// The file derives the equivalent mass (eq 4.18) and the loss damping
    /// (from efficiencies); `--set` of either wins, and the effective text
    /// must not hold both forms (that is an error when parsed).
    #[test]
    fn an_override_beats_the_derived_form_in_the_text() {
        let base = rig_file("quarter-car-indirect.toml");
        assert!(base.text.contains("efficiency_gearbox"));
        assert!(base.text.contains("flywheel_inertia_kg_m2"));
        let sets = overrides(&[
            "drive.equivalent_mass_kg=3.5",
            "drive.loss_damping_ns_per_m=40",
        ]);
        let rig = Rig::parse(&base.text, &base.origin, &sets).unwrap();
        let text = rig.effective_toml().unwrap();
        assert!(!text.contains("efficiency_gearbox"), "{text}");
        let back = Rig::parse(&text, &base.origin, &[]).unwrap();
        assert_eq!(back.value("drive.equivalent_mass_kg"), Some(3.5));
        assert!(same_rig(&rig, &back));
    }
}
