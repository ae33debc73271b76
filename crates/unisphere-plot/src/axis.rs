//! Axis arithmetic: the transform (identity or log10), automatic ranges, tick positions and
//! tick labels. Everything here works in *transformed* units (log10 of the value on a log
//! axis), so the drawing code maps every axis the same linear way.

use super::Scale;

/// Values this large are skipped like infinities: their spans overflow f64.
const HUGE: f64 = 1e150;

/// The transformed value, or `None` where it cannot be drawn (NaN, ±∞, ≤ 0 on a log axis).
pub(super) fn fwd(scale: Scale, v: f64) -> Option<f64> {
    if !v.is_finite() || v.abs() > HUGE {
        return None;
    }
    match scale {
        Scale::Linear => Some(v),
        Scale::Log if v > 0.0 => Some(v.log10()),
        Scale::Log => None,
    }
}

/// One axis: its scale and its range in transformed units (`lo < hi`, both finite).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Axis {
    pub scale: Scale,
    pub lo: f64,
    pub hi: f64,
}

impl Axis {
    /// Where `t` (transformed) lies, 0 at `lo` and 1 at `hi`.
    pub fn frac(&self, t: f64) -> f64 {
        (t - self.lo) / (self.hi - self.lo)
    }

    pub fn contains(&self, t: f64) -> bool {
        let eps = (self.hi - self.lo) * 1e-9;
        t >= self.lo - eps && t <= self.hi + eps
    }
}

/// The range of `ts` (transformed, finite), padded by `pad` of its span on each side.
/// `zero_floor`: the data are counts on a linear axis, so the range starts at 0 when they
/// are all ≥ 0. No data gives [0, 1] (linear) or [1, 10] (log); one value (or all equal)
/// gives a window around it.
pub(super) fn auto_range(
    scale: Scale,
    ts: impl IntoIterator<Item = f64>,
    pad: f64,
    zero_floor: bool,
) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for t in ts {
        lo = lo.min(t);
        hi = hi.max(t);
    }
    if lo > hi {
        // [0, 1] on a linear axis, [1, 10] on a log one.
        return (0.0, 1.0);
    }
    let floor = zero_floor && scale == Scale::Linear && lo >= 0.0;
    if floor {
        lo = 0.0;
    }
    let span = hi - lo;
    if span <= 1e-12 * lo.abs().max(hi.abs()) || span == 0.0 {
        // Zero range: a window around the value (a decade each way on a log axis).
        let half = match scale {
            Scale::Log => 0.5,
            Scale::Linear if hi == 0.0 => 1.0,
            Scale::Linear => 0.1 * hi.abs(),
        };
        let mid = 0.5 * (lo + hi);
        return if floor {
            (0.0, if hi > 0.0 { hi * 1.1 } else { 1.0 })
        } else {
            (mid - half, mid + half)
        };
    }
    let lo_pad = if floor { 0.0 } else { pad * span };
    (lo - lo_pad, hi + pad * span)
}

/// Checks and transforms a range the caller fixed; the error text says what to change.
pub(super) fn fixed_range(scale: Scale, (lo, hi): (f64, f64)) -> Result<(f64, f64), RangeError> {
    if !(lo.is_finite() && hi.is_finite()) || lo >= hi {
        return Err(RangeError::NotOrdered(lo, hi));
    }
    match (fwd(scale, lo), fwd(scale, hi)) {
        (Some(a), Some(b)) if a < b => Ok((a, b)),
        _ if scale == Scale::Log => Err(RangeError::LogNotPositive(lo, hi)),
        _ => Err(RangeError::TooLarge(lo, hi)),
    }
}

/// A range fixed for an axis that cannot be drawn.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum RangeError {
    #[error("the range ({0}, {1}) must be two finite numbers, low < high")]
    NotOrdered(f64, f64),
    #[error("the range ({0}, {1}) is on a log axis: both ends must be > 0")]
    LogNotPositive(f64, f64),
    #[error("the range ({0}, {1}) is too large to draw")]
    TooLarge(f64, f64),
}

/// Major ticks (transformed position, label) and minor tick positions.
#[derive(Debug, Clone, PartialEq, Default)]
pub(super) struct Ticks {
    pub major: Vec<(f64, String)>,
    pub minor: Vec<f64>,
}

/// Ticks for `axis`, at most `max_major` labelled ones (at least 2 are aimed for).
pub(super) fn ticks(axis: &Axis, max_major: usize) -> Ticks {
    let max_major = max_major.max(2);
    match axis.scale {
        Scale::Linear => Ticks {
            major: linear_ticks(axis.lo, axis.hi, max_major),
            minor: Vec::new(),
        },
        Scale::Log => log_ticks(axis, max_major),
    }
}

/// The smallest step of the form {1, 2, 5}·10ᵏ that puts at most `max` ticks in [lo, hi].
fn nice_step(lo: f64, hi: f64, max: usize) -> f64 {
    let count = |step: f64| ((hi / step + 1e-9).floor() - (lo / step - 1e-9).ceil()) as i64 + 1;
    let mag = 10f64.powf(((hi - lo) / max.max(1) as f64).log10().floor());
    // The answer lies within two decades of the first guess.
    for m in [1.0, 2.0, 5.0, 10.0, 20.0, 50.0, 100.0] {
        if count(m * mag) <= max as i64 {
            return m * mag;
        }
    }
    100.0 * mag
}

fn linear_ticks(lo: f64, hi: f64, max: usize) -> Vec<(f64, String)> {
    let step = nice_step(lo, hi, max);
    let first = (lo / step - 1e-9).ceil();
    let mut out = Vec::new();
    // Bounded: the step allows at most `max` ticks, plus rounding slack.
    for k in 0..(max + 2) {
        let mut v = (first + k as f64) * step;
        if v > hi + step * 1e-9 {
            break;
        }
        if v.abs() < step * 1e-9 {
            v = 0.0;
        }
        out.push((v, format_linear(v, step)));
    }
    out
}

fn log_ticks(axis: &Axis, max_major: usize) -> Ticks {
    let (lo, hi) = (axis.lo, axis.hi);
    let eps = 1e-9;
    let first = (lo - eps).ceil() as i64;
    let last = (hi + eps).floor() as i64;
    let decades = last - first + 1;
    if decades >= 2 {
        // Decades, every `every`-th one labelled when there are too many.
        let every = ((decades as usize).div_ceil(max_major)).max(1) as i64;
        let major: Vec<(f64, String)> = (first..=last)
            .filter(|k| k.rem_euclid(every) == 0)
            .map(|k| (k as f64, power_of_ten(k)))
            .collect();
        let mut minor = Vec::new();
        if every == 1 && decades <= 8 {
            for k in (first - 1)..=last {
                for m in 2..10 {
                    let t = k as f64 + (m as f64).log10();
                    if t > lo && t < hi {
                        minor.push(t);
                    }
                }
            }
        } else {
            minor.extend(
                (first..=last)
                    .filter(|k| k.rem_euclid(every) != 0)
                    .map(|k| k as f64),
            );
        }
        return Ticks { major, minor };
    }
    // Less than two decades: plain numbers at round mantissas, the coarsest set that gives
    // three ticks without crowding (log spacing shrinks towards the top of a decade).
    let min_gap = 0.8 * (hi - lo) / max_major as f64;
    let sets: [&[f64]; 4] = [
        &[1.0, 2.0, 5.0],
        &[1.0, 2.0, 3.0, 5.0],
        &[1.0, 1.5, 2.0, 3.0, 5.0, 7.0],
        &[1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0],
    ];
    for mantissas in sets {
        let mut major = Vec::new();
        for k in (first - 1)..=last {
            for &m in mantissas {
                let v = m * 10f64.powi(k as i32);
                let t = v.log10();
                if axis.contains(t) {
                    major.push((t, format_plain(v)));
                }
            }
        }
        let spaced = major.windows(2).all(|w| w[1].0 - w[0].0 >= min_gap);
        if major.len() >= 3 && major.len() <= max_major && spaced {
            return Ticks {
                major,
                minor: Vec::new(),
            };
        }
    }
    // A narrow range (e.g. 0.61 … 0.69): even steps of the value, placed on the log axis.
    let (vlo, vhi) = (10f64.powf(lo), 10f64.powf(hi));
    let major = linear_ticks(vlo, vhi, max_major)
        .into_iter()
        .filter(|(v, _)| *v > 0.0)
        .map(|(v, s)| (v.log10(), s))
        .collect();
    Ticks {
        major,
        minor: Vec::new(),
    }
}

/// `v` with as many decimals as `step` needs; `a×10ᵏ` for very large or small magnitudes.
pub(super) fn format_linear(v: f64, step: f64) -> String {
    let step_exp = step.abs().log10().floor() as i32;
    let mag = if v == 0.0 {
        0
    } else {
        v.abs().log10().floor() as i32
    };
    if v == 0.0 && (step_exp >= 5 || step_exp <= -4) {
        return "0".into();
    }
    if mag >= 5 || mag <= -4 {
        let digits = (mag - step_exp).clamp(0, 15) as usize;
        let mantissa = v / 10f64.powi(mag);
        let m = format!("{mantissa:.digits$}");
        let m = if m == "1" {
            String::new()
        } else {
            format!("{m}×")
        };
        return minus(format!("{m}10{}", superscript(mag as i64)));
    }
    let decimals = (-step_exp).clamp(0, 15) as usize;
    minus(format!("{v:.decimals$}"))
}

/// A value read off a log axis (a round mantissa times a power of ten), with just the
/// decimals it needs.
fn format_plain(v: f64) -> String {
    let mag = v.abs().log10().floor() as i32;
    if !(-3..5).contains(&mag) {
        let mantissa = v / 10f64.powi(mag);
        let m = shortest(mantissa);
        return if m == "1" {
            power_of_ten(mag as i64)
        } else {
            minus(format!("{m}×10{}", superscript(mag as i64)))
        };
    }
    minus(shortest(v))
}

/// The fewest decimals that give `v` back to 1e-9 relative.
fn shortest(v: f64) -> String {
    (0..16)
        .map(|d| format!("{v:.d$}"))
        .find(|s| {
            s.parse::<f64>()
                .is_ok_and(|p| (p - v).abs() <= 1e-9 * v.abs())
        })
        .unwrap_or_else(|| format!("{v}"))
}

/// "10ᵏ" with a superscript exponent.
pub(super) fn power_of_ten(k: i64) -> String {
    format!("10{}", superscript(k))
}

fn superscript(k: i64) -> String {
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

/// The typographic minus sign instead of a hyphen.
fn minus(s: String) -> String {
    s.replace('-', "−")
}

#[cfg(test)]
mod tests {
    use super::*;

    fn labels(t: &Ticks) -> Vec<&str> {
        t.major.iter().map(|(_, s)| s.as_str()).collect()
    }

    #[test]
    fn linear_ticks_are_round_numbers_inside_the_range() {
        let axis = Axis {
            scale: Scale::Linear,
            lo: -0.13,
            hi: 0.92,
        };
        let t = ticks(&axis, 6);
        assert_eq!(labels(&t), ["0.0", "0.2", "0.4", "0.6", "0.8"]);
        let axis = Axis {
            scale: Scale::Linear,
            lo: 0.0,
            hi: 3.0e5,
        };
        assert_eq!(labels(&ticks(&axis, 4)), ["0", "10⁵", "2×10⁵", "3×10⁵"]);
        let axis = Axis {
            scale: Scale::Linear,
            lo: -3.0,
            hi: -1.0,
        };
        assert_eq!(labels(&ticks(&axis, 3)), ["−3", "−2", "−1"]);
    }

    #[test]
    fn log_ticks_label_decades_or_mantissas() {
        let axis = Axis {
            scale: Scale::Log,
            lo: -3.2,
            hi: 0.1,
        };
        let t = ticks(&axis, 8);
        assert_eq!(labels(&t), ["10⁻³", "10⁻²", "10⁻¹", "10⁰"]);
        assert!(t.minor.iter().all(|&m| m > -3.2 && m < 0.1));
        assert_eq!(
            t.minor.len(),
            3 * 8 + 3,
            "2…9 in each full decade, 7…9 × 10⁻⁴ below 10⁻³"
        );
        // 2 … 80: one decade only, so 1-2-5 mantissas.
        let axis = Axis {
            scale: Scale::Log,
            lo: 2f64.log10(),
            hi: 80f64.log10(),
        };
        assert_eq!(labels(&ticks(&axis, 8)), ["2", "5", "10", "20", "50"]);
        // 0.07 … 0.25: 1-2-5 gives two ticks only, so 1.5 and 7 join in.
        let axis = Axis {
            scale: Scale::Log,
            lo: 0.07f64.log10(),
            hi: 0.25f64.log10(),
        };
        assert_eq!(labels(&ticks(&axis, 6)), ["0.07", "0.1", "0.15", "0.2"]);
        // 0.61 … 0.69: no round mantissa fits, so even steps of the value.
        let axis = Axis {
            scale: Scale::Log,
            lo: 0.61f64.log10(),
            hi: 0.69f64.log10(),
        };
        assert_eq!(labels(&ticks(&axis, 6)), ["0.62", "0.64", "0.66", "0.68"]);
    }

    #[test]
    fn degenerate_ranges_open_a_window() {
        assert_eq!(auto_range(Scale::Linear, [], 0.05, false), (0.0, 1.0));
        assert_eq!(
            auto_range(Scale::Linear, [0.0, 0.0], 0.05, false),
            (-1.0, 1.0)
        );
        let (lo, hi) = auto_range(Scale::Linear, [5.0], 0.05, false);
        assert!((lo - 4.5).abs() < 1e-12 && (hi - 5.5).abs() < 1e-12);
        assert_eq!(auto_range(Scale::Log, [2.0], 0.05, false), (1.5, 2.5));
        assert_eq!(auto_range(Scale::Linear, [3.0, 7.0], 0.0, true), (0.0, 7.0));
        assert!(fixed_range(Scale::Log, (0.0, 1.0)).is_err());
        assert!(fixed_range(Scale::Linear, (1.0, 1.0)).is_err());
        assert!(fixed_range(Scale::Linear, (f64::NAN, 1.0)).is_err());
        assert_eq!(fixed_range(Scale::Log, (1.0, 100.0)), Ok((0.0, 2.0)));
    }
}
