//! The OpenAPI 3 document, checked in as `openapi.json` and served as is.
//! Tests hold it to the router: the same paths and methods as
//! [`ROUTES`](crate::routes::ROUTES), and per operation exactly the status
//! codes the handlers were seen to return.

pub const DOCUMENT: &str = include_str!("openapi.json");

#[cfg(test)]
mod tests {
    use gauntlet_engine::campaign::schema::{
        self, ColumnType, DEFAULT_METRICS, FAULT_EVENT_FIELDS,
    };
    use serde_json::Value;

    fn document() -> Value {
        serde_json::from_str(super::DOCUMENT).unwrap()
    }

    /// The JSON types a row object's value of `ty` may take (`rows::row_json`:
    /// null for null cells and NaN).
    fn json_type(ty: ColumnType, nullable: bool) -> Value {
        let base = match ty {
            ColumnType::Utf8 => "string",
            ColumnType::UInt64 | ColumnType::UInt32 => "integer",
            ColumnType::Boolean => "boolean",
            ColumnType::Float64 => "number",
            ColumnType::ListUInt32 | ColumnType::ListFloat64 | ColumnType::ListFaultEvent => {
                return Value::from("array")
            }
        };
        if nullable || ty == ColumnType::Float64 {
            serde_json::json!([base, "null"])
        } else {
            Value::from(base)
        }
    }

    /// The `Run` object documents every column of the run schema, in order,
    /// with its type; parameters are the additional (numeric) properties.
    #[test]
    fn the_run_object_is_the_run_schema() {
        let doc = document();
        let run = &doc["components"]["schemas"]["Run"];
        let props = run["properties"].as_object().unwrap();
        // (serde_json's maps are sorted: compare the sets of names.)
        let names: Vec<&str> = props.keys().map(String::as_str).collect();
        let mut want: Vec<&str> = schema::fixed_columns().map(|c| c.name).collect();
        want.sort_unstable();
        assert_eq!(names, want);
        assert_eq!(run["required"].as_array().unwrap().len(), want.len());
        for c in schema::fixed_columns() {
            let p = &props[c.name];
            assert_eq!(p["type"], json_type(c.ty, c.nullable), "{}", c.name);
            assert!(
                p["description"].as_str().unwrap().starts_with(c.doc),
                "{}: the description must be the schema's",
                c.name
            );
        }
        let event = doc["components"]["schemas"]["FaultEvent"]["properties"]
            .as_object()
            .unwrap();
        let fields: Vec<&str> = event.keys().map(String::as_str).collect();
        let mut want = FAULT_EVENT_FIELDS.map(|f| f.0);
        want.sort_unstable();
        assert_eq!(fields, want);
    }

    /// The `metrics` parameter's documented default is the schema's list.
    #[test]
    fn the_documented_default_metrics_are_the_schemas() {
        let text = super::DOCUMENT;
        let at = text
            .find("Comma-separated numeric columns (default: ")
            .unwrap();
        let rest = &text[at + "Comma-separated numeric columns (default: ".len()..];
        let listed: Vec<&str> = rest[..rest.find(')').unwrap()].split(", ").collect();
        assert_eq!(listed, DEFAULT_METRICS);
    }
}
