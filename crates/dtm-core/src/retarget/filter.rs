//! The one-euro filter (Casiez, Roussel & Vogel, CHI 2012), per frame: a first-order
//! low-pass whose cut-off rises with the signal's speed, so that jitter is removed when
//! still and lag stays small when moving.

use std::f64::consts::TAU;

/// Smoothing factor of a first-order low-pass at `cutoff` cycles per frame.
fn alpha(cutoff: f64) -> f64 {
    let tau = 1.0 / (TAU * cutoff.max(1e-9));
    1.0 / (1.0 + tau)
}

/// Parameters shared by every filtered value.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct OneEuroParams {
    pub min_cutoff: f64,
    pub beta: f64,
    pub d_cutoff: f64,
}

/// One filtered scalar.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub(crate) struct OneEuro {
    x: f64,
    dx: f64,
    init: bool,
}

impl OneEuro {
    /// The last output (the raw value before the first call).
    pub fn value(&self) -> f64 {
        self.x
    }

    /// Whether a sample has been seen.
    pub fn is_init(&self) -> bool {
        self.init
    }

    /// Filters the next sample. The first sample passes unchanged; a constant signal
    /// stays exactly constant; non-finite samples are passed through and reset the
    /// filter.
    pub fn filter(&mut self, x: f64, p: &OneEuroParams) -> f64 {
        if !x.is_finite() {
            self.init = false;
            return x;
        }
        if !self.init {
            *self = Self {
                x,
                dx: 0.0,
                init: true,
            };
            return x;
        }
        if x == self.x {
            self.dx *= 1.0 - alpha(p.d_cutoff);
            return x;
        }
        let ad = alpha(p.d_cutoff);
        self.dx = ad * (x - self.x) + (1.0 - ad) * self.dx;
        let a = alpha(p.min_cutoff + p.beta * self.dx.abs());
        self.x = a * x + (1.0 - a) * self.x;
        self.x
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn constant_passes_step_is_followed() {
        let p = OneEuroParams {
            min_cutoff: 0.1,
            beta: 10.0,
            d_cutoff: 0.1,
        };
        let mut f = OneEuro::default();
        for _ in 0..10 {
            assert_eq!(f.filter(2.5, &p), 2.5);
        }
        let mut last = 2.5;
        for _ in 0..60 {
            let y = f.filter(3.5, &p);
            assert!(y >= last && y <= 3.5);
            last = y;
        }
        assert!((last - 3.5).abs() < 1e-3, "{last}");
    }
}
