//! The linear electromechanical model of a rig: masses, springs, dampers,
//! drives and harvester circuits (`mechanics`), its state-space form with
//! named outputs (`state_space`), frequency response and modes (`frf`), and
//! exact discretisation for time-domain simulation (`discrete`).
//!
//! Pure: rigs in, matrices and numbers out. It must not read files, parse
//! SPECs or format tables.

pub mod discrete;
pub mod frf;
pub mod mechanics;
pub mod state_space;
#[cfg(test)]
mod tests;

pub use discrete::{Discrete, Hold, InputBlock, Simulator};
pub use frf::{InputPattern, Mode, Resonance};
pub use mechanics::Mechanics;
pub use state_space::{OutputDef, StateSpace};

use crate::rig::Rig;

#[derive(Debug, thiserror::Error, PartialEq)]
pub enum ModelError {
    #[error("the mass matrix is singular: every coordinate needs a mass or inertia > 0")]
    SingularMass,
    /// A logging-only rig (no `[model]`).
    #[error(transparent)]
    NoModel(#[from] crate::rig::NoModel),
    /// A matrix entry or a result that is infinite or NaN, and the rig
    /// value that makes it so when one can be named.
    #[error("{what} is not finite{}", blame_text(.blame))]
    NonFinite { what: String, blame: Option<Blame> },
}

/// The rig value behind a non-finite model or result.
#[derive(Clone, Debug, PartialEq)]
pub struct Blame {
    pub key: String,
    pub value: f64,
}

fn blame_text(blame: &Option<Blame>) -> String {
    match blame {
        Some(b) => format!(
            ": caused by `{} = {:e}`, which is out of the range the model can compute with; \
             check that value",
            b.key, b.value
        ),
        None => ": check the rig's values for one far out of range".to_string(),
    }
}

/// The one rig value whose replacement by a moderate value (1.0) makes
/// `healthy` true: the value that made the model or a result non-finite.
/// None when no single value does (several extreme values, or a rig that
/// is non-finite whatever its values).
pub fn blame(rig: &Rig, healthy: impl Fn(&Rig) -> bool) -> Option<Blame> {
    rig.numeric_keys().into_iter().find_map(|key| {
        let value = rig.value(&key)?;
        let moderate = rig.with_value(&key, 1.0).ok()?;
        healthy(&moderate).then_some(Blame { key, value })
    })
}

/// A rig's mechanics and state space, built once.
#[derive(Clone, Debug)]
pub struct Model {
    pub mechanics: Mechanics,
    pub ss: StateSpace,
}

impl Model {
    pub fn from_rig(rig: &Rig) -> Result<Model, ModelError> {
        let mechanics = mechanics::assemble(rig.model()?);
        let ss = StateSpace::from_mechanics(&mechanics)?;
        Ok(Model { mechanics, ss })
    }

    /// [`Model::from_rig`], refusing a model with an infinite or NaN matrix
    /// entry (e.g. `harvester.bl_tm = 1e200`, whose square overflows) with
    /// an error that names the value behind it. Commands that print or
    /// simulate use this; the fit, which may try extreme values on the way,
    /// uses `from_rig` and judges its residuals.
    pub fn from_rig_finite(rig: &Rig) -> Result<Model, ModelError> {
        let model = Model::from_rig(rig)?;
        let Some(what) = model.ss.non_finite_entry() else {
            return Ok(model);
        };
        let finite = |r: &Rig| Model::from_rig(r).is_ok_and(|m| m.ss.non_finite_entry().is_none());
        Err(ModelError::NonFinite {
            what: format!("the model's {what}"),
            blame: blame(rig, finite),
        })
    }
}
