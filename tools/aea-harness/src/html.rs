//! The HTML pieces shared by the pages the harness writes (a study's `report.html`,
//! [`crate::sweep::report`]; a run's `report.html`, [`crate::run_report`]): one
//! self-contained file each, its CSS inline and its pictures as `data:` URIs, so that a
//! page can be mailed or archived alone and opens without a network.
//!
//! Written by hand rather than with a template crate: the pages are a few tables and
//! pictures, and these five functions are all the templating they need.
//!
//! ```
//! use aea_harness::html;
//! let mut page = html::head("run paper");
//! page.push_str(&html::table(&["key", "value"], &[vec![html::esc("a<b"), "1".into()]]));
//! page.push_str(html::END);
//! assert!(page.contains("a&lt;b") && !page.contains("http"));
//! ```

use base64::Engine;
use std::fmt::Write;
use std::path::Path;

/// The page's style sheet, inline.
pub const STYLE: &str = "body{font-family:sans-serif;margin:2em;max-width:1400px}\
table{border-collapse:collapse;font-size:13px;margin:0.5em 0 1em 0}\
td,th{border:1px solid #ccc;padding:3px 6px;text-align:right;vertical-align:top}\
th{background:#eee}td.l,th.l{text-align:left}td.u{color:#555;text-align:left}\
td.def{text-align:left;color:#333;max-width:42em}tr.obj th{background:#f6f6f6;text-align:left}\
.pass{color:#060}.fail{color:#a00;font-weight:bold}img{max-width:100%;border:1px solid #ddd}\
code{font-size:12px}.plots{display:flex;flex-wrap:wrap;gap:1em}\
.plots figure{flex:1 1 540px;margin:0}figcaption{font-size:13px;color:#333}";

/// The end of a page.
pub const END: &str = "</body></html>\n";

/// `s` with `&`, `<`, `>` and `"` escaped (safe in text and in a quoted attribute).
pub fn esc(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// The start of a page titled `title`, up to and including `<body>`.
pub fn head(title: &str) -> String {
    format!(
        "<!doctype html><html><head><meta charset=\"utf-8\"><title>{}</title><style>{STYLE}</style></head><body>",
        esc(title)
    )
}

/// An `<img>` of the PNG file `png`, inlined as a base64 `data:` URI.
pub fn png_img(png: &Path, alt: &str) -> std::io::Result<String> {
    let b64 = base64::engine::general_purpose::STANDARD.encode(std::fs::read(png)?);
    Ok(format!(
        "<img alt=\"{}\" src=\"data:image/png;base64,{b64}\">",
        esc(alt)
    ))
}

/// A table: `header` (escaped here) over `rows` (cells already HTML).
pub fn table(header: &[&str], rows: &[Vec<String>]) -> String {
    let mut t = String::from("<table><tr>");
    for h in header {
        let _ = write!(t, "<th>{}</th>", esc(h));
    }
    t.push_str("</tr>");
    for r in rows {
        t.push_str("<tr>");
        for c in r {
            let _ = write!(t, "<td>{c}</td>");
        }
        t.push_str("</tr>");
    }
    t.push_str("</table>");
    t
}

/// A number as a table shows it: integers as such, small ones in scientific notation,
/// others to `digits` decimals.
pub fn num(x: f64, digits: usize) -> String {
    if x.fract() == 0.0 && x.abs() < 1e15 {
        format!("{x}")
    } else if x.abs() < 0.1f64.powi(digits as i32) {
        format!("{x:.2e}")
    } else {
        format!("{x:.digits$}")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn escapes_and_inlines() {
        assert_eq!(
            esc("<a href=\"x\">&</a>"),
            "&lt;a href=&quot;x&quot;&gt;&amp;&lt;/a&gt;"
        );
        let p = std::env::temp_dir().join(format!("aea-html-{}.png", std::process::id()));
        std::fs::write(&p, [0x89, b'P', b'N', b'G']).unwrap();
        assert_eq!(
            png_img(&p, "a").unwrap(),
            "<img alt=\"a\" src=\"data:image/png;base64,iVBORw==\">"
        );
        let _ = std::fs::remove_file(&p);
        assert_eq!(num(3.0, 2), "3");
        assert_eq!(num(1.23456, 2), "1.23");
        assert_eq!(num(2.5e-9, 3), "2.50e-9");
    }
}
