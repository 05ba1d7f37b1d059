pub mod jets;
pub mod objectives;
pub mod qp;
pub mod trajectory;
pub mod mpc;
pub mod trim;
pub mod plant;
pub mod flight;
