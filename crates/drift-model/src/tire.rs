//! Tire–ground friction: the Pacejka magic formula on combined slip, and the constant-μ model
//! that the paper's friction estimator and feedforward use.

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result, positive};
use crate::lanes::Real;

/// Slip below which the constant-μ model's coefficient ramps linearly to zero [-].
const COULOMB_RAMP_SLIP: f64 = 1e-6;

/// Magic-formula coefficients of one tire–ground pairing: μ(s) = D·sin(C·atan(B·s)), without
/// the E term (the paper's equation).
///
/// All three are dimensionless. `d` is the peak friction coefficient; `c` ∈ (0, 2] shapes the
/// curve (C = 2 gives zero friction at infinite slip, C > 2 would reverse the force and is
/// rejected); `b` is the stiffness factor.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TireParams {
    /// Stiffness factor B [-].
    pub b: f64,
    /// Shape factor C [-], in (0, 2].
    pub c: f64,
    /// Peak factor D [-]: the largest friction coefficient the curve reaches.
    pub d: f64,
}

impl TireParams {
    /// The authors' "snow" tire of the full-size simulation car (`prepare.jl`): B 5, C 2, D 0.3.
    pub const SNOW: Self = Self {
        b: 5.0,
        c: 2.0,
        d: 0.3,
    };

    /// The authors' "ice" tire (MathWorks' "Ice" magic-formula set): B 4, C 2, D 0.15.
    pub const ICE: Self = Self {
        b: 4.0,
        c: 2.0,
        d: 0.15,
    };

    /// A 1/10 car's hard drift tire on a smooth indoor floor, for the
    /// [`rc10`](crate::VehicleParams::rc10) car: B 6, C 2, D 0.4 (the shape of the snow and
    /// ice sets, with the peak μ of hard plastic drift tires on sealed concrete). Chosen so that
    /// the rc10 car has open-loop stable 1 m drift circles across the authors' β range
    /// (see [`VehicleParams::rc10`](crate::VehicleParams::rc10)).
    pub const RC_FLOOR: Self = Self {
        b: 6.0,
        c: 2.0,
        d: 0.4,
    };

    /// Rubber on dry asphalt, for the [`rc5`](crate::VehicleParams::rc5) car: B 10, C 1.9,
    /// D 0.8, within the range of published lateral magic-formula fits of road tyres
    /// (C 1.3–1.9, peak μ 0.8–1.1, B·C·D of 10–20 per unit slip), not picked for stability.
    pub const ASPHALT: Self = Self {
        b: 10.0,
        c: 1.9,
        d: 0.8,
    };

    /// Checks that the coefficients are finite, positive and C ≤ 2.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] naming `b`, `c` or `d`.
    pub fn validate(&self) -> Result<()> {
        positive("b", self.b)?;
        positive("d", self.d)?;
        positive("c", self.c)?;
        if self.c > 2.0 {
            return Err(Error::InvalidParameter {
                name: "c",
                value: self.c,
                reason: "must be <= 2 (C > 2 makes the force reverse at large slip)",
            });
        }
        Ok(())
    }

    /// The magic formula's |μ(s)| / s at slip `s` ≥ 0 for any C, its limit D·C·B at s = 0.
    fn ratio(&self, slip: f64) -> f64 {
        // Below this slip the ratio equals its limit to within 1e-15 relative.
        const SMALL_SLIP: f64 = 1e-9;
        if slip < SMALL_SLIP {
            self.d * self.c * self.b
        } else {
            self.d * (self.c * (self.b * slip).atan()).sin() / slip
        }
    }
}

/// How the friction coefficient depends on the combined slip s ≥ 0 of an axle.
///
/// The force direction is always opposite the slip vector: μ_ij = −(s_ij / s)·|μ(s)|.
/// In TOML: `{ kind = "pacejka", b = 5.0, c = 2.0, d = 0.3 }` or `{ kind = "constant", mu = 0.12 }`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum TireModel {
    /// |μ(s)| = D·sin(C·atan(B·s)).
    Pacejka(TireParams),
    /// |μ(s)| = μ (Coulomb friction): the paper's §III-A friction model. Below a slip of 1e-6
    /// the coefficient ramps linearly to 0, so that the force is continuous and vanishes at zero
    /// slip instead of jumping to ±μ on rounding noise.
    Constant {
        /// Friction coefficient μ [-].
        mu: f64,
    },
}

impl From<TireParams> for TireModel {
    fn from(params: TireParams) -> Self {
        Self::Pacejka(params)
    }
}

impl TireModel {
    /// Checks the coefficients (see [`TireParams::validate`]; μ must be finite and > 0).
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] naming the field.
    pub fn validate(&self) -> Result<()> {
        match self {
            Self::Pacejka(p) => p.validate(),
            Self::Constant { mu } => positive("mu", *mu).map(|_| ()),
        }
    }

    /// The largest friction coefficient the model can produce [-]: D, or μ.
    #[must_use]
    pub fn peak(&self) -> f64 {
        match self {
            Self::Pacejka(p) => p.d,
            Self::Constant { mu } => *mu,
        }
    }

    /// The friction coefficient magnitude at combined slip `slip` ≥ 0 [-].
    #[must_use]
    pub fn coefficient(&self, slip: f64) -> f64 {
        match self {
            Self::Pacejka(p) => p.d * (p.c * (p.b * slip).atan()).sin(),
            Self::Constant { mu } => mu * (slip / COULOMB_RAMP_SLIP).min(1.0),
        }
    }

    /// |μ(s)| / s [-], the factor that turns a slip vector into a friction-coefficient vector:
    /// μ_ij = −s_ij · `ratio(s)`.
    ///
    /// At s = 0 it is the limit D·C·B for the magic formula and μ/1e-6 for the regularised
    /// constant model, so that both forces are continuous and zero at zero slip.
    #[inline]
    #[must_use]
    pub fn ratio(&self, slip: f64) -> f64 {
        self.ratio_lanes(slip, slip * slip)
    }

    /// [`ratio`](Self::ratio) of slips in lanes, given `slip` s and `slip_squared` s²: the
    /// C = 2 curve needs only s², so that the model's step takes no square root.
    #[inline(always)]
    pub(crate) fn ratio_lanes<T: Real>(&self, slip: T, slip_squared: T) -> T {
        match self {
            // sin(2 atan x) = 2x/(1 + x²) exactly: the common C = 2 needs no trigonometry.
            Self::Pacejka(p) if p.c == 2.0 => {
                T::splat(2.0 * p.d * p.b) / (T::splat(1.0) + slip_squared * (p.b * p.b))
            }
            Self::Pacejka(p) => slip.map(|s| p.ratio(s)),
            Self::Constant { mu } => T::splat(*mu) / slip.max(T::splat(COULOMB_RAMP_SLIP)),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pacejka_ratio_is_continuous_at_zero_slip() {
        let tire = TireModel::from(TireParams::SNOW);
        let limit = tire.ratio(0.0);
        assert!((limit - 0.3 * 2.0 * 5.0).abs() < 1e-15);
        assert!((tire.ratio(1e-6) - limit).abs() / limit < 1e-9);
    }

    #[test]
    fn the_c2_shortcut_equals_the_formula() {
        for tire in [TireParams::SNOW, TireParams::ICE, TireParams::RC_FLOOR] {
            let model = TireModel::from(tire);
            for slip in [1e-12, 1e-3, 0.1, 0.94, 1.0, 5.0, 1e3] {
                let formula = tire.d * (tire.c * (tire.b * slip).atan()).sin() / slip;
                let ratio = model.ratio(slip);
                assert!(
                    (ratio - formula).abs() <= 1e-12 * formula.abs(),
                    "{tire:?} s {slip}"
                );
            }
        }
    }

    #[test]
    fn pacejka_peak_is_d_at_the_peak_slip() {
        // sin(C atan(B s)) = 1 at atan(B s) = π/(2C): for C = 2, s = 1/B.
        let tire = TireModel::from(TireParams::SNOW);
        assert!((tire.coefficient(0.2) - 0.3).abs() < 1e-15);
    }

    #[test]
    fn constant_model_is_continuous_through_zero_slip() {
        let tire = TireModel::Constant { mu: 0.1 };
        assert_eq!(tire.coefficient(0.0), 0.0);
        assert!((tire.coefficient(0.5e-6) - 0.05).abs() < 1e-15);
        assert!((tire.ratio(0.5e-6) * 0.5e-6 - 0.05).abs() < 1e-15);
        assert!((tire.ratio(0.5) * 0.5 - 0.1).abs() < 1e-15);
        assert_eq!(tire.coefficient(0.5), 0.1);
    }

    #[test]
    fn validation_names_the_field() {
        let bad = TireParams {
            c: 2.5,
            ..TireParams::SNOW
        };
        assert!(matches!(
            bad.validate(),
            Err(Error::InvalidParameter { name: "c", .. })
        ));
        let nan = TireModel::Constant { mu: f64::NAN };
        assert!(matches!(
            nan.validate(),
            Err(Error::InvalidParameter { name: "mu", .. })
        ));
    }

    #[test]
    fn toml_form_is_tagged() {
        let tire: TireModel =
            toml::from_str("kind = \"pacejka\"\nb = 5.0\nc = 2.0\nd = 0.3").unwrap();
        assert_eq!(tire, TireModel::Pacejka(TireParams::SNOW));
        let bad = toml::from_str::<TireModel>("kind = \"constant\"\nmu = 0.1\nnu = 2.0");
        assert!(bad.is_err());
    }
}
