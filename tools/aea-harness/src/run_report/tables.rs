//! The summary's keys as HTML tables: each documented key with its value, its unit and
//! its definition, lists as tables with a column per documented field.

use super::KeyDoc;
use crate::html::{self, esc, num};
use serde_json::Value;
use std::collections::BTreeSet;
use std::fmt::Write;

/// The value at a dotted path (no `[]`).
fn lookup<'a>(v: &'a Value, key: &str) -> Option<&'a Value> {
    key.split('.').try_fold(v, |v, k| v.get(k))
}

fn dist(v: &Value) -> String {
    let f = |k: &str| {
        v.get(k)
            .and_then(Value::as_f64)
            .map_or("-".into(), |x| num(x, 1))
    };
    format!(
        "p50 {} / p99 {} / p99.9 {} / p99.99 {} / max {} ({} samples)",
        f("p50"),
        f("p99"),
        f("p999"),
        f("p9999"),
        f("max"),
        v.get("count").map_or("-".into(), Value::to_string)
    )
}

fn is_dist(v: &Value) -> bool {
    v.get("p99").is_some() && v.get("count").is_some()
}

/// A value as a cell: numbers rounded, distributions on one line, opaque objects as their
/// fields, lists of objects as a table.
pub(super) fn cell(v: &Value) -> String {
    match v {
        Value::Null => "n/a".into(),
        Value::Bool(b) => b.to_string(),
        Value::Number(n) => n.as_f64().map_or(n.to_string(), |x| num(x, 3)),
        Value::String(s) => esc(s),
        Value::Array(a) if a.iter().all(|x| !x.is_object()) => {
            let items: Vec<String> = a.iter().map(cell).collect();
            format!("[{}]", items.join(", "))
        }
        Value::Array(a) => {
            let mut cols: Vec<&str> = Vec::new();
            for x in a.iter().filter_map(Value::as_object) {
                for (k, x) in x {
                    if !x.is_array() && !cols.contains(&k.as_str()) {
                        cols.push(k);
                    }
                }
            }
            let at = |x: &Value, c: &str| x.get(c).map_or("-".into(), cell);
            if cols.len() <= 8 {
                let rows: Vec<Vec<String>> = a
                    .iter()
                    .map(|x| cols.iter().map(|c| at(x, c)).collect())
                    .collect();
                return html::table(&cols, &rows);
            }
            // Many fields (each loop's figures): one column per entry, one row per field.
            let names: Vec<String> = a
                .iter()
                .enumerate()
                .map(|(i, x)| {
                    x.get("name")
                        .and_then(Value::as_str)
                        .map_or(i.to_string(), str::to_string)
                })
                .collect();
            let mut header = vec!["field"];
            header.extend(names.iter().map(String::as_str));
            let rows: Vec<Vec<String>> = cols
                .iter()
                .map(|c| {
                    let mut r = vec![format!("<code>{}</code>", esc(c))];
                    r.extend(a.iter().map(|x| at(x, c)));
                    r
                })
                .collect();
            html::table(&header, &rows)
        }
        Value::Object(_) if is_dist(v) => dist(v),
        Value::Object(m) => m
            .iter()
            .map(|(k, x)| format!("{}: {}", esc(k), cell(x)))
            .collect::<Vec<_>>()
            .join("<br>"),
    }
}

/// The rows of one section: every documented key under `prefixes` that the summary has
/// (a child of a `null` object is not there), in the document's order.
pub(super) fn section(v: &Value, docs: &[KeyDoc], keep: impl Fn(&str) -> bool) -> String {
    let mut t = String::from(
        "<table><tr><th class=\"l\">key</th><th>value</th><th class=\"l\">unit</th><th class=\"l\">definition</th></tr>",
    );
    for d in docs.iter().filter(|d| keep(d.key) && !d.key.contains("[]")) {
        let Some(x) = lookup(v, d.key) else {
            continue;
        };
        let opaque = d.definition.contains("opaque");
        // A table (a list of objects, an opaque object) goes on a row of its own, full width.
        let (value, below) = match x {
            Value::Object(_) if !opaque && !is_dist(x) => (String::new(), None),
            Value::Array(a) if a.iter().any(Value::is_object) => {
                (format!("{} entries", a.len()), Some(list(d.key, a, docs)))
            }
            Value::Array(a)
                if a.is_empty()
                    && docs
                        .iter()
                        .any(|f| f.key.starts_with(&format!("{}[].", d.key))) =>
            {
                ("none".into(), None)
            }
            Value::Object(_) if opaque => ("see below".into(), Some(cell(x))),
            _ => (cell(x), None),
        };
        let class = if matches!(x, Value::Object(_)) && value.is_empty() {
            " class=\"obj\""
        } else {
            ""
        };
        let _ = write!(
            t,
            "<tr{class} data-key=\"{k}\" data-unit=\"{u}\"><td class=\"l\"><code>{k}</code></td><td>{value}</td><td class=\"u\">{u}</td><td class=\"def\">{def}</td></tr>",
            k = esc(d.key),
            u = esc(d.unit),
            def = md(d.definition)
        );
        if let Some(b) = below {
            let _ = write!(t, "<tr><td class=\"l\" colspan=\"4\">{b}</td></tr>");
        }
    }
    t.push_str("</table>");
    t
}

/// Markdown's `code` spans as HTML, the rest escaped.
fn md(s: &str) -> String {
    esc(s)
        .split('`')
        .enumerate()
        .map(|(i, part)| {
            if i % 2 == 1 {
                format!("<code>{part}</code>")
            } else {
                part.to_string()
            }
        })
        .collect()
}

/// A list key's value: a table whose columns are its documented `key[].field`s (each
/// with its unit), or a plain list.
fn list(key: &str, a: &[Value], docs: &[KeyDoc]) -> String {
    let prefix = format!("{key}[].");
    let fields: Vec<&KeyDoc> = docs.iter().filter(|d| d.key.starts_with(&prefix)).collect();
    if fields.is_empty() {
        return cell(&Value::Array(a.to_vec()));
    }
    let mut t = String::from("<table><tr>");
    for f in &fields {
        let _ = write!(
            t,
            "<th data-key=\"{k}\" data-unit=\"{u}\" title=\"{k}\">{n} [{u}]</th>",
            k = esc(f.key),
            u = esc(f.unit),
            n = esc(&f.key[prefix.len()..])
        );
    }
    t.push_str("</tr>");
    for x in a {
        t.push_str("<tr>");
        for f in &fields {
            let _ = write!(
                t,
                "<td>{}</td>",
                x.get(&f.key[prefix.len()..]).map_or("-".into(), cell)
            );
        }
        t.push_str("</tr>");
    }
    t.push_str("</table>");
    t
}

/// Every key path of the summary that `docs/summary.md` does not list (shown apart, so a
/// key the document lacks is seen, not dropped).
pub(super) fn undocumented(v: &Value, docs: &[KeyDoc]) -> Vec<(String, String)> {
    fn walk(v: &Value, p: &str, known: &BTreeSet<&str>, out: &mut Vec<(String, String)>) {
        match v {
            Value::Object(m) if !is_dist(v) => {
                for (k, x) in m {
                    let q = if p.is_empty() {
                        k.clone()
                    } else {
                        format!("{p}.{k}")
                    };
                    if !known.contains(q.as_str()) {
                        out.push((q.clone(), cell(x)));
                    } else if !known.contains(format!("{q}#opaque").as_str()) {
                        walk(x, &q, known, out);
                    }
                }
            }
            Value::Array(a) => {
                for x in a.iter().filter(|x| x.is_object()).take(1) {
                    walk(x, &format!("{p}[]"), known, out);
                }
            }
            _ => {}
        }
    }
    let opaque: Vec<String> = docs
        .iter()
        .filter(|d| d.definition.contains("opaque") || d.unit == "distribution")
        .map(|d| format!("{}#opaque", d.key))
        .collect();
    let known: BTreeSet<&str> = docs
        .iter()
        .map(|d| d.key)
        .chain(opaque.iter().map(String::as_str))
        .collect();
    let mut out = Vec::new();
    walk(v, "", &known, &mut out);
    out
}
