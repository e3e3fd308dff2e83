//! A reader of Python pickle protocol 0 (the text protocol) for the attributes PyTables
//! writes with `pandas.DataFrame.to_hdf(format="table")`: `values_block_0_kind`,
//! `non_index_axes`, `info`, `index_cols`, ...
//!
//! ```text
//! (lp0
//! (VDLC_resnet50_wormJan1shuffle1_100000
//! p1
//! Vseg01
//! p2
//! Vx
//! p3
//! tp4
//! a(g1
//! ...
//! ```
//!
//! Only data is read: lists, tuples, dicts, text (`V` raw-unicode-escape, `S` quoted
//! bytes), integers, floats, booleans and `None`, plus the memo (`p`/`g`) and `0` (POP).
//! Every opcode that names or calls Python code (GLOBAL `c`, REDUCE `R`, BUILD `b`, INST
//! `i`, OBJ `o`, PERSID `P`, ...) is refused, as is every opcode of the binary protocols:
//! nothing is ever executed or imported. The input is untrusted: the memo, the nesting
//! depth and the size of the result are bounded (a memo entry may be fetched many times,
//! so a short pickle could otherwise describe an exponentially large value).

use std::collections::HashMap;

/// Deepest nesting of containers accepted (PyTables' attributes nest 4 deep at most).
pub const MAX_DEPTH: usize = 32;

/// A value read from a pickle.
#[derive(Debug, Clone, PartialEq)]
pub enum Value {
    /// A Python list.
    List(Vec<Value>),
    /// A Python tuple.
    Tuple(Vec<Value>),
    /// A Python dict, in insertion order (keys may repeat only if the pickle repeats them).
    Dict(Vec<(Value, Value)>),
    /// A `str` (or Python 2 `str`/bytes read as Latin-1).
    Str(String),
    /// An `int` that fits in 64 bits.
    Int(i64),
    /// A `float`.
    Float(f64),
    /// `True` or `False` (protocol 0 writes them as `I01` / `I00`).
    Bool(bool),
    /// `None`.
    None,
}

impl Value {
    /// The text of a `Str`.
    pub fn as_str(&self) -> Option<&str> {
        match self {
            Value::Str(s) => Some(s),
            _ => None,
        }
    }

    /// The items of a `List` or `Tuple`.
    pub fn items(&self) -> Option<&[Value]> {
        match self {
            Value::List(v) | Value::Tuple(v) => Some(v),
            _ => None,
        }
    }

    /// The value of a `Dict` under `key` (compared with `==`).
    pub fn get(&self, key: &Value) -> Option<&Value> {
        match self {
            Value::Dict(pairs) => pairs.iter().find(|(k, _)| k == key).map(|(_, v)| v),
            _ => None,
        }
    }
}

/// A node of the object graph as the pickle builds it. The memo shares nodes (Python
/// semantics: `g` fetches the same object, which may be appended to afterwards), so the
/// graph is built first and turned into a tree at STOP, with the depth and size bounds.
#[derive(Debug)]
enum Node {
    List(Vec<usize>),
    Tuple(Vec<usize>),
    Dict(Vec<(usize, usize)>),
    Leaf(Value),
}

/// An entry of the pickle machine's stack.
#[derive(Debug, Clone, Copy)]
enum Slot {
    Mark,
    Obj(usize),
}

/// The machine state.
struct Machine {
    nodes: Vec<Node>,
    stack: Vec<Slot>,
    memo: HashMap<u32, usize>,
    /// Open marks (`(`), i.e. the nesting depth being built.
    marks: usize,
    /// Bound on nodes, memo entries and the size of the result: the input length.
    limit: usize,
}

impl Machine {
    fn push_node(&mut self, node: Node) -> Result<(), String> {
        if self.nodes.len() >= self.limit {
            return Err("more objects than the input has bytes".into());
        }
        self.nodes.push(node);
        self.stack.push(Slot::Obj(self.nodes.len() - 1));
        Ok(())
    }

    fn pop_obj(&mut self, op: char) -> Result<usize, String> {
        match self.stack.pop() {
            Some(Slot::Obj(k)) => Ok(k),
            Some(Slot::Mark) => Err(format!("`{op}` found a mark where it expected a value")),
            None => Err(format!("`{op}` on an empty stack")),
        }
    }

    /// The objects above the topmost mark, removing them and the mark.
    fn pop_to_mark(&mut self, op: char) -> Result<Vec<usize>, String> {
        let at = self
            .stack
            .iter()
            .rposition(|s| matches!(s, Slot::Mark))
            .ok_or_else(|| format!("`{op}` without a preceding mark `(`"))?;
        let items = self
            .stack
            .split_off(at)
            .into_iter()
            .filter_map(|s| match s {
                Slot::Obj(k) => Some(k),
                Slot::Mark => None,
            })
            .collect();
        self.marks = self.marks.saturating_sub(1);
        Ok(items)
    }

    /// The node index of the value on top of the stack (for `a`, `s`, `p`).
    fn top(&self, op: char) -> Result<usize, String> {
        match self.stack.last() {
            Some(Slot::Obj(k)) => Ok(*k),
            _ => Err(format!("`{op}` expected a value on top of the stack")),
        }
    }

    /// Turns node `k` into a value, spending one unit of `budget` per value.
    fn build(&self, k: usize, depth: usize, budget: &mut usize) -> Result<Value, String> {
        if depth > MAX_DEPTH {
            return Err(format!(
                "nested deeper than {MAX_DEPTH} levels (or a cycle)"
            ));
        }
        *budget = budget
            .checked_sub(1)
            .ok_or("the value has more items than the input has bytes (memo reuse)")?;
        let node = self.nodes.get(k).ok_or("dangling object reference")?;
        let many = |ks: &[usize], budget: &mut usize| -> Result<Vec<Value>, String> {
            ks.iter()
                .map(|&c| self.build(c, depth + 1, budget))
                .collect()
        };
        Ok(match node {
            Node::List(ks) => Value::List(many(ks, budget)?),
            Node::Tuple(ks) => Value::Tuple(many(ks, budget)?),
            Node::Dict(kv) => Value::Dict(
                kv.iter()
                    .map(|&(a, b)| {
                        Ok((
                            self.build(a, depth + 1, budget)?,
                            self.build(b, depth + 1, budget)?,
                        ))
                    })
                    .collect::<Result<_, String>>()?,
            ),
            Node::Leaf(v) => v.clone(),
        })
    }
}

/// Reads a protocol-0 pickle. Errors say which opcode at which byte offset failed.
pub fn unpickle(input: &str) -> Result<Value, String> {
    let bytes = input.as_bytes();
    let mut m = Machine {
        nodes: Vec::new(),
        stack: Vec::new(),
        memo: HashMap::new(),
        marks: 0,
        limit: bytes.len(),
    };
    let mut pos = 0usize;
    while let Some(&op) = bytes.get(pos) {
        let at = pos;
        pos += 1;
        let op = char::from(op);
        let fail = |msg: String| format!("opcode `{}` at byte {at}: {msg}", op.escape_default());
        match op {
            '(' => m.mark().map_err(fail)?,
            'l' | 't' | 'd' => m.close_container(op).map_err(fail)?,
            ')' => m.push_node(Node::Tuple(Vec::new())).map_err(fail)?,
            'a' => m.append(op).map_err(fail)?,
            's' => m.set_item(op).map_err(fail)?,
            '0' => {
                m.stack
                    .pop()
                    .ok_or_else(|| fail("POP on an empty stack".into()))?;
            }
            'p' => {
                let a = text_arg(input, &mut pos, op, at)?;
                m.memo_put(op, a).map_err(fail)?;
            }
            'g' => {
                let a = text_arg(input, &mut pos, op, at)?;
                m.memo_get(a).map_err(fail)?;
            }
            'V' | 'S' | 'I' | 'L' | 'F' => {
                let a = text_arg(input, &mut pos, op, at)?;
                let v = scalar(op, a).map_err(fail)?;
                m.push_node(Node::Leaf(v)).map_err(fail)?;
            }
            'N' => m.push_node(Node::Leaf(Value::None)).map_err(fail)?,
            '.' => {
                let root = m.stop(op, bytes.get(pos..)).map_err(fail)?;
                let mut budget = m.limit;
                return m.build(root, 0, &mut budget);
            }
            'c' | 'i' | 'R' | 'b' | 'o' | 'P' | 'Q' | '\u{93}' | '\u{81}' | '\u{92}' => {
                return Err(fail(
                    "refused: the opcode imports or calls Python code; expected plain data".into(),
                ));
            }
            _ => {
                return Err(fail(
                    "not a protocol-0 data opcode this reader supports \
                     (lists, tuples, dicts, str, int, float, None)"
                        .into(),
                ));
            }
        }
    }
    Err("the pickle ends without STOP `.` (truncated?)".into())
}

/// The newline-terminated argument of text opcode `op` (at byte `at`) starting at `pos`,
/// which moves past the newline.
#[inline]
fn text_arg<'a>(input: &'a str, pos: &mut usize, op: char, at: usize) -> Result<&'a str, String> {
    let rest = input.get(*pos..).unwrap_or("");
    let end = rest
        .find('\n')
        .ok_or_else(|| format!("opcode `{op}` at byte {at}: argument has no newline"))?;
    let a = rest.get(..end).unwrap_or("");
    *pos += end + 1;
    Ok(a)
}

/// The value of a scalar opcode from its text argument: `V` raw-unicode-escape text, `S`
/// quoted bytes, `I` integer (or `01` / `00` for booleans), `L` long, `F` float.
#[inline]
fn scalar(op: char, a: &str) -> Result<Value, String> {
    Ok(match op {
        'V' => Value::Str(raw_unicode_escape(a)?),
        'S' => Value::Str(quoted_string(a)?),
        'I' => match a {
            "01" => Value::Bool(true),
            "00" => Value::Bool(false),
            _ => Value::Int(
                a.parse()
                    .map_err(|_| format!("`{}` is not a 64-bit integer", a.escape_default()))?,
            ),
        },
        'L' => {
            let digits = a.strip_suffix('L').unwrap_or(a);
            let v: i64 = digits
                .parse()
                .map_err(|_| format!("`{}` is not a 64-bit integer", a.escape_default()))?;
            Value::Int(v)
        }
        _ => Value::Float(
            a.parse()
                .map_err(|_| format!("`{}` is not a float", a.escape_default()))?,
        ),
    })
}

impl Machine {
    /// `(` MARK: opens a container, at most [`MAX_DEPTH`] deep.
    #[inline]
    fn mark(&mut self) -> Result<(), String> {
        if self.marks >= MAX_DEPTH {
            return Err(format!("nested deeper than {MAX_DEPTH} levels"));
        }
        self.marks += 1;
        self.stack.push(Slot::Mark);
        Ok(())
    }

    /// `l` LIST, `t` TUPLE, `d` DICT: the objects above the topmost mark become one
    /// container (a dict takes them as key/value pairs).
    #[inline]
    fn close_container(&mut self, op: char) -> Result<(), String> {
        let items = self.pop_to_mark(op)?;
        let node = match op {
            'l' => Node::List(items),
            't' => Node::Tuple(items),
            _ => {
                if items.len() % 2 != 0 {
                    return Err("a dict needs key/value pairs; found an odd count".into());
                }
                Node::Dict(
                    items
                        .chunks_exact(2)
                        .filter_map(|p| match p {
                            [k, v] => Some((*k, *v)),
                            _ => None,
                        })
                        .collect(),
                )
            }
        };
        self.push_node(node)
    }

    /// `a` APPEND: the value on top onto the list below it.
    #[inline]
    fn append(&mut self, op: char) -> Result<(), String> {
        let v = self.pop_obj(op)?;
        let list = self.top(op)?;
        match self.nodes.get_mut(list) {
            Some(Node::List(items)) => items.push(v),
            _ => return Err("APPEND onto something that is not a list".into()),
        }
        Ok(())
    }

    /// `s` SETITEM: the key and value on top into the dict below them.
    #[inline]
    fn set_item(&mut self, op: char) -> Result<(), String> {
        let v = self.pop_obj(op)?;
        let k = self.pop_obj(op)?;
        let dict = self.top(op)?;
        match self.nodes.get_mut(dict) {
            Some(Node::Dict(pairs)) => pairs.push((k, v)),
            _ => return Err("SETITEM onto something that is not a dict".into()),
        }
        Ok(())
    }

    /// `p` PUT: stores the value on top in the memo under key `a` (the memo no larger
    /// than the input).
    #[inline]
    fn memo_put(&mut self, op: char, a: &str) -> Result<(), String> {
        let key = memo_key(a)?;
        let top = self.top(op)?;
        if self.memo.len() >= self.limit {
            return Err("memo larger than the input".into());
        }
        self.memo.insert(key, top);
        Ok(())
    }

    /// `g` GET: pushes the memo's value under key `a`.
    #[inline]
    fn memo_get(&mut self, a: &str) -> Result<(), String> {
        let key = memo_key(a)?;
        let k = *self
            .memo
            .get(&key)
            .ok_or_else(|| format!("memo key {key} was never stored"))?;
        self.stack.push(Slot::Obj(k));
        Ok(())
    }

    /// `.` STOP: the node of the one value on the stack; only padding may follow (`rest`).
    fn stop(&mut self, op: char, rest: Option<&[u8]>) -> Result<usize, String> {
        let root = self.pop_obj(op)?;
        if !self.stack.is_empty() {
            return Err("STOP with more than one value on the stack".into());
        }
        // PyTables stores the pickle in a string attribute: padding may follow.
        if rest.is_some_and(|r| r.iter().any(|&b| b != 0 && b != b'\n')) {
            return Err("data after STOP".into());
        }
        Ok(root)
    }
}

/// A memo key (`p12`, `g12`): a decimal below 2^32.
fn memo_key(a: &str) -> Result<u32, String> {
    if a.is_empty() || !a.bytes().all(|b| b.is_ascii_digit()) {
        return Err(format!("memo key `{}` is not a number", a.escape_default()));
    }
    a.parse()
        .map_err(|_| format!("memo key `{a}` is too large"))
}

/// Decodes Python's `raw-unicode-escape`: `\uXXXX` and `\UXXXXXXXX` are code points,
/// everything else is itself (a backslash not followed by `u`/`U` included).
fn raw_unicode_escape(a: &str) -> Result<String, String> {
    let mut out = String::with_capacity(a.len());
    let mut chars = a.char_indices();
    while let Some((i, c)) = chars.next() {
        let width = match (c, a.get(i + 1..i + 2)) {
            ('\\', Some("u")) => 4,
            ('\\', Some("U")) => 8,
            _ => {
                out.push(c);
                continue;
            }
        };
        let hex = a.get(i + 2..i + 2 + width).ok_or("truncated \\u escape")?;
        let cp = u32::from_str_radix(hex, 16).map_err(|_| format!("bad escape \\u{hex}"))?;
        out.push(char::from_u32(cp).ok_or_else(|| format!("escape \\u{hex} is no character"))?);
        // Skip the `u` and the hex digits (all ASCII).
        for _ in 0..width + 1 {
            chars.next();
        }
    }
    Ok(out)
}

/// Decodes the argument of `S`: a Python 2 `repr` of a byte string, `'...'` or `"..."`,
/// with `\\ \' \" \n \r \t \xHH` escapes; bytes are read as Latin-1.
fn quoted_string(a: &str) -> Result<String, String> {
    let inner = ['\'', '"']
        .iter()
        .find_map(|&q| a.strip_prefix(q).and_then(|r| r.strip_suffix(q)))
        .filter(|_| a.len() >= 2)
        .ok_or("`S` argument is not a quoted string")?;
    let mut out = String::with_capacity(inner.len());
    let mut chars = inner.chars();
    while let Some(c) = chars.next() {
        if c != '\\' {
            out.push(c);
            continue;
        }
        match chars.next() {
            Some('\\') => out.push('\\'),
            Some('\'') => out.push('\''),
            Some('"') => out.push('"'),
            Some('n') => out.push('\n'),
            Some('r') => out.push('\r'),
            Some('t') => out.push('\t'),
            Some('x') => {
                let hex: String = chars.by_ref().take(2).collect();
                let b = u8::from_str_radix(&hex, 16).map_err(|_| format!("bad escape \\x{hex}"))?;
                out.push(char::from(b));
            }
            other => return Err(format!("unsupported escape `\\{}`", other.unwrap_or(' '))),
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn s(x: &str) -> Value {
        Value::Str(x.to_owned())
    }

    // Guards the layout PyTables writes: a list of tuples sharing memoised strings.
    #[test]
    fn list_of_tuples_with_memo() {
        let p = "(lp0\n(VDLC\np1\nVseg01\np2\nVx\np3\ntp4\na(g1\ng2\nVy\np5\ntp6\na.";
        let v = unpickle(p).expect("parse");
        assert_eq!(
            v,
            Value::List(vec![
                Value::Tuple(vec![s("DLC"), s("seg01"), s("x")]),
                Value::Tuple(vec![s("DLC"), s("seg01"), s("y")]),
            ])
        );
    }

    // Guards dicts, ints, booleans, None and escapes (the `info` attribute's shape).
    #[test]
    fn dict_and_scalars() {
        let p = "(dp0\nI1\n(dp1\nVnames\np2\n(lp3\nVa\\u00e9\\u005c\np4\nasVn\nNsVb\nI01\nsVf\nF1.5\nsVs\nS'q\\'x'\nss.";
        let v = unpickle(p).expect("parse");
        let inner = v.get(&Value::Int(1)).expect("key 1");
        assert_eq!(
            inner.get(&s("names")),
            Some(&Value::List(vec![s("a\u{e9}\\")]))
        );
        assert_eq!(inner.get(&s("n")), Some(&Value::None));
        assert_eq!(inner.get(&s("b")), Some(&Value::Bool(true)));
        assert_eq!(inner.get(&s("f")), Some(&Value::Float(1.5)));
        assert_eq!(inner.get(&s("s")), Some(&s("q'x")));
    }

    // Guards safety: code-calling opcodes are refused, never interpreted.
    #[test]
    fn global_and_reduce_refused() {
        let e = unpickle("cos\nsystem\n(Vls\ntR.").expect_err("GLOBAL");
        assert!(e.contains("refused"), "{e}");
        let e = unpickle("(Vx\ntR.").expect_err("REDUCE");
        assert!(e.contains("refused"), "{e}");
        assert!(unpickle("\u{80}\u{2}.").is_err());
    }

    // Guards truncation: every prefix of a valid pickle is an error, not a panic.
    #[test]
    fn truncated_input_errors() {
        let p = "(lp0\n(VDLC\np1\nVseg01\np2\nVx\np3\ntp4\na.";
        for n in 0..p.len() {
            assert!(unpickle(&p[..n]).is_err(), "prefix {n}");
        }
    }

    // Guards the bounds: nesting depth, a memo bomb and a self-containing list.
    #[test]
    fn depth_and_size_bounds() {
        let deep = format!("{}{}.", "(".repeat(40), "l".repeat(40));
        assert!(unpickle(&deep).expect_err("deep").contains("deeper"));
        let ok = format!("{}{}.", "(".repeat(10), "l".repeat(10));
        assert!(unpickle(&ok).is_ok());
        // Each level holds the previous one twice: 2^31 items from ~500 bytes.
        let mut bomb = String::from("VA\np0\n0");
        for k in 0..30 {
            bomb.push_str(&format!("(g{k}\ng{k}\ntp{}\n0", k + 1));
        }
        bomb.push_str("g30\n.");
        let e = unpickle(&bomb).expect_err("bomb");
        assert!(e.contains("more items than the input"), "{e}");
        // A list appended to itself is a cycle: stopped by the depth or size bound.
        let e = unpickle("(lp0\ng0\na.").expect_err("cycle");
        assert!(e.contains("deeper") || e.contains("more items"), "{e}");
        assert!(
            unpickle("g7\n.")
                .expect_err("memo")
                .contains("never stored")
        );
    }
}
