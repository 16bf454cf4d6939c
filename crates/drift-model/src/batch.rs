//! The model on many states at once, for sampling-based planners, learning and sweeps.
//!
//! States go through the model four at a time, one per lane of [`Lanes`]: the same code as for
//! one state, so each result has the bits that [`Vehicle::step`] and [`Vehicle::derivative`]
//! give for its row, but the processor overlaps the four states' chains of divisions and square
//! roots and packs them into SIMD registers.

use crate::bicycle::{HeldInput, Vehicle};
use crate::integrate::Rk4;
use crate::lanes::Lanes;
use crate::tire::TireModel;

/// States computed together.
const LANES: usize = 4;

/// A group of states, one per lane, in the layout of [`VehicleState::to_array`](crate::VehicleState::to_array).
type Group = [Lanes<LANES>; 6];

impl Vehicle {
    /// One integrator step of every row of `states` under the held input of the same row of
    /// `inputs`, into the same row of `out`.
    ///
    /// A state row is laid out as [`VehicleState::to_array`](crate::VehicleState::to_array)
    /// (\[m\], \[rad\], [m/s], \[rad/s\]); an input row is [steering δ \[rad\], wheel speed ω
    /// \[rad/s\]]. Row i of `out` equals, bit for bit, [`step`](Self::step) of row i. On one
    /// core it costs about a third as much per state as calling `step` row by row (the
    /// `batch/` group of `benches/drift.rs`).
    ///
    /// ```
    /// use drift_model::{Actuation, Rk4, TireModel, TireParams, Vehicle, VehicleParams, VehicleState};
    /// let car = Vehicle::new(VehicleParams::fullsize())?;
    /// let snow = TireModel::from(TireParams::SNOW);
    /// let rk4 = Rk4::new(0.01, 1)?;
    /// let states = [[0.0, 0.0, 0.0, 3.0, 0.0, 0.0], [1.0, 2.0, 0.5, 2.0, -1.0, 0.3]];
    /// let inputs = [[0.1, 20.0], [-0.2, 15.0]];
    /// let mut next = [[0.0; 6]; 2];
    /// car.step_batch(&states, &inputs, &snow, &rk4, &mut next);
    /// let one = car.step(
    ///     &VehicleState::from_array(states[1]),
    ///     &Actuation { steering: -0.2, wheel_speed: 15.0 },
    ///     &snow,
    ///     &rk4,
    /// );
    /// assert_eq!(next[1], one.to_array());
    /// # Ok::<(), drift_model::Error>(())
    /// ```
    ///
    /// # Panics
    /// If the three slices differ in length.
    pub fn step_batch(
        &self,
        states: &[[f64; 6]],
        inputs: &[[f64; 2]],
        tire: &TireModel,
        integrator: &Rk4,
        out: &mut [[f64; 6]],
    ) {
        self.in_groups(states, inputs, out, |x, held| {
            integrator.advance(x, |x| self.rates(x, held, tire))
        });
    }

    /// The derivative of every row of `states` under the input of the same row of `inputs`,
    /// into the same row of `out` (layouts as in [`step_batch`](Self::step_batch)): row i
    /// equals, bit for bit, [`derivative`](Self::derivative) of row i as
    /// [`StateDerivative::to_array`](crate::StateDerivative::to_array).
    ///
    /// # Panics
    /// If the three slices differ in length.
    pub fn derivative_batch(
        &self,
        states: &[[f64; 6]],
        inputs: &[[f64; 2]],
        tire: &TireModel,
        out: &mut [[f64; 6]],
    ) {
        self.in_groups(states, inputs, out, |x, held| self.rates(&x, held, tire));
    }

    /// Applies `f` to the rows in groups of [`LANES`]; a last, short group repeats its last
    /// row in the spare lanes and writes only its own rows.
    #[inline(always)]
    fn in_groups(
        &self,
        states: &[[f64; 6]],
        inputs: &[[f64; 2]],
        out: &mut [[f64; 6]],
        f: impl Fn(Group, &HeldInput<Lanes<LANES>>) -> Group,
    ) {
        assert!(
            states.len() == inputs.len() && states.len() == out.len(),
            "step_batch/derivative_batch: {} states, {} inputs and {} output rows",
            states.len(),
            inputs.len(),
            out.len()
        );
        for ((s, u), o) in states
            .chunks(LANES)
            .zip(inputs.chunks(LANES))
            .zip(out.chunks_mut(LANES))
        {
            let row = |lane: usize| lane.min(s.len() - 1);
            let held = self.hold_lanes(
                Lanes::from_fn(|l| u[row(l)][0]),
                Lanes::from_fn(|l| u[row(l)][1]),
            );
            let x = std::array::from_fn(|j| Lanes::from_fn(|l| s[row(l)][j]));
            let y = f(x, &held);
            for (l, o) in o.iter_mut().enumerate() {
                *o = std::array::from_fn(|j| y[j].0[l]);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Actuation, TireParams, VehicleParams, VehicleState};
    use proptest::prelude::*;

    fn tires() -> [TireModel; 3] {
        [
            TireParams::SNOW.into(),
            // C ≠ 2 takes the magic formula's trigonometric path.
            TireParams {
                b: 7.0,
                c: 1.6,
                d: 0.9,
            }
            .into(),
            TireModel::Constant { mu: 0.12 },
        ]
    }

    fn input(u: [f64; 2]) -> Actuation {
        Actuation {
            steering: u[0],
            wheel_speed: u[1],
        }
    }

    /// Both batch calls against the one-state calls, bit for bit, row by row.
    fn check(states: &[[f64; 6]], inputs: &[[f64; 2]]) {
        let car = Vehicle::new(VehicleParams::fullsize()).unwrap();
        let rk4 = Rk4::new(0.02, 2).unwrap();
        for tire in tires() {
            let mut next = vec![[f64::NAN; 6]; states.len()];
            let mut rates = next.clone();
            car.step_batch(states, inputs, &tire, &rk4, &mut next);
            car.derivative_batch(states, inputs, &tire, &mut rates);
            for (i, (s, u)) in states.iter().zip(inputs).enumerate() {
                let x = VehicleState::from_array(*s);
                let one = car.step(&x, &input(*u), &tire, &rk4).to_array();
                let d = car.derivative(&x, &input(*u), &tire).to_array();
                assert_eq!(
                    next[i].map(f64::to_bits),
                    one.map(f64::to_bits),
                    "step row {i}"
                );
                assert_eq!(
                    rates[i].map(f64::to_bits),
                    d.map(f64::to_bits),
                    "rate row {i}"
                );
            }
        }
    }

    #[test]
    fn every_length_matches_the_one_state_calls() {
        // Whole groups, short last groups and no rows at all.
        for n in 0..=9_u32 {
            let states: Vec<[f64; 6]> = (0..n)
                .map(|i| {
                    let k = f64::from(i);
                    [k, -k, 0.7 * k - 3.0, 3.0 - k, 0.4 * k - 1.0, 0.3 - 0.1 * k]
                })
                .collect();
            let inputs: Vec<[f64; 2]> = (0..n)
                .map(|i| [0.05 * f64::from(i) - 0.2, 25.0 - 3.0 * f64::from(i)])
                .collect();
            check(&states, &inputs);
        }
    }

    #[test]
    #[should_panic(expected = "3 states, 2 inputs and 3 output rows")]
    fn mismatched_lengths_panic_with_the_lengths() {
        let car = Vehicle::new(VehicleParams::fullsize()).unwrap();
        let mut out = [[0.0; 6]; 3];
        car.derivative_batch(
            &[[0.0; 6]; 3],
            &[[0.0; 2]; 2],
            &TireParams::SNOW.into(),
            &mut out,
        );
    }

    proptest! {
        #[test]
        fn random_rows_match_the_one_state_calls(
            rows in prop::collection::vec(
                (prop::array::uniform6(-50.0..50.0_f64), -0.6..0.6_f64, -60.0..60.0_f64),
                0..11,
            )
        ) {
            let states: Vec<[f64; 6]> = rows.iter().map(|r| r.0).collect();
            let inputs: Vec<[f64; 2]> = rows.iter().map(|r| [r.1, r.2]).collect();
            check(&states, &inputs);
        }
    }
}
