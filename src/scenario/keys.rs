//! The machinery under the scenario schema: a span-keeping value wrapper with a transparent JSON Schema, and
//! tables whose keys are split among the physics that own them.
//!
//! A `[[material]]` or `[[body]]` table is flat in the file (`sound_speed` and `young` sit side by side), but
//! each physics declares its own keys as a *key group* ([`key_group!`](crate::key_group)) in its own module. A table made of
//! groups ([`grouped_table!`](crate::grouped_table)) hands every key to the group that owns it, refuses keys no group owns with
//! serde's own "unknown field" message (at the key's span), and publishes the union of the groups' JSON
//! Schemas.

use schemars::{JsonSchema, Schema, SchemaGenerator};
use serde::de::{self, DeserializeSeed, Deserializer, MapAccess, Visitor};
use serde::{Deserialize, Serialize};
use std::borrow::Cow;
use std::fmt;
use std::ops::Range;

/// A value with its byte range in the scenario text, so that a check made after parsing can point at it.
/// Parsed as `toml::Spanned`; its JSON Schema is the value's own.
#[derive(Clone, Debug, PartialEq)]
pub struct Spanned<T>(toml::Spanned<T>);

impl<T> Spanned<T> {
    pub fn new(span: Range<usize>, value: T) -> Self {
        Self(toml::Spanned::new(span, value))
    }
    pub fn get_ref(&self) -> &T {
        self.0.get_ref()
    }
    pub fn span(&self) -> Range<usize> {
        self.0.span()
    }
    pub fn into_inner(self) -> T {
        self.0.into_inner()
    }
}

impl<'de, T: Deserialize<'de>> Deserialize<'de> for Spanned<T> {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        toml::Spanned::<T>::deserialize(d).map(Spanned)
    }
}

impl<T: JsonSchema> JsonSchema for Spanned<T> {
    fn inline_schema() -> bool {
        T::inline_schema()
    }
    fn schema_name() -> Cow<'static, str> {
        T::schema_name()
    }
    fn schema_id() -> Cow<'static, str> {
        T::schema_id()
    }
    fn json_schema(generator: &mut SchemaGenerator) -> Schema {
        T::json_schema(generator)
    }
}

/// The value a key takes when the table does not give it: `None`, an empty list, `false`, or an error for a
/// required key.
pub trait Absent: Sized {
    fn absent<E: de::Error>(key: &'static str) -> Result<Self, E>;
}
impl<T> Absent for Option<T> {
    fn absent<E: de::Error>(_: &'static str) -> Result<Self, E> {
        Ok(None)
    }
}
impl<T> Absent for Vec<T> {
    fn absent<E: de::Error>(_: &'static str) -> Result<Self, E> {
        Ok(Vec::new())
    }
}
impl Absent for bool {
    fn absent<E: de::Error>(_: &'static str) -> Result<Self, E> {
        Ok(false)
    }
}
impl<T> Absent for Spanned<T> {
    fn absent<E: de::Error>(key: &'static str) -> Result<Self, E> {
        Err(E::missing_field(key))
    }
}

/// Where a key given in the scenario sits (None when the table does not give it).
pub trait Given {
    fn given(&self) -> Option<Range<usize>>;
}
impl<T> Given for Option<Spanned<T>> {
    fn given(&self) -> Option<Range<usize>> {
        self.as_ref().map(Spanned::span)
    }
}
impl<T> Given for Spanned<T> {
    fn given(&self) -> Option<Range<usize>> {
        Some(self.span())
    }
}
impl<T> Given for Vec<Spanned<T>> {
    fn given(&self) -> Option<Range<usize>> {
        self.first().map(Spanned::span)
    }
}
impl Given for bool {
    fn given(&self) -> Option<Range<usize>> {
        None
    }
}

/// The keys one physics owns in a shared table (see [`key_group!`](crate::key_group)).
pub trait KeyGroup: Sized + JsonSchema {
    /// The keys, as written in the file.
    const KEYS: &'static [&'static str];
    /// The keys read so far.
    type Partial: Default;
    /// Reads the value of `key` into `partial` if this group owns the key; false otherwise.
    fn take<'de, A: MapAccess<'de>>(partial: &mut Self::Partial, key: &str, map: &mut A) -> Result<bool, A::Error>;
    /// The group once the table is read: absent keys take their [`Absent`] value.
    fn finish<E: de::Error>(partial: Self::Partial) -> Result<Self, E>;
    /// The keys the scenario gave, with their spans, in declaration order.
    fn given(&self) -> Vec<(&'static str, Range<usize>)>;
}

/// Declares a physics' key group: a struct whose fields are its keys (each `Option<Spanned<_>>`, `Vec<_>`,
/// `bool` or a required `Spanned<_>`); doc comments become the keys' descriptions in the JSON Schema.
#[macro_export]
#[doc(hidden)]
macro_rules! key_group {
    ($(#[$m:meta])* $vis:vis struct $name:ident { $( $(#[$fm:meta])* $fvis:vis $field:ident : $ty:ty ),* $(,)? }) => {
        #[derive(Debug, schemars::JsonSchema)]
        #[schemars(deny_unknown_fields)]
        $(#[$m])*
        $vis struct $name { $( $(#[$fm])* $fvis $field: $ty, )* }

        pastey::paste! {
            #[doc(hidden)]
            #[derive(Default)]
            $vis struct [<$name Partial>] { $( $field: Option<$ty>, )* }

            impl $crate::scenario::keys::KeyGroup for $name {
                const KEYS: &'static [&'static str] = &[$(stringify!($field)),*];
                type Partial = [<$name Partial>];
                fn take<'de, A: serde::de::MapAccess<'de>>(
                    partial: &mut Self::Partial,
                    key: &str,
                    map: &mut A,
                ) -> Result<bool, A::Error> {
                    match key {
                        $( stringify!($field) => partial.$field = Some(map.next_value()?), )*
                        _ => return Ok(false),
                    }
                    Ok(true)
                }
                fn finish<E: serde::de::Error>(partial: Self::Partial) -> Result<Self, E> {
                    Ok(Self {
                        $( $field: match partial.$field {
                            Some(v) => v,
                            None => $crate::scenario::keys::Absent::absent(stringify!($field))?,
                        }, )*
                    })
                }
                fn given(&self) -> Vec<(&'static str, std::ops::Range<usize>)> {
                    let all = [$( (stringify!($field), $crate::scenario::keys::Given::given(&self.$field)) ),*];
                    all.into_iter().filter_map(|(k, s)| s.map(|s| (k, s))).collect()
                }
            }
        }
    };
}

/// Declares a table made of key groups: `base` (the keys every entry has, reached through `Deref`) and one
/// field per physics that adds keys to the table. Adding a physics' keys is one field line.
#[macro_export]
#[doc(hidden)]
macro_rules! grouped_table {
    ($(#[$m:meta])* pub struct $name:ident { $(#[$bm:meta])* pub base: $base:ty, $( $(#[$fm:meta])* pub $field:ident : $ty:ty ),* $(,)? }) => {
        $(#[$m])*
        #[derive(Debug)]
        pub struct $name {
            $(#[$bm])* pub base: $base,
            $( $(#[$fm])* pub $field: $ty, )*
        }

        impl std::ops::Deref for $name {
            type Target = $base;
            fn deref(&self) -> &$base {
                &self.base
            }
        }

        impl $name {
            /// Every key of the table.
            pub fn keys() -> &'static [&'static str] {
                static ALL: std::sync::OnceLock<Vec<&'static str>> = std::sync::OnceLock::new();
                ALL.get_or_init(|| {
                    [<$base as $crate::scenario::keys::KeyGroup>::KEYS, $( <$ty as $crate::scenario::keys::KeyGroup>::KEYS ),*]
                        .concat()
                })
            }
        }

        impl<'de> serde::Deserialize<'de> for $name {
            fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
                struct V;
                impl<'de> serde::de::Visitor<'de> for V {
                    type Value = $name;
                    fn expecting(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                        write!(f, "a {} table", stringify!($name))
                    }
                    fn visit_map<A: serde::de::MapAccess<'de>>(self, mut map: A) -> Result<$name, A::Error> {
                        use $crate::scenario::keys::KeyGroup;
                        let mut base = <$base as KeyGroup>::Partial::default();
                        $( let mut $field = <$ty as KeyGroup>::Partial::default(); )*
                        while let Some(key) = map.next_key_seed($crate::scenario::keys::KnownKey($name::keys()))? {
                            let _owned = <$base as KeyGroup>::take(&mut base, key, &mut map)?
                                $( || <$ty as KeyGroup>::take(&mut $field, key, &mut map)? )*;
                        }
                        Ok($name {
                            base: <$base as KeyGroup>::finish(base)?,
                            $( $field: <$ty as KeyGroup>::finish($field)?, )*
                        })
                    }
                }
                d.deserialize_map(V)
            }
        }

        impl schemars::JsonSchema for $name {
            fn schema_name() -> std::borrow::Cow<'static, str> {
                stringify!($name).into()
            }
            fn json_schema(g: &mut schemars::SchemaGenerator) -> schemars::Schema {
                $crate::scenario::keys::union(vec![
                    <$base as schemars::JsonSchema>::json_schema(g),
                    $( <$ty as schemars::JsonSchema>::json_schema(g), )*
                ])
            }
        }
    };
}

/// A key seed that accepts the table's keys and refuses any other with serde's "unknown field" message.
pub struct KnownKey(pub &'static [&'static str]);

impl<'de> DeserializeSeed<'de> for KnownKey {
    type Value = &'static str;
    fn deserialize<D: Deserializer<'de>>(self, d: D) -> Result<&'static str, D::Error> {
        d.deserialize_identifier(self)
    }
}

impl<'de> Visitor<'de> for KnownKey {
    type Value = &'static str;
    fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("a key")
    }
    fn visit_str<E: de::Error>(self, v: &str) -> Result<&'static str, E> {
        self.0.iter().find(|k| **k == v).copied().ok_or_else(|| E::unknown_field(v, self.0))
    }
}

/// One object schema holding the properties and required keys of every part (the groups of a table).
pub fn union(parts: Vec<Schema>) -> Schema {
    let mut properties = serde_json::Map::new();
    let mut required = Vec::new();
    let mut description = None;
    for part in parts {
        let mut part = part.to_value();
        if description.is_none() {
            description = part.get("description").cloned();
        }
        if let Some(serde_json::Value::Object(p)) = part.get_mut("properties").map(serde_json::Value::take) {
            properties.extend(p);
        }
        if let Some(serde_json::Value::Array(r)) = part.get_mut("required").map(serde_json::Value::take) {
            required.extend(r);
        }
    }
    let mut schema = serde_json::json!({
        "type": "object",
        "properties": properties,
        "additionalProperties": false,
    });
    if !required.is_empty() {
        schema["required"] = serde_json::Value::Array(required);
    }
    if let Some(d) = description {
        schema["description"] = d;
    }
    Schema::try_from(schema).expect("an object schema")
}

/// A schema transform that writes the defaults of `D` (a `Default` struct named like the keys) into the
/// properties' `default`: the defaults are written once, in `D`'s `Default` impl, and the schema shows them.
pub fn with_defaults<D: Default + Serialize>(schema: &mut Schema) {
    let defaults = serde_json::to_value(D::default()).expect("defaults serialise");
    let Some(serde_json::Value::Object(defaults)) = Some(defaults) else {
        return;
    };
    let Some(props) = schema.get_mut("properties").and_then(serde_json::Value::as_object_mut) else {
        return;
    };
    for (key, value) in defaults {
        if let Some(serde_json::Value::Object(p)) = props.get_mut(&key) {
            p.insert("default".into(), value);
        }
    }
}
