//! The parameters of the avalanche relaxation and what one relaxation reports.

use crate::error::Error;

/// Parameters of [`Bouchaud`](super::Bouchaud). `Default` gives the values of the model (Schwämmle & Herrmann).
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(default, deny_unknown_fields)
)]
pub struct AvalancheParams {
    /// Angle of repose θ, degrees, in (0°, 90°): sand steeper than `tan θ` slides. Default 34°.
    pub repose_angle_deg: f64,
    /// Angle θr a toppling cell relaxes to, degrees, in (0°, θ]. Default: equal to the angle of
    /// repose (34°), the steady state of the Bouchaud model. A smaller value models the paper's
    /// "relaxes to a somewhat smaller angle" (hysteresis) and makes avalanches run down a whole
    /// slip face at once.
    pub relaxed_angle_deg: f64,
    /// Slope tolerance (dimensionless, on `tan θ`), finite and > 0: a cell topples only if its
    /// `|∇h|` exceeds `tan θ + tolerance`, so after [`Bouchaud::relax`](super::Bouchaud::relax) every cell holding sand
    /// has `|∇h| ≤ tan θ + tolerance`. Default `1e-3` (0.03° at 34°).
    pub tolerance: f64,
    /// Most iterations (synchronous rounds over the unstable cells) per call, ≥ 1. Default
    /// 100 000.
    pub max_iterations: usize,
}

impl Default for AvalancheParams {
    fn default() -> Self {
        AvalancheParams {
            repose_angle_deg: 34.0,
            relaxed_angle_deg: 34.0,
            tolerance: 1e-3,
            max_iterations: 100_000,
        }
    }
}

impl AvalancheParams {
    /// `tan θ` of the angle of repose.
    pub fn tan_repose(&self) -> f64 {
        self.repose_angle_deg.to_radians().tan()
    }

    /// Checks every parameter.
    ///
    /// # Errors
    /// [`Error::BadParameter`] naming the first parameter out of range, with its value.
    pub fn validate(&self) -> Result<(), Error> {
        let theta = self.repose_angle_deg;
        if !(theta.is_finite() && theta > 0.0 && theta < 90.0) {
            return Err(Error::param(
                "repose_angle_deg",
                theta,
                "finite, in (0, 90) degrees",
            ));
        }
        let relaxed = self.relaxed_angle_deg;
        if !(relaxed.is_finite() && relaxed > 0.0 && relaxed <= theta) {
            return Err(Error::param(
                "relaxed_angle_deg",
                relaxed,
                "finite, in (0, repose_angle_deg] degrees",
            ));
        }
        if !(self.tolerance.is_finite() && self.tolerance > 0.0) {
            return Err(Error::param("tolerance", self.tolerance, "finite and > 0"));
        }
        if self.max_iterations == 0 {
            return Err(Error::param("max_iterations", 0.0, ">= 1"));
        }
        Ok(())
    }
}

/// What one call of [`Bouchaud::relax`](super::Bouchaud::relax) did.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct RelaxInfo {
    /// Synchronous rounds over the list of unstable cells (0 if the surface was already stable).
    pub iterations: usize,
    /// Topples done (each moves sand from one cell to its downhill neighbours): the work.
    pub topples: usize,
    /// Distinct cells whose height changed.
    pub cells_changed: usize,
    /// Largest remaining `|∇h|` (the measure of the module docs, dimensionless) over the cells
    /// that hold erodible sand; bare non-erodible ground may be steeper. 0 if no cell holds sand.
    pub max_slope: f64,
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::avalanche::Bouchaud;
    use crate::surface::BoundaryKind::Open;
    use crate::surface::Grid;

    #[test]
    fn defaults_are_the_design_values() {
        let p = AvalancheParams::default();
        assert_eq!((p.repose_angle_deg, p.relaxed_angle_deg), (34.0, 34.0));
        assert!(p.validate().is_ok());
        let grid = Grid::profile(4, 1.0, Open).unwrap();
        let b = Bouchaud::new(&grid, p).unwrap();
        assert!((b.tan_repose() - 0.674_508_516_842_427).abs() < 1e-14);
    }
}
