//! The shape of a job document, checked against the JSON Schema generated from [`JobSpec`]
//! before serde reads it, so that one run names every shape problem (an unknown field, a
//! missing one, a wrong type) with its path, where serde stops at the first.
//!
//! The schema is the one `kinetrace schema` prints (schemars, from the Rust types), so an
//! editor that validates against it and this check agree. The validator is the `jsonschema`
//! crate (draft 2020-12, without its network and file resolvers: the schema has no external
//! references). Two kinds of schema error need more than the validator's words:
//!
//! * `oneOf` / `anyOf` failures (which clip or camera variant was meant?) say only "not valid
//!   under any of the schemas": the variant whose tag (`kind`, `type`) the document names is
//!   judged instead, field by field, and an unknown tag is one problem listing the known ones;
//! * value bounds (`minimum`, `maximum`) are [`JobSpec::validate`]'s, worded as it words them;
//!   they are reported here only beside shape problems, where `validate` cannot run.

use std::sync::OnceLock;

use jsonschema::error::{TypeKind, ValidationErrorKind};
use serde_json::Value;

use crate::error::{ErrorKind, FieldPath, Problem};

/// The compiled validator of the job schema (compiled once per process).
fn validator() -> &'static jsonschema::Validator {
    static VALIDATOR: OnceLock<jsonschema::Validator> = OnceLock::new();
    VALIDATOR.get_or_init(|| {
        let schema: Value = serde_json::from_str(&super::json_schema()).expect("the generated schema is JSON");
        jsonschema::validator_for(&schema).expect("the generated schema is a valid JSON Schema")
    })
}

/// Whether a schema error is about a value's range rather than the document's shape.
fn is_bound(kind: &ValidationErrorKind) -> bool {
    matches!(
        kind,
        ValidationErrorKind::Minimum { .. }
            | ValidationErrorKind::Maximum { .. }
            | ValidationErrorKind::ExclusiveMinimum { .. }
            | ValidationErrorKind::ExclusiveMaximum { .. }
    )
}

/// The field path of a JSON pointer (`/clips/0/kind` -> `clips[0].kind`), walking `doc` to
/// tell array indices from object keys that look like numbers.
fn field_of(pointer: &str, doc: &Value) -> FieldPath {
    let mut path = FieldPath::root();
    let mut at = Some(doc);
    for raw in pointer.split('/').skip(1) {
        let token = raw.replace("~1", "/").replace("~0", "~");
        match (at, token.parse::<usize>()) {
            (Some(Value::Array(items)), Ok(i)) => {
                at = items.get(i);
                path = path.index(i);
            }
            (node, _) => {
                at = node.and_then(|n| n.get(&token));
                path = path.key(token);
            }
        }
    }
    path
}

/// A JSON value as a job error quotes it: strings in quotes, long values cut.
fn quoted(v: &Value) -> String {
    let text = v.to_string();
    if text.chars().count() > 40 { format!("{}...", text.chars().take(40).collect::<String>()) } else { text }
}

/// What a schema error says, in the words of the rest of the job errors.
fn message(e: &jsonschema::ValidationError, doc: &Value) -> String {
    let got = || doc.pointer(e.instance_path().as_str()).map_or_else(String::new, |v| format!(", got {}", quoted(v)));
    match e.kind() {
        ValidationErrorKind::Type { kind } => {
            let wanted = match kind {
                TypeKind::Single(t) => format!("{t:?}").to_lowercase(),
                TypeKind::Multiple(ts) => format!("one of {ts:?}").to_lowercase(),
            };
            format!("must be of type {wanted}{}", got())
        }
        ValidationErrorKind::Enum { options } => format!("must be one of {options}{}", got()),
        ValidationErrorKind::Constant { expected_value } => format!("must be {expected_value}{}", got()),
        ValidationErrorKind::Minimum { limit } => format!("must be >= {limit}{}", got()),
        ValidationErrorKind::Maximum { limit } => format!("must be <= {limit}{}", got()),
        ValidationErrorKind::ExclusiveMinimum { limit } => format!("must be > {limit}{}", got()),
        ValidationErrorKind::ExclusiveMaximum { limit } => format!("must be < {limit}{}", got()),
        _ => e.to_string(),
    }
}

/// Whether a schema error says that a variant's tag (`kind`, `type`) is not this variant's.
fn is_tag_mismatch(e: &jsonschema::ValidationError) -> bool {
    matches!(e.kind(), ValidationErrorKind::Constant { .. })
        && e.instance_path().as_str().rsplit('/').next().is_some_and(|last| last == "kind" || last == "type")
}

/// Adds the problems `e` stands for to `out`: a `oneOf` of tagged variants (a clip's `kind`,
/// a camera's `type`) is judged by the variant its tag names; an unknown tag is one problem
/// listing the tags there are.
fn collect(e: &jsonschema::ValidationError, doc: &Value, out: &mut Vec<Found>) {
    let bound = is_bound(e.kind());
    let mut push = |field: FieldPath, text: String| {
        if !out.iter().any(|f| f.field == field && f.text == text) {
            out.push(Found { field, text, bound });
        }
    };
    let field = field_of(e.instance_path().as_str(), doc);
    match e.kind() {
        ValidationErrorKind::OneOfNotValid { context } | ValidationErrorKind::AnyOf { context } => {
            let chosen: Vec<_> = context.iter().filter(|branch| !branch.iter().any(is_tag_mismatch)).collect();
            match chosen.as_slice() {
                [branch] => branch.iter().for_each(|inner| collect(inner, doc, out)),
                [] => {
                    let tags: Vec<String> = context
                        .iter()
                        .flatten()
                        .filter(|inner| is_tag_mismatch(inner))
                        .filter_map(|inner| match inner.kind() {
                            ValidationErrorKind::Constant { expected_value } => Some(expected_value.to_string()),
                            _ => None,
                        })
                        .collect();
                    let Some(tag) = context.iter().flatten().find(|inner| is_tag_mismatch(inner)) else { return };
                    let tag_field = field_of(tag.instance_path().as_str(), doc);
                    let got = doc.pointer(tag.instance_path().as_str()).map_or_else(String::new, quoted);
                    push(tag_field, format!("unknown variant {got}, expected one of {}", tags.join(", ")));
                }
                // Several variants fit the tag: serde's reader says which field is wrong.
                _ => {}
            }
        }
        ValidationErrorKind::OneOfMultipleValid { .. } => {}
        ValidationErrorKind::AdditionalProperties { unexpected } => {
            for name in unexpected {
                push(field.clone().key(name.clone()), format!("unknown field `{name}`"));
            }
        }
        // Named at the object that lacks it, as serde names it.
        ValidationErrorKind::Required { property } => match property.as_str() {
            Some(name) => push(field, format!("missing field `{name}`")),
            None => push(field, e.to_string()),
        },
        _ => push(field, message(e, doc)),
    }
}

/// One problem the schema found.
struct Found {
    field: FieldPath,
    text: String,
    /// A value bound (see the module docs).
    bound: bool,
}

/// The shape problems of `doc` (none when it has the job schema's shape; bounds as the
/// module says). An unknown field is named itself (`render.samples`), a missing one at the
/// object that lacks it, as serde names them.
pub(super) fn shape_problems(doc: &Value) -> Vec<Problem> {
    let mut found = Vec::new();
    for e in validator().iter_errors(doc) {
        collect(&e, doc, &mut found);
    }
    if found.iter().all(|f| f.bound) {
        return Vec::new();
    }
    found.into_iter().map(|f| Problem::field(f.field, f.text).kind(ErrorKind::Shape)).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn problems(doc: &str) -> Vec<String> {
        shape_problems(&serde_json::from_str(doc).unwrap()).iter().map(|p| p.to_string()).collect()
    }

    #[test]
    fn a_good_document_has_no_shape_problems() {
        let good = r#"{"version": 1, "name": "t", "rig": {"path": "r.json"}, "frames": "1-3"}"#;
        assert!(problems(good).is_empty());
        // A bound alone is `validate`'s to report, in its words.
        let bound = r#"{"version": 1, "name": "t", "rig": {"path": "r.json"}, "frames": "1-3", "render": {"spp": 0}}"#;
        assert!(problems(bound).is_empty(), "{:?}", problems(bound));
    }

    #[test]
    fn every_shape_problem_is_named_with_its_path_in_one_answer() {
        let doc = r#"{"name": "t", "rig": {"path": "r.json", "colour": 1}, "frames": "1-3",
                      "render": {"width": "wide", "spp": 0}, "extra": true}"#;
        let got = problems(doc);
        let has = |needle: &str| got.iter().any(|p| p.contains(needle));
        assert!(got.iter().any(|p| p == "missing field `version`"), "{got:?}");
        assert!(has("rig.colour: unknown field `colour`"), "{got:?}");
        assert!(has("render.width: must be of type integer, got \"wide\""), "{got:?}");
        assert!(has("extra: unknown field `extra`"), "{got:?}");
        // Beside shape problems, a bound is reported too, so nothing waits for the next run.
        assert!(has("render.spp: must be >= 1, got 0"), "{got:?}");
    }

    #[test]
    fn a_variant_is_judged_by_its_tag_and_an_unknown_tag_lists_the_known_ones() {
        let base = r#"{"version": 1, "name": "t", "rig": {"path": "r.json"}, "frames": "1-3", "clip": CLIP}"#;
        let got = problems(&base.replace("CLIP", r#"{"kind": "bvh", "bogus": 1}"#));
        assert!(got.iter().any(|p| p == "clip: missing field `path`"), "{got:?}");
        assert!(got.iter().any(|p| p == "clip.bogus: unknown field `bogus`"), "{got:?}");
        let got = problems(&base.replace("CLIP", r#"{"kind": "mocap"}"#));
        assert_eq!(got.len(), 1, "{got:?}");
        assert!(
            got[0].starts_with(r#"clip.kind: unknown variant "mocap", expected one of "embedded", "keyframes""#),
            "{got:?}"
        );
    }

    #[test]
    fn pointers_become_field_paths_with_indices_only_into_arrays() {
        let doc: Value = serde_json::from_str(r#"{"clips": [{"kind": 1}], "map": {"0": {"a": 2}}}"#).unwrap();
        assert_eq!(field_of("/clips/0/kind", &doc).to_string(), "clips[0].kind");
        assert_eq!(field_of("/map/0/a", &doc).to_string(), "map.0.a");
        assert_eq!(field_of("", &doc).to_string(), "");
    }
}
