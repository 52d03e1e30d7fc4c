//! From a checked model file ([`crate::syntax::ast::Model`]) to the expression DAG, and from there
//! to the response's gradient and Hessian with respect to every parameter.

use std::collections::HashMap;

use super::diff::Differ;
use super::graph::{Func, Graph, NodeId, SymId, SymKind};
use crate::syntax::ast::{self, BinOp, Diagnostic, Diagnostics, Expr, Span};

/// The deepest response DAG the engine accepts (the parser limits one expression's nesting; a
/// chain of `let`s can nest deeper).
pub const MAX_DEPTH: u32 = 400;

/// A parameter of the model with its metadata from the model file.
#[derive(Clone, Debug, PartialEq)]
pub struct ParamInfo {
    /// The parameter's name.
    pub name: String,
    /// The mean value, in the parameter's unit.
    pub mean: f64,
    /// The unit from the model file, if any.
    pub unit: Option<String>,
    /// The spread (`cov` or `sd`) from the model file.
    pub spread: ast::Spread,
    /// The distribution (normal or lognormal) from the model file.
    pub dist: ast::DistKind,
    /// The parameter's trailing `# comment` in the model file, if any.
    pub doc: Option<String>,
    /// The parameter's symbol in the model's graph.
    pub sym: SymId,
}

impl ParamInfo {
    /// The standard deviation implied by the model file's spread.
    pub fn sd(&self) -> f64 {
        self.spread.sd(self.mean)
    }
}

/// A model as an expression DAG.
#[derive(Clone, Debug)]
pub struct ModelIr {
    /// The name from `model NAME`, or `model` if the file does not name it.
    pub name: String,
    /// The model file's name as given to the parser.
    pub file: String,
    /// The DAG holding the response, the `let`s, the `require`s and (after
    /// [`derive`](ModelIr::derive)) the derivatives.
    pub graph: Graph,
    /// The parameters, in file order (the order of gradient and Hessian entries).
    pub params: Vec<ParamInfo>,
    /// The `const` declarations: name and value, in file order.
    pub consts: Vec<(String, f64)>,
    /// Position along the span.
    pub x: SymId,
    /// Time.
    pub t: SymId,
    /// The mode index.
    pub j: SymId,
    /// The name of the chosen response (`response NAME = ...`; the first unless [`build_for`]
    /// chose another).
    pub response_name: String,
    /// The response's node in [`graph`](ModelIr::graph).
    pub response: NodeId,
    /// Named intermediate quantities, in file order, for printing.
    pub lets: Vec<(String, NodeId)>,
    /// Validity conditions (`require` statements).
    pub requires: Vec<RequireIr>,
    /// The responses built, in file order: a coupled model's every one; a closed-form model's
    /// up to the chosen one, [`response`](ModelIr::response) ([`build_for`]).
    pub responses: Vec<ResponseIr>,
    /// The `state` declarations of a coupled model, in file order (none: a closed-form model).
    pub states: Vec<StateIr>,
    /// The `equation` statements of a coupled model, in file order.
    pub equations: Vec<EquationIr>,
}

/// A `response NAME = EXPR` statement as a DAG node.
#[derive(Clone, Debug, PartialEq)]
pub struct ResponseIr {
    /// The response's name.
    pub name: String,
    /// Its node.
    pub node: NodeId,
    /// Where the statement's `response` keyword is written.
    pub span: Span,
}

/// A `state` declaration of a coupled model: one symbol per derivative level below the one its
/// equation gives (`ys, ys'` for `equation ys'' = ...`), each of kind [`SymKind::State`].
#[derive(Clone, Debug, PartialEq)]
pub struct StateIr {
    /// The state's name (`ys`, `q`).
    pub name: String,
    /// The mode index of a family (`q[j]`: one member per mode), `None` for a scalar state.
    pub index: Option<String>,
    /// The unit of the declaration, if any.
    pub unit: Option<String>,
    /// The symbols of levels `0..order`, `order` the number of primes of its equation's
    /// left-hand side.
    pub syms: Vec<SymId>,
}

impl StateIr {
    /// The state at derivative level `level` as written: `ys`, `ys'`, `q[j]''`.
    pub fn label(&self, level: usize) -> String {
        let base = match &self.index {
            Some(j) => format!("{}[{j}]", self.name),
            None => self.name.clone(),
        };
        format!("{base}{}", "'".repeat(level))
    }
}

/// An `equation` of a coupled model: the highest derivative of [`state`](EquationIr::state)
/// (level `states[state].syms.len()`) equals `rhs`.
#[derive(Clone, Debug, PartialEq)]
pub struct EquationIr {
    /// The state, by its position in [`ModelIr::states`].
    pub state: usize,
    /// The right-hand side.
    pub rhs: NodeId,
    /// Where the statement's `equation` keyword is written.
    pub span: Span,
}

impl ModelIr {
    /// Whether the model has states (a coupled model, integrated in time).
    pub fn is_coupled(&self) -> bool {
        !self.states.is_empty()
    }
}

/// A `require lhs op rhs` statement as DAG nodes.
#[derive(Clone, Debug, PartialEq)]
pub struct RequireIr {
    /// The left side of the comparison.
    pub lhs: NodeId,
    /// The comparison.
    pub op: ast::CmpOp,
    /// The right side of the comparison.
    pub rhs: NodeId,
    /// The condition as written in the model file, without the comment.
    pub text: String,
    /// The 1-based line of the `require` statement in the model file.
    pub line: u32,
}

/// The response and its derivatives with respect to every parameter, in parameter order.
#[derive(Clone, Debug)]
pub struct Derived {
    /// The response itself.
    pub value: NodeId,
    /// `dW/dp` for each parameter `p`, in parameter order.
    pub grad: Vec<NodeId>,
    /// Lower triangle, row by row: `(0,0), (1,0), (1,1), (2,0), ...`; see [`hess_index`].
    pub hess: Vec<NodeId>,
}

/// Position of Hessian entry `(a, b)` in the lower-triangle storage.
pub fn hess_index(a: usize, b: usize) -> usize {
    let (r, c) = if a >= b { (a, b) } else { (b, a) };
    r * (r + 1) / 2 + c
}

fn err(file: &str, span: Span, message: String) -> Diagnostics {
    Diagnostics(vec![Diagnostic {
        file: file.to_string(),
        span,
        message,
    }])
}

struct Builder<'a> {
    g: Graph,
    file: &'a str,
    names: HashMap<String, NodeId>,
    index_syms: HashMap<String, SymId>,
    bound: Vec<(String, SymId)>,
    /// The states of a coupled model (name, family index, symbol per level).
    states: Vec<StateIr>,
    /// The time, where `rdot(u)` outside an integral is the rate along `t` (coupled models).
    time: Option<SymId>,
    /// The time derivatives of a coupled model's states (`ys -> ys'`, `ys' ->` the equation's
    /// right-hand side), once its equations are built; `d(e, t)` differentiates through them.
    /// Empty for a closed-form model.
    rates: Option<Vec<(SymId, NodeId)>>,
}

pub use crate::syntax::check::MAX_DERIVATIVE_ORDER;

/// `(base, primes)` of a state reference `ys''`, `q[j]'`, `ys`.
fn primes(e: &Expr) -> (&Expr, usize) {
    match e {
        Expr::Prime(inner, _) => {
            let (b, n) = primes(inner);
            (b, n + 1)
        }
        other => (other, 0),
    }
}

impl Builder<'_> {
    fn expr(&mut self, e: &Expr) -> Result<NodeId, Diagnostics> {
        Ok(match e {
            Expr::Num(v, _) => self.g.constant(*v),
            Expr::Var(id) => {
                if let Some((_, s)) = self.bound.iter().rev().find(|(n, _)| *n == id.name) {
                    self.g.sym(*s)
                } else if self.states.iter().any(|s| s.name == id.name) {
                    self.state(e)?
                } else if let Some(&n) = self.names.get(&id.name) {
                    n
                } else {
                    return Err(err(
                        self.file,
                        id.span,
                        format!("unknown name '{}'", id.name),
                    ));
                }
            }
            Expr::Index { .. } | Expr::Prime(..) => self.state(e)?,
            Expr::Neg(a, _) => {
                let a = self.expr(a)?;
                self.g.neg(a)
            }
            Expr::Binary { op, lhs, rhs, .. } => {
                let a = self.expr(lhs)?;
                let b = self.expr(rhs)?;
                match op {
                    BinOp::Add => self.g.add2(a, b),
                    BinOp::Sub => self.g.sub(a, b),
                    BinOp::Mul => self.g.mul2(a, b),
                    BinOp::Div => self.g.div(a, b),
                    BinOp::Pow => self.g.pow(a, b),
                }
            }
            Expr::Call { func, args, span } => self.call(&func.name, args, *span)?,
        })
    }

    /// The symbol of a state reference (`ys`, `ys'`, `q[j]`, `q[j]'`).
    fn state(&mut self, e: &Expr) -> Result<NodeId, Diagnostics> {
        let (base, level) = primes(e);
        let (name, index) = match base {
            Expr::Var(id) => (id, None),
            Expr::Index { name, index, .. } => (name, Some(index)),
            _ => {
                return Err(err(
                    self.file,
                    e.span(),
                    "a prime (time derivative) applies to a state only".to_string(),
                ))
            }
        };
        let Some(st) = self.states.iter().find(|s| s.name == name.name) else {
            return Err(err(
                self.file,
                name.span,
                format!(
                    "'{}' is not a state: only a state (`state {}`) has time derivatives and \
                     members `{}[j]`",
                    name.name, name.name, name.name
                ),
            ));
        };
        match (&st.index, index) {
            (None, Some(i)) => {
                return Err(err(
                    self.file,
                    i.span,
                    format!(
                        "'{}' is a scalar state: write it without [{}]",
                        st.name, i.name
                    ),
                ))
            }
            (Some(j), None) => {
                return Err(err(
                    self.file,
                    name.span,
                    format!(
                        "'{}' is a family of states, one per mode: write {}[{j}]",
                        st.name, st.name
                    ),
                ))
            }
            (Some(j), Some(i)) if *j != i.name => {
                return Err(err(
                    self.file,
                    i.span,
                    format!(
                        "the members of '{}' are indexed by the mode index '{j}', not '{}'",
                        st.name, i.name
                    ),
                ))
            }
            _ => {}
        }
        match st.syms.get(level) {
            Some(&s) => Ok(self.g.sym(s)),
            None => Err(err(
                self.file,
                e.span(),
                format!(
                    "`{}` is not a state: its equation gives the highest derivative `{}`, and \
                     the states are {}",
                    st.label(level),
                    st.label(st.syms.len()),
                    (0..st.syms.len())
                        .map(|k| format!("`{}`", st.label(k)))
                        .collect::<Vec<_>>()
                        .join(", ")
                ),
            )),
        }
    }

    fn bound_name<'e>(&self, e: &'e Expr) -> Result<&'e ast::Ident, Diagnostics> {
        match e {
            Expr::Var(id) => Ok(id),
            other => Err(err(
                self.file,
                other.span(),
                "expected a variable name here".to_string(),
            )),
        }
    }

    fn call(&mut self, name: &str, args: &[Expr], span: Span) -> Result<NodeId, Diagnostics> {
        let arity = |n: usize| -> Result<(), Diagnostics> {
            if args.len() == n {
                Ok(())
            } else {
                Err(err(
                    self.file,
                    span,
                    format!("'{name}' takes {n} arguments, found {}", args.len()),
                ))
            }
        };
        match name {
            "sin" | "cos" | "exp" | "ln" | "sqrt" => {
                arity(1)?;
                let a = self.expr(&args[0])?;
                Ok(match name {
                    "sin" => self.g.func(Func::Sin, a),
                    "cos" => self.g.func(Func::Cos, a),
                    "exp" => self.g.func(Func::Exp, a),
                    "ln" => self.g.func(Func::Ln, a),
                    _ => self.g.sqrt(a),
                })
            }
            "min" | "max" => {
                arity(2)?;
                let a = self.expr(&args[0])?;
                let b = self.expr(&args[1])?;
                Ok(if name == "min" {
                    self.g.min(a, b)
                } else {
                    self.g.max(a, b)
                })
            }
            "sum" => {
                arity(2)?;
                let id = self.bound_name(&args[0])?;
                let Some(&s) = self.index_syms.get(&id.name) else {
                    return Err(err(
                        self.file,
                        id.span,
                        format!("'{}' is not declared with 'index'", id.name),
                    ));
                };
                let body = self.expr(&args[1])?;
                Ok(self.g.sum(s, body))
            }
            "integral" => {
                arity(4)?;
                let id = self.bound_name(&args[0])?.clone();
                let lo = self.expr(&args[1])?;
                let hi = self.expr(&args[2])?;
                let s = self.g.add_symbol(id.name.clone(), SymKind::Bound);
                self.bound.push((id.name, s));
                let body = self.expr(&args[3]);
                self.bound.pop();
                Ok(self.g.integral(s, lo, hi, body?))
            }
            "within" => {
                arity(3)?;
                let u = self.expr(&args[0])?;
                let lo = self.expr(&args[1])?;
                let hi = self.expr(&args[2])?;
                Ok(self.g.within(u, lo, hi))
            }
            "r" => {
                arity(1)?;
                let a = self.expr(&args[0])?;
                Ok(self.g.func(Func::Road(0), a))
            }
            "rdot" => {
                // rdot(u) = d/dtau r(u) = r'(u) du/dtau, tau the innermost integration variable
                arity(1)?;
                let var = self.bound.last().map(|&(_, tau)| tau).or(self.time);
                let Some(tau) = var else {
                    return Err(err(
                        self.file,
                        span,
                        "'rdot(u)' is the rate of change of r(u) along an integral's variable; \
                         use it inside integral(...)"
                            .into(),
                    ));
                };
                let a = self.expr(&args[0])?;
                let du = super::diff::Differ::new().diff(&mut self.g, a, tau);
                let slope = self.g.func(Func::Road(1), a);
                Ok(self.g.mul2(slope, du))
            }
            "d" => self.derivative(args, span),
            other => Err(err(
                self.file,
                span,
                format!("'{other}' is not supported by the symbolic engine yet"),
            )),
        }
    }

    /// `d(e, u)` or `d(e, u, n)`: the `n`-th derivative (1 by default, at most
    /// [`MAX_DERIVATIVE_ORDER`]) of `e` with respect to the input `u` (`x` or `t`), through sums,
    /// integrals (Leibniz) and piecewise nodes; in a coupled model with respect to `t` through
    /// the states (`d(q[j], t) = q[j]'`, `d(q[j]', t)` = the right-hand side of `q[j]''`).
    fn derivative(&mut self, args: &[Expr], span: Span) -> Result<NodeId, Diagnostics> {
        if !(2..=3).contains(&args.len()) {
            return Err(err(
                self.file,
                span,
                format!(
                    "'d' takes 2 or 3 arguments (d(e, x), d(e, t, 2)), found {}",
                    args.len()
                ),
            ));
        }
        let id = self.bound_name(&args[1])?;
        let input = match self.bound.iter().rev().find(|(n, _)| *n == id.name) {
            Some(_) => None,
            None => self
                .names
                .get(&id.name)
                .and_then(|&n| match self.g.node(n) {
                    crate::symbolic::graph::Node::Sym(s)
                        if matches!(self.g.symbol(*s).kind, SymKind::Input) =>
                    {
                        Some(*s)
                    }
                    _ => None,
                }),
        };
        let Some(wrt) = input else {
            return Err(err(
                self.file,
                id.span,
                format!(
                    "d(.., {}): a derivative is taken with respect to an input ('x' or 't'),                      and '{}' is not one",
                    id.name, id.name
                ),
            ));
        };
        let order = match args.get(2) {
            None => 1,
            Some(Expr::Num(v, _))
                if v.fract() == 0.0 && (1.0..=f64::from(MAX_DERIVATIVE_ORDER)).contains(v) =>
            {
                *v as u32
            }
            Some(other) => {
                return Err(err(
                    self.file,
                    other.span(),
                    format!(
                        "the order of 'd' must be a whole number from 1 to                          {MAX_DERIVATIVE_ORDER}"
                    ),
                ))
            }
        };
        let e = self.expr(&args[0])?;
        let rates = if Some(wrt) == self.time {
            let Some(rates) = self.rates.clone() else {
                return Err(err(
                    self.file,
                    span,
                    "d(.., t) of a model with states is taken in a 'response' only (it needs                      the equations)"
                        .into(),
                ));
            };
            rates
        } else {
            Vec::new()
        };
        let mut d = Differ::with_rates(rates);
        let mut n = e;
        for _ in 0..order {
            n = d.diff(&mut self.g, n, wrt);
        }
        Ok(n)
    }
}

impl Builder<'_> {
    /// A built response or equation: no division by a literal zero, not too deep.
    fn root_ok(&self, n: NodeId, span: Span, what: &str) -> Result<(), Diagnostics> {
        if self
            .g
            .topo(&[n])
            .iter()
            .any(|&m| self.g.as_const(m).is_some_and(f64::is_nan))
        {
            return Err(err(
                self.file,
                span,
                format!(
                    "{what} divides by a literal zero (an undefined constant such as 1/0 or 0^-1)"
                ),
            ));
        }
        let depth = self.g.depth(n);
        if depth > MAX_DEPTH {
            return Err(err(
                self.file,
                span,
                format!(
                    "{what} is nested {depth} levels deep through its definitions (at most \
                     {MAX_DEPTH}): the engine's recursive stages would need too much stack"
                ),
            ));
        }
        Ok(())
    }
}

/// The state an equation's left-hand side (`ys''`, `q[j]''`) names, checked against the states
/// built by [`states`].
fn equation_state(
    states: &[StateIr],
    eq: &ast::Equation,
    file: &str,
) -> Result<usize, Diagnostics> {
    let (base, level) = primes(&eq.lhs);
    let name = match base {
        Expr::Var(id) | Expr::Index { name: id, .. } => id,
        _ => {
            return Err(err(
                file,
                eq.lhs.span(),
                "an equation's left-hand side is a state's highest derivative, such as ys''".into(),
            ))
        }
    };
    match states.iter().position(|s| s.name == name.name) {
        Some(k) if states[k].syms.len() == level => Ok(k),
        _ => Err(err(
            file,
            eq.lhs.span(),
            format!(
                "the equation of '{}' is not that of a state's highest derivative",
                name.name
            ),
        )),
    }
}

/// The states of a coupled model, their levels from the equations' left-hand sides (`ys''`:
/// the states `ys`, `ys'`), in declaration order; one symbol per state and level.
fn states(g: &mut Graph, model: &ast::Model) -> Result<Vec<StateIr>, Diagnostics> {
    let file = model.file.as_str();
    let index = model.indices.first().map(|d| d.name.name.clone());
    let mut out: Vec<StateIr> = Vec::new();
    for (k, st) in model.states.iter().enumerate() {
        if let Some(i) = &st.index {
            if index.as_deref() != Some(i.name.as_str()) {
                return Err(err(
                    file,
                    i.span,
                    format!("'{}' is not the model's mode index", i.name),
                ));
            }
        }
        let mut eqs = model.equations.iter().filter(|e| {
            matches!(primes(&e.lhs).0, Expr::Var(id) | Expr::Index { name: id, .. } if id.name == st.name.name)
        });
        let Some(eq) = eqs.next() else {
            return Err(err(
                file,
                st.span,
                format!(
                    "state '{}' has no equation (say `equation {}'' = ...`)",
                    st.name.name, st.name.name
                ),
            ));
        };
        if let Some(second) = eqs.next() {
            return Err(err(
                file,
                second.span,
                format!("state '{}' has a second equation", st.name.name),
            ));
        }
        let (lhs, order) = primes(&eq.lhs);
        let ok = match (lhs, &st.index) {
            (Expr::Var(_), None) => true,
            (Expr::Index { index: i, .. }, Some(j)) => i.name == j.name,
            _ => false,
        };
        if order == 0 || !ok {
            return Err(err(
                file,
                eq.lhs.span(),
                format!(
                    "an equation's left-hand side is a derivative of the state as declared, \
                     such as {}{}''",
                    st.name.name,
                    st.index
                        .as_ref()
                        .map(|i| format!("[{}]", i.name))
                        .unwrap_or_default()
                ),
            ));
        }
        let mut ir = StateIr {
            name: st.name.name.clone(),
            index: st.index.as_ref().map(|i| i.name.clone()),
            unit: st.unit.clone(),
            syms: Vec::new(),
        };
        for level in 0..order {
            let s = g.add_symbol(
                ir.label(level),
                SymKind::State {
                    state: k,
                    level: level as u32,
                },
            );
            ir.syms.push(s);
        }
        out.push(ir);
    }
    if let Some(eq) = model.equations.iter().find(|e| {
        !matches!(primes(&e.lhs).0, Expr::Var(id) | Expr::Index { name: id, .. } if out.iter().any(|s| s.name == id.name))
    }) {
        return Err(err(
            file,
            eq.lhs.span(),
            "an equation's left-hand side must be the highest derivative of a declared state"
                .into(),
        ));
    }
    Ok(out)
}

/// Whether `e` calls the function `name`.
fn calls(e: &Expr, name: &str) -> bool {
    match e {
        Expr::Num(..) | Expr::Var(_) | Expr::Index { .. } => false,
        Expr::Neg(a, _) | Expr::Prime(a, _) => calls(a, name),
        Expr::Binary { lhs, rhs, .. } => calls(lhs, name) || calls(rhs, name),
        Expr::Call { func, args, .. } => func.name == name || args.iter().any(|a| calls(a, name)),
    }
}

/// Builds the DAG of a checked model. The model must declare inputs `x` and `t` and one index.
/// The response of a closed-form model is its first (see [`build_for`]).
pub fn build(model: &ast::Model) -> Result<ModelIr, Diagnostics> {
    build_for(model, None)
}

/// Builds the DAG of a checked model with the closed-form response `response` (by name; `None`:
/// the first) as [`ModelIr::response`]. A closed-form model's responses are built in file order
/// up to the chosen one (a later response may use an earlier one by name, say
/// `response V = d(W, t)`), so the graph of the first response is the same whatever the file
/// holds after it. A coupled model builds its responses up to the chosen one and at least up to
/// the last one not derived by `d(...)` (all are rows of its system, and a derived one's mode
/// sums would join the integrator's solve): `W` and `F_c` always, `V` only where chosen.
///
/// # Errors
///
/// The model's diagnostics, or a diagnostic at the first response if none is named `response`.
pub fn build_for(model: &ast::Model, response: Option<&str>) -> Result<ModelIr, Diagnostics> {
    let file = model.file.as_str();
    let mut b = Builder {
        g: Graph::new(),
        file,
        names: HashMap::new(),
        index_syms: HashMap::new(),
        bound: Vec::new(),
        states: Vec::new(),
        time: None,
        rates: model.states.is_empty().then(Vec::new),
    };
    let pi = b.g.add_symbol("pi", SymKind::Const(std::f64::consts::PI));
    let pi = b.g.sym(pi);
    b.names.insert("pi".into(), pi);
    let mut params = Vec::new();
    for (i, p) in model.params.iter().enumerate() {
        let s = b.g.add_symbol(p.name.name.clone(), SymKind::Param(i));
        let n = b.g.sym(s);
        b.names.insert(p.name.name.clone(), n);
        params.push(ParamInfo {
            name: p.name.name.clone(),
            mean: p.mean,
            unit: p.unit.clone(),
            spread: p.spread,
            dist: p.dist,
            doc: p.doc.clone(),
            sym: s,
        });
    }
    for c in &model.consts {
        let s = b.g.add_symbol(c.name.name.clone(), SymKind::Const(c.value));
        let n = b.g.sym(s);
        b.names.insert(c.name.name.clone(), n);
    }
    let mut input = |name: &str| -> Result<SymId, Diagnostics> {
        match model.inputs.iter().find(|d| d.name.name == name) {
            Some(d) => {
                let s = b.g.add_symbol(d.name.name.clone(), SymKind::Input);
                let n = b.g.sym(s);
                b.names.insert(d.name.name.clone(), n);
                Ok(s)
            }
            None => Err(err(
                file,
                Span {
                    line: 1,
                    col: 1,
                    len: 1,
                },
                format!("the model must declare 'input {name}'"),
            )),
        }
    };
    let x = input("x")?;
    let t = input("t")?;
    if let Some(extra) = model
        .inputs
        .iter()
        .find(|d| d.name.name != "x" && d.name.name != "t")
    {
        return Err(err(
            file,
            extra.span,
            format!(
                "input '{}': only the inputs 'x' (position) and 't' (time) are supported",
                extra.name.name
            ),
        ));
    }
    let j = match model.indices.as_slice() {
        [one] => {
            let s = b.g.add_symbol(one.name.name.clone(), SymKind::Index);
            let n = b.g.sym(s);
            b.names.insert(one.name.name.clone(), n);
            b.index_syms.insert(one.name.name.clone(), s);
            s
        }
        [] => {
            return Err(err(
                file,
                Span {
                    line: 1,
                    col: 1,
                    len: 1,
                },
                "the model must declare one 'index' (the mode number)".into(),
            ))
        }
        [_, second, ..] => {
            return Err(err(
                file,
                second.span,
                "only one 'index' (the mode number) is supported".into(),
            ))
        }
    };
    if !model.states.is_empty() {
        b.time = Some(t);
        b.states = states(&mut b.g, model)?;
    }
    let mut lets = Vec::new();
    for l in &model.lets {
        let n = b.expr(&l.value)?;
        b.names.insert(l.name.name.clone(), n);
        lets.push((l.name.name.clone(), n));
    }
    let Some(resp) = model.responses.first() else {
        return Err(err(
            file,
            Span {
                line: 1,
                col: 1,
                len: 1,
            },
            "the model has no 'response'".into(),
        ));
    };
    let mut equations = Vec::new();
    for eq in &model.equations {
        let state = equation_state(&b.states, eq, file)?;
        let rhs = b.expr(&eq.value)?;
        b.root_ok(rhs, eq.span, "the equation")?;
        equations.push(EquationIr {
            state,
            rhs,
            span: eq.span,
        });
    }
    if !model.states.is_empty() {
        let mut rates = Vec::new();
        for (k, st) in b.states.iter().enumerate() {
            for (level, &s) in st.syms.iter().enumerate() {
                let rate = match st.syms.get(level + 1) {
                    Some(&next) => b.g.sym(next),
                    None => match equations.iter().find(|e| e.state == k) {
                        Some(eq) => eq.rhs,
                        None => continue,
                    },
                };
                rates.push((s, rate));
            }
        }
        b.rates = Some(rates);
    }
    let chosen = match response {
        None => 0,
        Some(name) => match model.responses.iter().position(|r| r.name.name == name) {
            Some(k) => k,
            None => {
                let names: Vec<&str> = model
                    .responses
                    .iter()
                    .map(|r| r.name.name.as_str())
                    .collect();
                return Err(err(
                    file,
                    resp.span,
                    format!(
                        "the model has no response '{name}'; its responses: {}",
                        names.join(", ")
                    ),
                ));
            }
        },
    };
    // a coupled model: at least its responses up to the last that `d` does not derive (their
    // mode sums are columns of the system its integrator solves, so a derived response adds to
    // it only where chosen)
    let last = if model.states.is_empty() {
        chosen
    } else {
        let primary = model
            .responses
            .iter()
            .rposition(|r| !calls(&r.value, "d"))
            .unwrap_or(0);
        chosen.max(primary)
    };
    let mut responses = Vec::new();
    for r in &model.responses[..=last] {
        let node = b.expr(&r.value)?;
        b.root_ok(node, r.span, "the response")?;
        b.names.entry(r.name.name.clone()).or_insert(node);
        responses.push(ResponseIr {
            name: r.name.name.clone(),
            node,
            span: r.span,
        });
    }
    let response = responses[chosen].node;
    let response_name = responses[chosen].name.clone();
    let mut requires = Vec::new();
    for r in &model.requires {
        requires.push(RequireIr {
            lhs: b.expr(&r.lhs)?,
            op: r.op,
            rhs: b.expr(&r.rhs)?,
            text: r.text.clone(),
            line: r.span.line,
        });
    }
    Ok(ModelIr {
        name: model
            .name
            .as_ref()
            .map(|n| n.name.clone())
            .unwrap_or_else(|| "model".into()),
        file: model.file.clone(),
        graph: b.g,
        params,
        consts: model
            .consts
            .iter()
            .map(|c| (c.name.name.clone(), c.value))
            .collect(),
        x,
        t,
        j,
        response_name,
        response,
        lets,
        requires,
        responses,
        states: b.states,
        equations,
    })
}

impl ModelIr {
    /// The response's gradient and Hessian with respect to every parameter.
    pub fn derive(&mut self) -> Derived {
        let mut d = Differ::new();
        let g = &mut self.graph;
        let syms: Vec<SymId> = self.params.iter().map(|p| p.sym).collect();
        let grad: Vec<NodeId> = syms.iter().map(|&s| d.diff(g, self.response, s)).collect();
        let mut hess = Vec::with_capacity(syms.len() * (syms.len() + 1) / 2);
        for (a, &da) in grad.iter().enumerate() {
            for &sb in &syms[..=a] {
                hess.push(d.diff(g, da, sb));
            }
        }
        Derived {
            value: self.response,
            grad,
            hess,
        }
    }

    /// The position of the parameter named `name` in [`params`](ModelIr::params), if any.
    pub fn param_index(&self, name: &str) -> Option<usize> {
        self.params.iter().position(|p| p.name == name)
    }
}

/// Builds extra named expressions into an existing model's DAG, in order, and returns their
/// nodes (used by [`crate::audit`] to evaluate a paper's printed formulas next to the model).
///
/// The expressions may use the model's parameters, constants, inputs, index (inside
/// `sum(j, ...)`), `pi`, the model's response by its name (`W`), and the names of earlier
/// entries of `defs`. The model's own `let` definitions are deliberately not visible, so that
/// expressions written against the model do not silently reuse its definitions. `file` names the
/// file the expressions come from, for diagnostics. The model's existing nodes are unchanged.
///
/// # Errors
///
/// The first unknown name, unsupported function or misuse of `sum`/`integral`, with its place in
/// `file`.
pub fn build_exprs(
    ir: &mut ModelIr,
    defs: &[(String, ast::Expr)],
    file: &str,
) -> Result<Vec<NodeId>, Diagnostics> {
    let mut b = Builder {
        g: std::mem::take(&mut ir.graph),
        file,
        names: HashMap::new(),
        index_syms: HashMap::new(),
        bound: Vec::new(),
        states: std::mem::take(&mut ir.states),
        time: ir.is_coupled().then_some(ir.t),
        rates: None,
    };
    let symbols: Vec<(String, SymKind)> =
        b.g.symbols()
            .iter()
            .map(|s| (s.name.clone(), s.kind.clone()))
            .collect();
    for (i, (name, kind)) in symbols.into_iter().enumerate() {
        let s = SymId(i as u32);
        match kind {
            SymKind::Param(_) | SymKind::Const(_) | SymKind::Input => {
                let n = b.g.sym(s);
                b.names.insert(name, n);
            }
            SymKind::Index => {
                let n = b.g.sym(s);
                b.names.insert(name.clone(), n);
                b.index_syms.insert(name, s);
            }
            SymKind::Bound
            | SymKind::IntegralValue(_)
            | SymKind::State { .. }
            | SymKind::Column(_) => {}
        }
    }
    b.names.insert(ir.response_name.clone(), ir.response);
    let mut out = Vec::with_capacity(defs.len());
    let mut result = Ok(());
    for (name, e) in defs {
        match b.expr(e) {
            Ok(n) => {
                b.names.insert(name.clone(), n);
                out.push(n);
            }
            Err(d) => {
                result = Err(d);
                break;
            }
        }
    }
    ir.graph = b.g;
    ir.states = b.states;
    result.map(|()| out)
}
