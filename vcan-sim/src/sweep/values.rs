//! How one swept quantity takes its value: fixed, a grid, or a distribution; and the categorical
//! choices (plant case, law, injection point) that are fixed or a grid.
//!
//! In the TOML file a number is fixed (`g_ob = 0.5`), an array is a grid
//! (`g_ob = [0.0, 0.5, 1.0]`), and a table with one key is one of
//! `{ grid = [..] }`, `{ range = [from, to, step] }` (a grid),
//! `{ uniform = [low, high] }` or `{ normal = [mean, std] }` (truncated at ±3 σ: parts outside
//! are what an end-of-line test rejects). A malformed value is refused where it is written,
//! with its line, by the TOML parser.

use std::fmt;

use rand::Rng;
use rand_distr::{Distribution, StandardNormal};
use serde::de::{self, Deserializer, MapAccess, SeqAccess, Visitor};
use serde::{Deserialize, Serialize};

/// Where a normal distribution is truncated, in standard deviations.
pub const NORMAL_TRUNCATION_SIGMA: f64 = 3.0;

/// Most values a `range` may expand to (a typo in the step should not make a billion runs).
pub const MAX_GRID_VALUES: usize = 10_000;

/// How one numeric quantity is set in the runs of a sweep.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Values {
    /// The same value in every run.
    Fixed(f64),
    /// One grid axis: each value is a cell of the sweep.
    Grid(Vec<f64>),
    /// Drawn per run, uniform on `[low, high]`.
    Uniform {
        /// Lower bound.
        low: f64,
        /// Upper bound.
        high: f64,
    },
    /// Drawn per run, normal, truncated at ±[`NORMAL_TRUNCATION_SIGMA`].
    Normal {
        /// Mean.
        mean: f64,
        /// Standard deviation.
        std: f64,
    },
}

impl Values {
    /// The smallest and largest value a run can take.
    pub fn bounds(&self) -> (f64, f64) {
        match self {
            Values::Fixed(v) => (*v, *v),
            Values::Grid(g) => g
                .iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &v| {
                    (lo.min(v), hi.max(v))
                }),
            Values::Uniform { low, high } => (*low, *high),
            Values::Normal { mean, std } => (
                mean - NORMAL_TRUNCATION_SIGMA * std,
                mean + NORMAL_TRUNCATION_SIGMA * std,
            ),
        }
    }

    /// The grid's values, if this is a grid.
    pub fn grid(&self) -> Option<&[f64]> {
        match self {
            Values::Grid(g) => Some(g),
            _ => None,
        }
    }

    /// The value of a run: the grid's value at `cell_index` (grids), a draw from `rng`
    /// (distributions), or the fixed value.
    pub fn value(&self, cell_index: usize, rng: &mut impl Rng) -> f64 {
        match self {
            Values::Fixed(v) => *v,
            Values::Grid(g) => g[cell_index],
            Values::Uniform { low, high } => low + (high - low) * rng.random::<f64>(),
            Values::Normal { mean, std } => loop {
                let x: f64 = StandardNormal.sample(rng);
                if x.abs() <= NORMAL_TRUNCATION_SIGMA {
                    break mean + std * x;
                }
            },
        }
    }

    fn from_table(t: Table) -> Result<Self, String> {
        let given = [
            t.grid.is_some(),
            t.range.is_some(),
            t.uniform.is_some(),
            t.normal.is_some(),
        ];
        if given.iter().filter(|&&g| g).count() != 1 {
            return Err(
                "give exactly one of `grid = [..]`, `range = [from, to, step]`, \
                 `uniform = [low, high]`, `normal = [mean, std]`"
                    .into(),
            );
        }
        let v = if let Some(g) = t.grid {
            Self::grid_of(g)?
        } else if let Some([from, to, step]) = t.range {
            Self::range(from, to, step)?
        } else if let Some([low, high]) = t.uniform {
            finite(&[low, high])?;
            if low > high {
                return Err(format!("uniform: low {low} is above high {high}"));
            }
            Values::Uniform { low, high }
        } else if let Some([mean, std]) = t.normal {
            finite(&[mean, std])?;
            if std < 0.0 {
                return Err(format!("normal: negative standard deviation {std}"));
            }
            Values::Normal { mean, std }
        } else {
            unreachable!("one key given")
        };
        Ok(v)
    }

    fn grid_of(g: Vec<f64>) -> Result<Self, String> {
        if g.is_empty() {
            return Err("empty grid: give at least one value".into());
        }
        if g.len() > MAX_GRID_VALUES {
            return Err(format!(
                "grid of {} values (at most {MAX_GRID_VALUES})",
                g.len()
            ));
        }
        finite(&g)?;
        for (k, w) in g.windows(2).enumerate() {
            if w[0] == w[1] {
                return Err(format!("grid repeats {} (values {k} and {})", w[0], k + 1));
            }
        }
        Ok(Values::Grid(g))
    }

    /// `from, from + step, ..., to`, each value rounded to 12 decimals so `0.1 + 2·0.1` reads
    /// `0.3` in the outputs.
    fn range(from: f64, to: f64, step: f64) -> Result<Self, String> {
        finite(&[from, to, step])?;
        if step <= 0.0 {
            return Err(format!("range: step {step} is not positive"));
        }
        if to < from {
            return Err(format!("range: to {to} is below from {from}"));
        }
        let n = ((to - from) / step).round();
        if n + 1.0 > MAX_GRID_VALUES as f64 {
            return Err(format!(
                "range of {} values (at most {MAX_GRID_VALUES})",
                n + 1.0
            ));
        }
        if (from + n * step - to).abs() > 1e-9 * step.max(to.abs()) {
            return Err(format!(
                "range: {from} + k·{step} does not reach {to} (make `to` a multiple of `step` past `from`)"
            ));
        }
        let round = |v: f64| (v * 1e12).round() / 1e12;
        Self::grid_of(
            (0..=n as usize)
                .map(|k| round(from + k as f64 * step))
                .collect(),
        )
    }
}

fn finite(v: &[f64]) -> Result<(), String> {
    match v.iter().find(|x| !x.is_finite()) {
        Some(x) => Err(format!("{x} is not a finite number")),
        None => Ok(()),
    }
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct Table {
    grid: Option<Vec<f64>>,
    range: Option<[f64; 3]>,
    uniform: Option<[f64; 2]>,
    normal: Option<[f64; 2]>,
}

impl<'de> Deserialize<'de> for Values {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = Values;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str(
                    "a number, an array of numbers (a grid), or a table with one of \
                     grid, range, uniform, normal",
                )
            }
            fn visit_f64<E: de::Error>(self, v: f64) -> Result<Values, E> {
                finite(&[v]).map_err(E::custom)?;
                Ok(Values::Fixed(v))
            }
            fn visit_i64<E: de::Error>(self, v: i64) -> Result<Values, E> {
                Ok(Values::Fixed(v as f64))
            }
            fn visit_u64<E: de::Error>(self, v: u64) -> Result<Values, E> {
                Ok(Values::Fixed(v as f64))
            }
            fn visit_seq<A: SeqAccess<'de>>(self, seq: A) -> Result<Values, A::Error> {
                let g = Vec::<f64>::deserialize(de::value::SeqAccessDeserializer::new(seq))?;
                Values::grid_of(g).map_err(de::Error::custom)
            }
            fn visit_map<A: MapAccess<'de>>(self, map: A) -> Result<Values, A::Error> {
                let t = Table::deserialize(de::value::MapAccessDeserializer::new(map))?;
                Values::from_table(t).map_err(de::Error::custom)
            }
        }
        d.deserialize_any(V)
    }
}

/// A categorical setting's names (the plant case, the law, the injection point).
pub trait Named: Copy + PartialEq + 'static {
    /// What the setting is called in errors.
    const WHAT: &'static str;
    /// Every choice with its name in the TOML file and the outputs.
    const ALL: &'static [(&'static str, Self)];

    /// The name of `self`.
    fn name(self) -> &'static str {
        Self::ALL
            .iter()
            .find(|(_, v)| *v == self)
            .map_or("?", |(n, _)| n)
    }

    /// The choice called `name`.
    fn parse(name: &str) -> Result<Self, String> {
        Self::ALL
            .iter()
            .find(|(n, _)| *n == name)
            .map(|(_, v)| *v)
            .ok_or_else(|| {
                let names: Vec<&str> = Self::ALL.iter().map(|(n, _)| *n).collect();
                format!(
                    "unknown {} `{name}`: expected one of {}",
                    Self::WHAT,
                    names.join(", ")
                )
            })
    }
}

/// A categorical setting: one choice (a string), or a grid of them (an array of strings).
#[derive(Debug, Clone, PartialEq)]
pub struct Choice<T>(pub Vec<T>);

impl<T: Named> Choice<T> {
    /// One choice in every run.
    pub fn one(v: T) -> Self {
        Choice(vec![v])
    }

    /// Whether this is a grid axis (more than one choice).
    pub fn is_grid(&self) -> bool {
        self.0.len() > 1
    }
}

impl<'de, T: Named> Deserialize<'de> for Choice<T> {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V<T>(std::marker::PhantomData<T>);
        impl<'de, T: Named> Visitor<'de> for V<T> {
            type Value = Choice<T>;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                write!(f, "a {} name or an array of them", T::WHAT)
            }
            fn visit_str<E: de::Error>(self, v: &str) -> Result<Choice<T>, E> {
                T::parse(v).map(Choice::one).map_err(E::custom)
            }
            fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Choice<T>, A::Error> {
                let mut out = Vec::new();
                while let Some(name) = seq.next_element::<String>()? {
                    let v = T::parse(&name).map_err(de::Error::custom)?;
                    if out.contains(&v) {
                        return Err(de::Error::custom(format!("{} `{name}` twice", T::WHAT)));
                    }
                    out.push(v);
                }
                if out.is_empty() {
                    return Err(de::Error::custom(format!(
                        "empty grid: give at least one {}",
                        T::WHAT
                    )));
                }
                Ok(Choice(out))
            }
        }
        d.deserialize_any(V(std::marker::PhantomData))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    fn parse(s: &str) -> Result<Values, String> {
        #[derive(Deserialize)]
        struct W {
            v: Values,
        }
        toml::from_str::<W>(&format!("v = {s}"))
            .map(|w| w.v)
            .map_err(|e| e.to_string())
    }

    #[test]
    fn every_form_parses() {
        assert_eq!(parse("0.5"), Ok(Values::Fixed(0.5)));
        assert_eq!(parse("2"), Ok(Values::Fixed(2.0)));
        assert_eq!(parse("[1, 2.5]"), Ok(Values::Grid(vec![1.0, 2.5])));
        assert_eq!(
            parse("{ range = [0.0, 1.0, 0.1] }")
                .unwrap()
                .grid()
                .unwrap(),
            &[0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0]
        );
        assert_eq!(
            parse("{ uniform = [0.9, 1.1] }"),
            Ok(Values::Uniform {
                low: 0.9,
                high: 1.1
            })
        );
        assert_eq!(
            parse("{ normal = [1.0, 0.02] }").unwrap().bounds(),
            (1.0 - 0.06, 1.0 + 0.06)
        );
    }

    #[test]
    fn bad_values_say_what_is_wrong() {
        for (text, says) in [
            ("[]", "empty grid"),
            ("{ grid = [] }", "empty grid"),
            ("{ range = [0.0, 1.0, 0.0] }", "not positive"),
            ("{ range = [1.0, 0.0, 0.1] }", "below from"),
            ("{ range = [0.0, 1.0, 0.3] }", "does not reach"),
            ("{ range = [0.0, 1e9, 1.0] }", "at most"),
            ("{ uniform = [1.1, 0.9] }", "above high"),
            ("{ normal = [1.0, -0.1] }", "negative standard deviation"),
            (
                "{ uniform = [0.9, 1.1], normal = [1.0, 0.1] }",
                "exactly one",
            ),
            (
                "{ uniform = [0.9, 1.1], unif = [1.0, 0.1] }",
                "unknown field `unif`",
            ),
            ("[1.0, 1.0]", "repeats"),
            ("nan", "not a finite number"),
            ("\"x\"", "a number, an array"),
        ] {
            let e = parse(text).expect_err(text);
            assert!(e.contains(says), "{text}: {e}");
        }
    }

    #[test]
    fn draws_stay_in_their_bounds_and_are_seeded() {
        let n = Values::Normal {
            mean: 1.0,
            std: 0.1,
        };
        let u = Values::Uniform {
            low: 0.9,
            high: 1.1,
        };
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let mut again = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
        for _ in 0..20_000 {
            let x = n.value(0, &mut rng);
            assert_eq!(x, n.value(0, &mut again));
            lo = lo.min(x);
            hi = hi.max(x);
            let y = u.value(0, &mut rng);
            assert_eq!(y, u.value(0, &mut again));
            assert!((0.9..=1.1).contains(&y), "{y}");
        }
        // truncated at ±3 σ, and reaching near it in 20,000 draws (P(|x| > 2.9 σ) = 0.4 %)
        assert!(lo >= 0.7 && hi <= 1.3, "{lo} {hi}");
        assert!(lo < 0.71 && hi > 1.29, "{lo} {hi}");
    }
}
