//! Study parameters and the rig each point of a study is.
//!
//! A parameter is a numeric rig key (`harvester.bl_tm`, `model.m1_kg`,
//! anything `--set` takes) or one the thesis sweeps that the rig file does
//! not hold (section 3.8): `windings`, a multiplier on the coil's turns;
//! `field_t`, the flux density B at a fixed coil length; and
//! `coil_length_m`, the wire length l at a fixed B. Each point becomes a
//! rig by `--set` overrides on the base rig's text, checked as `--set` is.
//! This module owns that mapping; it must not compute responses.

use super::StudyError;
use crate::rig::{Override, Rig};

/// The law a coil with N times the turns follows: the same wire, wound N
/// times as long, in the same field.
pub const WINDINGS_LAW: &str = "windings = N: the same wire wound N times as long in the same field: \
     Bl x N (eq 3.14, l x N), R_e x N (resistance of N times the wire), L_e x N^2 (inductance of N \
     times the turns)";

/// The law of a B or l sweep.
pub const FIELD_LAW: &str = "field_t = B, coil_length_m = l: Bl = B l; a longer coil is more turns of \
     the same wire (R_e x l/l0, L_e x (l/l0)^2); B alone changes only Bl";

const BL: &str = "harvester.bl_tm";
const RE: &str = "harvester.coil_resistance_ohm";
const LE: &str = "harvester.coil_inductance_h";
const LOAD: &str = "harvester.load_resistance_ohm";

/// One study parameter.
#[derive(Clone, Debug, PartialEq)]
pub enum Param {
    /// A numeric rig key, as `--set` spells it.
    Key(String),
    /// Multiplier on the coil's turns ([`WINDINGS_LAW`]).
    Windings,
    /// Flux density B in T at the rig's coil length.
    FieldT,
    /// Coil wire length l in m at the rig's flux density.
    CoilLengthM,
}

impl Param {
    /// Parse a key, checked against the rig's numeric keys.
    pub fn parse(key: &str, rig: &Rig) -> Result<Param, StudyError> {
        match key {
            "windings" => Ok(Param::Windings),
            "field_t" => Ok(Param::FieldT),
            "coil_length_m" => Ok(Param::CoilLengthM),
            _ => {
                let keys = rig.numeric_keys();
                if keys.iter().any(|k| k == key) {
                    Ok(Param::Key(key.to_string()))
                } else {
                    Err(StudyError::UnknownParam {
                        key: key.to_string(),
                        known: keys.join(", "),
                    })
                }
            }
        }
    }

    pub fn name(&self) -> &str {
        match self {
            Param::Key(k) => k,
            Param::Windings => "windings",
            Param::FieldT => "field_t",
            Param::CoilLengthM => "coil_length_m",
        }
    }

    fn is_coil(&self) -> bool {
        matches!(self, Param::FieldT | Param::CoilLengthM)
    }

    /// The base rig's value of this parameter (windings: 1).
    pub fn base_value(&self, base: &Base) -> Result<f64, StudyError> {
        match self {
            Param::Key(k) => base.rig.value(k).ok_or_else(|| StudyError::UnknownParam {
                key: k.clone(),
                known: base.rig.numeric_keys().join(", "),
            }),
            Param::Windings => Ok(1.0),
            Param::FieldT => Ok(base.bl_tm / base.coil_length(self)?),
            Param::CoilLengthM => base.coil_length(self),
        }
    }
}

/// Parameter values of one point of a study.
pub type Point = Vec<(Param, f64)>;

/// `key=value, key=value` for messages and tables.
pub fn describe(point: &[(Param, f64)]) -> String {
    if point.is_empty() {
        return "no change".into();
    }
    point
        .iter()
        .map(|(p, v)| format!("{}={v}", p.name()))
        .collect::<Vec<_>>()
        .join(", ")
}

/// The rig a study starts from, with the coil facts derived parameters need.
#[derive(Clone, Debug)]
pub struct Base {
    pub rig: Rig,
    /// The base coil's wire length l0 in m (Table 3.1: 110.2 m), needed by
    /// `field_t` and `coil_length_m`.
    pub coil_length_m: Option<f64>,
    /// Keep the load matched to the coil at every point (R = R_e, as the
    /// thesis does from Fig 4.42 on): set after every other value.
    pub match_load: bool,
    bl_tm: f64,
    re_ohm: f64,
    le_h: f64,
}

impl Base {
    pub fn new(rig: Rig, coil_length_m: Option<f64>) -> Result<Base, StudyError> {
        let get = |k: &str| {
            rig.value(k).ok_or(StudyError::MissingFact {
                param: "a study",
                needs: "a rig with a [harvester]",
            })
        };
        let (bl_tm, re_ohm, le_h) = (get(BL)?, get(RE)?, get(LE)?);
        Ok(Base {
            rig,
            coil_length_m,
            match_load: false,
            bl_tm,
            re_ohm,
            le_h,
        })
    }

    fn coil_length(&self, p: &Param) -> Result<f64, StudyError> {
        self.coil_length_m.ok_or(StudyError::MissingFact {
            param: if *p == Param::FieldT {
                "field_t"
            } else {
                "coil_length_m"
            },
            needs: "--coil-length-m, the rig's wire length (Table 3.1: 110.2 m)",
        })
    }

    /// The rig at `point`: derived parameters first (from the base coil),
    /// then rig keys, each as a `--set` override.
    pub fn rig_at(&self, point: &[(Param, f64)]) -> Result<Rig, StudyError> {
        let mut overrides = self.rig.overrides.clone();
        overrides.extend(self.coil_overrides(point)?);
        for (p, v) in point {
            if let Param::Key(k) = p {
                overrides.push(Override::number(k, *v));
            }
        }
        let parse = |overrides: &[Override]| {
            Rig::parse(&self.rig.text, &self.rig.origin, overrides).map_err(|source| {
                StudyError::Rig {
                    point: describe(point),
                    source: Box::new(source),
                }
            })
        };
        let rig = parse(&overrides)?;
        if !self.match_load {
            return Ok(rig);
        }
        let coil = rig.value(RE).unwrap_or(self.re_ohm);
        if rig.value(LOAD) == Some(coil) {
            return Ok(rig);
        }
        overrides.push(Override::number(LOAD, coil));
        parse(&overrides)
    }

    /// Bl, R_e and L_e overrides of the derived parameters in `point`.
    fn coil_overrides(&self, point: &[(Param, f64)]) -> Result<Vec<Override>, StudyError> {
        let mut turns = 1.0;
        let mut field = None;
        let mut length = None;
        for (p, v) in point {
            match p {
                Param::Windings => turns *= v,
                Param::FieldT => field = Some(*v),
                Param::CoilLengthM => length = Some(*v),
                Param::Key(_) => {}
            }
        }
        if turns == 1.0 && field.is_none() && length.is_none() {
            return Ok(Vec::new());
        }
        let mut bl = self.bl_tm * turns;
        if let Some(coil) = point.iter().map(|(p, _)| p).find(|p| p.is_coil()) {
            let l0 = self.coil_length(coil)?;
            let b = field.unwrap_or(self.bl_tm / l0);
            let l = length.unwrap_or(l0);
            turns *= l / l0;
            bl = b * l0 * turns;
        }
        Ok(vec![
            Override::number(BL, bl),
            Override::number(RE, self.re_ohm * turns),
            Override::number(LE, self.le_h * turns * turns),
        ])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn base() -> Base {
        let text = include_str!("../../rigs/thesis-2dof-halbach.toml");
        let rig = Rig::parse(text, "<test>", &[]).unwrap();
        Base::new(rig, Some(110.2)).unwrap()
    }

    #[test]
    fn windings_scale_bl_resistance_and_inductance() {
        let rig = base().rig_at(&[(Param::Windings, 10.0)]).unwrap();
        assert!((rig.value(BL).unwrap() - 28.0).abs() < 1e-9);
        assert!((rig.value(RE).unwrap() - 100.0).abs() < 1e-9);
        assert!((rig.value(LE).unwrap() - 0.415).abs() < 1e-9);
        // The load is the user's choice, not the coil's...
        assert_eq!(rig.value(LOAD), Some(10.0));
        // ...unless it is kept matched.
        let mut matched = base();
        matched.match_load = true;
        let rig = matched.rig_at(&[(Param::Windings, 10.0)]).unwrap();
        assert!((rig.value(LOAD).unwrap() - 100.0).abs() < 1e-9);
    }

    #[test]
    fn field_at_fixed_length_scales_bl_alone() {
        let b = base();
        let rig = b.rig_at(&[(Param::FieldT, 0.7874)]).unwrap();
        assert!((rig.value(BL).unwrap() - 0.7874 * 110.2).abs() < 1e-9);
        assert_eq!(rig.value(RE), Some(10.0));
        let b0 = Param::FieldT.base_value(&b).unwrap();
        assert!((b0 - 0.0254).abs() < 1e-4, "B0 {b0}");
    }

    #[test]
    fn longer_coil_is_more_turns() {
        let rig = base()
            .rig_at(&[(Param::FieldT, 0.5), (Param::CoilLengthM, 220.4)])
            .unwrap();
        assert!((rig.value(BL).unwrap() - 110.2).abs() < 1e-9);
        assert!((rig.value(RE).unwrap() - 20.0).abs() < 1e-9);
    }

    #[test]
    fn unknown_key_and_missing_length_are_errors() {
        let b = base();
        assert!(matches!(
            Param::parse("harvester.bl", &b.rig),
            Err(StudyError::UnknownParam { .. })
        ));
        let nolen = Base::new(b.rig.clone(), None).unwrap();
        assert!(matches!(
            nolen.rig_at(&[(Param::FieldT, 0.5)]),
            Err(StudyError::MissingFact { .. })
        ));
    }
}
