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

/// The weight table 4 gives a sensor that now has weight `current` (0 when isolated by
/// the rule), with 10 % hysteresis at the band edges: the weight is kept while the error
/// taken 10 % smaller or 10 % larger still falls in its band, so an error that sits on an
/// edge does not toggle the weight with every evaluation.
pub fn weight_with_hysteresis(error_mps2: f64, current: f64) -> f64 {
    let weight = |v: Verdict| match v {
        Verdict::Weight(w) => w,
        Verdict::Isolate => 0.0,
    };
    let kept = [weight_for(error_mps2 * 0.9), weight_for(error_mps2 * 1.1)].into_iter().any(|v| weight(v) == current);
    if kept { current } else { weight(weight_for(error_mps2)) }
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

    /// Every band edge of table 4 belongs to the band above it (E < edge keeps the band
    /// below), on both sides by one part in 10⁹.
    #[test]
    fn every_band_edge_of_table_4() {
        let w = |ug: f64| weight_for(ug * UG_MPS2);
        let edges = [
            (200.0, 1.0, Verdict::Weight(0.75)),
            (300.0, 0.75, Verdict::Weight(0.5)),
            (500.0, 0.5, Verdict::Weight(0.25)),
            (700.0, 0.25, Verdict::Weight(0.05)),
            (1400.0, 0.05, Verdict::Isolate),
        ];
        for (edge, below, above) in edges {
            assert_eq!(w(edge * (1.0 - 1e-9)), Verdict::Weight(below), "just under {edge} µg");
            assert_eq!(w(edge), above, "at {edge} µg");
            assert_eq!(w(-edge * (1.0 + 1e-9)), above, "just over −{edge} µg");
        }
    }

    /// 10 % hysteresis: at every edge, a sensor in the band below keeps its weight up to
    /// edge/0.9 and changes just past it; one in the band above keeps its weight down to
    /// edge/1.1 and changes just under it. Without hysteresis both would change at the edge.
    #[test]
    fn the_weight_holds_within_10_percent_of_a_band_edge() {
        let h = |ug: f64, current: f64| weight_with_hysteresis(ug * UG_MPS2, current);
        for (edge, below, above) in [(200.0, 1.0, 0.75), (300.0, 0.75, 0.5), (500.0, 0.5, 0.25), (700.0, 0.25, 0.05), (1400.0, 0.05, 0.0)] {
            let (up, down) = (edge / 0.9, edge / 1.1);
            assert_eq!(h(up * (1.0 - 1e-9), below), below, "rising through {edge} µg: held");
            assert_eq!(h(up * (1.0 + 1e-9), below), above, "rising past {edge}/0.9 µg: changed");
            assert_eq!(h(down * (1.0 + 1e-9), above), above, "falling through {edge} µg: held");
            assert_eq!(h(down * (1.0 - 1e-9), above), below, "falling past {edge}/1.1 µg: changed");
        }
    }
}
