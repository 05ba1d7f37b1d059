//! The sizes the stages share: the arm joints the MPC moves (the plant's servos it commands),
//! the jets' auxiliary inputs, and the MPC's state. Defined below every user so that the
//! plant, the MPC and its QP backends all take them from one place.

/// State size: CoM (3), linear momentum (3), rpy (3), angular momentum (3), thrusts (4),
/// thrust rates (4), CoM error integral (3), rpy error integral (3), gravity scale α_g (1).
pub const NX: usize = 27;
/// Joint-increment inputs (arm joints).
pub const NS: usize = 8;
/// Jet auxiliary inputs.
pub const NV: usize = 4;
