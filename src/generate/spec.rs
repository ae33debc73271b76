//! A named generated point set, `lp(10,10)`: what `generate`, `sweep`, `paper` and the
//! Python package build, count before they allocate, and write into tables.

use super::{fibonacci, healpix, ieap, lp, pcs, pcs_count, random, spiral};
use crate::error::{GenerateError, Result};
use crate::PointSet;
use std::fmt;

/// One family with its parameters. `Display` and `FromStr` agree: `lp(10,10)`, `ieap(3)`,
/// `pcs(21)`, `healpix(8)` (`healpix(8,nested)` for NESTED order), `spiral(1000)`,
/// `fibonacci(1000)`, `random(1000)` (the seed is given to [`Spec::build`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Spec {
    /// Icosadeltahedral lattice points LP(m, n).
    Lp {
        m: u32,
        n: u32,
    },
    /// Tegmark's icosahedron equal-area pixelization at resolution `res`.
    Ieap {
        res: u32,
    },
    /// Polar Coordinates Subdivision with `n` latitude bands.
    Pcs {
        n: u32,
    },
    /// HEALPix pixel centres, RING order unless `nested`.
    Healpix {
        nside: u32,
        nested: bool,
    },
    Spiral {
        count: usize,
    },
    Fibonacci {
        count: usize,
    },
    /// Uniformly random, seeded at [`Spec::build`].
    Random {
        count: usize,
    },
}

/// PCS sizes past this count their points by the estimate (2√3/π)·n² + 2n from above
/// instead of the exact O(n) sum: such sets fit no memory anyway.
const PCS_EXACT_MAX: u32 = 1_000_000;

impl Spec {
    pub fn family(self) -> &'static str {
        match self {
            Spec::Lp { .. } => "lp",
            Spec::Ieap { .. } => "ieap",
            Spec::Pcs { .. } => "pcs",
            Spec::Healpix { .. } => "healpix",
            Spec::Spiral { .. } => "spiral",
            Spec::Fibonacci { .. } => "fibonacci",
            Spec::Random { .. } => "random",
        }
    }

    /// A sweep table's `m` and `n`: LP's two indices; the one parameter of the other
    /// families (IEAP's resolution, PCS's bands, HEALPix's nside, the count) in `m`.
    pub fn params(self) -> (u64, Option<u64>) {
        match self {
            Spec::Lp { m, n } => (m.into(), Some(n.into())),
            Spec::Ieap { res } => (res.into(), None),
            Spec::Pcs { n } => (n.into(), None),
            Spec::Healpix { nside, .. } => (nside.into(), None),
            Spec::Spiral { count } | Spec::Fibonacci { count } | Spec::Random { count } => {
                (count as u64, None)
            }
        }
    }

    /// The spec of a table row's family, `m` and `n` (HEALPix in RING order); None where
    /// they name none.
    pub fn from_params(family: &str, m: u64, n: Option<u64>) -> Option<Spec> {
        let m32 = u32::try_from(m).ok();
        let count = usize::try_from(m).ok();
        Some(match family {
            "lp" => Spec::Lp {
                m: m32?,
                n: u32::try_from(n?).ok()?,
            },
            "ieap" => Spec::Ieap { res: m32? },
            "pcs" => Spec::Pcs { n: m32? },
            "healpix" => Spec::Healpix {
                nside: m32?,
                nested: false,
            },
            "spiral" => Spec::Spiral { count: count? },
            "fibonacci" => Spec::Fibonacci { count: count? },
            "random" => Spec::Random { count: count? },
            _ => return None,
        })
    }

    /// How many points [`Spec::build`] makes, from the closed forms and without
    /// allocating: saturating, so that parameters too large for any memory are counted
    /// (and can be refused) rather than overflowing.
    pub fn count(self) -> usize {
        let c: u64 = match self {
            Spec::Lp { m, n } => {
                let (m, n) = (m as u64, n as u64);
                m.saturating_mul(m)
                    .saturating_add(m.saturating_mul(n))
                    .saturating_add(n.saturating_mul(n))
                    .saturating_mul(10)
                    .saturating_add(2)
            }
            Spec::Ieap { res } => {
                let r = res as u64;
                r.saturating_mul(r.saturating_sub(1))
                    .saturating_mul(40)
                    .saturating_add(12)
            }
            Spec::Pcs { n } if n <= PCS_EXACT_MAX => pcs_count(n) as u64,
            Spec::Pcs { n } => {
                let n = n as f64;
                (2.0 * 3f64.sqrt() / std::f64::consts::PI * n * n + 2.0 * n) as u64
            }
            Spec::Healpix { nside, .. } => (nside as u64).pow(2).saturating_mul(12),
            Spec::Spiral { count } | Spec::Fibonacci { count } | Spec::Random { count } => {
                count as u64
            }
        };
        usize::try_from(c).unwrap_or(usize::MAX)
    }

    /// The points (`seed` seeds the random family; the others ignore it).
    pub fn build(self, seed: u64) -> Result<PointSet> {
        Ok(match self {
            Spec::Lp { m, n } => lp(m, n)?,
            Spec::Ieap { res } => ieap(res)?,
            Spec::Pcs { n } => pcs(n)?,
            Spec::Healpix { nside, nested } => healpix(nside, nested)?,
            Spec::Spiral { count } => spiral(count)?,
            Spec::Fibonacci { count } => fibonacci(count)?,
            Spec::Random { count } => random(count, seed)?,
        })
    }
}

impl fmt::Display for Spec {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match (self, self.params()) {
            (Spec::Healpix { nested: true, .. }, (m, _)) => write!(f, "healpix({m},nested)"),
            (_, (m, Some(n))) => write!(f, "{}({m},{n})", self.family()),
            (_, (m, None)) => write!(f, "{}({m})", self.family()),
        }
    }
}

impl std::str::FromStr for Spec {
    type Err = GenerateError;

    /// `family(a[,b])`, the family in any case, spaces allowed: what `Display` writes, and
    /// `lp(m)` for LP(m, 0).
    fn from_str(s: &str) -> std::result::Result<Spec, GenerateError> {
        let bad = || GenerateError::Spec(s.to_string());
        let t: String = s.chars().filter(|c| !c.is_whitespace()).collect();
        let t = t.to_ascii_lowercase();
        let (family, rest) = t.split_once('(').ok_or_else(bad)?;
        let args: Vec<&str> = rest.strip_suffix(')').ok_or_else(bad)?.split(',').collect();
        let int = |a: &str| a.parse::<u64>().map_err(|_| bad());
        let spec = match (family, args.as_slice()) {
            ("lp", [m]) => Spec::from_params("lp", int(m)?, Some(0)),
            ("lp", [m, n]) => Spec::from_params("lp", int(m)?, Some(int(n)?)),
            ("healpix", [nside, "nested"]) => Some(Spec::Healpix {
                nside: u32::try_from(int(nside)?).map_err(|_| bad())?,
                nested: true,
            }),
            ("lp", _) | ("healpix", [_, _]) => None,
            (f, [a]) => Spec::from_params(f, int(a)?, None),
            _ => None,
        };
        spec.ok_or_else(bad)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn display_and_from_str_agree_and_count_is_the_built_size() {
        let specs = [
            Spec::Lp { m: 4, n: 3 },
            Spec::Ieap { res: 3 },
            Spec::Pcs { n: 21 },
            Spec::Healpix {
                nside: 4,
                nested: false,
            },
            Spec::Healpix {
                nside: 4,
                nested: true,
            },
            Spec::Spiral { count: 77 },
            Spec::Fibonacci { count: 78 },
            Spec::Random { count: 79 },
        ];
        for s in specs {
            let text = s.to_string();
            assert_eq!(text.parse::<Spec>().unwrap(), s, "{text}");
            assert_eq!(s.build(5).unwrap().len(), s.count(), "{text}");
        }
        assert_eq!(Spec::Lp { m: 10, n: 10 }.to_string(), "lp(10,10)");
        assert_eq!(
            " LP( 7 ) ".parse::<Spec>().unwrap(),
            Spec::Lp { m: 7, n: 0 }
        );
        for bad in [
            "lp",
            "lp()",
            "lp(1,2,3)",
            "ieap(1,2)",
            "pcs(x)",
            "cube(3)",
            "lp(-1,0)",
            "healpix(4,ring)",
            "spiral(3",
        ] {
            assert!(bad.parse::<Spec>().is_err(), "{bad}");
        }
        // Sizes beyond any memory are counted, not overflowed.
        assert_eq!(
            Spec::Lp {
                m: u32::MAX,
                n: u32::MAX
            }
            .count(),
            usize::MAX
        );
        assert!(Spec::Pcs { n: u32::MAX }.count() > 10usize.pow(19));
        assert_eq!(
            Spec::Pcs { n: 1000 }.count(),
            crate::generate::pcs_count(1000)
        );
    }
}
