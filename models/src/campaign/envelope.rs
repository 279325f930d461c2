//! Percentile envelopes: at every output time, the minimum, the 0.15 %, 5 %, 50 %, 95 % and
//! 99.85 % percentiles and the maximum of each followed quantity over the samples that ran to the
//! end (0.15 % and 99.85 % bound the central 99.7 %, ±3σ of a normal distribution).
//!
//! Percentiles interpolate linearly between order statistics: the p-quantile of the sorted values
//! x₀ ≤ … ≤ x_{n−1} is x_⌊h⌋ + (h − ⌊h⌋)(x_{⌊h⌋+1} − x_⌊h⌋) with h = p(n − 1) (numpy's default,
//! Hyndman & Fan's type 7), so the 0 % and 100 % ones are the minimum and maximum.

/// The envelope's statistics, as fractions (min and max are 0 and 1).
pub const LEVELS: [f64; 7] = [0.0, 0.0015, 0.05, 0.5, 0.95, 0.9985, 1.0];

/// The column suffixes of [`LEVELS`].
pub const LEVEL_NAMES: [&str; 7] = ["min", "p0.15", "p5", "p50", "p95", "p99.85", "max"];

/// The p-quantile (0 ≤ p ≤ 1) of values sorted in increasing order; NaN for none.
pub fn quantile_sorted(x: &[f64], p: f64) -> f64 {
    let n = x.len();
    if n == 0 {
        return f64::NAN;
    }
    let h = p.clamp(0.0, 1.0) * (n - 1) as f64;
    let lo = h.floor() as usize;
    if lo + 1 >= n {
        return x[n - 1];
    }
    let frac = h - lo as f64;
    if frac == 0.0 {
        x[lo]
    } else {
        x[lo] + frac * (x[lo + 1] - x[lo])
    }
}

/// The [`LEVELS`] statistics of `values` (sorted in place; non-finite values are left out).
pub fn stats(values: &mut Vec<f64>) -> [f64; 7] {
    values.retain(|v| v.is_finite());
    values.sort_by(f64::total_cmp);
    LEVELS.map(|p| quantile_sorted(values, p))
}

/// The envelope of `series` (one entry per sample: `metrics` blocks of `times` values): for each
/// output time k and metric m, the [`LEVELS`] statistics over the samples, `out[k][m]`.
pub fn envelope(series: &[Vec<f64>], metrics: usize, times: usize) -> Vec<Vec<[f64; 7]>> {
    let mut column = Vec::with_capacity(series.len());
    (0..times)
        .map(|k| {
            (0..metrics)
                .map(|m| {
                    column.clear();
                    column.extend(series.iter().map(|s| s[m * times + k]));
                    stats(&mut column)
                })
                .collect()
        })
        .collect()
}

/// envelope.csv: a header `t,<metric>_min,<metric>_p0.15,…` and one row per output time.
pub fn envelope_csv(times: &[f64], metrics: &[String], env: &[Vec<[f64; 7]>]) -> String {
    let mut s = String::from("t");
    for m in metrics {
        for l in LEVEL_NAMES {
            s.push_str(&format!(",{m}_{l}"));
        }
    }
    s.push('\n');
    for (t, row) in times.iter().zip(env) {
        s.push_str(&format!("{t:?}"));
        for st in row {
            for v in st {
                s.push_str(&format!(",{v:?}"));
            }
        }
        s.push('\n');
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantiles_of_an_arithmetic_sequence_are_p_times_n_minus_one() {
        // x_i = i, i = 0..n−1: the type-7 p-quantile is p(n − 1) exactly (a closed form).
        for n in [1usize, 2, 7, 1001] {
            let x: Vec<f64> = (0..n).map(|i| i as f64).collect();
            for p in LEVELS {
                let want = p * (n - 1) as f64;
                assert!((quantile_sorted(&x, p) - want).abs() <= 1e-12 * want.max(1.0));
            }
        }
        // Shuffled input with a NaN: the statistics ignore the NaN and the order.
        let mut v = vec![4.0, f64::NAN, 0.0, 2.0, 1.0, 3.0];
        let s = stats(&mut v);
        assert_eq!(s[0], 0.0);
        assert_eq!(s[3], 2.0);
        assert_eq!(s[6], 4.0);
        assert!((s[2] - 0.2).abs() < 1e-15 && (s[4] - 3.8).abs() < 1e-15);
        assert!(quantile_sorted(&[], 0.5).is_nan());
    }

    #[test]
    fn envelope_reads_each_metric_at_each_time() {
        // Three samples, two metrics, two times: metric m at time k of sample s is 100m + 10k + s.
        let series: Vec<Vec<f64>> = (0..3)
            .map(|s| {
                (0..2)
                    .flat_map(|m| (0..2).map(move |k| (100 * m + 10 * k + s) as f64))
                    .collect()
            })
            .collect();
        let env = envelope(&series, 2, 2);
        assert_eq!(env[1][1][0], 110.0);
        assert_eq!(env[1][1][3], 111.0);
        assert_eq!(env[0][1][6], 102.0);
        let csv = envelope_csv(&[0.0, 1.0], &["a".into(), "b".into()], &env);
        assert!(csv.starts_with("t,a_min,a_p0.15,a_p5,a_p50,a_p95,a_p99.85,a_max,b_min"));
        assert_eq!(csv.lines().count(), 3);
    }
}
