//! Axis ranges, tick positions and tick labels: linear axes at 1, 2, 5 ×
//! 10ᵏ steps (small or large numbers as mantissas with a common ×10ᵏ), log
//! axes at decades (10⁻⁴) with unlabelled minor ticks.

/// (low, high) of an axis, in data units.
pub type Range = (f64, f64);

/// The ticks of one axis.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Ticks {
    /// Labelled ticks: (value in data units, label).
    pub major: Vec<(f64, String)>,
    /// Unlabelled ticks (log axes: 2..9 × 10ᵏ).
    pub minor: Vec<f64>,
    /// The common factor of the labels ("×10⁻⁴"), if any.
    pub factor: Option<String>,
}

/// The range of `values` (non-finite ones, and non-positive ones when
/// `log`, left out), padded by 5 % (of the decades when `log`); it
/// contains 0 when `with_zero` and the axis is linear.
pub(crate) fn data_range(values: impl Iterator<Item = f64>, with_zero: bool, log: bool) -> Range {
    let (mut lo, mut hi) = values
        .filter(|v| v.is_finite() && (!log || *v > 0.0))
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
            (a.min(v), b.max(v))
        });
    if log {
        if !(lo.is_finite() && hi.is_finite()) {
            return (1.0, 10.0);
        }
        let (mut a, mut b) = (lo.log10(), hi.log10());
        if b - a < 1e-9 {
            a -= 0.5;
            b += 0.5;
        }
        let pad = 0.05 * (b - a);
        return (10f64.powf(a - pad), 10f64.powf(b + pad));
    }
    if with_zero {
        lo = lo.min(0.0);
        hi = hi.max(0.0);
    }
    if !(lo.is_finite() && hi.is_finite()) {
        return (0.0, 1.0);
    }
    if hi - lo <= 1e-12 * hi.abs().max(lo.abs()).max(1e-300) {
        let half = if lo == 0.0 { 1.0 } else { 0.5 * lo.abs() };
        lo -= half;
        hi += half;
    }
    let pad = 0.05 * (hi - lo);
    (lo - pad, hi + pad)
}

/// The step of about `target` intervals over `span`: 1, 2 or 5 × 10ᵏ.
fn nice_step(span: f64, target: usize) -> f64 {
    let raw = span / target.max(1) as f64;
    let mag = 10f64.powf(raw.log10().floor());
    let f = raw / mag;
    let m = if f <= 1.0 {
        1.0
    } else if f <= 2.0 {
        2.0
    } else if f <= 5.0 {
        5.0
    } else {
        10.0
    };
    m * mag
}

/// Ticks of a linear axis over `range`, about `target` intervals.
pub(crate) fn linear(range: Range, target: usize) -> Ticks {
    let (lo, hi) = range;
    let step = nice_step(hi - lo, target);
    let first = (lo / step - 1e-9).ceil() as i64;
    let last = (hi / step + 1e-9).floor() as i64;
    let values: Vec<f64> = (first..=last)
        .map(|k| if k == 0 { 0.0 } else { k as f64 * step })
        .collect();
    let largest = values.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let exp = if largest > 0.0 {
        largest.log10().floor() as i32
    } else {
        0
    };
    let (scale, factor) = if !(-2..=4).contains(&exp) {
        (10f64.powi(exp), Some(format!("×10{}", superscript(exp))))
    } else {
        (1.0, None)
    };
    let decimals = (-((step / scale).log10() + 1e-9).floor()).max(0.0) as usize;
    let major = values.iter().map(|v| (*v, number(v / scale, decimals))).collect();
    Ticks {
        major,
        minor: Vec::new(),
        factor,
    }
}

/// Ticks of a log axis over `range` (both ends > 0), at most about
/// `target` labels.
pub(crate) fn log(range: Range, target: usize) -> Ticks {
    let (lo, hi) = range;
    let (a, b) = (lo.log10(), hi.log10());
    let in_range = |v: f64| v >= lo * (1.0 - 1e-9) && v <= hi * (1.0 + 1e-9);
    let decades: Vec<i32> = ((a.floor() as i32)..=(b.ceil() as i32))
        .filter(|k| in_range(10f64.powi(*k)))
        .collect();
    let minor = |mantissas: &[f64]| -> Vec<f64> {
        ((a.floor() as i32)..=(b.ceil() as i32))
            .flat_map(|k| mantissas.iter().map(move |m| m * 10f64.powi(k)))
            .filter(|v| in_range(*v))
            .collect()
    };
    if decades.len() >= 3 {
        let every = decades.len().div_ceil(target.max(2)).max(1);
        let major = decades
            .iter()
            .filter(|k| k.rem_euclid(every as i32) == 0)
            .map(|&k| (10f64.powi(k), format!("10{}", superscript(k))))
            .collect();
        let minor = if decades.len() <= 12 {
            minor(&[2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0])
        } else {
            Vec::new()
        };
        return Ticks {
            major,
            minor,
            factor: None,
        };
    }
    // Less than three decades: 1, 2, 5 × 10ᵏ, else every 1..9 × 10ᵏ.
    for mantissas in [
        &[1.0, 2.0, 5.0][..],
        &[1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0],
    ] {
        let values: Vec<(f64, i32, f64)> = ((a.floor() as i32)..=(b.ceil() as i32))
            .flat_map(|k| mantissas.iter().map(move |m| (*m, k, m * 10f64.powi(k))))
            .filter(|(_, _, v)| in_range(*v))
            .collect();
        if values.len() >= 2 {
            // Plain numbers if every tick is within 0.001..99999, else m×10ᵏ.
            let plain = values.iter().all(|(_, k, _)| (-3..=4).contains(k));
            let major = values
                .iter()
                .map(|&(m, k, v)| {
                    let label = if plain {
                        number(v, (-k).max(0) as usize)
                    } else if m == 1.0 {
                        format!("10{}", superscript(k))
                    } else {
                        format!("{m}×10{}", superscript(k))
                    };
                    (v, label)
                })
                .collect();
            let minor = if mantissas.len() == 3 {
                minor(&[3.0, 4.0, 6.0, 7.0, 8.0, 9.0])
            } else {
                Vec::new()
            };
            return Ticks {
                major,
                minor,
                factor: None,
            };
        }
    }
    // A range inside one step of 1..9 × 10ᵏ: its ends.
    Ticks {
        major: vec![(lo, short(lo)), (hi, short(hi))],
        minor: Vec::new(),
        factor: None,
    }
}

/// `v` with `decimals` decimals, a true minus sign and no "−0".
pub(crate) fn number(v: f64, decimals: usize) -> String {
    let s = format!("{v:.decimals$}");
    let negative_zero = s.starts_with('-') && s[1..].chars().all(|c| c == '0' || c == '.');
    if negative_zero {
        s[1..].to_string()
    } else {
        s.replace('-', "−")
    }
}

/// A compact label for any value: 3 significant digits.
fn short(v: f64) -> String {
    let exp = if v != 0.0 {
        v.abs().log10().floor() as i32
    } else {
        0
    };
    if (-2..=4).contains(&exp) {
        number(v, (2 - exp).max(0) as usize)
    } else {
        format!("{}×10{}", number(v / 10f64.powi(exp), 2), superscript(exp))
    }
}

/// `k` in superscript digits (−4 → ⁻⁴).
pub(crate) fn superscript(k: i32) -> String {
    k.to_string()
        .chars()
        .map(|c| match c {
            '-' => '⁻',
            '0' => '⁰',
            '1' => '¹',
            '2' => '²',
            '3' => '³',
            '4' => '⁴',
            '5' => '⁵',
            '6' => '⁶',
            '7' => '⁷',
            '8' => '⁸',
            _ => '⁹',
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn labels(t: &Ticks) -> Vec<&str> {
        t.major.iter().map(|(_, l)| l.as_str()).collect()
    }

    #[test]
    fn ranges_are_padded_and_contain_zero_when_asked() {
        let (lo, hi) = data_range([1.0, 3.0].into_iter(), false, false);
        assert!(lo < 1.0 && hi > 3.0 && lo > 0.0);
        let (lo, hi) = data_range([1.0, 3.0].into_iter(), true, false);
        assert!(lo < 0.0 && hi > 3.0);
        assert_eq!(data_range([f64::NAN].into_iter(), false, false), (0.0, 1.0));
        // A constant gets a range around it.
        let (lo, hi) = data_range([2.0, 2.0].into_iter(), false, false);
        assert!(lo < 2.0 && hi > 2.0);
    }

    #[test]
    fn log_ranges_leave_out_non_positive_values() {
        let (lo, hi) = data_range([0.0, -1.0, 1e-4, 1e-1].into_iter(), false, true);
        assert!(lo < 1e-4 && lo > 5e-5 && hi > 1e-1 && hi < 2e-1, "{lo} {hi}");
        assert_eq!(data_range([0.0].into_iter(), false, true), (1.0, 10.0));
    }

    #[test]
    fn linear_ticks_step_by_one_two_five() {
        let t = linear((-0.3, 2.9), 7);
        assert_eq!(labels(&t), ["0.0", "0.5", "1.0", "1.5", "2.0", "2.5"]);
        assert_eq!(t.factor, None);
        let t = linear((0.0, 48.0), 5);
        assert_eq!(labels(&t), ["0", "10", "20", "30", "40"]);
    }

    #[test]
    fn small_numbers_get_a_common_factor() {
        // Errors of a few 1e-4 rad: mantissas and ×10⁻⁴.
        let t = linear((-4.46e-4, 5.41e-4), 5);
        assert_eq!(labels(&t), ["−4", "−2", "0", "2", "4"]);
        assert_eq!(t.factor.as_deref(), Some("×10⁻⁴"));
        let t = linear((0.0, 8.4e-3), 5);
        assert_eq!(labels(&t), ["0", "2", "4", "6", "8"]);
        assert_eq!(t.factor.as_deref(), Some("×10⁻³"));
        let t = linear((1.0e-4, 1.6e-4), 3);
        assert_eq!(labels(&t), ["1.0", "1.2", "1.4", "1.6"]);
        // Values within 1e-2..1e4 stay plain.
        assert_eq!(linear((0.0, 0.05), 5).factor, None);
    }

    #[test]
    fn tick_values_are_multiples_of_the_step_within_the_range() {
        let t = linear((-4.46e-4, 5.41e-4), 5);
        for (v, _) in &t.major {
            assert!(*v >= -4.46e-4 && *v <= 5.41e-4);
            assert!(((v / 2e-4).round() * 2e-4 - v).abs() < 1e-15);
        }
    }

    #[test]
    fn log_ticks_are_decades_with_minor_ticks() {
        let t = log((5e-5, 2e-1), 8);
        assert_eq!(labels(&t), ["10⁻⁴", "10⁻³", "10⁻²", "10⁻¹"]);
        assert!(t.minor.iter().any(|v| (v - 2e-4).abs() < 1e-18));
        assert!(t.minor.iter().all(|v| *v >= 5e-5 && *v <= 2e-1));
        // Many decades: every other one labelled.
        let t = log((1e-6, 1e6), 6);
        assert!(t.major.len() <= 7, "{:?}", labels(&t));
    }

    #[test]
    fn log_ticks_over_two_decades_add_two_and_five() {
        let t = log((4e-3, 0.17), 8);
        assert_eq!(labels(&t), ["0.005", "0.01", "0.02", "0.05", "0.1"]);
        let t = log((4e-5, 1.7e-3), 8);
        assert_eq!(labels(&t), ["5×10⁻⁵", "10⁻⁴", "2×10⁻⁴", "5×10⁻⁴", "10⁻³"]);
        assert!(t.minor.iter().any(|v| (v - 3e-4).abs() < 1e-18));
    }

    #[test]
    fn log_ticks_within_a_decade_use_mantissas() {
        let t = log((1.1e-4, 9e-4), 8);
        assert_eq!(labels(&t), ["2×10⁻⁴", "5×10⁻⁴"]);
        let t = log((0.15, 0.45), 8);
        assert_eq!(labels(&t), ["0.2", "0.3", "0.4"]);
    }

    #[test]
    fn numbers_use_a_minus_sign_and_no_negative_zero() {
        assert_eq!(number(-1.5, 1), "−1.5");
        assert_eq!(number(-0.0001, 2), "0.00");
        assert_eq!(superscript(-12), "⁻¹²");
    }
}
