//! The page layer: view models handed to the minijinja templates in `templates/`, which are
//! compiled into the binary with `include_str!`. Templates named `*.html` auto-escape every
//! value, so text from data (trial ids, warnings, errors) is always escaped; only the SVG
//! strings that this crate drew are marked safe (`|safe` in `macros.html`).

use std::sync::OnceLock;

use minijinja::Environment;
use minijinja::value::{Serde, Value};
use serde::Serialize;

use crate::ReportError;

const TEMPLATES: [(&str, &str); 9] = [
    ("style.css", include_str!("../templates/style.css")),
    ("base.html", include_str!("../templates/base.html")),
    ("macros.html", include_str!("../templates/macros.html")),
    ("trial.html", include_str!("../templates/trial.html")),
    ("tracking.html", include_str!("../templates/tracking.html")),
    (
        "simulation.html",
        include_str!("../templates/simulation.html"),
    ),
    ("batch.html", include_str!("../templates/batch.html")),
    (
        "comparison.html",
        include_str!("../templates/comparison.html"),
    ),
    (
        "controller.html",
        include_str!("../templates/controller.html"),
    ),
];

/// One table cell.
#[derive(Debug, Clone, Serialize)]
pub struct Cell {
    /// Text (escaped by the template).
    pub text: String,
    /// Relative link target, already sanitised.
    pub href: Option<String>,
    /// Right-aligned number.
    pub num: bool,
}

impl Cell {
    /// A text cell.
    pub fn text(t: impl Into<String>) -> Self {
        Self {
            text: t.into(),
            href: None,
            num: false,
        }
    }

    /// A number cell.
    pub fn num(t: impl Into<String>) -> Self {
        Self {
            num: true,
            ..Self::text(t)
        }
    }
}

/// A table with a header row and optional footer rows.
#[derive(Debug, Clone, Serialize)]
pub struct Table {
    /// `id` attribute (stable for tests).
    pub id: String,
    /// Column headers, units included.
    pub headers: Vec<String>,
    /// Body rows.
    pub rows: Vec<Vec<Cell>>,
    /// Footer rows (summaries).
    pub foot: Vec<Vec<Cell>>,
    /// Shown instead of an empty body.
    pub empty: String,
}

impl Table {
    /// An empty table with headers.
    pub fn new(id: &str, headers: &[&str], empty: &str) -> Self {
        Self {
            id: id.into(),
            headers: headers.iter().map(|h| (*h).to_string()).collect(),
            rows: Vec::new(),
            foot: Vec::new(),
            empty: empty.into(),
        }
    }

    /// `key | value` rows.
    pub fn key_value(
        id: &str,
        headers: [&str; 2],
        pairs: &[(String, String)],
        empty: &str,
    ) -> Self {
        let mut t = Self::new(id, &headers, empty);
        t.rows = pairs
            .iter()
            .map(|(k, v)| vec![Cell::text(k.clone()), Cell::text(v.clone())])
            .collect();
        t
    }
}

fn environment() -> Result<&'static Environment<'static>, ReportError> {
    static ENV: OnceLock<Result<Environment<'static>, String>> = OnceLock::new();
    ENV.get_or_init(|| {
        let mut env = Environment::new();
        for (name, source) in TEMPLATES {
            env.add_template(name, source)
                .map_err(|e| format!("{name}: {e:#}"))?;
        }
        Ok(env)
    })
    .as_ref()
    .map_err(|message| ReportError::Template {
        template: "(loading)".into(),
        message: message.clone(),
    })
}

/// Renders `template` with `page` as its context plus `version`.
pub fn render<T: Serialize>(template: &str, page: &T) -> Result<String, ReportError> {
    let env = environment()?;
    let err = |e: minijinja::Error| ReportError::Template {
        template: template.into(),
        message: format!("{e:#}"),
    };
    let tmpl = env.get_template(template).map_err(err)?;
    let ctx = minijinja::context! {
        page => Value::from(Serde(page)),
        version => env!("CARGO_PKG_VERSION"),
    };
    tmpl.render(ctx).map_err(err)
}
