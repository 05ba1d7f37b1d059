pub mod flight;
pub mod jets;
pub mod mpc;
pub mod objectives;
pub mod plant;
pub mod qp;
pub mod trajectory;
pub mod trim;
