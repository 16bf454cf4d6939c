//! Steady circular drifts: solve for the inputs that hold a given radius and sideslip.
//!
//! A steady drift on a counter-clockwise circle of radius R at sideslip β has constant body
//! velocity u = V cos β, v = V sin β, r = V/R. With the inputs (δ, ω) held, it is a zero of the
//! body-frame dynamics (u̇, v̇, ṙ) of [`Vehicle::body_acceleration`]: three equations in the
//! three unknowns (V, δ, ω).
//!
//! The slips depend only on the contact-velocity *directions* and on ρ = V/(ω r_r), not on V
//! itself (while |ω r| is above the slip-speed floor), and so do the forces. The problem
//! therefore splits: first find (ρ, δ) with zero tangential force and zero yaw moment, then
//! V² = R·a_n from the normal acceleration a_n, and ω = V/(ρ r_r). The search scans a grid of
//! (ρ, δ) cells for sign changes of both residuals, runs Newton from each candidate cell,
//! polishes every root with Newton on the full three equations in SI units, and classifies its
//! open-loop stability from the eigenvalues of the 3×3 Jacobian of (u̇, v̇, ṙ) over (u, v, r).

use nalgebra::{Matrix2, Matrix3, Vector2, Vector3};
use serde::{Deserialize, Serialize};

use crate::bicycle::Vehicle;
use crate::error::{Error, Result, positive};
use crate::state::{Actuation, BodyVelocity};
use crate::tire::TireModel;

/// One eigenvalue λ = re + i·im [1/s].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Eigenvalue {
    /// Real part [1/s].
    pub re: f64,
    /// Imaginary part [rad/s].
    pub im: f64,
}

/// A steady counter-clockwise circular drift and its open-loop stability.
///
/// For the clockwise mirror image negate `sideslip` and `steering` (and the yaw rate); speed,
/// wheel speed and eigenvalues are unchanged.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Equilibrium {
    /// Circle radius R \[m\].
    pub radius: f64,
    /// Sideslip β \[rad\] (negative for a counter-clockwise drift).
    pub sideslip: f64,
    /// Speed V [m/s].
    pub speed: f64,
    /// Steering δ \[rad\].
    pub steering: f64,
    /// Wheel speed ω [rad/s].
    pub wheel_speed: f64,
    /// Eigenvalues of ∂(u̇, v̇, ṙ)/∂(u, v, r) with the inputs held [1/s], sorted by real part.
    pub eigenvalues: [Eigenvalue; 3],
    /// Largest absolute body-frame acceleration at the solution [m/s² or rad/s²].
    pub residual: f64,
}

impl Equilibrium {
    /// Yaw rate r = V/R [rad/s].
    #[must_use]
    pub fn yaw_rate(&self) -> f64 {
        self.speed / self.radius
    }

    /// Whether every eigenvalue has a negative real part (open-loop asymptotically stable).
    #[must_use]
    pub fn is_stable(&self) -> bool {
        self.eigenvalues.iter().all(|e| e.re < 0.0)
    }

    /// The held inputs.
    #[must_use]
    pub fn actuation(&self) -> Actuation {
        Actuation {
            steering: self.steering,
            wheel_speed: self.wheel_speed,
        }
    }
}

/// Where and how finely [`EquilibriumSearch::solve`] looks for drift equilibria.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct EquilibriumSearch {
    /// Steering angles searched: [−max, max] \[rad\]. Default 0.7.
    pub steering_max: f64,
    /// Smallest speed ratio ρ = V/(ω r_r) searched [-]. Default 0.02.
    pub speed_ratio_min: f64,
    /// Largest speed ratio ρ searched [-] (ρ > 1 is a braking drift). Default 2.
    pub speed_ratio_max: f64,
    /// Grid cells along the steering axis. Default 24.
    pub steering_cells: usize,
    /// Grid cells along the speed-ratio axis. Default 24.
    pub speed_ratio_cells: usize,
}

impl Default for EquilibriumSearch {
    fn default() -> Self {
        Self {
            steering_max: 0.7,
            speed_ratio_min: 0.02,
            speed_ratio_max: 2.0,
            steering_cells: 24,
            speed_ratio_cells: 24,
        }
    }
}

/// Newton iterations allowed per root (quadratic convergence needs far fewer).
const NEWTON_ITERATIONS: usize = 30;

impl EquilibriumSearch {
    /// Checks the search range and grid.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] naming the field.
    pub fn validate(&self) -> Result<()> {
        positive("steering_max", self.steering_max)?;
        positive("speed_ratio_min", self.speed_ratio_min)?;
        positive("speed_ratio_max", self.speed_ratio_max)?;
        if self.speed_ratio_max <= self.speed_ratio_min {
            return Err(Error::InvalidParameter {
                name: "speed_ratio_max",
                value: self.speed_ratio_max,
                reason: "must be greater than speed_ratio_min",
            });
        }
        for (name, cells) in [
            ("steering_cells", self.steering_cells),
            ("speed_ratio_cells", self.speed_ratio_cells),
        ] {
            if !(1..=10_000).contains(&cells) {
                #[expect(clippy::cast_precision_loss, reason = "only reported in the error")]
                return Err(Error::InvalidParameter {
                    name,
                    value: cells as f64,
                    reason: "must be between 1 and 10000",
                });
            }
        }
        Ok(())
    }

    /// Every counter-clockwise drift equilibrium of `vehicle` on a circle of `radius` \[m\] at
    /// `sideslip` \[rad\] with `tire`, sorted by steering angle. Empty when there is none in the
    /// search range.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] for a non-positive radius, a sideslip outside (−π/2, π/2)
    /// (the car would drive backwards), an invalid tire or search.
    pub fn solve(
        &self,
        vehicle: &Vehicle,
        radius: f64,
        sideslip: f64,
        tire: &TireModel,
    ) -> Result<Vec<Equilibrium>> {
        self.validate()?;
        let problem = Problem::new(vehicle, radius, sideslip, tire)?;

        let (nd, nr) = (self.steering_cells, self.speed_ratio_cells);
        let delta_at = |i: usize| -> f64 {
            #[expect(clippy::cast_precision_loss, reason = "grid indices are small")]
            let t = i as f64 / nd as f64;
            -self.steering_max + 2.0 * self.steering_max * t
        };
        let ratio_at = |j: usize| -> f64 {
            #[expect(clippy::cast_precision_loss, reason = "grid indices are small")]
            let t = j as f64 / nr as f64;
            self.speed_ratio_min + (self.speed_ratio_max - self.speed_ratio_min) * t
        };

        let corners: Vec<[f64; 2]> = (0..=nd)
            .flat_map(|i| (0..=nr).map(move |j| (i, j)))
            .map(|(i, j)| problem.reduced(ratio_at(j), delta_at(i)))
            .collect();
        let corner = |i: usize, j: usize| corners[i * (nr + 1) + j];

        let mut found: Vec<Equilibrium> = Vec::new();
        for i in 0..nd {
            for j in 0..nr {
                let cell = [
                    corner(i, j),
                    corner(i + 1, j),
                    corner(i, j + 1),
                    corner(i + 1, j + 1),
                ];
                let changes = |k: usize| {
                    let lo = cell.iter().map(|g| g[k]).fold(f64::INFINITY, f64::min);
                    let hi = cell.iter().map(|g| g[k]).fold(f64::NEG_INFINITY, f64::max);
                    lo <= 0.0 && hi >= 0.0
                };
                if !(changes(0) && changes(1)) {
                    continue;
                }
                let seed = [
                    0.5 * (ratio_at(j) + ratio_at(j + 1)),
                    0.5 * (delta_at(i) + delta_at(i + 1)),
                ];
                let Some(eq) = problem.root_from(seed) else {
                    continue;
                };
                let duplicate = found.iter().any(|f| {
                    (f.steering - eq.steering).abs() < 1e-7
                        && (f.wheel_speed - eq.wheel_speed).abs() < 1e-7 * eq.wheel_speed.abs()
                });
                if !duplicate {
                    found.push(eq);
                }
            }
        }
        found.sort_by(|a, b| a.steering.total_cmp(&b.steering));
        Ok(found)
    }

    /// The equilibrium reached by Newton's method from `guess` (V [m/s], δ \[rad\], ω [rad/s] of
    /// a nearby equilibrium, for example the previous point of a table), if it converges.
    ///
    /// # Errors
    /// As [`solve`](Self::solve).
    pub fn solve_near(
        vehicle: &Vehicle,
        radius: f64,
        sideslip: f64,
        tire: &TireModel,
        guess: &Equilibrium,
    ) -> Result<Option<Equilibrium>> {
        let problem = Problem::new(vehicle, radius, sideslip, tire)?;
        let rho = guess.speed / (guess.wheel_speed * vehicle.params().wheel_radius_rear);
        Ok(problem.root_from([rho, guess.steering]))
    }
}

impl Vehicle {
    /// Every counter-clockwise drift equilibrium on a circle of `radius` \[m\] at `sideslip`
    /// \[rad\], with the default [`EquilibriumSearch`].
    ///
    /// ```
    /// use drift_model::{TireParams, Vehicle, VehicleParams};
    /// use std::f64::consts::PI;
    /// let car = Vehicle::new(VehicleParams::fullsize())?;
    /// let eq = car.drift_equilibria(10.0, -3.0 * PI / 8.0, &TireParams::SNOW.into())?;
    /// assert_eq!(eq.len(), 1);
    /// assert!((eq[0].wheel_speed - 32.277).abs() < 1e-3 && eq[0].is_stable());
    /// # Ok::<(), drift_model::Error>(())
    /// ```
    ///
    /// # Errors
    /// See [`EquilibriumSearch::solve`].
    pub fn drift_equilibria(
        &self,
        radius: f64,
        sideslip: f64,
        tire: &TireModel,
    ) -> Result<Vec<Equilibrium>> {
        EquilibriumSearch::default().solve(self, radius, sideslip, tire)
    }
}

/// One (vehicle, R, β, tire) request.
struct Problem<'a> {
    vehicle: &'a Vehicle,
    tire: &'a TireModel,
    radius: f64,
    sideslip: f64,
    cos_b: f64,
    sin_b: f64,
}

impl<'a> Problem<'a> {
    fn new(vehicle: &'a Vehicle, radius: f64, sideslip: f64, tire: &'a TireModel) -> Result<Self> {
        positive("radius", radius)?;
        if !(sideslip.is_finite() && sideslip.abs() < std::f64::consts::FRAC_PI_2) {
            return Err(Error::InvalidParameter {
                name: "sideslip",
                value: sideslip,
                reason: "must be finite and inside (-pi/2, pi/2)",
            });
        }
        vehicle.check_tire(tire)?;
        let (sin_b, cos_b) = sideslip.sin_cos();
        Ok(Self {
            vehicle,
            tire,
            radius,
            sideslip,
            cos_b,
            sin_b,
        })
    }

    /// Body accelerations on the circle at speed V [m/s] with inputs (δ, ω).
    fn accel(&self, speed: f64, steering: f64, wheel_speed: f64) -> [f64; 3] {
        let body = BodyVelocity {
            forward: speed * self.cos_b,
            left: speed * self.sin_b,
            yaw_rate: speed / self.radius,
        };
        let input = Actuation {
            steering,
            wheel_speed,
        };
        self.vehicle.body_acceleration(&body, &input, self.tire)
    }

    /// The wheel speed [rad/s] for speed ratio ρ at speed V.
    fn wheel_speed(&self, rho: f64, speed: f64) -> f64 {
        speed / (rho * self.vehicle.params().wheel_radius_rear)
    }

    /// The speed-free residuals at (ρ, δ): tangential acceleration and yaw acceleration, both
    /// scaled to g, evaluated at a reference speed of 1 m/s.
    fn reduced(&self, rho: f64, steering: f64) -> [f64; 2] {
        let a = self.accel(1.0, steering, self.wheel_speed(rho, 1.0));
        let p = self.vehicle.params();
        let tangential = a[0] * self.cos_b + a[1] * self.sin_b;
        let yaw = a[2] * p.yaw_inertia / (p.mass * p.wheelbase());
        [tangential / p.gravity, yaw / p.gravity]
    }

    /// The normal (centripetal) acceleration produced at (ρ, δ) [m/s²] at 1 m/s.
    fn normal_accel(&self, rho: f64, steering: f64) -> f64 {
        let a = self.accel(1.0, steering, self.wheel_speed(rho, 1.0));
        -a[0] * self.sin_b + a[1] * self.cos_b + 1.0 / self.radius
    }

    /// Newton on the reduced problem from `seed` = (ρ, δ), then on the full problem in SI
    /// units; `None` if either does not converge to a physical drift.
    fn root_from(&self, seed: [f64; 2]) -> Option<Equilibrium> {
        let [rho, steering] = self.reduced_newton(seed)?;
        let a_n = self.normal_accel(rho, steering);
        if a_n <= 0.0 {
            return None;
        }
        let speed = (a_n * self.radius).sqrt();
        let guess = Vector3::new(speed, steering, self.wheel_speed(rho, speed));
        let x = self.full_newton(guess)?;
        Some(self.classify(x))
    }

    fn reduced_newton(&self, seed: [f64; 2]) -> Option<[f64; 2]> {
        let mut x = Vector2::from(seed);
        for _ in 0..NEWTON_ITERATIONS {
            let g = Vector2::from(self.reduced(x[0], x[1]));
            let h = [1e-7 * x[0].abs().max(1e-3), 1e-7];
            let mut jac = Matrix2::zeros();
            for k in 0..2 {
                let mut xp = x;
                xp[k] += h[k];
                let gp = Vector2::from(self.reduced(xp[0], xp[1]));
                jac.set_column(k, &((gp - g) / h[k]));
            }
            let step = jac.lu().solve(&g)?;
            x -= step;
            if !(x[0] > 0.0 && x[1].abs() < std::f64::consts::FRAC_PI_2) {
                return None;
            }
            if step[0].abs() < 1e-13 * x[0] && step[1].abs() < 1e-13 {
                return Some([x[0], x[1]]);
            }
        }
        None
    }

    fn full_newton(&self, guess: Vector3<f64>) -> Option<Vector3<f64>> {
        let mut x = guess;
        let residual = |x: &Vector3<f64>| Vector3::from(self.accel(x[0], x[1], x[2]));
        for _ in 0..NEWTON_ITERATIONS {
            let g = residual(&x);
            if g.amax() < 1e-13 {
                return Some(x);
            }
            let mut jac = Matrix3::zeros();
            for k in 0..3 {
                let h = 1e-7 * x[k].abs().max(1e-3);
                let mut xp = x;
                let mut xm = x;
                xp[k] += h;
                xm[k] -= h;
                jac.set_column(k, &((residual(&xp) - residual(&xm)) / (2.0 * h)));
            }
            let step = jac.lu().solve(&g)?;
            x -= step;
            if !(x[0] > 0.0 && x.iter().all(|v| v.is_finite())) {
                return None;
            }
            if step[0].abs() < 1e-14 * x[0]
                && step[1].abs() < 1e-14
                && step[2].abs() < 1e-14 * x[2].abs()
            {
                return Some(x);
            }
        }
        None
    }

    fn classify(&self, x: Vector3<f64>) -> Equilibrium {
        let (speed, steering, wheel_speed) = (x[0], x[1], x[2]);
        let input = Actuation {
            steering,
            wheel_speed,
        };
        let at = |b: Vector3<f64>| {
            let body = BodyVelocity {
                forward: b[0],
                left: b[1],
                yaw_rate: b[2],
            };
            Vector3::from(self.vehicle.body_acceleration(&body, &input, self.tire))
        };
        let b0 = Vector3::new(speed * self.cos_b, speed * self.sin_b, speed / self.radius);
        let mut jac = Matrix3::zeros();
        for k in 0..3 {
            let h = 1e-6 * b0.amax();
            let mut bp = b0;
            let mut bm = b0;
            bp[k] += h;
            bm[k] -= h;
            jac.set_column(k, &((at(bp) - at(bm)) / (2.0 * h)));
        }
        let ev = jac.complex_eigenvalues();
        let mut eigenvalues = [0, 1, 2].map(|k| Eigenvalue {
            re: ev[k].re,
            im: ev[k].im,
        });
        eigenvalues.sort_by(|a, b| a.re.total_cmp(&b.re).then(a.im.total_cmp(&b.im)));
        Equilibrium {
            radius: self.radius,
            sideslip: self.sideslip,
            speed,
            steering,
            wheel_speed,
            eigenvalues,
            residual: at(b0).amax(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{TireParams, VehicleParams};
    use std::f64::consts::PI;

    fn fullsize() -> Vehicle {
        Vehicle::new(VehicleParams::fullsize()).unwrap()
    }

    fn only(radius: f64, beta: f64, tire: TireParams) -> Equilibrium {
        let eq = fullsize()
            .drift_equilibria(radius, beta, &tire.into())
            .unwrap();
        assert_eq!(eq.len(), 1, "{eq:?}");
        eq[0]
    }

    /// spec.md §3: ω within 1e-4 rad/s, δ within 1e-5 rad, residual below 1e-9.
    fn assert_matches(eq: &Equilibrium, speed: f64, steering: f64, wheel_speed: f64) {
        assert!((eq.wheel_speed - wheel_speed).abs() < 1e-4, "{eq:?}");
        assert!((eq.steering - steering).abs() < 1e-5, "{eq:?}");
        assert!((eq.speed - speed).abs() < 1e-4, "{eq:?}");
        assert!(eq.residual < 1e-9, "{eq:?}");
    }

    #[test]
    fn snow_r10_reference_drift() {
        let eq = only(10.0, -3.0 * PI / 8.0, TireParams::SNOW);
        assert_matches(&eq, 3.4523, 0.12732, 32.27735);
        assert!(eq.is_stable());
        // −0.066 ± 0.298j and −0.127.
        let [a, b, c] = eq.eigenvalues;
        assert!((a.re + 0.127).abs() < 1e-3 && a.im.abs() < 1e-9, "{a:?}");
        assert!(
            (b.re + 0.066).abs() < 1e-3 && (b.im.abs() - 0.298).abs() < 1e-3,
            "{b:?}"
        );
        assert!((c.re - b.re).abs() < 1e-12 && (c.im + b.im).abs() < 1e-12);
    }

    #[test]
    fn ice_r10_reference_drift() {
        let eq = only(10.0, -3.0 * PI / 8.0, TireParams::ICE);
        assert_matches(&eq, 2.6992, 0.11390, 24.79129);
        assert!(eq.is_stable());
    }

    #[test]
    fn snow_r10_at_minus_pi_over_3() {
        let eq = fullsize()
            .drift_equilibria(10.0, -PI / 3.0, &TireParams::SNOW.into())
            .unwrap();
        let drift = eq.iter().find(|e| e.steering > 0.0).unwrap();
        assert_matches(drift, 3.5251, 0.17014, 25.11149);
        assert!(drift.is_stable());
    }

    #[test]
    fn snow_r5_stable_and_r20_saddle() {
        let r5 = only(5.0, -3.0 * PI / 8.0, TireParams::SNOW);
        assert!((r5.speed - 2.432).abs() < 1e-3 && (r5.steering - 0.1927).abs() < 1e-4);
        assert!((r5.wheel_speed - 25.206).abs() < 1e-3 && r5.is_stable());
        let r20 = only(20.0, -3.0 * PI / 8.0, TireParams::SNOW);
        assert!((r20.speed - 4.896).abs() < 1e-3 && (r20.steering - 0.0876).abs() < 1e-4);
        assert!((r20.wheel_speed - 43.240).abs() < 1e-3 && !r20.is_stable());
    }

    #[test]
    fn constant_mu_reproduces_the_full_model_wheel_speeds() {
        let car = fullsize();
        for (mu, omega) in [(0.1216, 32.2), (0.0743, 24.8)] {
            let eq = car
                .drift_equilibria(10.0, -3.0 * PI / 8.0, &TireModel::Constant { mu })
                .unwrap();
            assert_eq!(eq.len(), 1);
            assert!((eq[0].wheel_speed - omega).abs() < 0.1, "{eq:?}");
        }
    }

    #[test]
    fn solve_near_follows_a_branch() {
        let car = fullsize();
        let tire = TireParams::SNOW.into();
        let r10 = only(10.0, -3.0 * PI / 8.0, TireParams::SNOW);
        let r11 = EquilibriumSearch::solve_near(&car, 11.0, -3.0 * PI / 8.0, &tire, &r10)
            .unwrap()
            .unwrap();
        let full = car.drift_equilibria(11.0, -3.0 * PI / 8.0, &tire).unwrap();
        assert!((r11.wheel_speed - full[0].wheel_speed).abs() < 1e-9);
    }

    #[test]
    fn rejects_bad_requests() {
        let car = fullsize();
        let tire = TireParams::SNOW.into();
        assert!(car.drift_equilibria(0.0, -1.0, &tire).is_err());
        assert!(car.drift_equilibria(10.0, -2.0, &tire).is_err());
        assert!(car.drift_equilibria(10.0, f64::NAN, &tire).is_err());
    }
}
