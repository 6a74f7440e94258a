//! A report as one self-contained HTML page beside its Markdown: the same text
//! and tables (CommonMark with tables, by pulldown-cmark), each SVG plot the
//! Markdown links inlined, a style sheet in the page; no script, no network
//! access, nothing else to fetch.  A reviewer opens `report.html` in a browser.

use std::path::{Path, PathBuf};

use pulldown_cmark::{CowStr, Event, Options, Parser, Tag, TagEnd};

use super::ReviewError;

/// The page's style: readable text, ruled tables, plots no wider than the page.
const STYLE: &str = "body{font-family:system-ui,-apple-system,'Segoe UI',sans-serif;max-width:1200px;margin:2em auto;\
padding:0 1em;line-height:1.45;color:#1b1b1b}\
table{border-collapse:collapse;margin:1em 0;font-size:0.92em}\
th,td{border:1px solid #cfcfcf;padding:0.25em 0.6em;vertical-align:top}\
th{background:#f3f3f3}tr:nth-child(even) td{background:#fafafa}\
td:not(:first-child){font-variant-numeric:tabular-nums}\
code{background:#f4f4f4;padding:0 0.2em;border-radius:3px}\
blockquote{border-left:4px solid #e0a040;margin:1em 0;padding:0.2em 1em;background:#fff8ec}\
figure{margin:1.5em 0}figure svg{max-width:100%;height:auto;display:block}\
figcaption{color:#555;font-size:0.9em}";

/// Escape text for HTML.
fn escape(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;").replace('"', "&quot;")
}

/// The SVG text of `src` (relative to `dir`), without its XML prolog, if it
/// is a readable SVG file inside `dir`.
fn inline_svg(dir: &Path, src: &str) -> Option<String> {
    if !src.ends_with(".svg") || src.contains("..") || src.contains("://") || src.starts_with('/') {
        return None;
    }
    let text = std::fs::read_to_string(dir.join(src)).ok()?;
    let start = text.find("<svg")?;
    Some(text[start..].to_string())
}

/// The page of `markdown` (its plots read from `dir`), titled `title`.
pub fn page(title: &str, markdown: &str, dir: &Path) -> String {
    let mut events = Vec::new();
    let mut parser = Parser::new_ext(markdown, Options::ENABLE_TABLES | Options::ENABLE_STRIKETHROUGH);
    while let Some(e) = parser.next() {
        match e {
            Event::Start(Tag::Image { dest_url, .. }) => {
                // The image's alt text, up to its end.
                let mut alt = String::new();
                for inner in parser.by_ref() {
                    match inner {
                        Event::End(TagEnd::Image) => break,
                        Event::Text(t) | Event::Code(t) => alt.push_str(&t),
                        _ => {}
                    }
                }
                let html = match inline_svg(dir, &dest_url) {
                    Some(svg) => format!(
                        "<figure role=\"img\" aria-label=\"{a}\">{svg}<figcaption>{a}</figcaption></figure>",
                        a = escape(&alt)
                    ),
                    // (not an SVG of the run folder: a plain link, nothing fetched)
                    None => format!("<a href=\"{}\">{}</a>", escape(&dest_url), escape(&alt)),
                };
                events.push(Event::Html(CowStr::from(html)));
            }
            // (raw HTML in the Markdown is shown as text: a name read from a
            // record cannot put markup or a script into the page)
            Event::Html(t) | Event::InlineHtml(t) => events.push(Event::Text(t)),
            other => events.push(other),
        }
    }
    let mut body = String::new();
    pulldown_cmark::html::push_html(&mut body, events.into_iter());
    format!(
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n<meta name=\"viewport\" \
         content=\"width=device-width, initial-scale=1\">\n<title>{}</title>\n<style>{STYLE}</style>\n</head>\n\
         <body>\n{body}</body>\n</html>\n",
        escape(title)
    )
}

/// Write the page of `markdown` to `dir/name` (atomically), its plots read
/// from `dir`.
pub fn write_page(dir: &Path, name: &str, title: &str, markdown: &str) -> Result<PathBuf, ReviewError> {
    let path = dir.join(name);
    crate::io::write_atomic(&path, page(title, markdown, dir).as_bytes())?;
    Ok(path)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn plots_are_inlined_tables_kept_and_nothing_is_fetched() {
        let dir = tempfile::tempdir().unwrap();
        std::fs::create_dir_all(dir.path().join("plots")).unwrap();
        std::fs::write(
            dir.path().join("plots/a.svg"),
            "<?xml version=\"1.0\"?>\n<svg width=\"10\" height=\"5\" xmlns=\"http://www.w3.org/2000/svg\"><rect/></svg>",
        )
        .unwrap();
        let md = "# Fit <of> x <script>alert(1)</script>\n\n| a | b |\n|---|---:|\n| `T4` | 1.0 |\n\n![m01 & plot](plots/a.svg)\n\n\
                  ![missing](plots/none.svg)\n\n![far](https://example.com/x.svg)\n";
        let html = page("t", md, dir.path());
        assert!(html.contains("<table>") && html.contains("<code>T4</code>"), "{html}");
        assert!(html.contains("<svg width=\"10\"") && !html.contains("<?xml"), "{html}");
        assert!(html.contains("<figcaption>m01 &amp; plot</figcaption>"), "{html}");
        assert!(html.contains("Fit &lt;of&gt; x"), "{html}");
        assert!(!html.contains("<img") && !html.contains("<script"), "{html}");
        assert!(html.contains("<a href=\"https://example.com/x.svg\">far</a>"), "{html}");
    }
}
