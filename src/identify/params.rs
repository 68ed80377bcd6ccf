//! The fitted parameters: rig keys, their positive values and the model
//! they make.
//!
//! The fit moves in log-parameters (`theta = ln value`), which keeps every
//! value positive and makes steps relative. Building a model from values
//! by re-parsing the rig (`Rig::with_value`) costs about 30 us a key; for
//! the quarter-car keys whose field can be set directly, and whose change
//! derives nothing else, the field is set in a clone instead. Each such
//! shortcut is checked once against `with_value` at construction and
//! dropped if the two models differ (the indirect drive derives its loss
//! damping from `bl_tm`, so `bl_tm` goes through the parser there). With
//! a `stage`, the model is that corner's suspension stage (`stage`), not
//! the whole rig. This module owns the key <-> value mapping; it must not
//! simulate.

use super::{BaseInput, IdentifyError, stage};
use crate::model::{Model, StateSpace};
use crate::rig::{Layout, Rig};

/// The keys fitted by default (the five of thesis Table 3.1 not weighed
/// or computed from geometry).
pub const DEFAULT_KEYS: [&str; 5] = [
    "harvester.bl_tm",
    "model.c1_ns_per_m",
    "model.c2_ns_per_m",
    "model.k1_n_per_m",
    "model.k2_n_per_m",
];

/// The name a key has in results: without the table prefix for the
/// default keys (`bl_tm`), the full dotted key otherwise.
pub fn display_name(key: &str) -> String {
    if DEFAULT_KEYS.contains(&key) {
        key.rsplit('.').next().unwrap_or(key).to_string()
    } else {
        key.to_string()
    }
}

/// The fitted keys of one rig.
#[derive(Clone, Debug)]
pub struct ParamSpace {
    base: Rig,
    pub keys: Vec<String>,
    /// Whether each key may be set directly in a clone.
    direct: Vec<bool>,
    /// The corner whose suspension stage is the model, if not the rig.
    stage: Option<usize>,
    /// Base inputs of the realisation (more than one: a joint fit).
    inputs: usize,
}

impl ParamSpace {
    pub fn new(
        rig: &Rig,
        keys: &[String],
        stage: Option<usize>,
    ) -> Result<ParamSpace, IdentifyError> {
        for key in keys {
            match rig.value(key) {
                None => {
                    return Err(IdentifyError::UnknownKey {
                        key: key.clone(),
                        known: rig.numeric_keys().join(", "),
                    });
                }
                Some(v) if !(v > 0.0 && v.is_finite()) => {
                    return Err(IdentifyError::NonPositive {
                        key: key.clone(),
                        value: v,
                    });
                }
                Some(_) => {}
            }
        }
        let mut space = ParamSpace {
            base: rig.clone(),
            keys: keys.to_vec(),
            direct: vec![false; keys.len()],
            stage,
            inputs: 1,
        };
        space.inputs = space.model(&space.initial())?.ss.inputs();
        for j in 0..keys.len() {
            space.direct[j] = space.shortcut_agrees(j);
        }
        Ok(space)
    }

    /// The rig's own values of the keys.
    pub fn initial(&self) -> Vec<f64> {
        self.keys
            .iter()
            .map(|k| self.base.value(k).unwrap_or(f64::NAN))
            .collect()
    }

    pub fn base(&self) -> &Rig {
        &self.base
    }

    /// The corner whose suspension stage is fitted, if not the whole rig.
    pub fn stage(&self) -> Option<usize> {
        self.stage
    }

    /// What the realisation's input is: the base displacement for the
    /// whole rig, the wheel acceleration for a stage.
    pub fn input_kind(&self) -> BaseInput {
        match self.stage {
            Some(_) => stage::STAGE_INPUT,
            None => BaseInput::Displacement,
        }
    }

    /// Base inputs of the realisation: 1, or one per wheel of a half or
    /// full car (a joint fit, `joint`).
    pub fn inputs(&self) -> usize {
        self.inputs
    }

    /// States of the realisation (the initial-state unknowns of a segment
    /// whose input the realisation takes as it is).
    pub fn base_states(&self) -> usize {
        self.model(&self.initial()).map_or(0, |m| m.ss.states())
    }

    /// The rig with the keys set to `values`.
    pub fn rig(&self, values: &[f64]) -> Result<Rig, IdentifyError> {
        let mut rig = self.base.clone();
        // The keys without a shortcut first: each re-parses the rig from
        // its text, which would undo a field set in place before it.
        let parsed = |j: &usize| !self.direct[*j];
        let direct = |j: &usize| self.direct[*j];
        for j in (0..self.keys.len())
            .filter(parsed)
            .chain((0..self.keys.len()).filter(direct))
        {
            let (key, v) = (&self.keys[j], values[j]);
            if !(self.direct[j] && set_field(&mut rig, key, v)) {
                rig = rig
                    .with_value(key, v)
                    .map_err(|e| IdentifyError::Rig(e.to_string()))?;
            }
        }
        Ok(rig)
    }

    pub fn model(&self, values: &[f64]) -> Result<Model, IdentifyError> {
        let rig = self.rig(values)?;
        match self.stage {
            Some(h) => stage::stage_model(&rig, h),
            None => Model::from_rig(&rig).map_err(|e| IdentifyError::Model(e.to_string())),
        }
    }

    /// Whether setting key `j` directly gives the parser's model.
    fn shortcut_agrees(&self, j: usize) -> bool {
        let key = &self.keys[j];
        let v = self.base.value(key).unwrap_or(1.0) * 1.1;
        let mut fast = self.base.clone();
        if !set_field(&mut fast, key, v) {
            return false;
        }
        let Ok(slow) = self.base.with_value(key, v) else {
            return false;
        };
        match (Model::from_rig(&fast), Model::from_rig(&slow)) {
            (Ok(a), Ok(b)) => same_realisation(&a.ss, &b.ss),
            _ => false,
        }
    }
}

/// Set a quarter-car field in place; false when the key has no shortcut.
fn set_field(rig: &mut Rig, key: &str, v: f64) -> bool {
    let Some(model) = rig.model.as_mut() else {
        return false;
    };
    if key == "harvester.bl_tm" {
        model.harvester.bl_tm = v;
        return true;
    }
    let Layout::QuarterCar { corner, m2_kg } = &mut model.layout else {
        return false;
    };
    let field = match key {
        "model.m1_kg" => &mut corner.m1_kg,
        "model.m2_kg" => m2_kg,
        "model.k1_n_per_m" => &mut corner.k1_n_per_m,
        "model.k2_n_per_m" => &mut corner.k2_n_per_m,
        "model.c1_ns_per_m" => &mut corner.c1_ns_per_m,
        "model.c2_ns_per_m" => &mut corner.c2_ns_per_m,
        _ => return false,
    };
    *field = v;
    true
}

fn same_realisation(a: &StateSpace, b: &StateSpace) -> bool {
    let close = |x: &nalgebra::DMatrix<f64>, y: &nalgebra::DMatrix<f64>| {
        x.shape() == y.shape() && (x - y).amax() <= 1e-12 * x.amax().max(y.amax()).max(1e-300)
    };
    close(&a.a, &b.a)
        && close(&a.b, &b.b)
        && close(&a.c, &b.c)
        && close(&a.d, &b.d)
        && close(&a.d1, &b.d1)
        && close(&a.d2, &b.d2)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rig(path: &str) -> Rig {
        let text = std::fs::read_to_string(format!("{}/{path}", env!("CARGO_MANIFEST_DIR")))
            .expect("rig file");
        Rig::parse(&text, path, &[]).expect("rig parses")
    }

    fn keys() -> Vec<String> {
        DEFAULT_KEYS.iter().map(|k| k.to_string()).collect()
    }

    #[test]
    fn a_key_set_in_place_survives_a_parsed_key_after_it() {
        // `--fit k2_n_per_m,bl_tm` on the indirect drive: bl_tm is parsed
        // (the loss damping follows from it), k2 set in place.
        let keys = ["model.k2_n_per_m", "harvester.bl_tm"].map(String::from);
        let space = ParamSpace::new(&rig("rigs/quarter-car-indirect.toml"), &keys, None).unwrap();
        assert_eq!(space.direct, vec![true, false]);
        let values = [31000.0, 5.0];
        let fast = space.model(&values).unwrap();
        let mut slow = space.base.clone();
        for (k, v) in keys.iter().zip(values) {
            slow = slow.with_value(k, v).unwrap();
        }
        assert!(same_realisation(
            &fast.ss,
            &Model::from_rig(&slow).unwrap().ss
        ));
    }

    #[test]
    fn shortcuts_match_the_parser_and_are_dropped_where_they_would_not() {
        let direct = ParamSpace::new(&rig("rigs/thesis-2dof-halbach.toml"), &keys(), None).unwrap();
        assert_eq!(direct.direct, vec![true; 5]);
        let values = [3.0, 11.0, 45.0, 9000.0, 8000.0];
        let fast = direct.model(&values).unwrap();
        let mut slow = direct.base.clone();
        for (k, v) in keys().iter().zip(values) {
            slow = slow.with_value(k, v).unwrap();
        }
        assert!(same_realisation(
            &fast.ss,
            &Model::from_rig(&slow).unwrap().ss
        ));
        // The indirect drive's loss damping follows from bl_tm.
        let indirect =
            ParamSpace::new(&rig("rigs/quarter-car-indirect.toml"), &keys(), None).unwrap();
        assert_eq!(indirect.direct, vec![false, true, true, true, true]);
    }

    #[test]
    fn unknown_and_non_positive_keys_are_refused() {
        let r = rig("rigs/thesis-2dof-halbach.toml");
        let err = ParamSpace::new(&r, &["model.k3_n_per_m".to_string()], None).unwrap_err();
        assert!(
            matches!(err, IdentifyError::UnknownKey { ref key, .. } if key == "model.k3_n_per_m")
        );
        let zero = r.with_value("model.c1_ns_per_m", 0.0).unwrap();
        let err = ParamSpace::new(&zero, &keys(), None).unwrap_err();
        assert!(matches!(err, IdentifyError::NonPositive { .. }));
        assert_eq!(display_name("harvester.bl_tm"), "bl_tm");
        assert_eq!(display_name("model.m1_kg"), "model.m1_kg");
    }
}
