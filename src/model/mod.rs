//! The linear electromechanical model (in progress).
