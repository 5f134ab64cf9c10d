//! The statistics a campaign reports beside its theory: exact binomial intervals,
//! percentiles, and the detection and isolation probabilities of the parity test (DESIGN §4).

use serde::Serialize;
use statrs::distribution::{ChiSquared, ContinuousCDF, Normal};

/// A measured proportion with its 95 % Clopper–Pearson interval.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Rate {
    pub measured: f64,
    pub ci95: [f64; 2],
    /// What it was counted on.
    pub successes: u64,
    pub trials: u64,
}

impl Rate {
    pub fn of(k: u64, n: u64) -> Rate {
        Rate { measured: if n == 0 { 0.0 } else { k as f64 / n as f64 }, ci95: clopper_pearson(k, n), successes: k, trials: n }
    }
}

/// The exact (Clopper–Pearson) 95 % interval of a binomial proportion k/n: the proportions
/// under which seeing k or more (or k or fewer) of n has probability 2.5 %. [0, 1] when n is 0.
pub fn clopper_pearson(k: u64, n: u64) -> [f64; 2] {
    if n == 0 {
        return [0.0, 1.0];
    }
    let (k, n) = (k as f64, n as f64);
    let lo = if k == 0.0 { 0.0 } else { beta_quantile(k, n - k + 1.0, 0.025) };
    let hi = if k == n { 1.0 } else { beta_quantile(k + 1.0, n - k, 0.975) };
    [lo, hi]
}

/// The q-quantile of Beta(a, b), by bisection on its CDF (the regularized incomplete beta
/// function). statrs' own inverse does not come back for a of tens and b of 10⁸ — the
/// false alarms of a campaign's hundreds of millions of tests; 200 halvings of [0, 1] are
/// finer than any f64 between them.
fn beta_quantile(a: f64, b: f64, q: f64) -> f64 {
    let (mut lo, mut hi) = (0.0f64, 1.0f64);
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if mid <= lo || mid >= hi {
            break;
        }
        if statrs::function::beta::beta_reg(a, b, mid) < q {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

/// p50 / p95 / p99 / max of a sample (nearest rank; zeros for an empty one).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Default)]
pub struct Spread {
    pub p50: f64,
    pub p95: f64,
    pub p99: f64,
    pub max: f64,
}

/// The nearest-rank quantile `q` of sorted values.
pub fn quantile(sorted: &[f64], q: f64) -> f64 {
    if sorted.is_empty() {
        return 0.0;
    }
    let rank = ((q * sorted.len() as f64).ceil() as usize).clamp(1, sorted.len());
    sorted[rank - 1]
}

impl Spread {
    pub fn of(values: impl IntoIterator<Item = f64>) -> Spread {
        let mut v: Vec<f64> = values.into_iter().collect();
        v.sort_by(f64::total_cmp);
        Spread { p50: quantile(&v, 0.5), p95: quantile(&v, 0.95), p99: quantile(&v, 0.99), max: v.last().copied().unwrap_or(0.0) }
    }
}

/// P(X ≤ x) for X ~ χ²(dof) with noncentrality λ: the Poisson(λ/2) mixture of central χ²
/// of dof + 2j degrees of freedom, summed until the Poisson weight left is below 1e-15.
pub fn noncentral_chi2_cdf(x: f64, dof: f64, lambda: f64) -> f64 {
    if lambda <= 0.0 {
        return ChiSquared::new(dof).expect("dof > 0").cdf(x);
    }
    let half = lambda / 2.0;
    // Start at the Poisson mode and walk both ways: the weights there carry the sum.
    let mode = half.floor() as u64;
    let log_weight = |j: u64| -half + j as f64 * half.ln() - ln_factorial(j);
    let term = |j: u64| log_weight(j).exp() * ChiSquared::new(dof + 2.0 * j as f64).expect("dof > 0").cdf(x);
    let (mut total, mut mass) = (0.0, 0.0);
    let mut j = mode;
    loop {
        total += term(j);
        mass += log_weight(j).exp();
        if j == 0 || log_weight(j).exp() < 1e-17 {
            break;
        }
        j -= 1;
    }
    let mut j = mode + 1;
    while 1.0 - mass > 1e-15 && j < mode + 100_000 {
        total += term(j);
        mass += log_weight(j).exp();
        j += 1;
    }
    total.clamp(0.0, 1.0)
}

fn ln_factorial(n: u64) -> f64 {
    statrs::function::gamma::ln_gamma(n as f64 + 1.0)
}

/// The threshold of the per-sample parity test: the χ²(dof) quantile at 1 − P_FA (in σ²
/// units, as the weigher tests pᵀp/σ²).
pub fn chi2_threshold(dof: f64, false_alarm_probability: f64) -> f64 {
    ChiSquared::new(dof).expect("dof > 0").inverse_cdf(1.0 - false_alarm_probability)
}

/// The probability that one parity test misses a bias `b` on one sensor of the hexad:
/// pᵀp/σ² is then χ²(3) with noncentrality λ = b²·(1 − P_ii)/σ², P_ii = 1/2 (the fault's
/// share in the parity space, DESIGN §4), below the threshold.
pub fn missed_detection_probability(bias_mps2: f64, sigma_mps2: f64, false_alarm_probability: f64) -> f64 {
    let lambda = bias_mps2 * bias_mps2 * 0.5 / (sigma_mps2 * sigma_mps2);
    noncentral_chi2_cdf(chi2_threshold(3.0, false_alarm_probability), 3.0, lambda)
}

/// The probability that the generalized likelihood test prefers fault direction j to the
/// true one i, when the parity directions have cosine `rho` and the fault shows with
/// strength `s` (its parity projection over the noise σ of the statistic it is judged on).
///
/// With unit directions u_i, u_j and p = s·u_i + n (n ~ N(0, I) in σ units), j wins when
/// (u_jᵀp)² > (u_iᵀp)², i.e. when d = (u_j − u_i)ᵀp and a = (u_j + u_i)ᵀp have the same
/// sign. d and a are independent Gaussians (|u_i| = |u_j|): d ~ N(−s(1−ρ), 2(1−ρ)),
/// a ~ N(s(1+ρ), 2(1+ρ)). So P = Q(α₋)(1 − Q(α₊)) + (1 − Q(α₋))Q(α₊) with
/// α∓ = s·√((1∓ρ)/2).
pub fn glt_confusion(s: f64, rho: f64) -> f64 {
    let q = |x: f64| 1.0 - Normal::standard().cdf(x);
    let (minus, plus) = (s * ((1.0 - rho) / 2.0).sqrt(), s * ((1.0 + rho) / 2.0).sqrt());
    q(minus) * (1.0 - q(plus)) + (1.0 - q(minus)) * q(plus)
}

/// The cosines between the parity directions of the six sensors (columns of V, normalized).
pub fn parity_cosines() -> [[f64; 6]; 6] {
    let v = icd::geometry::parity_matrix();
    let cols: Vec<_> = (0..6).map(|i| v.column(i).normalize()).collect();
    std::array::from_fn(|i| std::array::from_fn(|j| cols[i].dot(&cols[j])))
}

/// The pairwise (union) bound on a wrong isolation of a single fault on sensor `i` seen
/// with strength `s` (see [`glt_confusion`]): Σ over the other five.
pub fn glt_wrong_isolation_bound(i: usize, s: f64, cosines: &[[f64; 6]; 6]) -> f64 {
    (0..6).filter(|&j| j != i).map(|j| glt_confusion(s, cosines[i][j])).sum::<f64>().min(1.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn clopper_pearson_matches_the_textbook_values() {
        // 0 of 10: [0, 1 − 0.025^(1/10)] = [0, 0.3085]; 10 of 10 mirrors it.
        let [lo, hi] = clopper_pearson(0, 10);
        assert!(lo == 0.0 && (hi - (1.0 - 0.025f64.powf(0.1))).abs() < 1e-9, "{hi}");
        let [lo, hi] = clopper_pearson(10, 10);
        assert!((lo - 0.025f64.powf(0.1)).abs() < 1e-9 && hi == 1.0);
        // 13 of 100 (the harm count): [0.0711, 0.2120] (R's binom.test).
        let [lo, hi] = clopper_pearson(13, 100);
        assert!((lo - 0.0711).abs() < 5e-5 && (hi - 0.2120).abs() < 5e-5, "[{lo}, {hi}]");
        // Rare events in many trials: Garwood's Poisson interval, k = 48 of 4.8e8.
        let [lo, hi] = clopper_pearson(48, 480_000_000);
        let garwood = |q: f64, dof: f64| ChiSquared::new(dof).unwrap().inverse_cdf(q) / 2.0 / 4.8e8;
        assert!((lo / garwood(0.025, 96.0) - 1.0).abs() < 1e-3 && (hi / garwood(0.975, 98.0) - 1.0).abs() < 1e-3, "[{lo}, {hi}]");
    }

    #[test]
    fn quantiles_are_nearest_rank() {
        let s = Spread::of((1..=100).map(|x| x as f64));
        assert_eq!((s.p50, s.p95, s.p99, s.max), (50.0, 95.0, 99.0, 100.0));
        assert_eq!(Spread::of([]), Spread::default());
    }

    #[test]
    fn the_noncentral_chi2_is_the_central_one_at_zero_and_matches_known_values() {
        let central = ChiSquared::new(3.0).unwrap();
        for x in [0.5, 3.0, 9.0] {
            assert!((noncentral_chi2_cdf(x, 3.0, 0.0) - central.cdf(x)).abs() < 1e-12);
            assert!((noncentral_chi2_cdf(x, 3.0, 1e-9) - central.cdf(x)).abs() < 1e-9);
        }
        // SciPy's ncx2.cdf: P(χ²(3, λ=10) ≤ 10) = 0.373843374032, P(χ²(3, 400) ≤ 403) = 0.509945608484.
        assert!((noncentral_chi2_cdf(10.0, 3.0, 10.0) - 0.373_843_374_032).abs() < 1e-9, "{}", noncentral_chi2_cdf(10.0, 3.0, 10.0));
        assert!((noncentral_chi2_cdf(403.0, 3.0, 400.0) - 0.509_945_608_484).abs() < 1e-8, "{}", noncentral_chi2_cdf(403.0, 3.0, 400.0));
    }

    #[test]
    fn small_biases_are_missed_and_large_ones_caught_per_sample() {
        // σ = 400 µg (20 µg/√Hz at 400 Hz), P_FA 1e-7: the threshold is χ²₃ at 1 − 1e-7,
        // 35.4058 σ² (SciPy's chi2.ppf); a bias shows with λ = b²/(2σ²), so about 3.4 mg
        // sits at the edge.
        let ug = icd::UG_MPS2;
        let t = chi2_threshold(3.0, 1e-7);
        assert!((t - 35.405_751_58).abs() < 1e-6, "{t}");
        let miss = |b_ug: f64| missed_detection_probability(b_ug * ug, 400.0 * ug, 1e-7);
        assert!(miss(300.0) > 0.999999);
        assert!(miss(10_000.0) < 1e-12);
        let edge = miss(400.0 * (2.0 * t).sqrt());
        assert!(edge > 0.3 && edge < 0.7, "{edge}");
        assert!(miss(2000.0) > miss(3000.0) && miss(3000.0) > miss(4000.0));
    }

    #[test]
    fn the_glt_confuses_alike_directions_more_and_is_a_coin_flip_without_signal() {
        assert!((glt_confusion(0.0, -0.5) - 0.5).abs() < 1e-12, "no signal: either wins half the time");
        assert!(glt_confusion(5.0, 0.9) > glt_confusion(5.0, 0.2));
        assert!(glt_confusion(8.0, 0.2) < glt_confusion(4.0, 0.2));
        // Against a simulation of the definition.
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        let (s, rho): (f64, f64) = (2.0, -2.0 / 3.0);
        let (u_i, u_j) = (nalgebra::Vector2::new(1.0, 0.0), nalgebra::Vector2::new(rho, (1.0 - rho * rho).sqrt()));
        let n = 200_000;
        let wins = (0..n)
            .filter(|_| {
                let noise = nalgebra::Vector2::new(
                    rng.sample::<f64, _>(rand_distr::StandardNormal),
                    rng.sample::<f64, _>(rand_distr::StandardNormal),
                );
                let p = u_i * s + noise;
                u_j.dot(&p).powi(2) > u_i.dot(&p).powi(2)
            })
            .count();
        let sim = wins as f64 / n as f64;
        assert!((sim - glt_confusion(s, rho)).abs() < 0.005, "simulated {sim} vs {}", glt_confusion(s, rho));
    }

    #[test]
    fn parity_directions_of_the_hexad_have_the_cosines_of_its_geometry() {
        let c = parity_cosines();
        for i in 0..6 {
            assert!((c[i][i] - 1.0).abs() < 1e-12);
            // The parity projector is I − P = I − HHᵀ/2, so the cosine of two columns is
            // −h_iᵀh_j = −(1/3 + (2/3)·cos Δθ): adjacent (60°) −2/3 (the figure),
            // 120° apart 0, opposite +1/3.
            assert!((c[i][(i + 1) % 6] + 2.0 / 3.0).abs() < 1e-9, "{:?}", c[i]);
            assert!(c[i][(i + 2) % 6].abs() < 1e-9, "{:?}", c[i]);
            assert!((c[i][(i + 3) % 6] - 1.0 / 3.0).abs() < 1e-9, "{:?}", c[i]);
        }
    }
}
