//! The temperature of sampled decoding (the sampling itself is the model's:
//! `model::decode`). It is in the core because methods name it as text
//! (`c2t bench --solver model:FILE,samples=16,temperature=0.5`) in builds without the
//! network too.

/// The temperature `t` of sampled decoding: pairs are drawn from the softmax of the logits
/// divided by `t`, so below 1 the draws keep closer to the greedy pick and above 1 they
/// spread. Always finite and positive, so never NaN, and equality is total.
#[derive(Debug, Clone, Copy, PartialEq, PartialOrd)]
pub struct Temperature(f32);

impl Eq for Temperature {}

impl Temperature {
    /// The network's own distribution.
    pub const ONE: Self = Self(1.0);

    /// The temperature `t`, if it is finite and positive.
    pub fn new(t: f32) -> Option<Self> {
        (t.is_finite() && t > 0.0).then_some(Self(t))
    }

    /// The temperature as a number.
    pub fn get(self) -> f32 {
        self.0
    }
}

impl Default for Temperature {
    fn default() -> Self {
        Self::ONE
    }
}

/// Why a temperature's text does not parse.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("temperature {0:?}: write a positive number, as in 0.5")]
pub struct TemperatureError(pub String);

impl std::str::FromStr for Temperature {
    type Err = TemperatureError;

    fn from_str(text: &str) -> Result<Self, TemperatureError> {
        text.parse::<f32>().ok().and_then(Self::new).ok_or_else(|| TemperatureError(text.to_string()))
    }
}

impl std::fmt::Display for Temperature {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        self.0.fmt(f)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_temperature_reads_back_as_written_and_refuses_what_is_not_positive() {
        for text in ["1", "0.5", "2.25", "1e-3"] {
            let t: Temperature = text.parse().unwrap();
            assert_eq!(t.to_string().parse::<Temperature>(), Ok(t), "{text}");
        }
        assert_eq!("0.5".parse::<Temperature>().map(Temperature::get), Ok(0.5));
        for text in ["0", "-1", "nan", "inf", "", "warm"] {
            assert_eq!(text.parse::<Temperature>(), Err(TemperatureError(text.to_string())), "{text}");
        }
        assert_eq!(Temperature::default(), Temperature::ONE);
    }
}
