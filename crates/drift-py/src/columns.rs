//! `Columns`: a sequence of serde structs of numbers and flags, as one column per field.

use std::fmt;

use serde::Serialize;
use serde::ser::{self, Impossible};

/// Column-major storage of rows that serialize as (nested) structs of numbers and bools.
///
/// The first row fixes the columns: one per leaf field, named by its path joined with `_`
/// (`steering_pid.p` is `steering_pid_p`), in declaration order. Numbers are stored as f64,
/// bools as 0/1 and flagged; `None` is NaN.
#[derive(Debug, Default)]
pub struct Columns {
    /// Column names.
    pub names: Vec<String>,
    /// Whether each column holds bools.
    pub is_bool: Vec<bool>,
    /// The values, one vector per column.
    pub values: Vec<Vec<f64>>,
    rows: usize,
}

/// A row that does not fit the columns, or a type that is not a struct of numbers and bools.
#[derive(Debug)]
pub struct Error(String);

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for Error {}

impl ser::Error for Error {
    fn custom<T: fmt::Display>(msg: T) -> Self {
        Self(msg.to_string())
    }
}

impl Columns {
    /// Appends one row.
    ///
    /// # Errors
    /// A field that is not a number, bool, option or struct of them; a row whose fields differ
    /// from the first row's.
    pub fn push<T: Serialize>(&mut self, row: &T) -> Result<(), Error> {
        let mut writer = Writer {
            columns: self,
            path: String::new(),
            next: 0,
        };
        row.serialize(&mut writer)?;
        let fields = writer.next;
        if fields != self.names.len() {
            return Err(Error(format!(
                "row {} has {fields} fields, the first had {}",
                self.rows,
                self.names.len()
            )));
        }
        self.rows += 1;
        Ok(())
    }
}

struct Writer<'a> {
    columns: &'a mut Columns,
    path: String,
    next: usize,
}

impl Writer<'_> {
    fn leaf(&mut self, value: f64, is_bool: bool) -> Result<(), Error> {
        let c = &mut *self.columns;
        if c.rows == 0 {
            c.names.push(self.path.clone());
            c.is_bool.push(is_bool);
            c.values.push(Vec::new());
        } else if c.names.get(self.next) != Some(&self.path) || c.is_bool[self.next] != is_bool {
            return Err(Error(format!(
                "row {}: field `{}` does not match the first row's columns",
                c.rows, self.path
            )));
        }
        c.values[self.next].push(value);
        self.next += 1;
        Ok(())
    }

    fn unsupported(&self, what: &str) -> Error {
        Error(format!("field `{}`: {what} cannot be a column", self.path))
    }
}

macro_rules! numbers {
    ($($method:ident: $t:ty),*) => {$(
        // Integers above 2^53 lose precision, as in the trace columns.
        fn $method(self, v: $t) -> Result<(), Error> {
            self.leaf(v as f64, false)
        }
    )*};
}

impl ser::Serializer for &mut Writer<'_> {
    type Ok = ();
    type Error = Error;
    type SerializeSeq = Impossible<(), Error>;
    type SerializeTuple = Impossible<(), Error>;
    type SerializeTupleStruct = Impossible<(), Error>;
    type SerializeTupleVariant = Impossible<(), Error>;
    type SerializeMap = Impossible<(), Error>;
    type SerializeStruct = Self;
    type SerializeStructVariant = Impossible<(), Error>;

    numbers!(serialize_i8: i8, serialize_i16: i16, serialize_i32: i32, serialize_i64: i64,
             serialize_u8: u8, serialize_u16: u16, serialize_u32: u32, serialize_u64: u64,
             serialize_f32: f32, serialize_f64: f64);

    fn serialize_bool(self, v: bool) -> Result<(), Error> {
        self.leaf(if v { 1.0 } else { 0.0 }, true)
    }
    fn serialize_none(self) -> Result<(), Error> {
        self.leaf(f64::NAN, false)
    }
    fn serialize_some<T: ?Sized + Serialize>(self, value: &T) -> Result<(), Error> {
        value.serialize(self)
    }
    fn serialize_newtype_struct<T: ?Sized + Serialize>(
        self,
        _name: &'static str,
        value: &T,
    ) -> Result<(), Error> {
        value.serialize(self)
    }
    fn serialize_struct(self, _name: &'static str, _len: usize) -> Result<Self, Error> {
        Ok(self)
    }

    fn serialize_char(self, _: char) -> Result<(), Error> {
        Err(self.unsupported("a char"))
    }
    fn serialize_str(self, _: &str) -> Result<(), Error> {
        Err(self.unsupported("a string"))
    }
    fn serialize_bytes(self, _: &[u8]) -> Result<(), Error> {
        Err(self.unsupported("bytes"))
    }
    fn serialize_unit(self) -> Result<(), Error> {
        Err(self.unsupported("a unit"))
    }
    fn serialize_unit_struct(self, _: &'static str) -> Result<(), Error> {
        Err(self.unsupported("a unit struct"))
    }
    fn serialize_unit_variant(self, _: &'static str, _: u32, _: &'static str) -> Result<(), Error> {
        Err(self.unsupported("an enum"))
    }
    fn serialize_newtype_variant<T: ?Sized + Serialize>(
        self,
        _: &'static str,
        _: u32,
        _: &'static str,
        _: &T,
    ) -> Result<(), Error> {
        Err(self.unsupported("an enum"))
    }
    fn serialize_seq(self, _: Option<usize>) -> Result<Self::SerializeSeq, Error> {
        Err(self.unsupported("a sequence"))
    }
    fn serialize_tuple(self, _: usize) -> Result<Self::SerializeTuple, Error> {
        Err(self.unsupported("a tuple"))
    }
    fn serialize_tuple_struct(
        self,
        _: &'static str,
        _: usize,
    ) -> Result<Self::SerializeTupleStruct, Error> {
        Err(self.unsupported("a tuple struct"))
    }
    fn serialize_tuple_variant(
        self,
        _: &'static str,
        _: u32,
        _: &'static str,
        _: usize,
    ) -> Result<Self::SerializeTupleVariant, Error> {
        Err(self.unsupported("an enum"))
    }
    fn serialize_map(self, _: Option<usize>) -> Result<Self::SerializeMap, Error> {
        Err(self.unsupported("a map"))
    }
    fn serialize_struct_variant(
        self,
        _: &'static str,
        _: u32,
        _: &'static str,
        _: usize,
    ) -> Result<Self::SerializeStructVariant, Error> {
        Err(self.unsupported("an enum"))
    }
}

impl ser::SerializeStruct for &mut Writer<'_> {
    type Ok = ();
    type Error = Error;

    fn serialize_field<T: ?Sized + Serialize>(
        &mut self,
        key: &'static str,
        value: &T,
    ) -> Result<(), Error> {
        let len = self.path.len();
        if len > 0 {
            self.path.push('_');
        }
        self.path.push_str(key);
        let done = value.serialize(&mut **self);
        self.path.truncate(len);
        done
    }

    fn end(self) -> Result<(), Error> {
        Ok(())
    }
}
