//! Medians, spreads and fitted exponents.

/// Order statistics of a set of samples.
#[derive(Clone, Copy, Debug)]
pub struct Summary {
    pub mean: f64,
    pub median: f64,
    pub p10: f64,
    pub p90: f64,
    pub p95: f64,
}

/// Sorts `samples` and summarises them (zeros for an empty set).
pub fn summarize(samples: &mut [f64]) -> Summary {
    if samples.is_empty() {
        return Summary {
            mean: 0.0,
            median: 0.0,
            p10: 0.0,
            p90: 0.0,
            p95: 0.0,
        };
    }
    samples.sort_by(f64::total_cmp);
    let at = |q: f64| samples[((samples.len() - 1) as f64 * q).round() as usize];
    Summary {
        mean: samples.iter().sum::<f64>() / samples.len() as f64,
        median: at(0.5),
        p10: at(0.1),
        p90: at(0.9),
        p95: at(0.95),
    }
}

/// Least-squares slope of log(y) against log(x): the `k` of `y ~ x^k`.
pub fn fit_exponent(x: &[f64], y: &[f64]) -> f64 {
    let points: Vec<(f64, f64)> = x
        .iter()
        .zip(y)
        .filter(|(x, y)| **x > 0.0 && **y > 0.0)
        .map(|(x, y)| (x.ln(), y.ln()))
        .collect();
    let n = points.len() as f64;
    let (mx, my) = points
        .iter()
        .fold((0.0, 0.0), |(a, b), (x, y)| (a + x / n, b + y / n));
    let (sxy, sxx) = points.iter().fold((0.0, 0.0), |(a, b), (x, y)| {
        (a + (x - mx) * (y - my), b + (x - mx) * (x - mx))
    });
    if sxx > 0.0 { sxy / sxx } else { f64::NAN }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exponent_of_a_power_law() {
        let x = [1.0, 10.0, 100.0];
        let y = x.map(|x: f64| 3.0 * x.powf(1.5));
        assert!((fit_exponent(&x, &y) - 1.5).abs() < 1e-9);
    }

    #[test]
    fn percentiles() {
        let mut samples: Vec<f64> = (1..=101).map(f64::from).rev().collect();
        let s = summarize(&mut samples);
        assert_eq!(s.median, 51.0);
        assert_eq!(s.p10, 11.0);
        assert_eq!(s.p90, 91.0);
    }
}
