//! The 8 geometric design parameters of the paper (Table I): increments from the nominal design,
//! applied per side and mirrored left/right, on a stepped grid.

use serde::{Deserialize, Serialize};

use crate::error::ModelError;

/// One design parameter: its name (also the CSV column), unit, range `0..=max` and grid step.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ParamSpec {
    pub name: &'static str,
    pub unit: &'static str,
    pub max: f64,
    pub step: f64,
    pub description: &'static str,
}

impl ParamSpec {
    /// Number of grid levels (0, step, …, max).
    pub fn levels(&self) -> usize {
        (self.max / self.step).round() as usize + 1
    }

    /// Value of grid level `k`.
    pub fn value(&self, level: usize) -> f64 {
        level as f64 * self.step
    }

    /// Grid level of a value, or an error naming the parameter when it is off the grid or out of range.
    pub fn level(&self, value: f64) -> Result<usize, ModelError> {
        let err = |message: String| ModelError::Parameter {
            name: self.name.to_string(),
            value,
            message,
        };
        if !value.is_finite() {
            return Err(err("must be a finite number".into()));
        }
        if value < -1e-9 || value > self.max + 1e-9 {
            return Err(err(format!("out of range 0..{} {}", self.max, self.unit)));
        }
        let k = (value / self.step).round();
        if (value - k * self.step).abs() > 1e-6 {
            return Err(err(format!(
                "off the grid (step {} {})",
                self.step, self.unit
            )));
        }
        Ok(k as usize)
    }
}

/// The 8 parameters in paper order; `DesignParams::values()` uses the same order.
pub const PARAMETERS: [ParamSpec; 8] = [
    ParamSpec {
        name: "jet_angle_deg",
        unit: "deg",
        max: 14.0,
        step: 2.0,
        description: "jetpack turbine cant increase about chest x through the mount",
    },
    ParamSpec {
        name: "jet_offset_mm",
        unit: "mm",
        max: 30.0,
        step: 5.0,
        description: "jetpack turbine outward offset perpendicular to its axis (longer bracket)",
    },
    ParamSpec {
        name: "jet_height_mm",
        unit: "mm",
        max: 30.0,
        step: 5.0,
        description: "jetpack turbine raised along chest z",
    },
    ParamSpec {
        name: "forearm_mm",
        unit: "mm",
        max: 40.0,
        step: 5.0,
        description: "forearm lengthened: arm turbine moves along elbow -z",
    },
    ParamSpec {
        name: "shoulder_mm",
        unit: "mm",
        max: 50.0,
        step: 5.0,
        description: "shoulder yoke lengthened along shoulder_1 y",
    },
    ParamSpec {
        name: "hip_mm",
        unit: "mm",
        max: 50.0,
        step: 5.0,
        description: "hip roll joint moved outward along hip_1 y",
    },
    ParamSpec {
        name: "ankle_mm",
        unit: "mm",
        max: 50.0,
        step: 5.0,
        description: "ankle link lengthened downward: soles drop",
    },
    ParamSpec {
        name: "foot_mm",
        unit: "mm",
        max: 100.0,
        step: 10.0,
        description: "front foot plate moved forward",
    },
];

/// A point of the design space: the 8 increments in their display units (deg, mm).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct DesignParams {
    pub jet_angle_deg: f64,
    pub jet_offset_mm: f64,
    pub jet_height_mm: f64,
    pub forearm_mm: f64,
    pub shoulder_mm: f64,
    pub hip_mm: f64,
    pub ankle_mm: f64,
    pub foot_mm: f64,
}

impl DesignParams {
    /// The nominal design (all increments zero).
    pub fn nominal() -> Self {
        Self::default()
    }

    /// Values in `PARAMETERS` order.
    pub fn values(&self) -> [f64; 8] {
        [
            self.jet_angle_deg,
            self.jet_offset_mm,
            self.jet_height_mm,
            self.forearm_mm,
            self.shoulder_mm,
            self.hip_mm,
            self.ankle_mm,
            self.foot_mm,
        ]
    }

    /// Builds from values in `PARAMETERS` order.
    pub fn from_values(v: [f64; 8]) -> Self {
        Self {
            jet_angle_deg: v[0],
            jet_offset_mm: v[1],
            jet_height_mm: v[2],
            forearm_mm: v[3],
            shoulder_mm: v[4],
            hip_mm: v[5],
            ankle_mm: v[6],
            foot_mm: v[7],
        }
    }

    /// Grid levels, validating that every value is on the grid and in range.
    pub fn levels(&self) -> Result<[usize; 8], ModelError> {
        let v = self.values();
        let mut out = [0usize; 8];
        for i in 0..8 {
            out[i] = PARAMETERS[i].level(v[i])?;
        }
        Ok(out)
    }

    /// Builds from grid levels.
    pub fn from_levels(levels: [usize; 8]) -> Self {
        let mut v = [0.0; 8];
        for i in 0..8 {
            v[i] = PARAMETERS[i].value(levels[i]);
        }
        Self::from_values(v)
    }

    /// Values normalised to [0, 1] by each parameter's range (for clustering).
    pub fn normalised(&self) -> [f64; 8] {
        let v = self.values();
        let mut out = [0.0; 8];
        for i in 0..8 {
            out[i] = v[i] / PARAMETERS[i].max;
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn grid_has_the_papers_size() {
        let total: usize = PARAMETERS.iter().map(|p| p.levels()).product();
        assert_eq!(total, 51_653_448);
    }

    #[test]
    fn off_grid_and_out_of_range_are_errors() {
        assert!(
            PARAMETERS[0]
                .level(3.0)
                .unwrap_err()
                .to_string()
                .contains("off the grid")
        );
        assert!(
            PARAMETERS[7]
                .level(110.0)
                .unwrap_err()
                .to_string()
                .contains("out of range")
        );
        assert!(PARAMETERS[1].level(f64::NAN).is_err());
        assert_eq!(PARAMETERS[7].level(100.0).unwrap(), 10);
    }
}
