//! Emitting Rust from the lowered DAG: the body of the `model!` macro.
//!
//! Every emitted function evaluates a set of roots of the DAG. Nodes are emitted in the graph's
//! deterministic topological order; a node used more than once becomes a `let` binding (computed
//! once: common-subexpression elimination over all the roots of the function together, so the
//! value, the gradient and the Hessian share their work), a node used once is inlined. The
//! printing follows the usual conventions for floating-point code: `x.powi(3)`, `x.sqrt()`,
//! `x.recip()`, `if a <= b { .. } else { .. }` for piecewise expressions, parameters and
//! constants by the names the caller binds ([`Scope::names`]), fully qualified paths otherwise,
//! and parentheses only where Rust's precedence needs them ([`Code`]), so that the parse tree is
//! the DAG's and the floating-point operations are the same, in the same order.

use std::collections::{BTreeSet, HashMap};

use proc_macro2::{Ident, Literal, TokenStream};
use quote::{format_ident, quote};

use crate::symbolic::graph::{Func, Graph, Node, NodeId, SymId, SymKind};

/// How tightly an emitted expression binds, loosest first (Rust's operator precedence, for the
/// operators the generator writes).
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum Prec {
    /// `if a <= b { x } else { y }`.
    If,
    /// `a <= b`.
    Cmp,
    /// `a + b`, `a - b`.
    Sum,
    /// `a * b`, `a / b`.
    Product,
    /// `-a`.
    Unary,
    /// Names, literals, indexing, calls and method calls.
    Atom,
}

/// An emitted expression with its precedence, so that operands are parenthesized only where
/// Rust's precedence needs it (the parse tree, hence the order of the floating-point
/// operations, is the DAG's).
#[derive(Clone, Debug)]
pub struct Code {
    tokens: TokenStream,
    prec: Prec,
    /// An unsuffixed float literal (a method receiver needs its type: `2.0_f64.sin()`).
    literal: bool,
}

impl Code {
    fn new(tokens: TokenStream, prec: Prec) -> Self {
        Code {
            tokens,
            prec,
            literal: false,
        }
    }

    fn atom(tokens: TokenStream) -> Self {
        Code::new(tokens, Prec::Atom)
    }

    /// The tokens where any expression may stand (the right-hand side of a `let` or `=`).
    pub fn tokens(&self) -> &TokenStream {
        &self.tokens
    }

    /// How tightly the expression binds.
    pub fn prec(&self) -> Prec {
        self.prec
    }

    /// The tokens as an operand that must bind at least as tightly as `min`.
    pub fn at(&self, min: Prec) -> TokenStream {
        let t = &self.tokens;
        if self.prec >= min {
            t.clone()
        } else {
            quote!((#t))
        }
    }

    /// The tokens as the receiver of a method call.
    fn receiver(&self) -> TokenStream {
        if self.literal {
            let typed: TokenStream = format!("{}_f64", self.tokens)
                .parse()
                .unwrap_or_else(|_| self.tokens.clone());
            return typed;
        }
        self.at(Prec::Atom)
    }

    /// `-self` (a double negation keeps its parentheses).
    fn neg(&self) -> Code {
        let t = if self.prec > Prec::Unary {
            self.tokens.clone()
        } else {
            let t = &self.tokens;
            quote!((#t))
        };
        Code::new(quote!(-#t), Prec::Unary)
    }
}

/// How symbols and pre-computed nodes are referred to inside an emitted function.
pub struct Scope<'a> {
    /// Tokens standing for a node already available (hoisted slots, integral values).
    pub preset: &'a HashMap<NodeId, TokenStream>,
    /// Sums and products to emit as `preset-slot op remaining operands` (see
    /// [`crate::lower::Lowered::split`]).
    pub split: Option<&'a HashMap<NodeId, (usize, Vec<NodeId>)>>,
    /// Name of the integration variable where it may appear (`tau`).
    pub tau: Option<&'a str>,
    /// Parameters and constants referred to by a local name (bound by the caller at the top of
    /// the function); the others are written `p[i]` and as literals.
    pub names: &'a HashMap<SymId, Ident>,
}

/// What [`emit`] produces for a function body.
pub struct Emitted {
    /// `let` bindings of shared subexpressions, in evaluation order.
    pub lets: Vec<(String, Code)>,
    /// One expression per root.
    pub outs: Vec<Code>,
    /// The symbols the code reads (parameters, constants, inputs, ...).
    pub symbols: BTreeSet<SymId>,
}

/// The first branch of a piecewise node: typed (`1.0_f64`) when both branches are literals
/// (`d/dt min(t, c)` is `if t <= c { 1.0 } else { 0.0 }`), so that a method call on the value
/// (`.powi(2)`) knows its type.
fn branch(x: &Code, y: &Code) -> TokenStream {
    if x.literal && y.literal {
        x.receiver()
    } else {
        x.tokens().clone()
    }
}

/// A number as a Rust expression: `9.81`, `-0.5`, `f64::NAN`.
pub fn literal(c: f64) -> TokenStream {
    lit(c).tokens
}

fn lit(c: f64) -> Code {
    if c.is_nan() {
        Code::atom(quote!(f64::NAN))
    } else if c == f64::INFINITY {
        Code::atom(quote!(f64::INFINITY))
    } else if c == f64::NEG_INFINITY {
        Code::atom(quote!(f64::NEG_INFINITY))
    } else if c < 0.0 {
        let l = Literal::f64_unsuffixed(-c);
        Code {
            tokens: quote!(-#l),
            prec: Prec::Unary,
            literal: true,
        }
    } else {
        let l = Literal::f64_unsuffixed(c);
        Code {
            tokens: quote!(#l),
            prec: Prec::Atom,
            literal: true,
        }
    }
}

/// Emits `let` bindings and one expression per root.
pub fn emit(g: &Graph, roots: &[NodeId], scope: &Scope<'_>) -> Result<Emitted, String> {
    // Count uses, stopping at preset nodes (their operands are not emitted).
    let mut order = Vec::new();
    let mut uses: HashMap<NodeId, usize> = HashMap::new();
    let mut seen: HashMap<NodeId, ()> = HashMap::new();
    let mut stack: Vec<(NodeId, bool)> = roots.iter().rev().map(|&r| (r, false)).collect();
    for &r in roots {
        *uses.entry(r).or_default() += 1;
    }
    while let Some((n, done)) = stack.pop() {
        if done {
            order.push(n);
            continue;
        }
        if seen.insert(n, ()).is_some() {
            continue;
        }
        stack.push((n, true));
        if scope.preset.contains_key(&n) {
            continue;
        }
        let kids = match scope.split.and_then(|s| s.get(&n)) {
            Some((_, var)) => var.clone(),
            None => match (g.as_within(n), g.counterpart(n)) {
                (Some((u, lo, hi)), _) => vec![u, lo, hi],
                // computed from its counterpart: `x^-k = 1/x^k`, `c*X = c*(X)`
                (None, Some(c)) => vec![c],
                (None, None) => g.children(n),
            },
        };
        for &k in kids.iter() {
            *uses.entry(k).or_default() += 1;
        }
        for &k in kids.iter().rev() {
            if !seen.contains_key(&k) {
                stack.push((k, false));
            }
        }
    }
    let symbols: BTreeSet<SymId> = order
        .iter()
        .filter(|n| !scope.preset.contains_key(n))
        .filter_map(|&n| match g.node(n) {
            Node::Sym(s) => Some(*s),
            _ => None,
        })
        .collect();
    let mut names: HashMap<NodeId, Code> = scope
        .preset
        .iter()
        .map(|(&n, t)| (n, Code::atom(t.clone())))
        .collect();
    let mut lets = Vec::new();
    let mut counter = 0usize;
    let mut inline: HashMap<NodeId, Code> = HashMap::new();
    // comparisons shared by several piecewise nodes are computed once, as `let cK = a <= b;`
    let mut cond_uses: HashMap<(NodeId, NodeId), usize> = HashMap::new();
    for &n in &order {
        if let Node::IfLe { a, b, .. } = g.node(n) {
            if !names.contains_key(&n) && g.as_within(n).is_none() {
                *cond_uses.entry((*a, *b)).or_default() += 1;
            }
        }
    }
    let mut conds: HashMap<(NodeId, NodeId), TokenStream> = HashMap::new();
    for &n in &order {
        if names.contains_key(&n) {
            continue;
        }
        if let Node::IfLe { a, b, then, other } = *g.node(n) {
            if g.as_within(n).is_none() && cond_uses.get(&(a, b)).copied().unwrap_or(0) > 1 {
                let get = |k: NodeId| {
                    names
                        .get(&k)
                        .or_else(|| inline.get(&k))
                        .cloned()
                        .ok_or_else(|| {
                            format!("internal: operand {k:?} used before it was emitted")
                        })
                };
                let cond = match conds.get(&(a, b)) {
                    Some(c) => c.clone(),
                    None => {
                        let (at, bt) = (get(a)?.at(Prec::Sum), get(b)?.at(Prec::Sum));
                        let id = format_ident!("c{}", conds.len() + 1);
                        lets.push((id.to_string(), Code::new(quote!(#at <= #bt), Prec::Cmp)));
                        conds.insert((a, b), quote!(#id));
                        quote!(#id)
                    }
                };
                let (x, y) = (get(then)?, get(other)?);
                let x = branch(&x, &y);
                let y = y.tokens();
                let e = Code::new(quote!(if #cond { #x } else { #y }), Prec::If);
                if uses.get(&n).copied().unwrap_or(0) > 1 {
                    counter += 1;
                    let id = format_ident!("s{}", counter);
                    lets.push((id.to_string(), e));
                    names.insert(n, Code::atom(quote!(#id)));
                } else {
                    inline.insert(n, e);
                }
                continue;
            }
        }
        let e = match scope.split.and_then(|s| s.get(&n)) {
            Some((k, var)) => split_expr(g, n, *k, var, &names, &inline)?,
            None => match g.counterpart(n) {
                Some(c) => {
                    let ct = names
                        .get(&c)
                        .or_else(|| inline.get(&c))
                        .cloned()
                        .ok_or("internal: counterpart not emitted")?;
                    match g.node(n) {
                        Node::Pow(..) => {
                            let r = ct.receiver();
                            Code::atom(quote!(#r.recip()))
                        }
                        Node::Mul(xs) => {
                            let mut k = g.as_const(xs[0]).unwrap_or(1.0);
                            if let Node::Mul(cs) = g.node(c) {
                                // the counterpart has a coefficient of its own (-c*X from c*X)
                                k /= g.as_const(cs[0]).unwrap_or(1.0);
                            }
                            if k == -1.0 {
                                ct.neg()
                            } else {
                                let k = lit(k).at(Prec::Product);
                                let ct = ct.at(Prec::Unary);
                                Code::new(quote!(#k * #ct), Prec::Product)
                            }
                        }
                        _ => expr(g, n, &names, &inline, scope)?,
                    }
                }
                None => expr(g, n, &names, &inline, scope)?,
            },
        };
        let leaf = matches!(g.node(n), Node::Const(_) | Node::Sym(_));
        if !leaf && uses.get(&n).copied().unwrap_or(0) > 1 {
            counter += 1;
            let id = format_ident!("s{}", counter);
            lets.push((id.to_string(), e));
            names.insert(n, Code::atom(quote!(#id)));
        } else {
            inline.insert(n, e);
        }
    }
    let outs = roots
        .iter()
        .map(|r| {
            names
                .get(r)
                .or_else(|| inline.get(r))
                .cloned()
                .ok_or_else(|| format!("internal: root {r:?} was not emitted"))
        })
        .collect::<Result<Vec<_>, _>>()?;
    Ok(Emitted {
        lets,
        outs,
        symbols,
    })
}

fn expr(
    g: &Graph,
    n: NodeId,
    names: &HashMap<NodeId, Code>,
    inline: &HashMap<NodeId, Code>,
    scope: &Scope<'_>,
) -> Result<Code, String> {
    let get = |k: NodeId| -> Result<Code, String> {
        names
            .get(&k)
            .or_else(|| inline.get(&k))
            .cloned()
            .ok_or_else(|| format!("internal: operand {k:?} used before it was emitted"))
    };
    if let Some((u, lo, hi)) = g.as_within(n) {
        let (u, lo, hi) = (
            get(u)?.at(Prec::Sum),
            get(lo)?.at(Prec::Sum),
            get(hi)?.at(Prec::Sum),
        );
        return Ok(Code::new(
            quote!(if #lo <= #u && #u <= #hi { 1.0 } else { 0.0 }),
            Prec::If,
        ));
    }
    Ok(match g.node(n) {
        Node::Const(b) => lit(f64::from_bits(*b)),
        Node::Sym(s) => {
            if let Some(id) = scope.names.get(s) {
                return Ok(Code::atom(quote!(#id)));
            }
            let sym = g.symbol(*s);
            match &sym.kind {
                SymKind::Param(i) => {
                    let i = Literal::usize_unsuffixed(*i);
                    Code::atom(quote!(p[#i]))
                }
                SymKind::Const(_) if sym.name == "pi" => {
                    Code::atom(quote!(::core::f64::consts::PI))
                }
                SymKind::Const(c) => lit(*c),
                SymKind::Input if sym.name == "x" => Code::atom(quote!(x)),
                SymKind::Input => Code::atom(quote!(t)),
                SymKind::Index => Code::atom(quote!(j)),
                SymKind::Bound if scope.tau.is_some() => Code::atom(quote!(tau)),
                SymKind::Bound => {
                    return Err(format!(
                        "integration variable '{}' outside its integral",
                        sym.name
                    ))
                }
                SymKind::IntegralValue(k) => {
                    let k = Literal::usize_unsuffixed(*k);
                    Code::atom(quote!(ints[#k]))
                }
                SymKind::State { .. } | SymKind::Column(_) => {
                    return Err(format!(
                        "'{}' (a state or a column of a coupled model) in a coefficient",
                        sym.name
                    ))
                }
            }
        }
        Node::Add(xs) => {
            let mut it = xs.iter();
            let first = it.next().copied().ok_or("empty sum")?;
            let mut acc = get(first)?.at(Prec::Sum);
            for &x in it {
                let split = scope.split.is_some_and(|s| s.contains_key(&x));
                match neg_multiple(g, x, names).filter(|_| !split) {
                    Some(pos) => {
                        let p = mul_tokens(g, x, pos, names, inline, scope)?.at(Prec::Product);
                        acc = quote!(#acc - #p);
                    }
                    None => {
                        let e = get(x)?.at(Prec::Product);
                        acc = quote!(#acc + #e);
                    }
                }
            }
            Code::new(acc, Prec::Sum)
        }
        Node::Mul(_) => {
            let coef = match g.node(n) {
                Node::Mul(xs) => g.as_const(xs[0]).unwrap_or(1.0),
                _ => 1.0,
            };
            let body = mul_tokens(g, n, coef.abs(), names, inline, scope)?;
            if coef < 0.0 {
                body.neg()
            } else {
                body
            }
        }
        Node::Pow(b, e) => {
            let base = get(*b)?.receiver();
            Code::atom(match g.as_const(*e) {
                Some(0.5) => quote!(#base.sqrt()),
                Some(-0.5) => quote!(#base.sqrt().recip()),
                Some(-1.0) => quote!(#base.recip()),
                Some(c) if c.fract() == 0.0 && c.abs() <= 64.0 => {
                    let k = Literal::i32_unsuffixed(c as i32);
                    quote!(#base.powi(#k))
                }
                Some(c) => {
                    let k = lit(c);
                    let k = k.tokens();
                    quote!(#base.powf(#k))
                }
                None => {
                    let ex = get(*e)?;
                    let ex = ex.tokens();
                    quote!(#base.powf(#ex))
                }
            })
        }
        Node::Func(f, a) => {
            let a = get(*a)?;
            Code::atom(match f {
                Func::Road(n) => {
                    let n = Literal::u32_unsuffixed(u32::from(*n));
                    let a = a.tokens();
                    quote!(::vbi_core::road::derivative(road, #n, #a))
                }
                f => {
                    let r = a.receiver();
                    let m = match f {
                        Func::Sin => quote!(sin),
                        Func::Cos => quote!(cos),
                        Func::Exp => quote!(exp),
                        _ => quote!(ln),
                    };
                    quote!(#r.#m())
                }
            })
        }
        Node::IfLe { a, b, then, other } => {
            let (a, b) = (get(*a)?.at(Prec::Sum), get(*b)?.at(Prec::Sum));
            let (x, y) = (get(*then)?, get(*other)?);
            // both branches literals (`d/dt min(t, c)`): the type of the value, which a method
            // call on it (`.powi(2)`) needs
            let x = branch(&x, &y);
            let y = y.tokens();
            Code::new(quote!(if #a <= #b { #x } else { #y }), Prec::If)
        }
        Node::Sum { .. } | Node::Integral { .. } => {
            return Err("internal: a sum or integral reached code generation".into())
        }
    })
}

/// `c[k] op v1 op v2 ...` for a split sum or product.
fn split_expr(
    g: &Graph,
    n: NodeId,
    k: usize,
    var: &[NodeId],
    names: &HashMap<NodeId, Code>,
    inline: &HashMap<NodeId, Code>,
) -> Result<Code, String> {
    let k = Literal::usize_unsuffixed(k);
    let mut acc = quote!(c[#k]);
    let sum = matches!(g.node(n), Node::Add(_));
    for v in var {
        let e = names
            .get(v)
            .or_else(|| inline.get(v))
            .ok_or_else(|| format!("internal: operand {v:?} used before it was emitted"))?;
        acc = if sum {
            let e = e.at(Prec::Product);
            quote!(#acc + #e)
        } else {
            let e = e.at(Prec::Unary);
            quote!(#acc * #e)
        };
    }
    let prec = match (var.is_empty(), sum) {
        (true, _) => Prec::Atom,
        (false, true) => Prec::Sum,
        (false, false) => Prec::Product,
    };
    Ok(Code::new(acc, prec))
}

/// `Some(|c|)` when the node is a product with a negative numeric coefficient `c`.
fn neg_multiple(g: &Graph, n: NodeId, names: &HashMap<NodeId, Code>) -> Option<f64> {
    if names.contains_key(&n) {
        return None;
    }
    match g.node(n) {
        Node::Mul(xs) => g.as_const(xs[0]).filter(|c| *c < 0.0).map(|c| -c),
        _ => None,
    }
}

/// A product with its numeric coefficient replaced by `coef`, with factors of negative
/// integer exponent written as a division: `2.0 * a * b / (c * d.powi(2))`.
fn mul_tokens(
    g: &Graph,
    n: NodeId,
    coef: f64,
    names: &HashMap<NodeId, Code>,
    inline: &HashMap<NodeId, Code>,
    scope: &Scope<'_>,
) -> Result<Code, String> {
    if let Some(t) = names.get(&n) {
        return Ok(t.clone());
    }
    let Node::Mul(xs) = g.node(n) else {
        return expr(g, n, names, inline, scope);
    };
    let get = |k: NodeId| -> Result<Code, String> {
        names
            .get(&k)
            .or_else(|| inline.get(&k))
            .cloned()
            .ok_or_else(|| format!("internal: operand {k:?} used before it was emitted"))
    };
    let mut num: Vec<Code> = Vec::new();
    let mut den: Vec<Code> = Vec::new();
    let has_const = g.as_const(xs[0]).is_some();
    if coef != 1.0 || (has_const && xs.len() == 1) {
        num.push(lit(coef));
    }
    for &x in xs.iter().skip(usize::from(has_const)) {
        if !names.contains_key(&x) {
            if let Node::Pow(b, e) = g.node(x) {
                if let Some(c) = g.as_const(*e) {
                    if c < 0.0 && c.fract() == 0.0 && c >= -64.0 {
                        let base = get(*b)?;
                        let shared = g
                            .counterpart(x)
                            .and_then(|p| names.get(&p).or_else(|| inline.get(&p)).cloned());
                        den.push(if let Some(pos) = shared {
                            pos
                        } else if c == -1.0 {
                            base
                        } else {
                            let k = Literal::i32_unsuffixed(-c as i32);
                            let base = base.receiver();
                            Code::atom(quote!(#base.powi(#k)))
                        });
                        continue;
                    }
                }
            }
        }
        num.push(get(x)?);
    }
    let top = chain(&num, Prec::Product).unwrap_or_else(|| lit(1.0));
    Ok(match den.len() {
        0 => top,
        n => {
            let top = top.at(Prec::Product);
            let d = chain(&den, Prec::Product).ok_or("internal: empty denominator")?;
            // a product of several denominators stays one operand: `a / (b * c)`
            let d = if n == 1 {
                d.at(Prec::Unary)
            } else {
                let d = d.tokens();
                quote!((#d))
            };
            Code::new(quote!(#top / #d), Prec::Product)
        }
    })
}

/// `a * b * c` (left to right) for the factors, or the single factor itself.
fn chain(factors: &[Code], prec: Prec) -> Option<Code> {
    let (first, rest) = factors.split_first()?;
    if rest.is_empty() {
        return Some(first.clone());
    }
    let mut acc = first.at(prec);
    for f in rest {
        let f = f.at(Prec::Unary);
        acc = quote!(#acc * #f);
    }
    Some(Code::new(acc, prec))
}
