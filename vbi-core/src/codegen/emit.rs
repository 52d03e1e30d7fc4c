//! Emitting Rust from the lowered DAG: the body of the `model!` macro.
//!
//! Every emitted function evaluates a set of roots of the DAG. Nodes are emitted in the graph's
//! deterministic topological order; a node used more than once becomes a `let` binding (computed
//! once: common-subexpression elimination over all the roots of the function together, so the
//! value, the gradient and the Hessian share their work), a node used once is inlined. The
//! printing follows the usual conventions for floating-point code: `x.powi(3)`, `x.sqrt()`,
//! `x.recip()`, `if a <= b { .. } else { .. }` for piecewise expressions, literal `f64`s and
//! fully qualified paths.

use std::collections::HashMap;

use proc_macro2::{Literal, TokenStream};
use quote::{format_ident, quote};

use crate::symbolic::graph::{Func, Graph, Node, NodeId, SymKind};

/// How symbols and pre-computed nodes are referred to inside an emitted function.
pub struct Scope<'a> {
    /// Tokens standing for a node already available (hoisted slots, integral values).
    pub preset: &'a HashMap<NodeId, TokenStream>,
    /// Sums and products to emit as `preset-slot op remaining operands` (see
    /// [`crate::lower::Lowered::split`]).
    pub split: Option<&'a HashMap<NodeId, (usize, Vec<NodeId>)>>,
    /// Name of the integration variable where it may appear (`tau`).
    pub tau: Option<&'a str>,
}

fn lit(c: f64) -> TokenStream {
    if c < 0.0 {
        let l = Literal::f64_unsuffixed(-c);
        quote!((-#l))
    } else if c.is_finite() {
        let l = Literal::f64_unsuffixed(c);
        quote!(#l)
    } else if c.is_nan() {
        quote!(::core::f64::NAN)
    } else {
        quote!(::core::f64::INFINITY)
    }
}

/// Emits `let` bindings and one expression per root; returns `(bindings, root expressions)`.
pub fn emit(
    g: &Graph,
    roots: &[NodeId],
    scope: &Scope<'_>,
) -> Result<(Vec<(String, TokenStream)>, Vec<TokenStream>), String> {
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
            None => match counterpart(g, n) {
                // computed from its counterpart: `x^-k = 1/x^k`, `c*X = c*(X)`
                Some(c) => vec![c],
                None => g.children(n),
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
    let mut names: HashMap<NodeId, TokenStream> = scope.preset.clone();
    let mut lets = Vec::new();
    let mut counter = 0usize;
    let mut inline: HashMap<NodeId, TokenStream> = HashMap::new();
    // comparisons shared by several piecewise nodes are computed once, as `let cK = a <= b;`
    let mut cond_uses: HashMap<(NodeId, NodeId), usize> = HashMap::new();
    for &n in &order {
        if let Node::IfLe { a, b, .. } = g.node(n) {
            if !names.contains_key(&n) {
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
            if cond_uses.get(&(a, b)).copied().unwrap_or(0) > 1 {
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
                        let (at, bt) = (get(a)?, get(b)?);
                        let id = format_ident!("c{}", conds.len() + 1);
                        lets.push((id.to_string(), quote!(#at <= #bt)));
                        conds.insert((a, b), quote!(#id));
                        quote!(#id)
                    }
                };
                let (x, y) = (get(then)?, get(other)?);
                let e = quote!((if #cond { #x } else { #y }));
                if uses.get(&n).copied().unwrap_or(0) > 1 {
                    counter += 1;
                    let id = format_ident!("s{}", counter);
                    lets.push((id.to_string(), e));
                    names.insert(n, quote!(#id));
                } else {
                    inline.insert(n, e);
                }
                continue;
            }
        }
        let e = match scope.split.and_then(|s| s.get(&n)) {
            Some((k, var)) => split_expr(g, n, *k, var, &names, &inline)?,
            None => match counterpart(g, n) {
                Some(c) => {
                    let ct = names
                        .get(&c)
                        .or_else(|| inline.get(&c))
                        .cloned()
                        .ok_or("internal: counterpart not emitted")?;
                    match g.node(n) {
                        Node::Pow(..) => quote!(#ct.recip()),
                        Node::Mul(xs) => {
                            let mut k = g.as_const(xs[0]).unwrap_or(1.0);
                            if let Node::Mul(cs) = g.node(c) {
                                // the counterpart has a coefficient of its own (-c*X from c*X)
                                k /= g.as_const(cs[0]).unwrap_or(1.0);
                            }
                            if k == -1.0 {
                                quote!((-#ct))
                            } else {
                                let k = lit(k);
                                quote!((#k * #ct))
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
            names.insert(n, quote!(#id));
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
    Ok((lets, outs))
}

fn expr(
    g: &Graph,
    n: NodeId,
    names: &HashMap<NodeId, TokenStream>,
    inline: &HashMap<NodeId, TokenStream>,
    scope: &Scope<'_>,
) -> Result<TokenStream, String> {
    let get = |k: NodeId| -> Result<TokenStream, String> {
        names
            .get(&k)
            .or_else(|| inline.get(&k))
            .cloned()
            .ok_or_else(|| format!("internal: operand {k:?} used before it was emitted"))
    };
    Ok(match g.node(n) {
        Node::Const(b) => lit(f64::from_bits(*b)),
        Node::Sym(s) => {
            let sym = g.symbol(*s);
            match &sym.kind {
                SymKind::Param(i) => {
                    let i = Literal::usize_unsuffixed(*i);
                    quote!(p[#i])
                }
                SymKind::Const(_) if sym.name == "pi" => quote!(::core::f64::consts::PI),
                SymKind::Const(c) => lit(*c),
                SymKind::Input if sym.name == "x" => quote!(x),
                SymKind::Input => quote!(t),
                SymKind::Index => quote!(j),
                SymKind::Bound if scope.tau.is_some() => quote!(tau),
                SymKind::Bound => {
                    return Err(format!(
                        "integration variable '{}' outside its integral",
                        sym.name
                    ))
                }
                SymKind::IntegralValue(k) => {
                    let k = Literal::usize_unsuffixed(*k);
                    quote!(ints[#k])
                }
            }
        }
        Node::Add(xs) => {
            let mut it = xs.iter();
            let first = it.next().copied().ok_or("empty sum")?;
            let mut acc = get(first)?;
            for &x in it {
                let split = scope.split.is_some_and(|s| s.contains_key(&x));
                match neg_multiple(g, x, names).filter(|_| !split) {
                    Some(pos) => {
                        let p = mul_tokens(g, x, pos, names, inline, scope)?;
                        acc = quote!(#acc - #p);
                    }
                    None => {
                        let e = get(x)?;
                        acc = quote!(#acc + #e);
                    }
                }
            }
            quote!((#acc))
        }
        Node::Mul(_) => {
            let coef = match g.node(n) {
                Node::Mul(xs) => g.as_const(xs[0]).unwrap_or(1.0),
                _ => 1.0,
            };
            let (neg, body) = (
                coef < 0.0,
                mul_tokens(g, n, coef.abs(), names, inline, scope)?,
            );
            if neg {
                quote!((-#body))
            } else {
                body
            }
        }
        Node::Pow(b, e) => {
            let base = get(*b)?;
            match g.as_const(*e) {
                Some(c) if c == 0.5 => quote!(#base.sqrt()),
                Some(c) if c == -0.5 => quote!(#base.sqrt().recip()),
                Some(c) if c == -1.0 => quote!(#base.recip()),
                Some(c) if c.fract() == 0.0 && c.abs() <= 64.0 => {
                    let k = Literal::i32_unsuffixed(c as i32);
                    quote!(#base.powi(#k))
                }
                Some(c) => {
                    let k = lit(c);
                    quote!(#base.powf(#k))
                }
                None => {
                    let ex = get(*e)?;
                    quote!(#base.powf(#ex))
                }
            }
        }
        Node::Func(f, a) => {
            let a = get(*a)?;
            match f {
                Func::Sin => quote!(#a.sin()),
                Func::Cos => quote!(#a.cos()),
                Func::Exp => quote!(#a.exp()),
                Func::Ln => quote!(#a.ln()),
                Func::Road(n) => {
                    let n = u32::from(*n);
                    quote!(::vbi_core::road::derivative(road, #n, #a))
                }
            }
        }
        Node::IfLe { a, b, then, other } => {
            let (a, b, x, y) = (get(*a)?, get(*b)?, get(*then)?, get(*other)?);
            quote!((if #a <= #b { #x } else { #y }))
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
    names: &HashMap<NodeId, TokenStream>,
    inline: &HashMap<NodeId, TokenStream>,
) -> Result<TokenStream, String> {
    let k = Literal::usize_unsuffixed(k);
    let mut acc = quote!(c[#k]);
    for v in var {
        let e = names
            .get(v)
            .or_else(|| inline.get(v))
            .cloned()
            .ok_or_else(|| format!("internal: operand {v:?} used before it was emitted"))?;
        acc = if matches!(g.node(n), Node::Add(_)) {
            quote!(#acc + #e)
        } else {
            quote!(#acc * #e)
        };
    }
    Ok(quote!((#acc)))
}

/// A node this one is emitted from when both are in the graph: `x^k` for `x^-k` (`k != 1`),
/// and the product `X` for a numeric multiple `c*X`, so that neither is computed twice.
fn counterpart(g: &Graph, n: NodeId) -> Option<NodeId> {
    match g.node(n) {
        Node::Pow(b, e) => {
            let k = g.as_const(*e)?;
            if k >= 0.0 || k == -1.0 {
                return None;
            }
            let pos = g.find(&Node::Const(key(-k)))?;
            g.find(&Node::Pow(*b, pos))
        }
        Node::Mul(xs) if g.as_const(xs[0]).is_some() => {
            let rest = &xs[1..];
            let plain = if rest.len() == 1 {
                Some(rest[0])
            } else {
                g.find(&Node::Mul(rest.to_vec().into_boxed_slice()))
            };
            // -c*X from c*X when X alone is not in the graph
            let c = g.as_const(xs[0])?;
            plain.or_else(|| {
                if c >= 0.0 {
                    return None;
                }
                let pos = g.find(&Node::Const(key(-c)))?;
                let mut v = vec![pos];
                v.extend_from_slice(rest);
                g.find(&Node::Mul(v.into_boxed_slice()))
            })
        }
        _ => None,
    }
}

fn key(c: f64) -> u64 {
    if c == 0.0 {
        0.0f64.to_bits()
    } else {
        c.to_bits()
    }
}

/// `Some(|c|)` when the node is a product with a negative numeric coefficient `c`.
fn neg_multiple(g: &Graph, n: NodeId, names: &HashMap<NodeId, TokenStream>) -> Option<f64> {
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
    names: &HashMap<NodeId, TokenStream>,
    inline: &HashMap<NodeId, TokenStream>,
    scope: &Scope<'_>,
) -> Result<TokenStream, String> {
    if let Some(t) = names.get(&n) {
        return Ok(t.clone());
    }
    let Node::Mul(xs) = g.node(n) else {
        return expr(g, n, names, inline, scope);
    };
    let get = |k: NodeId| -> Result<TokenStream, String> {
        names
            .get(&k)
            .or_else(|| inline.get(&k))
            .cloned()
            .ok_or_else(|| format!("internal: operand {k:?} used before it was emitted"))
    };
    let mut num: Vec<TokenStream> = Vec::new();
    let mut den: Vec<TokenStream> = Vec::new();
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
                        let shared = counterpart(g, x)
                            .and_then(|p| names.get(&p).or_else(|| inline.get(&p)).cloned());
                        den.push(if let Some(pos) = shared {
                            pos
                        } else if c == -1.0 {
                            base
                        } else {
                            let k = Literal::i32_unsuffixed(-c as i32);
                            quote!(#base.powi(#k))
                        });
                        continue;
                    }
                }
            }
        }
        num.push(get(x)?);
    }
    let top = if num.is_empty() {
        quote!(1.0)
    } else {
        let first = &num[0];
        let rest = &num[1..];
        quote!(#first #(* #rest)*)
    };
    Ok(match den.len() {
        0 => quote!((#top)),
        1 => {
            let d = &den[0];
            quote!((#top / #d))
        }
        _ => {
            let first = &den[0];
            let rest = &den[1..];
            quote!((#top / (#first #(* #rest)*)))
        }
    })
}
