//! Enums whose values have names, in files, on the command line and in the browser. Each
//! name is written once, in [`named!`], which gives the enum `ALL`, `name`, `parse`,
//! `FromStr`, `Display` and serde as that name.

/// A name that is none of an enum's.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown {what} {text:?}: expected one of {}", .names.join(", "))]
pub struct UnknownName {
    /// What the enum names ("solver", "model variant", ...).
    pub what: &'static str,
    pub text: String,
    pub names: Vec<&'static str>,
}

/// Declares a fieldless enum with a name per value:
///
/// ```ignore
/// named! {
///     /// Docs.
///     pub enum Colour as "colour" {
///         /// Docs.
///         Red = "red",
///         Green = "green",
///     }
/// }
/// ```
///
/// `ALL` lists the values in the order written; `parse` (and `FromStr`, and serde) accepts
/// a name in any case.
macro_rules! named {
    (
        $(#[$meta:meta])*
        $vis:vis enum $type:ident as $what:literal {
            $($(#[$variant_meta:meta])* $variant:ident = $name:literal),+ $(,)?
        }
    ) => {
        $(#[$meta])*
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
        $vis enum $type {
            $($(#[$variant_meta])* $variant),+
        }

        impl $type {
            /// Every value, in the order the names are written.
            pub const ALL: [$type; [$($name),+].len()] = [$($type::$variant),+];

            /// The value's name.
            pub fn name(self) -> &'static str {
                match self {
                    $($type::$variant => $name),+
                }
            }

            /// The value of a name, in any case.
            pub fn parse(text: &str) -> Result<Self, $crate::names::UnknownName> {
                Self::ALL.into_iter().find(|value| value.name().eq_ignore_ascii_case(text)).ok_or_else(|| {
                    $crate::names::UnknownName {
                        what: $what,
                        text: text.to_string(),
                        names: Self::ALL.iter().map(|value| value.name()).collect(),
                    }
                })
            }
        }

        impl std::str::FromStr for $type {
            type Err = $crate::names::UnknownName;

            fn from_str(text: &str) -> Result<Self, Self::Err> {
                Self::parse(text)
            }
        }

        impl std::fmt::Display for $type {
            fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                f.write_str(self.name())
            }
        }

        impl serde::Serialize for $type {
            fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
                serializer.serialize_str(self.name())
            }
        }

        impl<'de> serde::Deserialize<'de> for $type {
            fn deserialize<D: serde::Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
                let text = <String as serde::Deserialize>::deserialize(deserializer)?;
                Self::parse(&text).map_err(serde::de::Error::custom)
            }
        }
    };
}

pub(crate) use named;

#[cfg(test)]
mod tests {
    named! {
        /// A test enum.
        enum Colour as "colour" {
            Red = "red",
            /// Green.
            Green = "green-ish",
        }
    }

    /// Every value reads back from its name, as text and through serde; a name in another
    /// case is accepted; an unknown name lists the names there are.
    #[test]
    fn names_read_back_and_unknown_names_say_which_there_are() {
        for colour in Colour::ALL {
            assert_eq!(Colour::parse(colour.name()), Ok(colour));
            assert_eq!(colour.to_string().parse::<Colour>(), Ok(colour));
            let json = serde_json::to_string(&colour).unwrap();
            assert_eq!(json, format!("\"{}\"", colour.name()));
            assert_eq!(serde_json::from_str::<Colour>(&json).unwrap(), colour);
        }
        assert_eq!(Colour::parse("GREEN-ISH"), Ok(Colour::Green));
        let error = Colour::parse("blue").unwrap_err().to_string();
        assert_eq!(error, "unknown colour \"blue\": expected one of red, green-ish");
        assert!(serde_json::from_str::<Colour>("\"blue\"").unwrap_err().to_string().contains("unknown colour"));
    }
}
