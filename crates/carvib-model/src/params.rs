//! Model parameters addressed by the scene file's own dotted keys, for sensitivities,
//! model updating and parameter studies.
//!
//! A **selector** is a dotted key as it reads in the file, with array indices and `*`
//! wildcards: `joints.D.dofs[0].stiffness`, `bodies.engine.inertia[1]`,
//! `joints.top_mount_*.dofs[0].stiffness` (the four corners), `springs.arb_*.stiffness`.
//! A wildcard **ties** every key it matches to one value: the matched values must agree in the
//! file (else an error lists them). `*` matches within one key segment (it never crosses a
//! `.`); `[*]` matches every index.
//!
//! Tyre stiffness and damping live in the `.tir` property file; the selectors
//! `tyres.<name>.tir.<KEY>` address a numeric key of it (nominal value read from the file,
//! a changed value written into the scene as a `tir = { KEY = value }` override; see
//! docs/model.md).
//!
//! Changed values are written by replacing the literal in the file's text (everything else
//! — comments, layout, order — stays as it is), optionally with a comment giving the old
//! value, and the edited text is read with the same validation as any scene.

use crate::scene::resolve;
use crate::{load_scenario_with, Model, ModelError, Scenario};
use std::ops::Range;
use std::path::{Path, PathBuf};
use toml::de::{DeTable, DeValue};

/// Property-file keys offered for every tyre (the ones the linear model depends on).
pub const TYRE_KEYS: [&str; 2] = ["VERTICAL_STIFFNESS", "VERTICAL_DAMPING"];

/// A numeric value of the scene (a leaf of its TOML tree, or a tyre property-file key).
#[derive(Debug, Clone, PartialEq)]
pub struct Leaf {
    /// Canonical dotted key: `joints.D.dofs[0].stiffness`.
    pub key: String,
    pub value: f64,
    /// 1-based line in the model file (for tyre keys: the tyre's table header).
    pub line: usize,
    edit: Edit,
}

#[derive(Debug, Clone, PartialEq)]
enum Edit {
    /// Replace the literal at this byte range of the model file.
    Replace(Range<usize>),
    /// A tyre property-file key without an override yet: add it to the tyre's `tir` table —
    /// a new `tir = { .. }` line after byte `at` (end of the `[tyres.x]` header line), or
    /// into the existing inline table before its closing brace at byte `at`.
    TyreOverride {
        at: usize,
        inline: bool,
        tir_key: String,
    },
}

/// A selected parameter: one value shared by every key the selector matched.
#[derive(Debug, Clone, PartialEq)]
pub struct Param {
    /// The selector as given (`joints.top_mount_*.dofs[0].stiffness`).
    pub selector: String,
    /// The concrete keys it ties (one for a selector without wildcards).
    pub keys: Vec<String>,
    /// The value in the file.
    pub nominal: f64,
}

impl Param {
    /// The selector's last key segment without an index (`stiffness`, `mass`, `inertia`,
    /// `VERTICAL_STIFFNESS`): what kind of quantity the parameter is.
    pub fn quantity(&self) -> &str {
        let last = self.selector.rsplit('.').next().unwrap_or("");
        last.split('[').next().unwrap_or(last)
    }
}

/// The numeric values of a scene (or of the model file a scenario names) and the means to
/// change them.
#[derive(Debug, Clone)]
pub struct SceneParams {
    /// The file given (a scene or a scenario).
    pub file: PathBuf,
    /// The file the parameters live in: `file` itself, or the model file it names.
    pub model_file: PathBuf,
    text: String,
    leaves: Vec<Leaf>,
}

impl SceneParams {
    /// Reads the scene (validating it as [`crate::load_scenario`] does) and indexes every
    /// numeric value of its model file.
    pub fn open(file: &Path) -> Result<SceneParams, ModelError> {
        let scenario = crate::load_scenario(file)?;
        let model_file = scenario.model.source.clone();
        let text = scenario
            .model
            .source_texts
            .iter()
            .find(|(p, _)| *p == model_file)
            .map(|(_, t)| t.clone())
            .ok_or_else(|| err(&model_file, "", None, "model text not recorded".into()))?;
        let leaves = index_leaves(&model_file, &text)?;
        Ok(SceneParams {
            file: file.to_path_buf(),
            model_file,
            text,
            leaves,
        })
    }

    /// Every numeric value, in file order (tyre keys after their tyre's table).
    pub fn leaves(&self) -> &[Leaf] {
        &self.leaves
    }

    /// The text of the model file.
    pub fn text(&self) -> &str {
        &self.text
    }

    /// Resolves a selector to the keys it matches; a wildcard ties them to one value.
    pub fn select(&self, selector: &str) -> Result<Param, ModelError> {
        let sel = selector.trim();
        let fail = |m: String| err(&self.model_file, sel, None, m);
        if sel.is_empty() || sel.split('.').any(str::is_empty) {
            return Err(fail(
                "expected a dotted key such as `joints.D.dofs[0].stiffness`".into(),
            ));
        }
        let hits: Vec<&Leaf> = self
            .leaves
            .iter()
            .filter(|l| glob_match(sel, &l.key))
            .collect();
        let Some(first) = hits.first() else {
            let near = self.suggest(sel);
            return Err(fail(format!(
                "no numeric value of the model matches `{sel}`{near}"
            )));
        };
        let tol = 1e-12 * first.value.abs().max(1e-300);
        if let Some(odd) = hits.iter().find(|l| (l.value - first.value).abs() > tol) {
            return Err(err(
                &self.model_file,
                sel,
                Some(odd.line),
                format!(
                    "`{sel}` ties {} values that differ in the file ({} = {}, {} = {}): a wildcard gives every match one value; select them one by one or make them equal",
                    hits.len(),
                    first.key,
                    first.value,
                    odd.key,
                    odd.value
                ),
            ));
        }
        Ok(Param {
            selector: sel.to_string(),
            keys: hits.iter().map(|l| l.key.clone()).collect(),
            nominal: first.value,
        })
    }

    /// The nearest keys (edit distance, wildcards as literal text) for an error message.
    fn suggest(&self, sel: &str) -> String {
        let mut near: Vec<(usize, &str)> = self
            .leaves
            .iter()
            .map(|l| (edit_distance(sel, &l.key), l.key.as_str()))
            .collect();
        near.sort();
        let near: Vec<&str> = near.iter().take(3).map(|n| n.1).collect();
        if near.is_empty() {
            String::new()
        } else {
            format!(" (nearest keys: {})", near.join(", "))
        }
    }

    /// The model's physical parameters: every non-zero stiffness, damping, mass and inertia
    /// of joints, springs and bodies, and the tyres' [`TYRE_KEYS`], one parameter per key.
    pub fn physical_parameters(&self) -> Vec<Param> {
        self.leaves
            .iter()
            .filter(|l| {
                let p = Param {
                    selector: l.key.clone(),
                    keys: vec![],
                    nominal: l.value,
                };
                matches!(
                    p.quantity(),
                    "stiffness"
                        | "damping"
                        | "mass"
                        | "inertia"
                        | "VERTICAL_STIFFNESS"
                        | "VERTICAL_DAMPING"
                ) && l.value != 0.0
            })
            .map(|l| Param {
                selector: l.key.clone(),
                keys: vec![l.key.clone()],
                nominal: l.value,
            })
            .collect()
    }

    /// The model file's text with the parameters set to `values`; with `annotate`, each
    /// changed line carries a comment with the old value.
    pub fn text_with(
        &self,
        values: &[(&Param, f64)],
        annotate: bool,
    ) -> Result<String, ModelError> {
        struct Patch {
            at: Range<usize>,
            text: String,
            comment: Option<String>,
        }
        let mut patches: Vec<Patch> = Vec::new();
        // Tyre overrides without a `tir` table yet: one new line per tyre.
        let mut new_tir: Vec<(usize, Vec<(String, f64, f64)>)> = Vec::new();
        for (p, v) in values {
            if !v.is_finite() {
                return Err(err(
                    &self.model_file,
                    &p.selector,
                    None,
                    format!("value {v} is not a finite number"),
                ));
            }
            for key in &p.keys {
                let leaf = self.leaves.iter().find(|l| &l.key == key).ok_or_else(|| {
                    err(
                        &self.model_file,
                        key,
                        None,
                        "not a key of this model".into(),
                    )
                })?;
                let lit = number_literal(*v);
                match &leaf.edit {
                    Edit::Replace(r) => patches.push(Patch {
                        at: r.clone(),
                        text: lit,
                        comment: annotate.then(|| format!("{} was {}", short_key(key), leaf.value)),
                    }),
                    Edit::TyreOverride {
                        at,
                        inline: true,
                        tir_key,
                    } => patches.push(Patch {
                        at: *at..*at,
                        text: format!(", {tir_key} = {lit}"),
                        comment: annotate
                            .then(|| format!("{tir_key} was {} (property file)", leaf.value)),
                    }),
                    Edit::TyreOverride {
                        at,
                        inline: false,
                        tir_key,
                    } => match new_tir.iter_mut().find(|(a, _)| a == at) {
                        Some((_, list)) => list.push((tir_key.clone(), *v, leaf.value)),
                        None => new_tir.push((*at, vec![(tir_key.clone(), *v, leaf.value)])),
                    },
                }
            }
        }
        for (at, list) in new_tir {
            let body: Vec<String> = list
                .iter()
                .map(|(k, v, _)| format!("{k} = {}", number_literal(*v)))
                .collect();
            let was: Vec<String> = list
                .iter()
                .map(|(k, _, old)| format!("{k} was {old}"))
                .collect();
            let comment = if annotate {
                format!("  # property-file override: {}", was.join(", "))
            } else {
                String::new()
            };
            patches.push(Patch {
                at: at..at,
                text: format!("\ntir = {{ {} }}{comment}", body.join(", ")),
                comment: None,
            });
        }
        patches.sort_by_key(|p| p.at.start);
        if patches
            .windows(2)
            .any(|w| w[0].at.end > w[1].at.start || w[0].at == w[1].at && !w[0].at.is_empty())
        {
            return Err(err(
                &self.model_file,
                "",
                None,
                "two parameters set the same key (their selectors overlap)".into(),
            ));
        }
        // Comments go at the end of the line the patch is on (a TOML comment may end any
        // line outside a multi-line string, and scene values are not in one).
        let mut line_comments: Vec<(usize, String)> = Vec::new();
        for p in &patches {
            if let Some(c) = &p.comment {
                let eol = self.text[p.at.start..]
                    .find('\n')
                    .map_or(self.text.len(), |i| p.at.start + i);
                match line_comments.iter_mut().find(|(e, _)| *e == eol) {
                    Some((_, s)) => {
                        s.push_str("; ");
                        s.push_str(c);
                    }
                    None => line_comments.push((eol, c.clone())),
                }
            }
        }
        let mut out = String::with_capacity(self.text.len() + 256);
        let mut pos = 0;
        let mut events: Vec<(usize, usize, String)> = patches
            .into_iter()
            .map(|p| (p.at.start, p.at.end, p.text))
            .collect();
        for (eol, c) in line_comments {
            let line_start = self.text[..eol].rfind('\n').map_or(0, |i| i + 1);
            let has_comment = line_has_comment(&self.text[line_start..eol]);
            let sep = if has_comment { "; " } else { "  # " };
            events.push((eol, eol, format!("{sep}{c}")));
        }
        events.sort_by_key(|e| (e.0, e.1));
        for (start, end, text) in events {
            out.push_str(&self.text[pos..start]);
            out.push_str(&text);
            pos = end;
        }
        out.push_str(&self.text[pos..]);
        Ok(out)
    }

    /// The scenario (or scene) with the parameters set to `values`, fully validated.
    pub fn scenario_with(&self, values: &[(&Param, f64)]) -> Result<Scenario, ModelError> {
        let text = self.text_with(values, false)?;
        load_scenario_with(&self.file, &[(self.model_file.clone(), text)])
    }

    /// The model with the parameters set to `values`, fully validated.
    pub fn model_with(&self, values: &[(&Param, f64)]) -> Result<Model, ModelError> {
        Ok(self.scenario_with(values)?.model)
    }
}

fn err(file: &Path, key: &str, line: Option<usize>, message: String) -> ModelError {
    ModelError::rule(
        crate::Location::file(file).at_line(line).at_key(key),
        message,
    )
}

/// `text` (a scenario file) with `[scenario] duration = d`: the literal replaced, or the key
/// added after the `[scenario]` header (or a new table at the end).
/// (A time-domain study's `analysis.duration` sets it in the scenario it runs.)
pub fn scenario_with_duration(file: &Path, text: &str, d: f64) -> Result<String, ModelError> {
    use toml::de::{DeTable, DeValue};
    let doc = DeTable::parse(text)
        .map_err(|e| ModelError::rule(crate::Location::file(file), e.to_string()))?;
    let lit = format!("{d:?}");
    if let Some(sc) = doc.get_ref().get("scenario") {
        if let DeValue::Table(t) = sc.get_ref() {
            if let Some(v) = t.get("duration") {
                let r = v.span();
                return Ok(format!("{}{lit}{}", &text[..r.start], &text[r.end..]));
            }
        }
        let header = text
            .lines()
            .scan(0usize, |pos, l| {
                let start = *pos;
                *pos += l.len() + 1;
                Some((start, l))
            })
            .find(|(_, l)| l.trim_start().starts_with("[scenario]"))
            .map(|(start, l)| start + l.len());
        return match header {
            Some(at) => Ok(format!("{}\nduration = {lit}{}", &text[..at], &text[at..])),
            None => Err(ModelError::rule(
                crate::Location::file(file),
                "`scenario` is not a [scenario] table: set its duration by hand",
            )),
        };
    }
    Ok(format!("{text}\n[scenario]\nduration = {lit}\n"))
}

/// `joints.D.dofs[0].stiffness` -> `stiffness` (for the old-value comments).
fn short_key(key: &str) -> &str {
    key.rsplit('.').next().unwrap_or(key)
}

/// A TOML float literal that reads back as exactly `v` (Rust's shortest round-trip form).
fn number_literal(v: f64) -> String {
    let s = format!("{v:?}");
    if s.contains(['.', 'e', 'E']) || s.contains("inf") || s.contains("NaN") {
        s
    } else {
        format!("{s}.0")
    }
}

/// Does this line (outside strings) carry a `#` comment?
fn line_has_comment(line: &str) -> bool {
    let mut in_str: Option<char> = None;
    let mut prev = ' ';
    for c in line.chars() {
        match in_str {
            Some(q) => {
                if c == q && !(q == '"' && prev == '\\') {
                    in_str = None;
                }
            }
            None => match c {
                '"' | '\'' => in_str = Some(c),
                '#' => return true,
                _ => {}
            },
        }
        prev = c;
    }
    false
}

/// Glob match of a selector against a canonical key: `*` matches any run of characters
/// other than `.`, `[` and `]`; everything else literally.
pub fn glob_match(pattern: &str, key: &str) -> bool {
    fn rec(p: &[u8], k: &[u8]) -> bool {
        match p.first() {
            None => k.is_empty(),
            Some(b'*') => {
                let mut i = 0;
                loop {
                    if rec(&p[1..], &k[i..]) {
                        return true;
                    }
                    if i == k.len() || matches!(k[i], b'.' | b'[' | b']') {
                        return false;
                    }
                    i += 1;
                }
            }
            Some(c) => k.first() == Some(c) && rec(&p[1..], &k[1..]),
        }
    }
    rec(pattern.as_bytes(), key.as_bytes())
}

fn edit_distance(a: &str, b: &str) -> usize {
    let b: Vec<char> = b.chars().collect();
    let mut row: Vec<usize> = (0..=b.len()).collect();
    for (i, ca) in a.chars().enumerate() {
        let mut prev = row[0];
        row[0] = i + 1;
        for j in 0..b.len() {
            let cur = row[j + 1];
            row[j + 1] = (prev + usize::from(ca != b[j]))
                .min(row[j] + 1)
                .min(cur + 1);
            prev = cur;
        }
    }
    row[b.len()]
}

fn line_of(text: &str, byte: usize) -> usize {
    text[..byte.min(text.len())].matches('\n').count() + 1
}

/// Every numeric leaf of the model file, with the byte range of its literal, plus the
/// tyres' property-file keys.
fn index_leaves(file: &Path, text: &str) -> Result<Vec<Leaf>, ModelError> {
    let doc = DeTable::parse(text)
        .map_err(|e| err(file, "", None, format!("invalid scene file:\n{e}")))?;
    let mut leaves = Vec::new();
    walk_table(doc.get_ref(), "", text, &mut leaves);
    // Tyre property-file keys.
    if let Some(tyres) = doc.get_ref().get("tyres").map(|v| v.get_ref()) {
        let DeValue::Table(tyres) = tyres else {
            return Ok(leaves);
        };
        for (name, t) in tyres.iter() {
            let name = name.get_ref().to_string();
            let DeValue::Table(tt) = t.get_ref() else {
                continue;
            };
            let Some(DeValue::String(pf)) = tt.get("property_file").map(|v| v.get_ref()) else {
                continue;
            };
            let tir_path = resolve(file, pf);
            let tir_text = std::fs::read_to_string(&tir_path).unwrap_or_default();
            let existing = tt.get("tir");
            let header = format!("[tyres.{name}]");
            let header_end = text
                .lines()
                .scan(0usize, |pos, l| {
                    let start = *pos;
                    *pos += l.len() + 1;
                    Some((start, l))
                })
                .find(|(_, l)| l.trim_start().starts_with(&header))
                .map(|(start, l)| start + l.len());
            for k in TYRE_KEYS {
                let key = format!("tyres.{name}.tir.{k}");
                if leaves.iter().any(|l: &Leaf| l.key == key) {
                    continue; // already overridden in the scene: a plain leaf
                }
                let Some(value) = tir_value(&tir_text, k) else {
                    continue;
                };
                let edit = match existing {
                    Some(v) => {
                        let r = v.span();
                        if text[r.clone()].trim_start().starts_with('{') {
                            // `, KEY = v` goes right after the last entry.
                            let close = text[..r.end].rfind('}').unwrap_or(r.end);
                            let at = text[..close].trim_end().len();
                            Edit::TyreOverride {
                                at,
                                inline: true,
                                tir_key: k.to_string(),
                            }
                        } else {
                            continue; // a [tyres.x.tir] table: add keys there by hand
                        }
                    }
                    None => match header_end {
                        Some(at) => Edit::TyreOverride {
                            at,
                            inline: false,
                            tir_key: k.to_string(),
                        },
                        None => continue,
                    },
                };
                let at = match &edit {
                    Edit::TyreOverride { at, .. } => *at,
                    Edit::Replace(r) => r.start,
                };
                leaves.push(Leaf {
                    key,
                    value,
                    line: line_of(text, at),
                    edit,
                });
            }
        }
    }
    Ok(leaves)
}

fn walk_table(t: &DeTable<'_>, prefix: &str, text: &str, out: &mut Vec<Leaf>) {
    for (k, v) in t.iter() {
        let key = if prefix.is_empty() {
            k.get_ref().to_string()
        } else {
            format!("{prefix}.{}", k.get_ref())
        };
        walk_value(v, &key, text, out);
    }
}

fn walk_value(v: &toml::Spanned<DeValue<'_>>, key: &str, text: &str, out: &mut Vec<Leaf>) {
    let number = |s: &str| s.replace('_', "").parse::<f64>().ok();
    match v.get_ref() {
        DeValue::Integer(i) if i.radix() == 10 => {
            if let Some(x) = number(i.as_str()) {
                out.push(leaf(key, x, v.span(), text));
            }
        }
        DeValue::Float(f) => {
            if let Some(x) = number(f.as_str()).filter(|x| x.is_finite()) {
                out.push(leaf(key, x, v.span(), text));
            }
        }
        DeValue::Array(a) => {
            for (i, e) in a.iter().enumerate() {
                walk_value(e, &format!("{key}[{i}]"), text, out);
            }
        }
        DeValue::Table(t) => walk_table(t, key, text, out),
        _ => {}
    }
}

fn leaf(key: &str, value: f64, span: Range<usize>, text: &str) -> Leaf {
    Leaf {
        key: key.to_string(),
        value,
        line: line_of(text, span.start),
        edit: Edit::Replace(span),
    }
}

/// A numeric `KEY = value` of a property file (comments after `$`), case-insensitive.
fn tir_value(tir: &str, key: &str) -> Option<f64> {
    tir.lines().find_map(|l| {
        let l = l.split(['$', '!']).next()?;
        let (k, v) = l.split_once('=')?;
        if k.trim().eq_ignore_ascii_case(key) {
            v.trim().trim_matches('\'').parse().ok()
        } else {
            None
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Located;

    #[test]
    fn scenario_duration_is_replaced_or_added() {
        let f = Path::new("s.toml");
        let t = "model = \"m.toml\"\n\n[scenario]\nname = \"x\"\nduration = 60.0  # s\n";
        assert_eq!(
            scenario_with_duration(f, t, 12.0).unwrap(),
            "model = \"m.toml\"\n\n[scenario]\nname = \"x\"\nduration = 12.0  # s\n"
        );
        let t = "model = \"m.toml\"\n[scenario]\nseed = 1\n";
        assert_eq!(
            scenario_with_duration(f, t, 4.0).unwrap(),
            "model = \"m.toml\"\n[scenario]\nduration = 4.0\nseed = 1\n"
        );
        let t = "model = \"m.toml\"\n";
        assert_eq!(
            scenario_with_duration(f, t, 4.5).unwrap(),
            "model = \"m.toml\"\n\n[scenario]\nduration = 4.5\n"
        );
    }

    fn vehicle() -> SceneParams {
        SceneParams::open(&Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenes/vehicle.toml"))
            .unwrap()
    }

    #[test]
    fn glob() {
        assert!(glob_match(
            "joints.top_mount_*.dofs[0].stiffness",
            "joints.top_mount_fr.dofs[0].stiffness"
        ));
        assert!(!glob_match(
            "joints.top_mount_*.dofs[0].stiffness",
            "joints.top_mount_fr.dofs[1].stiffness"
        ));
        assert!(glob_match(
            "joints.D.dofs[*].damping",
            "joints.D.dofs[1].damping"
        ));
        // `*` never crosses a key segment
        assert!(!glob_match(
            "joints.*.stiffness",
            "joints.D.dofs[0].stiffness"
        ));
        assert!(glob_match(
            "bodies.engine.inertia[1]",
            "bodies.engine.inertia[1]"
        ));
    }

    #[test]
    fn select_ties_and_sets_four_corners() {
        let sp = vehicle();
        let p = sp.select("joints.top_mount_*.dofs[0].stiffness").unwrap();
        assert_eq!(p.keys.len(), 4);
        assert_eq!(p.nominal, 600000.0);
        let m = sp.model_with(&[(&p, 480000.0)]).unwrap();
        let tm: Vec<f64> = m
            .joints
            .iter()
            .filter(|j| j.name.starts_with("top_mount_"))
            .map(|j| j.dofs[0].stiffness)
            .collect();
        assert_eq!(tm, vec![480000.0; 4]);
        // Everything else unchanged.
        let nominal = crate::load_model(&sp.model_file).unwrap();
        for (a, b) in nominal.joints.iter().zip(&m.joints) {
            if !a.name.starts_with("top_mount_") {
                assert_eq!(a.dofs, b.dofs, "{}", a.name);
            }
        }
    }

    #[test]
    fn untied_values_are_refused_and_unknown_keys_named() {
        let sp = vehicle();
        // D has torsion 1.7647e6 and bending 1.38e6: a tie over both must fail.
        let e = sp.select("joints.D.dofs[*].stiffness").unwrap_err();
        assert!(e.message().contains("differ"), "{e}");
        let e = sp.select("joints.Q.dofs[0].stiffness").unwrap_err();
        assert!(e.message().contains("no numeric value"), "{e}");
    }

    #[test]
    fn annotated_text_keeps_the_file_and_names_old_values() {
        let sp = vehicle();
        let d = sp.select("joints.D.dofs[0].stiffness").unwrap();
        let m = sp.select("bodies.engine.mass").unwrap();
        let t = sp.text_with(&[(&d, 2.0e6), (&m, 300.5)], true).unwrap();
        assert!(
            t.contains(
                "{ rot = \"x\", stiffness = 2000000.0, damping = 59.0 },  # stiffness was 1764700"
            ),
            "{t}"
        );
        assert!(t.contains("mass = 300.5  # mass was 330"));
        // Only those lines changed.
        let changed = sp
            .text()
            .lines()
            .zip(t.lines())
            .filter(|(a, b)| a != b)
            .count();
        assert_eq!(changed, 2);
        assert_eq!(sp.text().lines().count(), t.lines().count());
    }

    #[test]
    fn tyre_property_keys_become_overrides() {
        let sp = vehicle();
        let p = sp.select("tyres.*.tir.VERTICAL_STIFFNESS").unwrap();
        assert_eq!(p.keys.len(), 4);
        assert_eq!(p.nominal, 220000.0);
        let c = sp.select("tyres.fr.tir.VERTICAL_DAMPING").unwrap();
        let t = sp.text_with(&[(&p, 2.5e5), (&c, 150.0)], true).unwrap();
        assert!(
            t.contains("tir = { VERTICAL_STIFFNESS = 250000.0, VERTICAL_DAMPING = 150.0 }"),
            "{t}"
        );
        let m = sp.model_with(&[(&p, 2.5e5), (&c, 150.0)]).unwrap();
        assert_eq!(
            m.tyres[0].tir_overrides,
            vec![
                ("VERTICAL_STIFFNESS".to_string(), 250000.0),
                ("VERTICAL_DAMPING".to_string(), 150.0)
            ]
        );
        assert_eq!(m.tyres[1].tir_overrides.len(), 1);
        // Physical parameters include them, and skip zeros.
        let all = sp.physical_parameters();
        assert!(all
            .iter()
            .any(|p| p.selector == "tyres.rl.tir.VERTICAL_DAMPING"));
        assert!(all.iter().all(|p| p.nominal != 0.0));
        assert!(all.iter().any(|p| p.selector == "bodies.engine.inertia[2]"));
    }
}
