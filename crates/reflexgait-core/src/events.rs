//! Gait events from a leg's vertical ground force: the one definition of contact, touchdown and
//! lift-off. The simulator applies it step by step as it walks (`step_events`, whose events
//! make the summary's steps, cadence and stance fraction); the analysis of a recording applies it
//! to the recorded force ([`detect`], `_core.gait_events` in Python).
//!
//! The rule ([`Rule`]): a leg is in contact while its force exceeds `threshold`. A change of
//! contact counts once it has lasted `debounce`: at the first sample at least `debounce` after the
//! sample that began it (to within 1e-12 s of rounding); a return to the old state before then
//! drops it, and a change still pending when the record ends does not count. The change is dated
//! at the sample that began it. The first sample's contact is the initial state, not an event.
//!
//! Both users put the threshold at [`EVENT_THRESHOLD`] of body weight, as force-plate studies
//! threshold measured forces, so that events are timed as the normative data's are. The simulator
//! once counted any load (its contact force is exactly zero in flight), and then a swing foot that
//! dragged its toe with a few newtons for longer than the debounce was a step: a walk with a weak
//! TA (F_max x 0.4) dragged 5 N for 30 ms after each lift-off, and its summary said 185 steps/min
//! where it took 99. A recording, 1 ms between samples, dates a change at the threshold crossing,
//! interpolated linearly between the sample before and the sample that began it ([`Change::t`]);
//! the simulator's steps are 1/8 ms apart and it dates a change at its step.

use crate::mechanics::Kinematics;

/// How a leg's vertical ground force is read as contact and gait events.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Rule {
    /// contact is a force above this [N]
    pub threshold: f64,
    /// a change of contact counts once it has lasted this long [s]
    pub debounce: f64,
}

/// What a pending change keeps of the sample that began it: at least its time.
pub trait Onset: Copy {
    /// time of the sample that began the change [s]
    fn time(&self) -> f64;
}

/// The simulator's onset: time [s], this leg's ankle x and the other leg's ankle x [m].
impl Onset for (f64, f64, f64) {
    #[inline]
    fn time(&self) -> f64 {
        self.0
    }
}

/// A recording's onset: time [s] and sample index.
impl Onset for (f64, usize) {
    #[inline]
    fn time(&self) -> f64 {
        self.0
    }
}

impl Rule {
    /// Feed one sample, the force `force` [N] at `time` [s], to a leg's debounced contact `state`
    /// and the change `pending` on it; `onset` makes what a change keeps when this sample begins
    /// one. Returns the change's onset when the change counts (`state` is then the new contact).
    #[inline]
    pub fn feed<P: Onset>(&self, state: &mut bool, pending: &mut Option<P>, force: f64, time: f64, onset: impl FnOnce() -> P) -> Option<P> {
        let contact = force > self.threshold;
        if contact == *state {
            *pending = None;
            return None;
        }
        let p = *pending.get_or_insert_with(onset);
        if time - p.time() >= self.debounce - 1e-12 {
            *state = contact;
            *pending = None;
            Some(p)
        } else {
            None
        }
    }
}

/// A change of contact in a recording.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Change {
    /// the sample that began it: the first of the new contact state
    pub index: usize,
    /// true for a touchdown, false for a lift-off
    pub touchdown: bool,
    /// the threshold crossing [s], interpolated linearly between samples `index - 1` (the old
    /// state) and `index` (the new); the time of sample `index` if a force there is not a number
    pub t: f64,
}

/// The debounced contact of one leg at every sample of a recording (`time` [s], `force` [N], of
/// equal length) and its changes, in order, by `rule`.
pub fn detect(time: &[f64], force: &[f64], rule: Rule) -> (Vec<bool>, Vec<Change>) {
    assert_eq!(time.len(), force.len(), "time and force must have the same length");
    let n = time.len();
    let mut contact = vec![false; n];
    let mut changes = Vec::new();
    if n == 0 {
        return (contact, changes);
    }
    let mut state = force[0] > rule.threshold;
    let mut pending: Option<(f64, usize)> = None;
    for i in 1..n {
        if let Some((_, k)) = rule.feed(&mut state, &mut pending, force[i], time[i], || (time[i], i)) {
            changes.push(Change { index: k, touchdown: state, t: crossing(time, force, k, rule.threshold) });
        }
    }
    // the contact flag: the initial state, switched at every change from the sample that began it
    let mut on = force[0] > rule.threshold;
    let mut next = changes.iter().peekable();
    for (i, c) in contact.iter_mut().enumerate() {
        if next.peek().is_some_and(|ch| ch.index == i) {
            on = next.next().expect("peeked").touchdown;
        }
        *c = on;
    }
    (contact, changes)
}

/// Where `force` crosses `threshold` between samples `k - 1` and `k` (k >= 1).
fn crossing(time: &[f64], force: &[f64], k: usize, threshold: f64) -> f64 {
    let (g0, g1, t0, t1) = (force[k - 1], force[k], time[k - 1], time[k]);
    let frac = if g1 != g0 { (threshold - g0) / (g1 - g0) } else { 1.0 };
    // a NaN force makes a NaN fraction, which takes the sample
    let frac = if (0.0..=1.0).contains(&frac) { frac } else { 1.0 };
    t0 + frac * (t1 - t0)
}

// The simulator's side: events as a walk goes, one step at a time.

/// A gait event: touchdown or lift-off of one leg.
#[derive(Clone, Copy, Debug)]
pub struct Event {
    /// time [s]
    pub t: f64,
    /// 0 left, 1 right
    pub side: usize,
    /// true for touchdown
    pub touchdown: bool,
    /// ankle x of this leg [m]
    pub x_ankle: f64,
    /// ankle x of the other leg [m]
    pub x_ankle_other: f64,
}

/// Debounced contact per leg, for gait events (not the controller's flag).
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct EventLeg {
    pub(crate) state: bool,
    pending: Option<(f64, f64, f64)>,
}

/// Contact, for gait events, is a leg's vertical force above this fraction of body weight (the
/// simulator's and the analysis's default).
pub const EVENT_THRESHOLD: f64 = 0.01;

/// Minimum time a contact change must persist to count as a gait event [s]: filters flicker of a
/// grazing foot without shifting the event time (the event is dated at the start of the change).
pub const EVENT_DEBOUNCE: f64 = 0.02;

/// Gait events from the actual contact of each leg (a force above [`EVENT_THRESHOLD`] of the body
/// weight `bw` [N]), debounced: a change counts once it has lasted [`EVENT_DEBOUNCE`], dated at its
/// start.
#[inline]
pub(crate) fn step_events(k: &Kinematics, leg_fy: &[f64; 2], bw: f64, time: f64, ev: &mut [EventLeg; 2], events: &mut Vec<Event>) {
    let x_ankle = [k.ankle[0].pos(k.hip)[0], k.ankle[1].pos(k.hip)[0]];
    let rule = Rule { threshold: EVENT_THRESHOLD * bw, debounce: EVENT_DEBOUNCE };
    for side in 0..2 {
        let e = &mut ev[side];
        if let Some((t0, xa, xo)) = rule.feed(&mut e.state, &mut e.pending, leg_fy[side], time, || (time, x_ankle[side], x_ankle[1 - side])) {
            // room is reserved up front (`reserve_events`); growing past it is rare and allowed
            events.push(Event { t: t0, side, touchdown: e.state, x_ankle: xa, x_ankle_other: xo });
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const RULE: Rule = Rule { threshold: 0.5, debounce: 2.0 };

    fn run(mask: &[u8]) -> (Vec<bool>, Vec<Change>) {
        let t: Vec<f64> = (0..mask.len()).map(|i| i as f64).collect();
        let f: Vec<f64> = mask.iter().map(|&m| m as f64).collect();
        detect(&t, &f, RULE)
    }

    #[test]
    fn a_change_counts_once_it_has_lasted_the_debounce() {
        // unit samples, debounce 2: a run of 3 samples (spanning 2) counts, one of 2 does not
        let (c, ch) = run(&[0, 0, 1, 1, 0, 0, 1, 1, 1, 0, 0]);
        assert_eq!(c, [0, 0, 0, 0, 0, 0, 1, 1, 1, 1, 1].map(|x| x == 1));
        assert_eq!(ch.len(), 1);
        assert_eq!((ch[0].index, ch[0].touchdown), (6, true));
        // the closing 2-sample flight is still pending at the end: no lift-off
    }

    #[test]
    fn the_initial_state_is_not_an_event() {
        let (c, ch) = run(&[1, 1, 1, 0, 0, 0, 1]);
        assert!(c[0]);
        assert_eq!(ch, [Change { index: 3, touchdown: false, t: 2.5 }]);
    }

    #[test]
    fn a_change_is_dated_at_the_threshold_crossing() {
        let t = [0.0, 0.001, 0.002, 0.003, 0.004];
        let f = [0.0, 0.0, 30.0, 50.0, 60.0];
        let (_, ch) = detect(&t, &f, Rule { threshold: 10.0, debounce: 0.002 });
        assert_eq!(ch.len(), 1);
        assert_eq!(ch[0].index, 2);
        assert!((ch[0].t - (0.001 + 0.001 / 3.0)).abs() < 1e-15, "{}", ch[0].t);
    }

    #[test]
    fn a_nan_force_is_no_contact_and_its_change_takes_the_sample() {
        let (c, ch) = detect(&[0.0, 1.0, 2.0], &[0.0, f64::NAN, 3.0], Rule { threshold: 1.0, debounce: 0.0 });
        assert_eq!(c, [false, false, true]);
        assert_eq!(ch, [Change { index: 2, touchdown: true, t: 2.0 }]);
        let (_, ch) = detect(&[0.0, 1.0, 2.0], &[0.0, 0.5, 3.0], Rule { threshold: 1.0, debounce: 0.0 });
        assert_eq!(ch, [Change { index: 2, touchdown: true, t: 1.0 + 0.5 / 2.5 }]);
    }

    #[test]
    fn without_debounce_every_change_counts() {
        let (c, ch) = detect(&[0.0, 1.0, 2.0, 3.0], &[0.0, 1.0, 0.0, 1.0], Rule { threshold: 0.5, debounce: 0.0 });
        assert_eq!(c, [false, true, false, true]);
        assert_eq!(ch.iter().map(|c| (c.index, c.touchdown)).collect::<Vec<_>>(), [(1, true), (2, false), (3, true)]);
        assert_eq!(detect(&[], &[], RULE), (vec![], vec![]));
    }
}
