//! The weight rule of the paper's table 4: a sensor's share in the weighted LSE from its
//! 2-second accumulated estimated error E (here: the magnitude of its mean estimated error
//! over the last two seconds).
//!
//! | E (µg)      | weight |
//! |-------------|--------|
//! | < 200       | 100 %  |
//! | 200 – 300   | 75 %   |
//! | 300 – 500   | 50 %   |
//! | 500 – 700   | 25 %   |
//! | 700 – 1400  | 5 %    |
//! | > 1400      | isolate |

use icd::UG_MPS2;

/// What the rule says of one sensor.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Verdict {
    Weight(f64),
    Isolate,
}

/// Band edges (µg) and weights of table 4.
pub const BANDS_UG: [(f64, f64); 5] = [(200.0, 1.0), (300.0, 0.75), (500.0, 0.5), (700.0, 0.25), (1400.0, 0.05)];

pub fn weight_for(error_mps2: f64) -> Verdict {
    let e_ug = error_mps2.abs() / UG_MPS2;
    BANDS_UG.iter().find(|(edge, _)| e_ug < *edge).map_or(Verdict::Isolate, |(_, w)| Verdict::Weight(*w))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn table_4_of_the_paper() {
        let w = |ug: f64| weight_for(ug * UG_MPS2);
        assert_eq!(w(0.0), Verdict::Weight(1.0));
        assert_eq!(w(199.0), Verdict::Weight(1.0));
        assert_eq!(w(250.0), Verdict::Weight(0.75));
        assert_eq!(w(-400.0), Verdict::Weight(0.5));
        assert_eq!(w(600.0), Verdict::Weight(0.25));
        assert_eq!(w(1000.0), Verdict::Weight(0.05));
        assert_eq!(w(1400.0), Verdict::Isolate);
        assert_eq!(w(10_000.0), Verdict::Isolate);
    }
}
