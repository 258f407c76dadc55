//! The size of a policy-guided beam search with greedy rollouts (the search itself is the
//! model's: `model::decode::beam`). It is in the core because methods name it as text
//! (`c2t bench --solver model:FILE,beam=4x4`) in builds without the network too.

/// The size of a beam search.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Beam {
    /// Episodes kept from one round to the next (`β`).
    pub width: usize,
    /// Children of each kept episode, each finished by a greedy rollout (`γ`).
    pub expansion: usize,
}

/// Why a beam's text does not parse.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("beam {0:?}: write WIDTHxEXPANSION, two whole numbers of at least 1, as in 4x4")]
pub struct BeamError(pub String);

/// As text a beam is `WIDTHxEXPANSION`, `4x4` say.
impl std::str::FromStr for Beam {
    type Err = BeamError;

    fn from_str(text: &str) -> Result<Self, BeamError> {
        let fail = || BeamError(text.to_string());
        let (width, expansion) = text.split_once('x').ok_or_else(fail)?;
        let width: usize = width.parse().map_err(|_| fail())?;
        let expansion: usize = expansion.parse().map_err(|_| fail())?;
        if width == 0 || expansion == 0 {
            return Err(fail());
        }
        Ok(Beam { width, expansion })
    }
}

impl std::fmt::Display for Beam {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}x{}", self.width, self.expansion)
    }
}

/// In files a beam is its text, `"4x4"`.
impl serde::Serialize for Beam {
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        serializer.collect_str(self)
    }
}

impl<'de> serde::Deserialize<'de> for Beam {
    fn deserialize<D: serde::Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        let text = String::deserialize(deserializer)?;
        text.parse().map_err(serde::de::Error::custom)
    }
}
