//! Straight-line Rust from the expression graph: one `let` per operation,
//! parameter-only subexpressions moved to a table computed once (`derive`),
//! sine and cosine of each joint shared through one `libm::sincos`.

use std::collections::{BTreeMap, BTreeSet};
use std::fmt::Write;

use crate::expr::{Expr, Graph, Input, Op};
use crate::scalar::OpCount;

/// The derived-constant table shared by all functions of one arm.
pub struct Constants {
    /// Parameter-only nodes the functions read, in table order.
    pub nodes: Vec<Expr>,
    index: BTreeMap<Expr, usize>,
}

fn live_state(g: &Graph, outputs: &[Expr]) -> BTreeSet<Expr> {
    let mut live = BTreeSet::new();
    let mut stack: Vec<Expr> = outputs.iter().copied().filter(|e| g.is_state(*e)).collect();
    while let Some(e) = stack.pop() {
        if live.insert(e) {
            stack.extend(g.op(e).operands().filter(|a| g.is_state(*a)));
        }
    }
    live
}

fn is_const(g: &Graph, e: Expr) -> bool {
    matches!(g.op(e), Op::Const(_))
}

impl Constants {
    /// Collects the parameter-only, non-literal nodes read by state code or
    /// returned directly, over all `functions` (lists of outputs).
    pub fn collect(g: &Graph, functions: &[&[Expr]]) -> Constants {
        let mut set = BTreeSet::new();
        for outputs in functions {
            for e in live_state(g, outputs) {
                set.extend(g.op(e).operands().filter(|a| !g.is_state(*a) && !is_const(g, *a)));
            }
            set.extend(outputs.iter().filter(|e| !g.is_state(**e) && !is_const(g, **e)));
        }
        let nodes: Vec<Expr> = set.into_iter().collect();
        let index = nodes.iter().enumerate().map(|(i, e)| (*e, i)).collect();
        Constants { nodes, index }
    }

    /// Number of table entries.
    pub fn len(&self) -> usize {
        self.nodes.len()
    }

    /// Whether the table is empty.
    pub fn is_empty(&self) -> bool {
        self.nodes.is_empty()
    }
}

fn literal(v: f64) -> String {
    let s = format!("{v:?}");
    if v < 0.0 { format!("({s})") } else { s }
}

/// How a function refers to nodes.
struct Names<'a> {
    g: &'a Graph,
    k: &'a Constants,
    /// In `derive`: parameter-only nodes are locals and parameters `p[i]`.
    deriving: bool,
}

impl Names<'_> {
    fn name(&self, e: Expr) -> String {
        match self.g.op(e) {
            Op::Const(bits) => literal(f64::from_bits(bits)),
            Op::Param(p) if self.deriving => format!("p[{p}]"),
            Op::Input(Input::Theta(i)) => format!("q[{i}]"),
            Op::Input(Input::ThetaD(i)) => format!("qd[{i}]"),
            Op::Input(Input::ThetaDD(i)) => format!("qdd[{i}]"),
            Op::Input(Input::Tau(i)) => format!("tau[{i}]"),
            _ if !self.deriving && !self.g.is_state(e) => format!("k[{}]", self.k.index[&e]),
            _ => format!("t{}", e.0),
        }
    }
}

/// The statements computing `nodes` (ascending ids), with their count.
fn statements(names: &Names<'_>, nodes: &BTreeSet<Expr>, indent: &str) -> (String, OpCount) {
    let g = names.g;
    let mut out = String::new();
    let mut count = OpCount::default();
    let mut done = BTreeSet::new();
    let n = |e: Expr| names.name(e);
    for &e in nodes {
        if done.contains(&e) {
            continue;
        }
        let t = format!("t{}", e.0);
        let rhs = match g.op(e) {
            Op::Const(_) | Op::Param(_) => continue,
            Op::Input(Input::GravityIfOn(p)) => format!("if gravity {{ self.params[{p}] }} else {{ 0.0 }}"),
            Op::Input(_) => continue,
            Op::Add(a, b) => {
                count.add += 1;
                format!("{} + {}", n(a), n(b))
            }
            Op::Sub(a, b) => {
                count.add += 1;
                format!("{} - {}", n(a), n(b))
            }
            Op::Mul(a, b) => {
                count.mul += 1;
                format!("{} * {}", n(a), n(b))
            }
            Op::Div(a, b) => {
                count.div += 1;
                format!("{} / {}", n(a), n(b))
            }
            Op::Neg(a) => {
                count.neg += 1;
                format!("-{}", n(a))
            }
            Op::Sin(a) | Op::Cos(a) => {
                count.trig += 1;
                let sin = g.find(Op::Sin(a)).filter(|s| nodes.contains(s));
                let cos = g.find(Op::Cos(a)).filter(|c| nodes.contains(c));
                if let (Some(s), Some(c)) = (sin, cos) {
                    done.insert(s);
                    done.insert(c);
                    let _ = writeln!(out, "{indent}let (t{}, t{}) = libm::sincos({});", s.0, c.0, n(a));
                    continue;
                }
                let f = if matches!(g.op(e), Op::Sin(_)) {
                    "sin"
                } else {
                    "cos"
                };
                format!("libm::{f}({})", n(a))
            }
            Op::SqrtChecked(a) => {
                count.sqrt += 1;
                let _ = writeln!(
                    out,
                    "{indent}if !({} > 0.0) {{\n{indent}    return Err(DynamicsError::MassMatrixNotPositiveDefinite);\n{indent}}}",
                    n(a)
                );
                format!("libm::sqrt({})", n(a))
            }
        };
        let _ = writeln!(out, "{indent}let {t} = {rhs};");
    }
    (out, count)
}

/// A function body computing `outputs` from state inputs and `self.k`.
pub struct Body {
    /// The statements (8-space indent), without the final assembly.
    pub code: String,
    /// Names of the outputs, in order (`None` for a literal 0).
    pub outputs: Vec<Option<String>>,
    /// Operations executed per call.
    pub count: OpCount,
    /// Whether `k` is read (then the body starts with `let k = &self.k;`).
    pub reads_k: bool,
    /// Whether the gravity switch is read.
    pub reads_gravity: bool,
    /// Which inputs are read: θ, θ̇, θ̈, τ.
    pub reads: [bool; 4],
}

/// Emits the body of a runtime function.
pub fn body(g: &Graph, k: &Constants, outputs: &[Expr]) -> Body {
    let names = Names {
        g,
        k,
        deriving: false,
    };
    let live = live_state(g, outputs);
    let (mut code, count) = statements(&names, &live, "        ");
    let mut reads = [false; 4];
    let mut reads_k = outputs.iter().any(|e| !g.is_state(*e) && !is_const(g, *e));
    let mut reads_gravity = false;
    for &e in &live {
        for a in g.op(e).operands().chain(std::iter::once(e)) {
            match g.op(a) {
                Op::Input(Input::Theta(_)) => reads[0] = true,
                Op::Input(Input::ThetaD(_)) => reads[1] = true,
                Op::Input(Input::ThetaDD(_)) => reads[2] = true,
                Op::Input(Input::Tau(_)) => reads[3] = true,
                Op::Input(Input::GravityIfOn(_)) => reads_gravity = true,
                _ if !g.is_state(a) && !is_const(g, a) => reads_k = true,
                _ => {}
            }
        }
    }
    if reads_k {
        code.insert_str(0, "        let k = &self.k;\n");
    }
    let outputs = outputs
        .iter()
        .map(|&e| (g.op(e) != Op::Const(0)).then(|| names.name(e)))
        .collect();
    Body {
        code,
        outputs,
        count,
        reads_k,
        reads_gravity,
        reads,
    }
}

/// The body of `derive(p) -> [f64; K]`.
pub fn derive(g: &Graph, k: &Constants) -> String {
    let names = Names { g, k, deriving: true };
    let mut nodes = BTreeSet::new();
    let mut stack = k.nodes.clone();
    while let Some(e) = stack.pop() {
        if nodes.insert(e) {
            stack.extend(g.op(e).operands().filter(|a| !is_const(g, *a)));
        }
    }
    let (mut code, _) = statements(&names, &nodes, "    ");
    let _ = writeln!(code, "    let mut k = [0.0; DERIVED];");
    for (i, &e) in k.nodes.iter().enumerate() {
        let _ = writeln!(code, "    k[{i}] = {};", names.name(e));
    }
    code.push_str("    k\n");
    code
}
