//! The fit at several placements of the windows in the same logs, and their spread: a real
//! car's log has its windows anywhere, and an estimate that moves with them is less certain
//! than its interval (which sees only the windows it was fitted on) says.

use crate::error::{Error, Result};
use crate::fit::{Identification, IdentifyParams, Log, Placement, Prior, fit_placed};

/// Fits B, C, D and I_z to `logs`, starting from and regularised toward `prior`, at
/// [`IdentifyParams::placements`] placements of the windows: the first, from
/// [`IdentifyParams::window_offset`], is reported; the others (shifted by 1/n, 2/n, … of a
/// window), each by the continuation from the first's estimate (fewer iterations than from
/// the prior), give each estimate's [`placement_spread`](crate::Estimate::placement_spread).
/// The first placement is also fitted from each other one's estimate, and the fit with the
/// lower [`objective`](Identification::objective) is reported: a local minimum that one
/// start falls into, another may not.
/// A placement that cannot be fitted is recorded with its error.
///
/// # Errors
/// [`Error::TooShort`] or [`Error::BadRows`] naming the log; [`Error::NoExcitation`] if no
/// parameter was excited; [`Error::InvalidParameter`] for a bad setting; [`Error::Model`] for
/// an invalid vehicle or prior tire: each for the first placement.
pub fn identify(
    logs: &[Log<'_>],
    prior: &Prior,
    params: &IdentifyParams,
) -> Result<Identification> {
    if params.placements == 0 {
        return Err(Error::InvalidParameter {
            name: "placements".to_owned(),
            value: 0.0,
            reason: "must be at least 1",
        });
    }
    let mut fit = fit_placed(logs, prior, params, 0.0, None)?;
    let values = fit.estimates.map(|e| e.value);
    #[expect(clippy::cast_precision_loss, reason = "a few placements")]
    let shift = |k: usize| k as f64 / params.placements as f64;
    let others: Vec<Placement> = (1..params.placements)
        .map(|k| Placement {
            shift: shift(k),
            fit: fit_placed(logs, prior, params, shift(k), Some(values))
                .map(|f| (f.estimates.map(|e| e.value), f.windows.len())),
        })
        .collect();
    // Levenberg–Marquardt finds a local minimum, and where the windows fall moves the basins:
    // the first placement is fitted again from each other one's estimate, and the better of
    // its minima by the objective is reported.
    for other in &others {
        if let Ok((start, _)) = &other.fit
            && let Ok(restart) = fit_placed(logs, prior, params, 0.0, Some(*start))
            && restart.objective < fit.objective
        {
            fit = restart;
        }
    }
    let values = fit.estimates.map(|e| e.value);
    let first = Placement {
        shift: 0.0,
        fit: Ok((values, fit.windows.len())),
    };
    fit.placements = std::iter::once(first).chain(others).collect();
    for (i, e) in fit.estimates.iter_mut().enumerate() {
        let logs: Vec<f64> = (fit.placements.iter())
            .filter_map(|p| p.fit.as_ref().ok())
            .map(|(values, _)| values[i].ln())
            .collect();
        let (low, high) = (logs.iter()).fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), v| {
            (l.min(*v), h.max(*v))
        });
        e.placement_spread = high - low;
    }
    Ok(fit)
}
