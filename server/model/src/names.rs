//! Enums whose variants are known by name: on the command line, in JSON and TOML, in the
//! database. [`named_enum!`](crate::named_enum) declares one with each variant's name written
//! once, and derives from that list everything that spells it: `name()`, `Display`, `FromStr`,
//! `ALL`/`NAMES`, and serde's `Serialize`/`Deserialize` (a plain string).

use std::fmt;

/// A name that is none of an enum's variants. Its message lists the names it knows:
/// `unknown QP backend 'fastest' (expected: fast, clarabel)`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct UnknownName {
    /// What the enum is called in messages (`QP backend`).
    pub what: &'static str,
    /// The name given.
    pub name: String,
    /// The names the enum knows, in declaration order.
    pub expected: &'static [&'static str],
}

impl fmt::Display for UnknownName {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "unknown {} '{}' (expected: {})",
            self.what,
            self.name,
            self.expected.join(", ")
        )
    }
}

impl std::error::Error for UnknownName {}

/// Serde for the macro's expansion, so a crate using it needs no path of its own to serde.
#[doc(hidden)]
pub use serde as __serde;

/// Declares a fieldless enum with one name per variant, written once:
///
/// ```
/// jc_model::named_enum! {
///     /// Which solver.
///     #[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
///     pub enum Solver("solver") {
///         #[default]
///         Fast = "fast",
///         Reference = "reference-ipm",
///     }
/// }
/// assert_eq!(Solver::Reference.name(), "reference-ipm");
/// assert_eq!(Solver::Reference.to_string(), "reference-ipm");
/// assert_eq!("fast".parse::<Solver>(), Ok(Solver::Fast));
/// assert_eq!(Solver::ALL, [Solver::Fast, Solver::Reference]);
/// assert_eq!(
///     "slow".parse::<Solver>().unwrap_err().to_string(),
///     "unknown solver 'slow' (expected: fast, reference-ipm)"
/// );
/// ```
///
/// The string in parentheses names the enum in [`UnknownName`] messages. Besides the enum
/// (with its attributes, so `derive` it as usual, but not `Serialize`/`Deserialize`), it
/// defines `ALL` and `NAMES` (declaration order), `name()`, `from_name()`, `Display` (the
/// name), `FromStr` (exactly the name, else [`UnknownName`]) and serde as the name string
/// (an unknown one is serde's usual "unknown variant" error).
#[macro_export]
macro_rules! named_enum {
    (
        $(#[$meta:meta])*
        $vis:vis enum $name:ident ($what:literal) {
            $(
                $(#[$variant_meta:meta])*
                $variant:ident = $text:literal
            ),+ $(,)?
        }
    ) => {
        $(#[$meta])*
        $vis enum $name {
            $(
                $(#[$variant_meta])*
                $variant,
            )+
        }

        impl $name {
            /// Every variant, in declaration order.
            pub const ALL: [Self; [$($text),+].len()] = [$(Self::$variant),+];

            /// Every variant's name, in declaration order.
            pub const NAMES: [&'static str; [$($text),+].len()] = [$($text),+];

            /// The variant's name.
            pub const fn name(self) -> &'static str {
                match self {
                    $(Self::$variant => $text,)+
                }
            }

            /// The variant named `name` exactly.
            pub fn from_name(name: &str) -> Option<Self> {
                match name {
                    $($text => Some(Self::$variant),)+
                    _ => None,
                }
            }
        }

        impl ::std::fmt::Display for $name {
            fn fmt(&self, f: &mut ::std::fmt::Formatter<'_>) -> ::std::fmt::Result {
                f.write_str(self.name())
            }
        }

        impl ::std::str::FromStr for $name {
            type Err = $crate::names::UnknownName;
            fn from_str(s: &str) -> ::std::result::Result<Self, Self::Err> {
                Self::from_name(s).ok_or_else(|| $crate::names::UnknownName {
                    what: $what,
                    name: s.to_string(),
                    expected: &Self::NAMES,
                })
            }
        }

        impl $crate::names::__serde::Serialize for $name {
            fn serialize<S>(&self, serializer: S) -> ::std::result::Result<S::Ok, S::Error>
            where
                S: $crate::names::__serde::Serializer,
            {
                serializer.serialize_str(self.name())
            }
        }

        impl<'de> $crate::names::__serde::Deserialize<'de> for $name {
            fn deserialize<D>(deserializer: D) -> ::std::result::Result<Self, D::Error>
            where
                D: $crate::names::__serde::Deserializer<'de>,
            {
                struct Visitor;
                impl $crate::names::__serde::de::Visitor<'_> for Visitor {
                    type Value = $name;
                    fn expecting(&self, f: &mut ::std::fmt::Formatter<'_>) -> ::std::fmt::Result {
                        write!(f, "a {} name ({})", $what, $name::NAMES.join(", "))
                    }
                    fn visit_str<E>(self, s: &str) -> ::std::result::Result<$name, E>
                    where
                        E: $crate::names::__serde::de::Error,
                    {
                        $name::from_name(s).ok_or_else(|| E::unknown_variant(s, &$name::NAMES))
                    }
                }
                deserializer.deserialize_str(Visitor)
            }
        }
    };
}

#[cfg(test)]
mod tests {
    crate::named_enum! {
        /// A test enum.
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
        enum Colour("colour") {
            #[default]
            Red = "red",
            DarkBlue = "dark-blue",
        }
    }

    #[test]
    fn names_round_trip_through_every_spelling() {
        assert_eq!(Colour::ALL, [Colour::Red, Colour::DarkBlue]);
        assert_eq!(Colour::NAMES, ["red", "dark-blue"]);
        assert_eq!(Colour::default(), Colour::Red);
        for c in Colour::ALL {
            assert_eq!(c.to_string(), c.name());
            assert_eq!(c.name().parse::<Colour>(), Ok(c));
            let json = serde_json::to_string(&c).unwrap();
            assert_eq!(json, format!("\"{}\"", c.name()));
            assert_eq!(serde_json::from_str::<Colour>(&json).unwrap(), c);
        }
        // An owned string (serde_json::Value) and a TOML value read the same.
        let value = serde_json::json!("dark-blue");
        assert_eq!(
            serde_json::from_value::<Colour>(value).unwrap(),
            Colour::DarkBlue
        );
        #[derive(serde::Deserialize)]
        struct Doc {
            colour: Colour,
        }
        let doc: Doc = toml::from_str("colour = \"red\"").unwrap();
        assert_eq!(doc.colour, Colour::Red);
    }

    #[test]
    fn unknown_names_are_refused_naming_the_known_ones() {
        let e = "Red".parse::<Colour>().unwrap_err();
        assert_eq!(
            e.to_string(),
            "unknown colour 'Red' (expected: red, dark-blue)"
        );
        let e = serde_json::from_str::<Colour>("\"blue\"").unwrap_err();
        assert!(
            e.to_string()
                .contains("unknown variant `blue`, expected `red` or `dark-blue`"),
            "{e}"
        );
        assert!(serde_json::from_str::<Colour>("3").is_err());
    }
}
