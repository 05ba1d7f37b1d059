//! jetcodesign: the library behind the `jetcodesign` binary, one crate per pipeline stage.

pub use jc_design as design;
pub use jc_dynamics as dynamics;
pub use jc_flight as flight;
pub use jc_model as model;
pub use jc_optimize as optimize;
pub use jc_store as store;
