//! The rig's `[source]` tables as pipeline sources: the factory is
//! [`rigscope::session::sources`]; the commands reach it through here.

pub use rigscope::session::sources::{SimOptions, build, file_spec};
