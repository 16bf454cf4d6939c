//! Anticipation of the reference's curvature: the rate at which the curvature of the task
//! circle, seen from the car, changes.
//!
//! About a moving centre the path curvature a car needs to stay on the circle changes around
//! every lap (by ±20 % at 0.3 m/s about the paper's 10 m circle), and the drift's curvature
//! answers a step of the wheel speed only over its slow real mode (−0.07 to −0.55 Ω on the
//! full-size car, R 5–15 m). Fed from the table at the curvature of this instant, the
//! feedforward arrives late: the car trails the circle by a second or two on each side of the
//! lap. Reading the table a lead T ahead, at κ + T dκ_n/d(Ωt) with κ_n the circle's own
//! curvature ([`OuterOutput::kappa_nominal`](crate::control::outer::OuterOutput)), makes up for
//! it. κ_n is constant about a fixed centre, so there the lead is exactly 0.

/// The low-passed rate of κ_n per radian of yaw travel.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct CurvatureLead {
    /// The last κ_n [1/m]; `None` before the first finite one.
    last: Option<f64>,
    /// dκ_n/d(Ωt), low-passed [1/m per rad].
    rate: f64,
}

impl CurvatureLead {
    /// One step of `travel` radians of yaw travel (Ω dt, > 0) to the curvature `nominal`
    /// [1/m]; returns the lead term T·dκ_n/d(Ωt) [1/m] for `lead` T and the rate's low-pass
    /// `filter` (both in radians of travel, ≥ 0). Non-finite inputs hold the state.
    pub fn update(&mut self, nominal: f64, travel: f64, lead: f64, filter: f64) -> f64 {
        if !(nominal.is_finite() && travel.is_finite() && travel > 0.0) {
            return lead * self.rate;
        }
        if let Some(last) = self.last {
            let rate = (nominal - last) / travel;
            self.rate += travel / (filter + travel) * (rate - self.rate);
        }
        self.last = Some(nominal);
        lead * self.rate
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_constant_curvature_has_no_lead() {
        let mut lead = CurvatureLead::default();
        for _ in 0..100 {
            assert_eq!(lead.update(0.1, 0.0035, 2.0, 0.3), 0.0);
        }
    }

    #[test]
    fn a_ramp_leads_by_the_lead_times_its_slope() {
        let mut lead = CurvatureLead::default();
        let (step, slope) = (0.01, 0.002);
        let mut out = 0.0;
        for k in 0..2000 {
            out = lead.update(0.1 + slope * f64::from(k) * step, step, 2.0, 0.3);
        }
        assert!((out - 2.0 * slope).abs() < 1e-9, "{out}");
        // A non-finite curvature holds it.
        assert_eq!(lead.update(f64::NAN, step, 2.0, 0.3), out);
    }
}
