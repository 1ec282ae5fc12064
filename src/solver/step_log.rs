//! The ends of a solve's accepted steps: the points a solution is read at where its own
//! steps resolve it better than any fixed grid. Every method reports its accepted steps in
//! order ([`OdeSystem::step_accepted`](super::OdeSystem::step_accepted)) with the states
//! and their derivatives f at both ends, so the log costs no evaluation: f at a step's end
//! is the method's own last stage (FSAL) or the next step's first.
//!
//! A step of an explicit pair is set by its error estimate, so its ends lie close
//! together wherever the state turns fast (the 2.6 kHz ringing: about 45 µs apart at
//! rtol 1e-7), and far apart only where the state changes slowly; with f at each end,
//! every turn of a component between two ends shows as a sign change of its rate
//! (`metrics::reading`, which reads the metrics off these points). A system that holds
//! several (a batch of samples) is logged whole, each point as one row, and each part is
//! read in place.
//!
//! A batch's log is about 1.6 MB (1,400 steps of 48 states and rates). Allocated and
//! freed batch after batch, the allocator hands that memory back to the system and every
//! page faults in again on the next batch (220,000 page faults and 0.65 s of system time
//! in `hhra review --condition 9` at 10⁴ samples), so a finished log's buffers are handed
//! back ([`recycle`]) and the next log on the same thread reuses them.

use std::cell::{Cell, RefCell};

use super::StepEnds;

/// Times, states and derivatives at a solve's start and at the end of each of its
/// accepted steps.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct StepPoints {
    /// t_0 and the end of every accepted step, increasing.
    pub t: Vec<f64>,
    /// States, row-major: `y[k * dim .. (k + 1) * dim]` is the state at `t[k]`.
    pub y: Vec<f64>,
    /// f(t_k, y_k), laid out as `y`.
    pub f: Vec<f64>,
    /// Dimension of the state.
    pub dim: usize,
}

/// The [`StepPoints`] of a solve, recorded as the steps are accepted (the system calls
/// [`StepLog::record`] from its `step_accepted`).
#[derive(Debug)]
pub(crate) struct StepLog {
    points: RefCell<StepPoints>,
}

impl StepLog {
    /// A log of a system of `dim` states, with room for `steps` steps before it grows (in
    /// the buffers of the last log [`recycle`]d on this thread, if there is one).
    pub(crate) fn new(dim: usize, steps: usize) -> Self {
        let mut points = SPARE.take().unwrap_or_default();
        let StepPoints { t, y, f, .. } = &mut points;
        for (v, len) in [
            (t, steps + 1),
            (y, (steps + 1) * dim),
            (f, (steps + 1) * dim),
        ] {
            v.clear();
            v.reserve(len);
        }
        points.dim = dim;
        Self {
            points: RefCell::new(points),
        }
    }

    /// Appends the end of an accepted step (and its start, on the first).
    pub(crate) fn record(&self, ends: StepEnds<'_>) {
        let mut points = self.points.borrow_mut();
        if points.t.is_empty() {
            points.t.push(ends.t.0);
            points.y.extend_from_slice(ends.y.0);
            points.f.extend_from_slice(ends.f.0);
        }
        points.t.push(ends.t.1);
        points.y.extend_from_slice(ends.y.1);
        points.f.extend_from_slice(ends.f.1);
    }

    /// The points logged, leaving the log empty.
    pub(crate) fn take(&self) -> StepPoints {
        let mut points = self.points.borrow_mut();
        let dim = points.dim;
        std::mem::replace(
            &mut points,
            StepPoints {
                dim,
                ..StepPoints::default()
            },
        )
    }
}

thread_local! {
    /// The buffers of the last log handed back on this thread.
    static SPARE: Cell<Option<StepPoints>> = const { Cell::new(None) };
}

/// Hands the buffers of `points`, whose reading is done, to the next [`StepLog`] on this
/// thread.
pub(crate) fn recycle(points: StepPoints) {
    SPARE.set(Some(points));
}
