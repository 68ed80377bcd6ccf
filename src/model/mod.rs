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
}
