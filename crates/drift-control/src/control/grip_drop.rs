//! The grip-drop recovery (spec.md §9): after a detected loss of grip, the curvature loop uses
//! the recovery's own wheel-speed limits and a scaled PID output, and the sideslip loop a
//! shallower β_ref for a while.
//!
//! [`GripDrop`] watches μ̂ once per control step ([`GripDrop::update`]). Detection is armed
//! once the drift is established (|β − β_ref| within `armed_band` for `armed_time`); an armed
//! detector starts a recovery when μ̂ falls below `drop_ratio` times the grip it tracks (a
//! first-order filter of μ̂). During a recovery the grip is not tracked; at its end tracking
//! resumes from the μ̂ of the detection. Angles are in the counter-clockwise frame (β < 0).
//!
//! The schedule is written in the drift's own units, so that it holds for any car, radius
//! and grip: its clock is the drift's yaw travel ∫Ω dt \[rad\] (Ω = V κ at the estimated grip,
//! see [`OperatingPoint`](crate::control::operating_point::OperatingPoint)), and its
//! wheel-speed limits are fractions of the drift's wheel speed ω_ff at the estimated grip.

use drift_model::wrap_angle;
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result, finite, non_negative, positive};

/// What the curvature loop does after a detected loss of grip (spec.md §9: switch the
/// feedforward to the new equilibrium and lower the bottom wheel-speed clamp).
///
/// A drop is detected when μ̂ falls below `drop_ratio` times the grip it has been tracking (a
/// first-order filter of μ̂ with time constant `reference_time_constant`). For `duration`
/// after that the curvature loop uses its own wheel-speed limits and the PID output is
/// multiplied by `gain_scale`; at the detection the PID can be re-seeded so that ω starts from
/// the new equilibrium's ω_ff plus `reseed_offset`. The sideslip loop's β_ref is offset by
/// `beta_ref_offset` for `beta_ref_hold`, then the offset ramps out over `beta_ref_ramp`.
/// Detection is armed once the drift is established (see `armed_band`).
///
/// Durations are yaw travel of the drift \[rad\] (time × Ω: 2π is one lap of the steady
/// drift), wheel speeds fractions of ω_ff [-].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct GripDropRecovery {
    /// Whether the recovery runs. Default true.
    pub enabled: bool,
    /// μ̂ below this fraction of the tracked grip is a drop [-], in (0, 1).
    pub drop_ratio: f64,
    /// Time constant of the tracked grip \[rad\] of travel, > 0.
    pub reference_time_constant: f64,
    /// Detection is armed only once |β − β_ref| has stayed within `armed_band` \[rad\] for
    /// `armed_time` (an established drift), so that the start-up's swings of μ̂ do not trigger
    /// it.
    pub armed_band: f64,
    /// See `armed_band` \[rad\] of travel, ≥ 0.
    pub armed_time: f64,
    /// Length of the recovery \[rad\] of travel, ≥ 0.
    pub duration: f64,
    /// Smallest wheel-speed command during the recovery, over ω_ff [-], in (0, 1].
    pub wheel_speed_min: f64,
    /// Largest wheel-speed command during the recovery, over ω_ff [-], ≥ `wheel_speed_min`.
    pub wheel_speed_max: f64,
    /// Largest wheel-speed command for the first `early_duration` of the recovery, over ω_ff
    /// [-], within [`wheel_speed_min`, `wheel_speed_max`].
    pub early_wheel_speed_max: f64,
    /// See `early_wheel_speed_max` \[rad\] of travel, ≥ 0.
    pub early_duration: f64,
    /// Factor on the curvature PID's output during the recovery [-], > 0.
    pub gain_scale: f64,
    /// Re-seed the curvature PID at the detection so that its output is `reseed_offset`.
    pub reseed: bool,
    /// The re-seeded PID output, over ω_ff [-] (0: ω = ω_ff of the new grip).
    pub reseed_offset: f64,
    /// Added to β_ref at the detection \[rad\] (counter-clockwise frame: > 0 is a shallower
    /// drift).
    pub beta_ref_offset: f64,
    /// How long the β_ref offset is held after the detection \[rad\] of travel, ≥ 0.
    pub beta_ref_hold: f64,
    /// After the hold, the offset falls linearly to 0 over this travel \[rad\], ≥ 0.
    pub beta_ref_ramp: f64,
}

impl Default for GripDropRecovery {
    /// On. The values and how they were chosen are in `docs/tuning.md`.
    fn default() -> Self {
        Self {
            enabled: true,
            drop_ratio: 0.76,
            reference_time_constant: 1.35,
            armed_band: 0.05,
            armed_time: 1.35,
            duration: 3.05,
            wheel_speed_min: 0.46,
            wheel_speed_max: 2.13,
            early_wheel_speed_max: 0.5,
            early_duration: 1.5,
            gain_scale: 1.83,
            reseed: false,
            reseed_offset: 0.0,
            beta_ref_offset: 0.1,
            beta_ref_hold: 1.57,
            beta_ref_ramp: 0.29,
        }
    }
}

impl GripDropRecovery {
    /// The default settings, switched off (the authors' controller had no recovery).
    #[must_use]
    pub fn disabled() -> Self {
        Self {
            enabled: false,
            ..Self::default()
        }
    }

    /// Checks the ratios, times and limits.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] naming the field.
    pub fn validate(&self) -> Result<()> {
        if !(self.drop_ratio > 0.0 && self.drop_ratio < 1.0) {
            return Err(Error::InvalidParameter {
                name: "drop_ratio".into(),
                value: self.drop_ratio,
                reason: "must lie in (0, 1)",
            });
        }
        positive("reference_time_constant", self.reference_time_constant)?;
        non_negative("duration", self.duration)?;
        if !(self.wheel_speed_min > 0.0 && self.wheel_speed_min <= 1.0) {
            return Err(Error::InvalidParameter {
                name: "wheel_speed_min".into(),
                value: self.wheel_speed_min,
                reason: "must lie in (0, 1]: a fraction of the drift's wheel speed",
            });
        }
        positive("wheel_speed_max", self.wheel_speed_max)?;
        if self.wheel_speed_min > self.wheel_speed_max {
            return Err(Error::InvalidParameter {
                name: "wheel_speed_min".into(),
                value: self.wheel_speed_min,
                reason: "must not exceed wheel_speed_max",
            });
        }
        finite("early_wheel_speed_max", self.early_wheel_speed_max)?;
        if !(self.wheel_speed_min..=self.wheel_speed_max).contains(&self.early_wheel_speed_max) {
            return Err(Error::InvalidParameter {
                name: "early_wheel_speed_max".into(),
                value: self.early_wheel_speed_max,
                reason: "must lie in [wheel_speed_min, wheel_speed_max]",
            });
        }
        positive("gain_scale", self.gain_scale)?;
        finite("reseed_offset", self.reseed_offset)?;
        finite("beta_ref_offset", self.beta_ref_offset)?;
        positive("armed_band", self.armed_band)?;
        non_negative("armed_time", self.armed_time)?;
        non_negative("early_duration", self.early_duration)?;
        non_negative("beta_ref_hold", self.beta_ref_hold)?;
        non_negative("beta_ref_ramp", self.beta_ref_ramp)?;
        Ok(())
    }

    /// The recovery's largest wheel-speed command over ω_ff [-] at `elapsed` travel after a
    /// detection \[rad\]: `early_wheel_speed_max` for `early_duration`, then `wheel_speed_max`.
    fn wheel_speed_max_at(&self, elapsed: f64) -> f64 {
        if elapsed < self.early_duration {
            self.early_wheel_speed_max
        } else {
            self.wheel_speed_max
        }
    }

    /// The β_ref offset \[rad\] at `elapsed` travel after a detection \[rad\].
    fn beta_ref_offset_at(&self, elapsed: f64) -> f64 {
        if elapsed <= self.beta_ref_hold {
            self.beta_ref_offset
        } else if elapsed < self.beta_ref_hold + self.beta_ref_ramp {
            self.beta_ref_offset * (1.0 - (elapsed - self.beta_ref_hold) / self.beta_ref_ramp)
        } else {
            0.0
        }
    }
}

/// What a recovery imposes on the curvature loop at one step.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct RecoveryLimits {
    /// Smallest wheel-speed command over ω_ff [-].
    pub wheel_speed_min: f64,
    /// Largest wheel-speed command over ω_ff [-] (the early cap for the recovery's first
    /// `early_duration`).
    pub wheel_speed_max: f64,
    /// Factor on the curvature PID's output [-].
    pub gain_scale: f64,
}

/// What [`GripDrop::update`] returns.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct GripDropOutput {
    /// The sideslip reference β_ref with the recovery's offset \[rad\] (counter-clockwise
    /// frame).
    pub beta_ref: f64,
    /// The curvature loop's limits while a recovery runs; `None` outside a recovery.
    pub recovery: Option<RecoveryLimits>,
}

/// The grip-drop detector and recovery schedule: [`GripDropRecovery`]'s parameters and the
/// state of one drive.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GripDrop {
    params: GripDropRecovery,
    /// The sideslip loop's β_ref without offset \[rad\] (counter-clockwise frame, < 0).
    beta_ref: f64,
    /// The grip tracked for drop detection [-].
    grip_reference: f64,
    /// Start of the last recovery, as travel \[rad\] (−∞ when none ran).
    recovery_start: f64,
    /// Since when (travel \[rad\]) |β − β_ref| has stayed within `armed_band` (+∞ while
    /// outside).
    drifting_since: f64,
    /// Whether detection is armed (latched once the drift was established).
    armed: bool,
    /// Whether the curvature PID is to be re-seeded at its next update.
    reseed_pending: bool,
}

impl GripDrop {
    /// A detector for the sideslip reference `beta_ref` \[rad\] (counter-clockwise frame),
    /// tracking the grip from `initial_mu` [-], disarmed and not recovering.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] from [`GripDropRecovery::validate`].
    pub fn new(params: GripDropRecovery, beta_ref: f64, initial_mu: f64) -> Result<Self> {
        params.validate()?;
        Ok(Self {
            params,
            beta_ref,
            grip_reference: initial_mu,
            recovery_start: f64::NEG_INFINITY,
            drifting_since: f64::INFINITY,
            armed: false,
            reseed_pending: false,
        })
    }

    /// The parameters.
    #[must_use]
    pub fn params(&self) -> &GripDropRecovery {
        &self.params
    }

    /// Whether detection is armed.
    #[must_use]
    pub fn is_armed(&self) -> bool {
        self.armed
    }

    /// The grip tracked for detection [-].
    #[must_use]
    pub fn grip_reference(&self) -> f64 {
        self.grip_reference
    }

    /// One control step at travel `t` \[rad\] (the schedule's clock, ∫Ω dt), `dt` \[rad\]
    /// after the last one, with sideslip `beta` \[rad\] (counter-clockwise frame) and friction
    /// estimate `mu` [-]: starts a recovery on a detected drop of μ̂, else tracks the grip;
    /// returns β_ref and the recovery's limits.
    pub fn update(&mut self, t: f64, dt: f64, beta: f64, mu: f64) -> GripDropOutput {
        let p = self.params;
        if !p.enabled {
            return GripDropOutput {
                beta_ref: self.beta_ref,
                recovery: None,
            };
        }
        if !self.armed {
            self.arm(t, beta);
        }
        if t >= self.recovery_start + p.duration {
            if self.armed && mu < p.drop_ratio * self.grip_reference {
                self.recovery_start = t;
                self.reseed_pending = p.reseed;
                self.grip_reference = mu;
            } else {
                let a = (dt / p.reference_time_constant).min(1.0);
                self.grip_reference += a * (mu - self.grip_reference);
            }
        }
        let elapsed = t - self.recovery_start;
        GripDropOutput {
            beta_ref: self.beta_ref + p.beta_ref_offset_at(elapsed),
            recovery: (t < self.recovery_start + p.duration).then(|| RecoveryLimits {
                wheel_speed_min: p.wheel_speed_min,
                wheel_speed_max: p.wheel_speed_max_at(elapsed),
                gain_scale: p.gain_scale,
            }),
        }
    }

    /// The curvature PID's output over ω_ff [-] to re-seed it to, once after a detection with
    /// `reseed` on; `None` otherwise. The curvature loop calls it when it updates.
    pub fn take_reseed(&mut self) -> Option<f64> {
        std::mem::take(&mut self.reseed_pending).then_some(self.params.reseed_offset)
    }

    /// Arms the detection once β \[rad\] (counter-clockwise frame) has stayed within
    /// `armed_band` of β_ref for `armed_time`, at travel `t` \[rad\].
    fn arm(&mut self, t: f64, beta: f64) {
        let p = &self.params;
        if wrap_angle(beta - self.beta_ref).abs() > p.armed_band {
            self.drifting_since = f64::INFINITY;
        } else if self.drifting_since.is_infinite() {
            self.drifting_since = t;
        }
        self.armed = t - self.drifting_since >= p.armed_time;
    }
}

#[cfg(test)]
mod tests {
    use std::f64::consts::PI;

    use super::*;

    const BETA_REF: f64 = -3.0 * PI / 8.0;
    const DT: f64 = 0.01;

    /// A detector of `params` driven at β_ref for `travel` \[rad\] with μ̂ = `mu`, from 0.
    fn drifted(params: GripDropRecovery, mu: f64, travel: f64) -> (GripDrop, f64) {
        let mut g = GripDrop::new(params, BETA_REF, mu).expect("valid");
        let mut t = 0.0;
        while t < travel {
            g.update(t, DT, BETA_REF, mu);
            t += DT;
        }
        (g, t)
    }

    #[test]
    fn parameters_are_validated() {
        assert!(GripDropRecovery::default().validate().is_ok());
        for bad in [
            GripDropRecovery {
                drop_ratio: 1.0,
                ..GripDropRecovery::default()
            },
            GripDropRecovery {
                duration: -1.0,
                ..GripDropRecovery::default()
            },
            GripDropRecovery {
                wheel_speed_min: 10.4, // rad/s, not a fraction of ω_ff
                ..GripDropRecovery::default()
            },
            GripDropRecovery {
                gain_scale: 0.0,
                ..GripDropRecovery::default()
            },
            GripDropRecovery {
                reference_time_constant: f64::NAN,
                ..GripDropRecovery::default()
            },
            GripDropRecovery {
                beta_ref_hold: -1.0,
                ..GripDropRecovery::default()
            },
            GripDropRecovery {
                armed_band: 0.0,
                ..GripDropRecovery::default()
            },
        ] {
            assert!(bad.validate().is_err(), "{bad:?}");
            assert!(GripDrop::new(bad, BETA_REF, 0.3).is_err());
        }
    }

    #[test]
    fn early_wheel_speed_cap_ends_after_its_duration() {
        let r = GripDropRecovery::default();
        assert!((r.wheel_speed_max_at(0.0) - r.early_wheel_speed_max).abs() < 1e-12);
        assert!((r.wheel_speed_max_at(r.early_duration) - r.wheel_speed_max).abs() < 1e-12);
        let above = GripDropRecovery {
            early_wheel_speed_max: r.wheel_speed_max + 1.0,
            ..r
        };
        assert!(above.validate().is_err());
    }

    #[test]
    fn beta_ref_offset_is_held_then_ramped_out() {
        let r = GripDropRecovery {
            beta_ref_offset: 0.2,
            beta_ref_hold: 3.0,
            beta_ref_ramp: 4.0,
            ..GripDropRecovery::default()
        };
        assert!((r.beta_ref_offset_at(0.0) - 0.2).abs() < 1e-12);
        assert!((r.beta_ref_offset_at(3.0) - 0.2).abs() < 1e-12);
        assert!((r.beta_ref_offset_at(5.0) - 0.1).abs() < 1e-12);
        assert!(r.beta_ref_offset_at(7.0).abs() < 1e-12);
        assert!(r.beta_ref_offset_at(f64::INFINITY).abs() < 1e-12);
        let step = GripDropRecovery {
            beta_ref_ramp: 0.0,
            ..r
        };
        assert!(step.beta_ref_offset_at(3.001).abs() < 1e-12);
    }

    #[test]
    fn detection_arms_after_an_established_drift() {
        let p = GripDropRecovery::default();
        let mut g = GripDrop::new(p, BETA_REF, 0.3).expect("valid");
        g.arm(0.0, BETA_REF + 0.2);
        g.arm(0.1, BETA_REF + 0.01);
        g.arm(0.1 + p.armed_time - 0.01, BETA_REF - 0.01);
        assert!(!g.is_armed(), "armed before `armed_time` inside the band");
        g.arm(0.1 + p.armed_time, BETA_REF);
        assert!(g.is_armed());
        // Latched: leaving the band later does not disarm it.
        g.update(0.11 + p.armed_time, DT, BETA_REF + 1.0, 0.3);
        assert!(g.is_armed());
    }

    #[test]
    fn a_drop_before_the_drift_is_established_is_not_a_recovery() {
        let mut g = GripDrop::new(GripDropRecovery::default(), BETA_REF, 0.3).expect("valid");
        let out = g.update(0.0, DT, BETA_REF, 0.05);
        assert!(out.recovery.is_none());
        assert!((out.beta_ref - BETA_REF).abs() < 1e-15);
        // The tracked grip follows μ̂ with the reference time constant.
        let expected =
            0.3 + DT / GripDropRecovery::default().reference_time_constant * (0.05 - 0.3);
        assert!((g.grip_reference() - expected).abs() < 1e-15);
    }

    #[test]
    fn an_armed_drop_starts_the_recovery_and_its_schedules() {
        let p = GripDropRecovery::default();
        let (mut g, t0) = drifted(p, 0.3, p.armed_time + 1.0);
        assert!(g.is_armed());
        // A small fall is no drop; 0.76 · 0.3 = 0.228 is the threshold.
        assert!(g.update(t0, DT, BETA_REF, 0.23).recovery.is_none());
        let out = g.update(t0 + DT, DT, BETA_REF, 0.1);
        let start = t0 + DT;
        let limits = out.recovery.expect("a recovery");
        assert_eq!(
            limits,
            RecoveryLimits {
                wheel_speed_min: p.wheel_speed_min,
                wheel_speed_max: p.early_wheel_speed_max,
                gain_scale: p.gain_scale,
            }
        );
        assert!((out.beta_ref - (BETA_REF + p.beta_ref_offset)).abs() < 1e-15);
        assert!(
            (g.grip_reference() - 0.1).abs() < 1e-15,
            "restarts at the new μ̂"
        );
        // After the early cap, the recovery's own upper limit; the β_ref offset ramps out.
        let ramped = p.beta_ref_hold + 0.95 * p.beta_ref_ramp;
        assert!(
            ramped > p.early_duration,
            "the test's instant is past the early cap"
        );
        let later = g.update(start + ramped, DT, BETA_REF, 0.1);
        let limits = later.recovery.expect("still recovering");
        assert!((limits.wheel_speed_max - p.wheel_speed_max).abs() < 1e-12);
        assert!((later.beta_ref - BETA_REF).abs() < 0.2 * p.beta_ref_offset);
        // The grip is not tracked during the recovery, even through a further fall.
        g.update(start + ramped + 0.1, DT, BETA_REF, 0.01);
        assert!((g.grip_reference() - 0.1).abs() < 1e-15);
        // It ends after `duration`, with no offset left.
        let after = g.update(start + p.duration, DT, BETA_REF, 0.1);
        assert!(after.recovery.is_none());
        assert!((after.beta_ref - BETA_REF).abs() < 1e-15);
    }

    #[test]
    fn the_reseed_is_taken_once_and_only_when_configured() {
        for reseed in [false, true] {
            let p = GripDropRecovery {
                reseed,
                reseed_offset: 1.5,
                ..GripDropRecovery::default()
            };
            let (mut g, t0) = drifted(p, 0.3, p.armed_time + 1.0);
            assert_eq!(g.take_reseed(), None);
            g.update(t0, DT, BETA_REF, 0.1);
            assert_eq!(g.take_reseed(), reseed.then_some(1.5));
            assert_eq!(g.take_reseed(), None);
        }
    }

    #[test]
    fn a_disabled_recovery_never_starts() {
        let (mut g, t0) = drifted(GripDropRecovery::disabled(), 0.3, 6.0);
        let out = g.update(t0, DT, BETA_REF, 0.01);
        assert_eq!(
            out,
            GripDropOutput {
                beta_ref: BETA_REF,
                recovery: None
            }
        );
        assert!(!g.is_armed());
    }
}
