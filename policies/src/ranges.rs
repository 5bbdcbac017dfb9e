//! The range every numeric setting must lie in, declared by the settings struct that owns
//! the field ([`Ranged`], implemented next to each struct). A scenario checks every value
//! against its range before anything runs and names the field, the value, the rule and
//! the default when one is outside it.
//!
//! The bounds are of two kinds: what the quantity means (a stiffness is positive, a
//! fraction lies in 0..1, a noise std is not negative) and what the simulation can honour
//! (a 1 m deep hole, a 1 s physics step or a 45 deg hole error is not a tight-clearance
//! insertion any more). The scenario's test checks that every number it holds has a
//! range, so a new field cannot be forgotten.

#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Range {
    /// `0 < v <= max`.
    Positive { max: f64 },
    /// `min <= v <= max`.
    Between { min: f64, max: f64 },
}

/// `0 < v <= max`.
pub const fn positive(max: f64) -> Range {
    Range::Positive { max }
}

/// `min <= v <= max`.
pub const fn between(min: f64, max: f64) -> Range {
    Range::Between { min, max }
}

/// Positive, with no bound beyond finiteness.
pub const POSITIVE: Range = positive(f64::MAX);
/// Zero or more.
pub const NON_NEGATIVE: Range = between(0.0, f64::MAX);
/// Lengths of a part, mm: a peg-in-hole cell on a bench.
pub const PART_MM: Range = positive(500.0);
pub const FORCE_N: Range = between(0.0, 200.0);
pub const TILT_DEG: Range = between(0.0, 30.0);
pub const FREQUENCY_HZ: Range = between(0.0, 50.0);
pub const SPEED_MM_S: Range = positive(200.0);
pub const DURATION_S: Range = positive(3600.0);
pub const AMPLITUDE_MM: Range = between(0.0, 10.0);
pub const FRACTION: Range = between(0.0, 1.0);

impl Range {
    pub fn holds(self, value: f64) -> bool {
        value.is_finite()
            && match self {
                Self::Positive { max } => value > 0.0 && value <= max,
                Self::Between { min, max } => (min..=max).contains(&value),
            }
    }

    pub fn describe(self) -> String {
        let bound = |v: f64| if v == f64::MAX { None } else { Some(v) };
        match self {
            Self::Positive { max } => match bound(max) {
                Some(max) => format!("a positive number, at most {max}"),
                None => "a positive (finite) number".into(),
            },
            Self::Between { min, max } => match bound(max) {
                Some(max) => format!("between {min} and {max}"),
                None if min == 0.0 => "zero or a positive (finite) number".into(),
                None => format!("at least {min} (finite)"),
            },
        }
    }
}

/// A settings struct that declares the range of each of its numeric fields.
pub trait Ranged {
    /// Adds each numeric field, by its key in this struct, with its range; a nested
    /// settings struct through [`Fields::section`].
    fn ranges(&self, fields: &mut Fields);
}

/// One field (an array's elements share the rule): its dotted path, values and range.
#[derive(Debug, Clone, PartialEq)]
pub struct NumericField {
    pub path: String,
    pub values: Vec<f64>,
    pub range: Range,
}

/// The fields collected so far, under the dotted prefix of the section being visited.
#[derive(Debug, Default)]
pub struct Fields {
    prefix: String,
    fields: Vec<NumericField>,
}

impl Fields {
    pub fn one(&mut self, key: &str, value: f64, range: Range) {
        self.many(key, &[value], range);
    }

    pub fn many(&mut self, key: &str, values: &[f64], range: Range) {
        self.fields.push(NumericField {
            path: format!("{}{key}", self.prefix),
            values: values.to_vec(),
            range,
        });
    }

    /// A whole number in `min..=max`.
    pub fn count(&mut self, key: &str, value: usize, min: usize, max: usize) {
        self.one(key, value as f64, between(min as f64, max as f64));
    }

    /// The fields of the nested `settings` at `key`.
    pub fn section(&mut self, key: &str, settings: &impl Ranged) {
        let outer = self.prefix.len();
        self.prefix.push_str(key);
        self.prefix.push('.');
        settings.ranges(self);
        self.prefix.truncate(outer);
    }

    pub fn into_fields(self) -> Vec<NumericField> {
        self.fields
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ranges_refuse_non_finite_values_and_name_their_bounds() {
        for range in [POSITIVE, NON_NEGATIVE, PART_MM, FRACTION] {
            assert!(!range.holds(f64::NAN) && !range.holds(f64::INFINITY));
            assert!(!range.holds(-1.0));
        }
        assert!(!POSITIVE.holds(0.0) && NON_NEGATIVE.holds(0.0));
        assert!(PART_MM.holds(500.0) && !PART_MM.holds(500.1));
        assert_eq!(PART_MM.describe(), "a positive number, at most 500");
        assert_eq!(
            NON_NEGATIVE.describe(),
            "zero or a positive (finite) number"
        );
    }

    struct Inner {
        gain: f64,
    }
    impl Ranged for Inner {
        fn ranges(&self, f: &mut Fields) {
            f.one("gain", self.gain, POSITIVE);
        }
    }
    struct Outer {
        steps: usize,
        inner: Inner,
        also: Inner,
    }
    impl Ranged for Outer {
        fn ranges(&self, f: &mut Fields) {
            f.count("steps", self.steps, 1, 10);
            f.section("inner", &self.inner);
            f.section("also", &self.also);
        }
    }

    #[test]
    fn a_section_prefixes_its_fields_and_the_prefix_ends_with_it() {
        let outer = Outer {
            steps: 3,
            inner: Inner { gain: 2.0 },
            also: Inner { gain: -1.0 },
        };
        let mut collected = Fields::default();
        outer.ranges(&mut collected);
        let fields = collected.into_fields();
        let paths: Vec<&str> = fields.iter().map(|f| f.path.as_str()).collect();
        assert_eq!(paths, ["steps", "inner.gain", "also.gain"]);
        assert_eq!(fields[0].range, between(1.0, 10.0));
        assert_eq!(fields[2].values, [-1.0]);
        assert!(!fields[2].range.holds(fields[2].values[0]));
    }
}
