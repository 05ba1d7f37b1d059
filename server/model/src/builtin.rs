//! The built-in base robot: the project's own iRonCub-Mk3 description
//! (`models/ironcub-mk3/robot.toml`), embedded in the binary.

use std::path::Path;
use std::sync::OnceLock;

use crate::description::{self, Description};
use crate::robot::Robot;

/// The iRonCub-Mk3 description file as embedded at build time.
pub const IRONCUB_MK3_TOML: &str = include_str!("../../../models/ironcub-mk3/robot.toml");

/// Repository path of the embedded file (named in error messages).
pub const IRONCUB_MK3_PATH: &str = "models/ironcub-mk3/robot.toml";

/// The parsed iRonCub-Mk3 description.
pub fn ironcub_mk3_description() -> Description {
    description::parse(IRONCUB_MK3_TOML, Path::new(IRONCUB_MK3_PATH))
        .expect("the embedded iRonCub-Mk3 description parses (checked by the builtin_model tests)")
}

/// The built-in iRonCub-Mk3: 65.950 kg, 26 revolute joints, 4 jets, base frame `chest`, home
/// posture and servo gains filled in, primitive visuals.
pub fn ironcub_mk3() -> Robot {
    static ROBOT: OnceLock<Robot> = OnceLock::new();
    ROBOT
        .get_or_init(|| {
            ironcub_mk3_description()
                .to_robot(Path::new(IRONCUB_MK3_PATH))
                .expect("the embedded iRonCub-Mk3 description is valid (checked by the builtin_model tests)")
        })
        .clone()
}
