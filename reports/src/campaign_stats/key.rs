//! Group keys: a polars value as JSON, and the order groups are listed in.

use std::cmp::Ordering;

use polars::prelude::AnyValue;
use serde_json::{Number, Value};

/// A group column's value as JSON: booleans, numbers (integers exactly),
/// strings and lists of those as themselves; null (and a NaN float, which
/// JSON cannot hold) as `null`.
pub(crate) fn to_json(value: &AnyValue<'_>) -> Value {
    match value {
        AnyValue::Null => Value::Null,
        AnyValue::Boolean(b) => Value::Bool(*b),
        AnyValue::String(s) => Value::String((*s).to_string()),
        AnyValue::StringOwned(s) => Value::String(s.to_string()),
        AnyValue::UInt8(v) => Value::from(*v),
        AnyValue::UInt16(v) => Value::from(*v),
        AnyValue::UInt32(v) => Value::from(*v),
        AnyValue::UInt64(v) => Value::from(*v),
        AnyValue::Int8(v) => Value::from(*v),
        AnyValue::Int16(v) => Value::from(*v),
        AnyValue::Int32(v) => Value::from(*v),
        AnyValue::Int64(v) => Value::from(*v),
        AnyValue::Float32(v) => float(f64::from(*v)),
        AnyValue::Float64(v) => float(*v),
        AnyValue::List(series) => Value::Array(series.iter().map(|v| to_json(&v)).collect()),
        // The plan admits only the types above as keys; anything else
        // (e.g. 128-bit integers) is shown as polars prints it rather than lost.
        other => Value::String(format!("{other:?}")),
    }
}

fn float(v: f64) -> Value {
    Number::from_f64(v).map_or(Value::Null, Value::Number)
}

/// The natural order of keys: numbers by value (so 10 follows 9), strings
/// by their UTF-8 bytes, `false` before `true`, lists element by element
/// (a prefix first: `[]`, `[1]`, `[1, 2]`, `[2]`), and null last. Keys of
/// one column share one type, so the order between types only fixes ties.
pub(crate) fn natural_cmp(a: &Value, b: &Value) -> Ordering {
    match (a, b) {
        (Value::Null, Value::Null) => Ordering::Equal,
        (Value::Null, _) => Ordering::Greater,
        (_, Value::Null) => Ordering::Less,
        (Value::Bool(x), Value::Bool(y)) => x.cmp(y),
        (Value::Number(x), Value::Number(y)) => number_cmp(x, y),
        (Value::String(x), Value::String(y)) => x.cmp(y),
        (Value::Array(x), Value::Array(y)) => x
            .iter()
            .zip(y)
            .map(|(p, q)| natural_cmp(p, q))
            .find(|o| o.is_ne())
            .unwrap_or_else(|| x.len().cmp(&y.len())),
        _ => rank(a).cmp(&rank(b)),
    }
}

/// Integers compare exactly (u64 and i64 are not all exact in f64); any
/// other pair by value.
fn number_cmp(x: &Number, y: &Number) -> Ordering {
    match (x.as_i64(), y.as_i64(), x.as_u64(), y.as_u64()) {
        (Some(a), Some(b), _, _) => a.cmp(&b),
        (_, _, Some(a), Some(b)) => a.cmp(&b),
        // One is a u64 above i64::MAX, the other a negative i64.
        (Some(_), None, _, Some(_)) => Ordering::Less,
        (None, Some(_), Some(_), _) => Ordering::Greater,
        _ => {
            let (a, b) = (
                x.as_f64().unwrap_or(f64::NAN),
                y.as_f64().unwrap_or(f64::NAN),
            );
            a.total_cmp(&b)
        }
    }
}

fn rank(v: &Value) -> u8 {
    match v {
        Value::Bool(_) => 0,
        Value::Number(_) => 1,
        Value::String(_) => 2,
        Value::Array(_) => 3,
        Value::Object(_) => 4,
        Value::Null => 5,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    fn sorted(mut v: Vec<Value>) -> Vec<Value> {
        v.sort_by(natural_cmp);
        v
    }

    #[test]
    fn numbers_sort_by_value_not_text() {
        assert_eq!(
            sorted(vec![
                json!(10),
                json!(9),
                json!(-1),
                json!(2.5),
                json!(u64::MAX)
            ]),
            vec![json!(-1), json!(2.5), json!(9), json!(10), json!(u64::MAX)]
        );
    }

    #[test]
    fn lists_sort_element_by_element_prefix_first() {
        assert_eq!(
            sorted(vec![
                json!([2]),
                json!([1, 2]),
                json!([]),
                json!([1]),
                json!([1, 10])
            ]),
            vec![
                json!([]),
                json!([1]),
                json!([1, 2]),
                json!([1, 10]),
                json!([2])
            ]
        );
    }

    #[test]
    fn null_last_false_first() {
        assert_eq!(
            sorted(vec![Value::Null, json!(true), json!(false)]),
            vec![json!(false), json!(true), Value::Null]
        );
        assert_eq!(
            sorted(vec![Value::Null, json!("b"), json!("a")]),
            vec![json!("a"), json!("b"), Value::Null]
        );
    }
}
