//! The feedforward table: drift equilibria over a grid of grip and curvature, interpolated.

use serde::{Deserialize, Serialize};

use crate::bicycle::Vehicle;
use crate::equilibrium::{Equilibrium, EquilibriumSearch};
use crate::error::{Error, Result};
use crate::tire::{TireModel, TireParams};

/// What the table's grip axis means.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum TableGrip {
    /// Grip is a constant friction coefficient μ ([`TireModel::Constant`]): the paper's
    /// feedforward model, indexed by the friction estimator's μ̂.
    ConstantMu,
    /// Grip is the magic formula's D, with B and C fixed.
    PacejkaD {
        /// Stiffness factor B [-].
        b: f64,
        /// Shape factor C [-].
        c: f64,
    },
}

impl TableGrip {
    /// The tire model at grip value `grip` [-].
    #[must_use]
    pub fn tire(&self, grip: f64) -> TireModel {
        match *self {
            Self::ConstantMu => TireModel::Constant { mu: grip },
            Self::PacejkaD { b, c } => TireModel::Pacejka(TireParams { b, c, d: grip }),
        }
    }
}

/// Feedforward inputs (and the speed they go with) for one grip and curvature.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Feedforward {
    /// Drift speed V [m/s].
    pub speed: f64,
    /// Steering δ_ff \[rad\].
    pub steering: f64,
    /// Wheel speed ω_ff [rad/s].
    pub wheel_speed: f64,
}

impl From<&Equilibrium> for Feedforward {
    fn from(eq: &Equilibrium) -> Self {
        Self {
            speed: eq.speed,
            steering: eq.steering,
            wheel_speed: eq.wheel_speed,
        }
    }
}

/// Drift equilibria on a grid of grip values × curvatures at one sideslip, with bilinear
/// interpolation between grid points and clamping outside the grid.
///
/// The grid holds counter-clockwise drifts (κ > 0, β < 0); [`lookup`](Self::lookup) mirrors
/// them for clockwise curvatures. At each point the table keeps the drift branch that steers
/// into the turn, open-loop stable where there is one, and the one closest in steering to the
/// previous curvature of the same grip row where several remain. A stable drift branch is
/// followed from one curvature to the next by Newton's method, and every branch is searched
/// only where that fails, which makes a 38 × 25 table about ten times faster to build.
///
/// ```
/// use drift_model::{EquilibriumTable, TableGrip, Vehicle, VehicleParams};
/// use std::f64::consts::PI;
/// let car = Vehicle::new(VehicleParams::fullsize())?;
/// let table = EquilibriumTable::generate(
///     &car, -3.0 * PI / 8.0, TableGrip::ConstantMu, vec![0.06, 0.1, 0.14], vec![0.05, 0.1, 0.2],
/// )?;
/// let ff = table.lookup(0.1216, 0.1);
/// assert!((ff.wheel_speed - 32.2).abs() < 0.2);
/// # Ok::<(), drift_model::Error>(())
/// ```
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "TableData", into = "TableData")]
pub struct EquilibriumTable {
    data: TableData,
}

/// The serialised form, checked by `TryFrom` on the way in.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct TableData {
    /// Sideslip of every point \[rad\] (counter-clockwise: negative).
    sideslip: f64,
    /// Meaning of the grip axis.
    grip_model: TableGrip,
    /// Grip axis, strictly increasing [-].
    grips: Vec<f64>,
    /// Curvature axis, strictly increasing and positive [1/m].
    curvatures: Vec<f64>,
    /// Row-major: `points[i * curvatures.len() + j]` is at `grips\[i\]`, `curvatures\[j\]`.
    points: Vec<Feedforward>,
}

impl TryFrom<TableData> for EquilibriumTable {
    type Error = Error;

    fn try_from(data: TableData) -> Result<Self> {
        let increasing = |v: &[f64]| {
            !v.is_empty()
                && v.iter().all(|x| x.is_finite() && *x > 0.0)
                && v.windows(2).all(|w| w[0] < w[1])
        };
        if !increasing(&data.grips) {
            return Err(Error::InvalidTable(
                "`grips` must be non-empty, positive and strictly increasing".into(),
            ));
        }
        if !increasing(&data.curvatures) {
            return Err(Error::InvalidTable(
                "`curvatures` must be non-empty, positive and strictly increasing".into(),
            ));
        }
        let expected = data.grips.len() * data.curvatures.len();
        if data.points.len() != expected {
            return Err(Error::InvalidTable(format!(
                "`points` has {} entries, the axes need {expected}",
                data.points.len()
            )));
        }
        let finite = |f: &Feedforward| {
            f.speed.is_finite() && f.steering.is_finite() && f.wheel_speed.is_finite()
        };
        if let Some(k) = data.points.iter().position(|f| !finite(f)) {
            return Err(Error::InvalidTable(format!("`points[{k}]` is not finite")));
        }
        if !data.sideslip.is_finite() {
            return Err(Error::InvalidTable(format!(
                "`sideslip` = {} is not finite",
                data.sideslip
            )));
        }
        Ok(Self { data })
    }
}

impl From<EquilibriumTable> for TableData {
    fn from(table: EquilibriumTable) -> Self {
        table.data
    }
}

impl EquilibriumTable {
    /// Solves the drift equilibrium at every (grip, curvature) of the grid.
    ///
    /// `sideslip` \[rad\] is that of the counter-clockwise drift (negative); `grips` [-] and
    /// `curvatures` [1/m] must be positive and strictly increasing.
    ///
    /// # Errors
    /// [`Error::InvalidTable`] for bad axes, [`Error::InvalidParameter`] for a grip the car cannot
    /// use, [`Error::NoEquilibrium`] naming the first grid point without a drift.
    pub fn generate(
        vehicle: &Vehicle,
        sideslip: f64,
        grip_model: TableGrip,
        grips: Vec<f64>,
        curvatures: Vec<f64>,
    ) -> Result<Self> {
        let search = EquilibriumSearch::default();
        let mut points = Vec::with_capacity(grips.len() * curvatures.len());
        for &grip in &grips {
            let tire = grip_model.tire(grip);
            let mut previous: Option<Equilibrium> = None;
            for &curvature in &curvatures {
                if !(curvature.is_finite() && curvature > 0.0) {
                    return Err(Error::InvalidTable(format!(
                        "curvature {curvature} must be finite and positive"
                    )));
                }
                let radius = 1.0 / curvature;
                // Follow the branch from the previous curvature (Newton, ~2 µs) while it stays
                // a stable drift steering into the turn; otherwise search every branch (~30 µs).
                let continued = match &previous {
                    Some(p) => EquilibriumSearch::solve_near(vehicle, radius, sideslip, &tire, p)?
                        .filter(|e| e.steering >= 0.0 && e.is_stable()),
                    None => None,
                };
                let best = match continued {
                    Some(e) => e,
                    None => {
                        let candidates = search.solve(vehicle, radius, sideslip, &tire)?;
                        let preference = |e: &Equilibrium| {
                            let distance = previous
                                .map_or(e.steering.abs(), |p| (e.steering - p.steering).abs());
                            (e.steering < 0.0, !e.is_stable(), distance)
                        };
                        candidates
                            .into_iter()
                            .min_by(|a, b| {
                                let (pa, pb) = (preference(a), preference(b));
                                pa.0.cmp(&pb.0)
                                    .then(pa.1.cmp(&pb.1))
                                    .then(pa.2.total_cmp(&pb.2))
                            })
                            .ok_or(Error::NoEquilibrium {
                                grip,
                                curvature,
                                sideslip,
                            })?
                    }
                };
                previous = Some(best);
                points.push(Feedforward::from(&best));
            }
        }
        Self::try_from(TableData {
            sideslip,
            grip_model,
            grips,
            curvatures,
            points,
        })
    }

    /// The feedforward at `grip` [-] and signed `curvature` [1/m] (negative: clockwise, whose
    /// steering is mirrored), interpolated bilinearly and clamped to the grid's edges.
    ///
    /// Allocation-free and O(log n); non-finite arguments are treated as the grid's lower edge.
    #[must_use]
    pub fn lookup(&self, grip: f64, curvature: f64) -> Feedforward {
        let d = &self.data;
        let (i, ti) = bracket(&d.grips, grip);
        let (j, tj) = bracket(&d.curvatures, curvature.abs());
        let n = d.curvatures.len();
        let at = |a: usize, b: usize| d.points[a * n + b];
        let i1 = (i + 1).min(d.grips.len() - 1);
        let j1 = (j + 1).min(n - 1);
        let lerp = |a: Feedforward, b: Feedforward, t: f64| Feedforward {
            speed: a.speed + t * (b.speed - a.speed),
            steering: a.steering + t * (b.steering - a.steering),
            wheel_speed: a.wheel_speed + t * (b.wheel_speed - a.wheel_speed),
        };
        let low = lerp(at(i, j), at(i, j1), tj);
        let high = lerp(at(i1, j), at(i1, j1), tj);
        let mut ff = lerp(low, high, ti);
        if curvature < 0.0 {
            ff.steering = -ff.steering;
        }
        ff
    }

    /// Sideslip of the tabulated counter-clockwise drifts \[rad\].
    #[must_use]
    pub fn sideslip(&self) -> f64 {
        self.data.sideslip
    }

    /// Meaning of the grip axis.
    #[must_use]
    pub fn grip_model(&self) -> TableGrip {
        self.data.grip_model
    }

    /// The grip axis [-].
    #[must_use]
    pub fn grips(&self) -> &[f64] {
        &self.data.grips
    }

    /// The curvature axis [1/m].
    #[must_use]
    pub fn curvatures(&self) -> &[f64] {
        &self.data.curvatures
    }

    /// The grid value at `grips()\[i\]`, `curvatures()\[j\]`, if in range.
    #[must_use]
    pub fn point(&self, i: usize, j: usize) -> Option<Feedforward> {
        let n = self.data.curvatures.len();
        (j < n)
            .then(|| self.data.points.get(i * n + j).copied())
            .flatten()
    }
}

/// The cell index i and the fraction t ∈ [0, 1] of `x` between `axis\[i\]` and `axis[i + 1]`,
/// clamped to the axis (a one-point axis gives (0, 0)).
fn bracket(axis: &[f64], x: f64) -> (usize, f64) {
    let last = axis.len() - 1;
    if last == 0 || x.is_nan() || x <= axis[0] {
        return (0, 0.0);
    }
    if x >= axis[last] {
        return (last - 1, 1.0);
    }
    let i = axis.partition_point(|a| *a <= x) - 1;
    (i, (x - axis[i]) / (axis[i + 1] - axis[i]))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::VehicleParams;
    use std::f64::consts::PI;

    fn table() -> EquilibriumTable {
        let car = Vehicle::new(VehicleParams::fullsize()).unwrap();
        EquilibriumTable::generate(
            &car,
            -3.0 * PI / 8.0,
            TableGrip::PacejkaD { b: 5.0, c: 2.0 },
            vec![0.15, 0.3],
            vec![0.05, 0.1, 0.2],
        )
        .unwrap()
    }

    #[test]
    fn grid_points_are_the_solved_equilibria() {
        let t = table();
        // snow R 10 and R 5 of spec.md §3.
        let r10 = t.lookup(0.3, 0.1);
        assert!((r10.wheel_speed - 32.27735).abs() < 1e-4 && (r10.steering - 0.12732).abs() < 1e-5);
        let r5 = t.lookup(0.3, 0.2);
        assert!((r5.wheel_speed - 25.206).abs() < 1e-3);
        assert_eq!(t.point(1, 1), Some(r10));
        assert_eq!(t.point(2, 0), None);
    }

    #[test]
    fn interpolates_linearly_and_clamps() {
        let t = table();
        let a = t.lookup(0.3, 0.05);
        let b = t.lookup(0.3, 0.1);
        let mid = t.lookup(0.3, 0.075);
        assert!((mid.wheel_speed - 0.5 * (a.wheel_speed + b.wheel_speed)).abs() < 1e-12);
        assert_eq!(t.lookup(0.3, 1.0), t.lookup(0.3, 0.2));
        assert_eq!(t.lookup(1.0, 0.1), t.lookup(0.3, 0.1));
        assert_eq!(t.lookup(f64::NAN, 0.1), t.lookup(0.15, 0.1));
    }

    #[test]
    fn clockwise_lookup_mirrors_the_steering() {
        let t = table();
        let ccw = t.lookup(0.2, 0.12);
        let cw = t.lookup(0.2, -0.12);
        assert_eq!(cw.steering, -ccw.steering);
        assert_eq!(cw.wheel_speed, ccw.wheel_speed);
    }

    #[test]
    fn serde_round_trip_and_validation() {
        let t = table();
        let json = serde_json::to_string(&t).unwrap();
        let back: EquilibriumTable = serde_json::from_str(&json).unwrap();
        assert_eq!(back, t);
        let broken = json.replace("\"curvatures\":[0.05,", "\"curvatures\":[0.5,");
        let err = serde_json::from_str::<EquilibriumTable>(&broken).unwrap_err();
        assert!(err.to_string().contains("curvatures"), "{err}");
    }
}
