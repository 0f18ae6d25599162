//! The XML tree: parsing (roxmltree, no DTDs, nesting bounded), `<include>` splicing with cycle
//! detection, and `<default>` / `$name` substitution. Reads the XML files; writes an `Elem` tree.

use super::*;

/// Deepest element nesting accepted (published scenes nest fewer than ten levels); deeper trees
/// are refused rather than recursed into.
pub const MAX_XML_DEPTH: u32 = 256;

/// One XML element with its origin, owned so that included files can be spliced in. Children are
/// shared (`Rc`): an id lookup or a ref hands out the element without copying its subtree.
#[derive(Clone, Debug)]
pub(super) struct Elem {
    pub(super) tag: String,
    pub(super) attrs: Vec<(String, String)>,
    pub(super) children: Vec<Rc<Elem>>,
    pub(super) file: Rc<str>,
    pub(super) line: u32,
}

impl Elem {
    pub(super) fn attr(&self, k: &str) -> Option<&str> {
        self.attrs
            .iter()
            .find(|(a, _)| a == k)
            .map(|(_, v)| v.as_str())
    }

    /// `file (line n) <tag type="t" name="n" id="i">` for messages.
    pub(super) fn at(&self) -> String {
        let mut s = format!("{} (line {}): <{}", self.file, self.line, self.tag);
        for k in ["type", "name", "id"] {
            if let Some(v) = self.attr(k) {
                s.push_str(&format!(" {k}=\"{v}\""));
            }
        }
        s.push('>');
        s
    }

    pub(super) fn err<T>(&self, msg: impl std::fmt::Display) -> Result<T> {
        Err(SceneError(format!("{}: {msg}", self.at())))
    }

    pub(super) fn required(&self, k: &str) -> Result<&str> {
        match self.attr(k) {
            Some(v) => Ok(v),
            None => self.err(format!("missing attribute '{k}'")),
        }
    }
}

pub(super) fn convert(
    node: roxmltree::Node,
    lines: &LineIndex,
    file: &Rc<str>,
    depth: u32,
) -> Result<Elem> {
    let line = lines.line(node.range().start);
    if depth > MAX_XML_DEPTH {
        return Err(SceneError(format!(
            "{file} (line {line}): <{}>: elements nest deeper than {MAX_XML_DEPTH} levels",
            node.tag_name().name()
        )));
    }
    let mut children = Vec::new();
    for c in node.children().filter(|c| c.is_element()) {
        children.push(Rc::new(convert(c, lines, file, depth + 1)?));
    }
    Ok(Elem {
        tag: node.tag_name().name().to_string(),
        attrs: node
            .attributes()
            .map(|a| (a.name().to_string(), a.value().to_string()))
            .collect(),
        children,
        file: file.clone(),
        line,
    })
}

/// Parses `path` and splices `<include>`d files into it (relative to the including file);
/// records every file read in `inputs`. `stack` holds the files whose includes are being read.
pub(super) fn read_tree(path: &Path, stack: &[PathBuf], inputs: &mut Vec<PathBuf>) -> Result<Elem> {
    let depth = stack.len();
    let name: Rc<str> = path.display().to_string().into();
    inputs.push(path.to_path_buf());
    if path.exists() && !path.is_file() {
        return Err(SceneError(format!(
            "{name}: not a regular file (a folder, device or pipe)"
        )));
    }
    let text = std::fs::read_to_string(path)
        .map_err(|e| SceneError(format!("{name}: cannot read the scene file: {e}")))?;
    let options = roxmltree::ParsingOptions {
        allow_dtd: false,
        nodes_limit: 1 << 24,
        ..Default::default()
    };
    let doc = roxmltree::Document::parse_with_options(&text, options)
        .map_err(|e| SceneError(format!("{name}: malformed XML: {e}")))?;
    let mut root = convert(doc.root_element(), &LineIndex::new(&text), &name, 0)?;
    if root.tag != "scene" {
        return root.err("the root element must be <scene>");
    }
    match root.attr("version") {
        Some(v) if v.starts_with("3.") => {}
        Some(v) => {
            return root.err(format!(
                "version \"{v}\" is not supported: wavepath reads Mitsuba 3 (version 3.x) scenes"
            ))
        }
        None => {
            return root.err("missing attribute 'version' (Mitsuba 3 scenes say version=\"3.x\")")
        }
    }
    let base = path.parent().unwrap_or(Path::new("."));
    let mut children = Vec::with_capacity(root.children.len());
    for c in std::mem::take(&mut root.children) {
        if c.tag == "include" {
            if depth >= 16 {
                return c.err("includes nest deeper than 16 (a cycle?)");
            }
            let f = c.required("filename")?;
            let target = base.join(f);
            if stack
                .iter()
                .chain([&path.to_path_buf()])
                .any(|p| same_file(p, &target))
            {
                return c.err(format!(
                    "'{f}' is already being read: the includes form a cycle"
                ));
            }
            let mut inner = stack.to_vec();
            inner.push(path.to_path_buf());
            let inc = read_tree(&target, &inner, inputs)
                .map_err(|e| SceneError(format!("{}: {}", c.at(), e.0)))?;
            children.extend(inc.children);
        } else {
            children.push(c);
        }
    }
    root.children = children;
    Ok(root)
}

pub(super) fn same_file(a: &Path, b: &Path) -> bool {
    match (a.canonicalize(), b.canonicalize()) {
        (Ok(a), Ok(b)) => a == b,
        _ => a == b,
    }
}

/// `<default>` values by name, for `$name` substitution.
pub(super) struct Defaults {
    pub(super) values: HashMap<String, String>,
    pub(super) longest: usize,
}

impl Defaults {
    pub(super) fn new(params: &[(String, String)]) -> Defaults {
        Defaults {
            values: params.iter().cloned().collect(),
            longest: params.iter().map(|(k, _)| k.len()).max().unwrap_or(0),
        }
    }

    /// `text` with each `$name` replaced by the longest defined name that follows the `$` (one
    /// pass, so the work is linear in the text, whatever the number of defaults).
    pub(super) fn apply(&self, text: &str) -> String {
        let mut out = String::with_capacity(text.len());
        let mut rest = text;
        while let Some(i) = rest.find('$') {
            out.push_str(&rest[..i]);
            let after = &rest[i + 1..];
            let found = (1..=self.longest.min(after.len()))
                .rev()
                .filter(|&n| after.is_char_boundary(n))
                .find_map(|n| self.values.get(&after[..n]).map(|v| (n, v)));
            match found {
                Some((n, v)) => {
                    out.push_str(v);
                    rest = &after[n..];
                }
                None => {
                    out.push('$');
                    rest = after;
                }
            }
        }
        out.push_str(rest);
        out
    }
}

/// Replaces `$name` in every attribute by the `<default>` values (longest names first).
pub(super) fn substitute(e: &mut Elem, params: &Defaults) -> Result<()> {
    for (_, v) in e.attrs.iter_mut() {
        if v.contains('$') {
            *v = params.apply(v);
        }
    }
    if let Some((k, v)) = e.attrs.iter().find(|(_, v)| v.contains('$')) {
        return e.err(format!(
            "attribute {k}=\"{v}\" names a parameter that no <default> defines"
        ));
    }
    for c in &mut e.children {
        substitute(Rc::make_mut(c), params)?;
    }
    Ok(())
}
