//! Choices by name: the names a configuration's choice fields take in Python (`"type2"`,
//! `"haar"`, …). Each stage names its own choices where it defines them.

/// A choice among named values.
pub trait Named: Sized + Copy + 'static {
    /// Every accepted name, in the order error messages list them.
    const NAMES: &'static [&'static str];
    /// The value of a name; `None` for an unknown one.
    fn from_name(name: &str) -> Option<Self>;
    /// The value's name.
    fn name(self) -> &'static str;
}

/// Implements [`Named`] from a table of (name, value); the first name of a value is its own.
macro_rules! named {
    ($type:ty { $($name:literal => $value:expr),+ $(,)? }) => {
        impl $crate::names::Named for $type {
            const NAMES: &'static [&'static str] = &[$($name),+];
            fn from_name(name: &str) -> Option<Self> {
                match name {
                    $($name => Some($value),)+
                    _ => None,
                }
            }
            fn name(self) -> &'static str {
                [$(($value, $name)),+]
                    .into_iter()
                    .find(|(value, _)| *value == self)
                    .map_or("", |(_, name)| name)
            }
        }
    };
}
pub(crate) use named;
