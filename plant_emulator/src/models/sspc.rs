//! Solid-state power controller of one load channel: on/off and voltage fading
//! (supply fraction), soft ramp, I2t trip (wire heating) and instantaneous trip.
//!
//! Trip characteristics follow SSPC datasheets (DDC SSP-21116, Sensitron; see
//! docs/models.md): I2t integrates `i^2 - I_r^2` and trips at `K = 9 I_r^2 s`
//! (200 % current trips in 3 s, 150 % in 7.2 s, 100 % never); the instantaneous
//! trip opens when the current exceeds 10 x rating for 50 us. A trip latches
//! until the channel is commanded off and on again.

use crate::ports::SspcState;

/// I2t trip constant in units of `I_r^2 * s` (200 % trips after 3 s).
pub const I2T_K_PU: f64 = 9.0;
/// Instantaneous trip threshold, multiple of rating.
pub const INSTANT_PU: f64 = 10.0;
/// Time above the instantaneous threshold before the switch opens, s.
pub const INSTANT_DELAY_S: f64 = 50e-6;
/// Soft rise/fall time of a full 0 -> 1 transition (EMI limit), s.
pub const RAMP_TIME_S: f64 = 200e-6;

/// One SSPC channel.
#[derive(Debug, Clone, Copy)]
pub struct Sspc {
    /// Rated current, A.
    pub rating_a: f64,
    /// Commanded supply fraction, 0..1.
    pub cmd: f64,
    /// Actual supply fraction, 0..1.
    pub frac: f64,
    /// Integrated `i^2 - I_r^2`, A^2 s (never below 0).
    pub i2t: f64,
    /// Time spent above the instantaneous threshold, s.
    pub over_s: f64,
    /// Latched trip, if any.
    pub trip: Option<SspcState>,
    /// Soft ramp on (Level 2); off: the fraction follows the command at once (Level 1).
    pub soft_ramp: bool,
}

impl Sspc {
    /// A channel rated `rating_a`, initially off.
    pub fn new(rating_a: f64, soft_ramp: bool) -> Self {
        Sspc {
            rating_a,
            cmd: 0.0,
            frac: 0.0,
            i2t: 0.0,
            over_s: 0.0,
            trip: None,
            soft_ramp,
        }
    }

    /// Sets the commanded supply fraction (clamped to 0..1). Commanding 0 resets a trip.
    pub fn command(&mut self, u: f64) {
        let u = if u.is_finite() {
            u.clamp(0.0, 1.0)
        } else {
            0.0
        };
        if u == 0.0 {
            self.trip = None;
            self.i2t = 0.0;
            self.over_s = 0.0;
        }
        self.cmd = u;
    }

    /// Moves the actual fraction towards the command over `dt_s`. Returns true if it changed.
    #[inline]
    pub fn ramp(&mut self, dt_s: f64) -> bool {
        let target = if self.trip.is_some() { 0.0 } else { self.cmd };
        if self.frac == target {
            return false;
        }
        if self.soft_ramp {
            let step = dt_s / RAMP_TIME_S;
            let d = target - self.frac;
            self.frac = if d.abs() <= step {
                target
            } else {
                self.frac + step.copysign(d)
            };
        } else {
            self.frac = target;
        }
        true
    }

    /// Protection: integrates the channel current `i_a` over `dt_s`. Returns true if it tripped now.
    #[inline]
    pub fn protect(&mut self, i_a: f64, dt_s: f64) -> bool {
        if self.trip.is_some() {
            return false;
        }
        let ir = self.rating_a;
        let i = i_a.abs();
        if i > INSTANT_PU * ir {
            self.over_s += dt_s;
            if self.over_s >= INSTANT_DELAY_S - 1e-12 {
                self.trip_now(SspcState::TripInstant);
                return true;
            }
        } else {
            self.over_s = 0.0;
        }
        self.i2t = (self.i2t + (i * i - ir * ir) * dt_s).max(0.0);
        if self.i2t >= I2T_K_PU * ir * ir {
            self.trip_now(SspcState::TripI2t);
            return true;
        }
        false
    }

    /// The I2t part of [`Sspc::protect`] alone (the instantaneous part checked elsewhere).
    #[inline]
    pub fn protect_i2t(&mut self, i_a: f64, dt_s: f64) -> bool {
        if self.trip.is_some() {
            return false;
        }
        let ir = self.rating_a;
        self.i2t = (self.i2t + (i_a * i_a - ir * ir) * dt_s).max(0.0);
        if self.i2t >= I2T_K_PU * ir * ir {
            self.trip_now(SspcState::TripI2t);
            return true;
        }
        false
    }

    fn trip_now(&mut self, s: SspcState) {
        self.trip = Some(s);
        self.frac = 0.0;
    }

    /// State as reported on the bus.
    pub fn state(&self) -> SspcState {
        match self.trip {
            Some(s) => s,
            None if self.frac <= 0.0 => SspcState::Off,
            None if self.frac >= 0.999 => SspcState::On,
            None => SspcState::Faded,
        }
    }

    /// Trip time of the I2t curve at a constant current of `pu` x rating, s (infinite at or below 1).
    pub fn i2t_trip_time_s(pu: f64) -> f64 {
        if pu <= 1.0 {
            f64::INFINITY
        } else {
            I2T_K_PU / (pu * pu - 1.0)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn run(s: &mut Sspc, i: f64, dt: f64, t_max: f64) -> Option<f64> {
        let mut t = 0.0;
        while t < t_max {
            t += dt;
            if s.protect(i, dt) {
                return Some(t);
            }
        }
        None
    }

    #[test]
    fn i2t_curve_points() {
        for pu in [1.5, 2.0, 4.0, 8.0] {
            let mut s = Sspc::new(10.0, true);
            s.command(1.0);
            let t = run(&mut s, pu * 10.0, 1e-4, 100.0).expect("trips");
            let want = Sspc::i2t_trip_time_s(pu);
            assert!(
                (t - want).abs() <= 2e-4 + 1e-3 * want,
                "pu {pu}: {t} vs {want}"
            );
            assert_eq!(s.state(), SspcState::TripI2t);
        }
        let mut s = Sspc::new(10.0, true);
        s.command(1.0);
        assert_eq!(
            run(&mut s, 10.0, 1e-3, 1000.0),
            None,
            "rated current never trips"
        );
    }

    #[test]
    fn instant_trip_within_100_us() {
        let mut s = Sspc::new(10.0, true);
        s.command(1.0);
        s.ramp(1.0);
        let t = run(&mut s, 105.0, 1e-5, 1.0).expect("trips");
        assert!((50e-6 - 1e-9..=100e-6).contains(&t), "{t}");
        assert_eq!(s.state(), SspcState::TripInstant);
        assert_eq!(s.frac, 0.0);
        // latched until commanded off and on
        s.command(1.0);
        s.ramp(1.0);
        assert_eq!(s.state(), SspcState::TripInstant);
        s.command(0.0);
        s.command(1.0);
        s.ramp(1.0);
        assert_eq!(s.state(), SspcState::On);
    }

    #[test]
    fn soft_ramp_takes_200_us() {
        let mut s = Sspc::new(10.0, true);
        s.command(1.0);
        s.ramp(100e-6);
        assert!((s.frac - 0.5).abs() < 1e-12);
        assert_eq!(s.state(), SspcState::Faded);
        s.ramp(100e-6);
        assert_eq!(s.state(), SspcState::On);
        let mut l1 = Sspc::new(10.0, false);
        l1.command(0.5);
        l1.ramp(1e-3);
        assert_eq!(l1.frac, 0.5);
    }
}
