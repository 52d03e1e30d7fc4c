//! The expansion of `model!("path")`: a module with the parameter struct and metadata, the
//! integrand kernels, and an implementation of [`crate::lower::plan::Kernels`].
//!
//! The code is meant to be read (`vbi derive --rust` prints it): every function binds the
//! parameters it reads to their names from the model file (`let zeta = p[2];`), the model's
//! constants are module constants by name (`const g: f64 = 9.81;`), operands are parenthesized
//! only where precedence needs it, arguments a function does not read are named `_x`, and slot
//! functions with the same body for several derivative orders are emitted once. [`pretty`]
//! also names each output in a comment (`// dW/dE`). The arithmetic is the DAG's, operation for
//! operation, so the numbers are those of the interpreter's evaluation order.

use std::collections::{BTreeSet, HashMap, HashSet};

use proc_macro2::{Ident, Literal, TokenStream, TokenTree};
use quote::{format_ident, quote};

use super::emit::{emit, Code, Prec, Scope};
use crate::interp::engine::Engine;
use crate::lower::plan::{Kernels, OscKind, Plan};
use crate::symbolic::graph::{NodeId, SymId, SymKind};

/// Names the generated code uses for its own arguments, locals and items. A parameter or
/// constant of the model file with one of these names (or `sK`, `cK`, or a Rust keyword) is not
/// bound to its name but written `p[i]` (or as its value).
const RESERVED: &[&str] = &[
    "p", "x", "t", "tau", "j", "c", "l", "ints", "out", "road", "holds", "ok", "order", "f64",
    "core", "std", "vbi_core", "PI", "N_PARAMS", "N_HESS", "PLAN", "MODEL", "Model", "Params",
    "SOURCE",
];

/// The macro call [`pretty`] turns into a `//` comment (token streams carry no comments).
const COMMENT: &str = "vbi_comment";

/// What the functions of the module share.
pub(super) struct Cx<'e> {
    pub(super) e: &'e Engine,
    /// Parameters and constants referred to by their names from the model file.
    pub(super) names: HashMap<SymId, Ident>,
    /// Whether to name each output in a comment.
    comments: bool,
}

impl<'e> Cx<'e> {
    fn new(e: &'e Engine, comments: bool) -> Self {
        let syms = e.ir.graph.symbols();
        let mut count: HashMap<&str, usize> = HashMap::new();
        for s in syms {
            *count.entry(s.name.as_str()).or_default() += 1;
        }
        let temp = |n: &str| {
            let mut cs = n.chars();
            matches!(cs.next(), Some('s' | 'c')) && n.len() > 1 && cs.all(|c| c.is_ascii_digit())
        };
        let names = syms
            .iter()
            .enumerate()
            .filter(|(_, s)| matches!(s.kind, SymKind::Param(_) | SymKind::Const(_)))
            .filter(|(_, s)| count[s.name.as_str()] == 1)
            .filter_map(|(i, s)| {
                let id = SymId(i as u32);
                if s.name == "pi" {
                    // `use ::core::f64::consts::PI;`
                    return Some((id, format_ident!("PI")));
                }
                let ok = !RESERVED.contains(&s.name.as_str())
                    && !temp(&s.name)
                    && syn::parse_str::<syn::Ident>(&s.name).is_ok();
                ok.then(|| (id, format_ident!("{}", s.name)))
            })
            .collect();
        Cx { e, names, comments }
    }

    /// `vbi_comment!("text");` (a statement or an item) when comments are on.
    pub(super) fn comment(&self, text: &str) -> TokenStream {
        if !self.comments {
            return quote!();
        }
        let path = format_ident!("{}", COMMENT);
        quote!(#path!(#text);)
    }

    /// `let name = p[i];` for each parameter among `symbols` that has a name, in plan order.
    pub(super) fn param_bindings(&self, symbols: &BTreeSet<SymId>) -> TokenStream {
        let g = &self.e.ir.graph;
        let mut params: Vec<(usize, &Ident)> = symbols
            .iter()
            .filter_map(|s| match (&g.symbol(*s).kind, self.names.get(s)) {
                (SymKind::Param(i), Some(id)) => Some((*i, id)),
                _ => None,
            })
            .collect();
        params.sort();
        let ls = params.iter().map(|(i, id)| {
            let i = Literal::usize_unsuffixed(*i);
            quote!(let #id = p[#i];)
        });
        quote!(#(#ls)*)
    }

    /// The names of `[value, grad..., hess (lower triangle)...]`: `W`, `dW/dE`, `d2W/dE dI`.
    fn output_labels(&self) -> Vec<String> {
        let w = &self.e.ir.response_name;
        let ps: Vec<&str> = self.e.ir.params.iter().map(|p| p.name.as_str()).collect();
        let mut out = vec![w.clone()];
        out.extend(ps.iter().map(|p| format!("d{w}/d{p}")));
        for a in 0..ps.len() {
            for b in 0..=a {
                out.push(if a == b {
                    format!("d2{w}/d{}^2", ps[a])
                } else {
                    format!("d2{w}/d{} d{}", ps[a], ps[b])
                });
            }
        }
        out
    }
}

/// An emitted function body and the symbols it reads.
struct Body {
    tokens: TokenStream,
    symbols: BTreeSet<SymId>,
}

/// Where the roots of a body go.
enum Sink<'a> {
    /// `out[k] = ...;`, each output named by its label in a comment.
    Out(Option<&'a [String]>),
    /// The only root is the function's value.
    Value,
}

pub(super) fn lets(bindings: &[(String, Code)]) -> TokenStream {
    let ls = bindings.iter().map(|(name, e)| {
        let id = format_ident!("{}", name);
        let e = e.tokens();
        quote!(let #id = #e;)
    });
    quote!(#(#ls)*)
}

/// A function body evaluating `roots`.
fn body(
    cx: &Cx<'_>,
    roots: &[NodeId],
    preset: &HashMap<NodeId, TokenStream>,
    tau: bool,
    split: Option<&HashMap<NodeId, (usize, Vec<NodeId>)>>,
    sink: Sink<'_>,
) -> Result<Body, String> {
    let scope = Scope {
        preset,
        split,
        tau: tau.then_some("tau"),
        names: &cx.names,
    };
    let em = emit(&cx.e.ir.graph, roots, &scope)?;
    let params = cx.param_bindings(&em.symbols);
    let ls = lets(&em.lets);
    let tail = match sink {
        Sink::Value => {
            let v = em.outs.first().ok_or("internal: no value to return")?;
            v.tokens().clone()
        }
        Sink::Out(labels) => {
            let assigns = em.outs.iter().enumerate().map(|(k, o)| {
                let c = match labels.and_then(|l| l.get(k)) {
                    Some(text) => cx.comment(text),
                    None => quote!(),
                };
                let k = Literal::usize_unsuffixed(k);
                let o = o.tokens();
                quote!(#c out[#k] = #o;)
            });
            quote!(#(#assigns)*)
        }
    };
    Ok(Body {
        tokens: quote!(#params #ls #tail),
        symbols: em.symbols,
    })
}

/// The body of `check(p, x)`: whether each requirement holds, in file order, and the first
/// that does not.
fn check_body(cx: &Cx<'_>) -> Result<Body, String> {
    use crate::syntax::ast::CmpOp;
    let e = cx.e;
    if e.ir.requires.is_empty() {
        return Ok(Body {
            tokens: quote!(::core::option::Option::None),
            symbols: BTreeSet::new(),
        });
    }
    let roots: Vec<NodeId> = e.ir.requires.iter().flat_map(|r| [r.lhs, r.rhs]).collect();
    let empty = HashMap::new();
    let scope = Scope {
        preset: &empty,
        split: None,
        tau: None,
        names: &cx.names,
    };
    let em = emit(&e.ir.graph, &roots, &scope)?;
    let params = cx.param_bindings(&em.symbols);
    let ls = lets(&em.lets);
    let tests = e.ir.requires.iter().enumerate().map(|(k, r)| {
        let (a, b) = (
            em.outs[2 * k].at(Prec::Sum),
            em.outs[2 * k + 1].at(Prec::Sum),
        );
        match r.op {
            CmpOp::Lt => quote!(#a < #b),
            CmpOp::Le => quote!(#a <= #b),
            CmpOp::Gt => quote!(#a > #b),
            CmpOp::Ge => quote!(#a >= #b),
        }
    });
    Ok(Body {
        tokens: quote! {
            #params
            #ls
            let holds = [#(#tests),*];
            holds.iter().position(|ok| !ok)
        },
        symbols: em.symbols,
    })
}

/// Every identifier in a token stream.
fn idents(ts: &TokenStream, out: &mut HashSet<String>) {
    for tt in ts.clone() {
        match tt {
            TokenTree::Ident(i) => {
                out.insert(i.to_string());
            }
            TokenTree::Group(g) => idents(&g.stream(), out),
            _ => {}
        }
    }
}

/// `name: ty, ...` for a function of `body`, with the arguments it does not read named `_name`.
fn args(list: &[(&str, TokenStream)], body: &TokenStream) -> TokenStream {
    let mut used = HashSet::new();
    idents(body, &mut used);
    let args = list.iter().map(|(name, ty)| {
        let id = if used.contains(*name) {
            format_ident!("{}", name)
        } else {
            format_ident!("_{}", name)
        };
        quote!(#id: #ty)
    });
    quote!(#(#args),*)
}

/// One slot function per derivative order, or fewer when orders share a body: the functions
/// and, for each order, the name of the one computing it.
fn dedup(family: &str, bodies: [TokenStream; 3]) -> (Vec<(Ident, TokenStream)>, [Ident; 3]) {
    let keys: Vec<String> = bodies.iter().map(ToString::to_string).collect();
    let first: Vec<usize> = (0..3)
        .map(|o| keys.iter().position(|k| *k == keys[o]).unwrap_or(o))
        .collect();
    let single = first.iter().all(|&f| f == 0);
    let name = |o: usize| {
        if single {
            format_ident!("{}", family)
        } else {
            format_ident!("{}_{}", family, o)
        }
    };
    let fns = bodies
        .into_iter()
        .enumerate()
        .filter(|(o, _)| first[*o] == *o)
        .map(|(o, b)| (name(o), b))
        .collect();
    (fns, [name(first[0]), name(first[1]), name(first[2])])
}

/// The arms of a `match order` calling `call(f)` for each order's function `f` (one arm per
/// function; the one of order 2 is the catch-all), or the one call when all orders share it.
fn dispatch(names: &[Ident; 3], call: impl Fn(&Ident) -> TokenStream) -> (TokenStream, bool) {
    if names[0] == names[1] && names[1] == names[2] {
        return (call(&names[0]), false);
    }
    let mut arms = Vec::new();
    for o in 0..2 {
        if names[o] == names[2] || names[..o].contains(&names[o]) {
            continue;
        }
        let orders: Vec<TokenStream> = (o..2)
            .filter(|&k| names[k] == names[o])
            .map(order_variant)
            .collect();
        let c = call(&names[o]);
        arms.push(quote!(#(#orders)|* => #c,));
    }
    let last = call(&names[2]);
    (quote!(match order { #(#arms)* _ => #last, }), true)
}

/// `::vbi_core::Order::Value` (0), `Gradient` (1) or `Hessian` (2).
fn order_variant(o: usize) -> TokenStream {
    match o {
        0 => quote!(::vbi_core::Order::Value),
        1 => quote!(::vbi_core::Order::Gradient),
        _ => quote!(::vbi_core::Order::Hessian),
    }
}

/// A doc comment's text as `#[doc]` lines of at most 90 characters.
fn doc_lines(text: &str) -> Vec<String> {
    let mut lines: Vec<String> = Vec::new();
    for word in text.split_whitespace() {
        match lines.last_mut() {
            Some(l) if l.len() + 1 + word.len() <= 90 => {
                l.push(' ');
                l.push_str(word);
            }
            _ => lines.push(format!(" {word}")),
        }
    }
    lines
}

/// "for derivative order 1 (value and gradient)", "for every derivative order", ...
fn orders_phrase(orders: &[usize]) -> String {
    let of = |o: usize| match o {
        0 => "0 (the value)",
        1 => "1 (value and gradient)",
        _ => "2 (value, gradient and Hessian)",
    };
    match orders {
        [_, _, _] => "for every derivative order".into(),
        [o] => format!("for derivative order {}", of(*o)),
        os => {
            let list: Vec<String> = os.iter().map(|o| o.to_string()).collect();
            format!("for derivative orders {}", list.join(" and "))
        }
    }
}

/// An argument of a slot function: its name there, the expression of the [`Kernels`] method
/// that passes it (`m.p` for a field of the mode's [`ModeContext`], `t`, `c`, ...), and its type.
///
/// [`ModeContext`]: crate::lower::plan::ModeContext
///
/// [`Kernels`]: crate::lower::plan::Kernels
pub(super) type ArgSpec = (&'static str, &'static str, TokenStream);

/// The slot functions of one kind (`coefficients`, `limits`, `outer`) and the body and
/// arguments of the [`crate::lower::plan::Kernels`] method dispatching to them.
pub(super) struct Family {
    pub(super) items: TokenStream,
    /// `order: Order, m: &ModeContext<'_>, ...` (`_order`, `_m` where unused).
    pub(super) params: TokenStream,
    pub(super) call: TokenStream,
}

/// Each slot function takes only the arguments its body reads, in the order of the
/// [`crate::lower::plan::Kernels`] method; `doc` gives its doc lines for the orders it serves.
pub(super) fn family(
    cx: &Cx<'_>,
    kind: &str,
    bodies: [TokenStream; 3],
    spec: &[ArgSpec],
    method: &[(&'static str, TokenStream)],
    doc: impl Fn(&str) -> String,
) -> Family {
    let (fns, names) = dedup(kind, bodies);
    let mut used_by_method: HashSet<&str> = HashSet::new();
    let mut calls: HashMap<String, TokenStream> = HashMap::new();
    let mut items = Vec::new();
    for (f, b) in &fns {
        let mut ids = HashSet::new();
        idents(b, &mut ids);
        let used: Vec<&ArgSpec> = spec.iter().filter(|a| ids.contains(a.0)).collect();
        used_by_method.extend(used.iter().map(|a| a.1.split('.').next().unwrap_or(a.1)));
        let sig = used.iter().map(|(n, _, ty)| {
            let n = format_ident!("{}", n);
            quote!(#n: #ty)
        });
        let passed = used.iter().map(|(_, m, _)| {
            let path = m.split('.').map(|part| format_ident!("{}", part));
            quote!(#(#path).*)
        });
        calls.insert(f.to_string(), quote!(#f(#(#passed),*)));
        let orders: Vec<usize> = (0..3).filter(|&o| names[o] == *f).collect();
        let docs = doc_lines(&doc(&orders_phrase(&orders)));
        // the arguments of a `Kernels` method: up to nine, more than clippy's limit of seven
        let allow = if used.len() > 7 {
            let why = cx.comment("the arguments of its Kernels method");
            quote!(#why #[allow(clippy::too_many_arguments)])
        } else {
            quote!()
        };
        items.push(quote!(#(#[doc = #docs])* #allow pub fn #f(#(#sig),*) { #b }));
    }
    let (call, matched) = dispatch(&names, |f| calls[&f.to_string()].clone());
    let order = if matched {
        quote!(order)
    } else {
        quote!(_order)
    };
    let params = method.iter().map(|(m, ty)| {
        let id = if used_by_method.contains(m) {
            format_ident!("{}", m)
        } else {
            format_ident!("_{}", m)
        };
        quote!(#id: #ty)
    });
    Family {
        items: quote!(#(#items)*),
        params: quote!(#order: ::vbi_core::Order, #(#params),*),
        call,
    }
}

fn plan_tokens(plan: &Plan) -> TokenStream {
    let params = plan.params.iter().map(|p| {
        let (name, mean, sd, unit, doc) = (
            p.name.as_ref(),
            Literal::f64_unsuffixed(p.mean.abs()),
            Literal::f64_unsuffixed(p.sd),
            p.unit.as_ref(),
            p.doc.as_ref(),
        );
        let mean = if p.mean < 0.0 {
            quote!(-#mean)
        } else {
            quote!(#mean)
        };
        let dist = match p.dist {
            crate::stats::DistKind::Normal => quote!(::vbi_core::stats::DistKind::Normal),
            crate::stats::DistKind::LogNormal => quote!(::vbi_core::stats::DistKind::LogNormal),
        };
        quote!(::vbi_core::ParamMeta {
            name: ::std::borrow::Cow::Borrowed(#name),
            mean: #mean,
            sd: #sd,
            dist: #dist,
            unit: ::std::borrow::Cow::Borrowed(#unit),
            doc: ::std::borrow::Cow::Borrowed(#doc),
        })
    });
    let integrals = plan.integrals.iter().map(|i| {
        let terms = i.terms.iter().map(|t| {
            let osc = t.osc.iter().map(|o| {
                let kind = match o.kind {
                    OscKind::Exp => quote!(::vbi_core::OscKind::Exp),
                    OscKind::Cos => quote!(::vbi_core::OscKind::Cos),
                    OscKind::Sin => quote!(::vbi_core::OscKind::Sin),
                    OscKind::Road(n) => quote!(::vbi_core::OscKind::Road(#n)),
                };
                let (a, b, c) = (o.rate_t, o.rate_tau, o.phase);
                quote!(::vbi_core::OscPlan { kind: #kind, rate_t: #a, rate_tau: #b, phase: #c })
            });
            let (coef, tp, taup) = (t.coef, t.t_pow, t.tau_pow);
            quote!(::vbi_core::TermPlan {
                coef: #coef, t_pow: #tp, tau_pow: #taup,
                osc: ::std::borrow::Cow::Borrowed(&[#(#osc),*]),
            })
        });
        let (lo, hi) = (i.lo, i.hi);
        quote!(::vbi_core::IntegralPlan {
            lo: #lo, hi: #hi,
            terms: ::std::borrow::Cow::Borrowed(&[#(#terms),*]),
        })
    });
    let name = plan.name.as_ref();
    let file = plan.file.as_ref();
    let requires = plan.requires.iter().map(|r| {
        let (text, line) = (r.text.as_ref(), r.line);
        quote!(::vbi_core::Requirement { text: ::std::borrow::Cow::Borrowed(#text), line: #line })
    });
    let arr = |a: [usize; 3]| {
        let [x, y, z] = a.map(Literal::usize_unsuffixed);
        quote!([#x, #y, #z])
    };
    let (ni, nc, nl) = (arr(plan.n_integrals), arr(plan.n_coefs), arr(plan.n_limits));
    let uses_road = plan.uses_road;
    let constants = plan.constants.iter().map(|(n, v)| {
        let sign = (*v < 0.0).then(|| quote!(-));
        let (n, v) = (n.as_ref(), Literal::f64_unsuffixed(v.abs()));
        quote!((::std::borrow::Cow::Borrowed(#n), #sign #v))
    });
    quote!(::vbi_core::Plan {
        name: ::std::borrow::Cow::Borrowed(#name),
        params: ::std::borrow::Cow::Borrowed(&[#(#params),*]),
        file: ::std::borrow::Cow::Borrowed(#file),
        constants: ::std::borrow::Cow::Borrowed(&[#(#constants),*]),
        requires: ::std::borrow::Cow::Borrowed(&[#(#requires),*]),
        integrals: ::std::borrow::Cow::Borrowed(&[#(#integrals),*]),
        n_integrals: #ni,
        n_coefs: #nc,
        n_limits: #nl,
        uses_road: #uses_road,
    })
}

/// Whether rustc's `non_snake_case` lint accepts the name.
fn is_snake_case(name: &str) -> bool {
    let mut underscore_ok = true;
    name.trim_matches('_').chars().all(|c| match c {
        '_' if !underscore_ok => false,
        '_' => {
            underscore_ok = false;
            true
        }
        c => {
            underscore_ok = true;
            !c.is_uppercase()
        }
    })
}

/// `#![allow(...)]` for the model file's names that do not follow Rust's case conventions
/// (parameters such as `E` or `C_t`, constants such as `g`), and the reason, naming them.
fn case_allow(cx: &Cx<'_>, consts: &[(&str, f64)]) -> Option<(TokenStream, String)> {
    let params: Vec<&str> =
        cx.e.ir
            .params
            .iter()
            .map(|p| p.name.as_str())
            .filter(|n| !is_snake_case(n))
            .collect();
    let lower: Vec<&str> = consts
        .iter()
        .map(|(n, _)| *n)
        .filter(|n| n.chars().any(char::is_lowercase))
        .collect();
    let mut lints = Vec::new();
    if !params.is_empty() {
        lints.push(format_ident!("non_snake_case"));
    }
    if !lower.is_empty() {
        lints.push(format_ident!("non_upper_case_globals"));
    }
    if lints.is_empty() {
        return None;
    }
    let all: Vec<&str> = params.iter().chain(&lower).copied().collect();
    let reason = format!(
        "the names of the model file ({}), which keep its case",
        all.join(", ")
    );
    Some((quote!(#![allow(#(#lints),*)]), reason))
}

/// The items of the generated module (without the `mod` wrapper).
pub fn items(e: &Engine, source_path: Option<&str>) -> Result<TokenStream, String> {
    items_with(&Cx::new(e, false), source_path).map(|(items, _)| items)
}

/// The items and, when they allow a case lint, the reason (for a comment).
fn items_with(
    cx: &Cx<'_>,
    source_path: Option<&str>,
) -> Result<(TokenStream, Option<String>), String> {
    let e = cx.e;
    if e.is_coupled() {
        let (kernels, symbols) = super::coupled::kernels(cx)?;
        return common(cx, source_path, symbols, [quote!(), kernels]);
    }
    let lw = &e.lowered;
    let np = e.plan.n_params();
    let empty = HashMap::new();
    let labels = cx.output_labels();
    let road_ty = quote!(::vbi_core::Road<'_>);
    // models that use the road profile take it as an argument (`r = 0` when `None`)
    let f64_ = quote!(f64);
    let slice = quote!(&[f64]);
    let out_ty = quote!(&mut [f64]);
    let with_road = |mut v: Vec<(&'static str, TokenStream)>| {
        if e.plan.uses_road {
            let out = v.pop();
            v.push(("road", road_ty.clone()));
            v.extend(out);
        }
        v
    };
    let mut symbols = BTreeSet::new();
    let mut track = |b: Body| {
        symbols.extend(b.symbols.iter().copied());
        b.tokens
    };

    // integrand kernels
    let integ0 = track(body(
        cx,
        &e.integrand[..1],
        &empty,
        true,
        None,
        Sink::Value,
    )?);
    let grad_labels = &labels[1..1 + np];
    let hess_labels = &labels[1 + np..];
    let integ1 = track(body(
        cx,
        &e.integrand[1..1 + np],
        &empty,
        true,
        None,
        Sink::Out(Some(grad_labels)),
    )?);
    let integ2 = track(body(
        cx,
        &e.integrand[1 + np..],
        &empty,
        true,
        None,
        Sink::Out(Some(hess_labels)),
    )?);
    let integrand_args = vec![
        ("p", slice.clone()),
        ("x", f64_.clone()),
        ("t", f64_.clone()),
        ("tau", f64_.clone()),
        ("j", f64_.clone()),
        ("out", out_ty.clone()),
    ];
    let mut value_args = with_road(integrand_args.clone());
    value_args.pop();
    let value_args = args(&value_args, &integ0);
    let grad_args = args(&with_road(integrand_args.clone()), &integ1);
    let hess_args = args(&with_road(integrand_args), &integ2);

    // per-order slot functions
    let mut coef_bodies = Vec::new();
    let mut limit_bodies = Vec::new();
    let mut outer_bodies = Vec::new();
    for order in 0..3 {
        let c = body(
            cx,
            &lw.coefs[..lw.n_coefs[order]],
            &empty,
            false,
            None,
            Sink::Out(None),
        )?;
        let l = body(
            cx,
            &lw.limits[..lw.n_limits[order]],
            &empty,
            false,
            None,
            Sink::Out(None),
        )?;
        let preset: HashMap<NodeId, TokenStream> = lw
            .hoisted
            .iter()
            .filter(|(_, &k)| k < lw.n_coefs[order])
            .map(|(&n, &k)| {
                let k = Literal::usize_unsuffixed(k);
                (n, quote!(c[#k]))
            })
            .collect();
        let split: HashMap<NodeId, (usize, Vec<NodeId>)> = lw
            .split
            .iter()
            .filter(|(_, (k, _))| *k < lw.n_coefs[order])
            .map(|(&n, v)| (n, v.clone()))
            .collect();
        let o = body(
            cx,
            &lw.outer[..lw.n_outer[order]],
            &preset,
            false,
            Some(&split),
            Sink::Out(Some(&labels[..lw.n_outer[order]])),
        )?;
        coef_bodies.push(track(c));
        limit_bodies.push(track(l));
        outer_bodies.push(track(o));
    }
    // limits that do not read the mode number are computed once for all modes
    let limits_read_j = limit_bodies.iter().any(|b| {
        let mut ids = HashSet::new();
        idents(b, &mut ids);
        ids.contains("j")
    });
    let mode_free = if limits_read_j {
        quote!()
    } else {
        quote!(
            fn limits_mode_free(&self) -> bool {
                true
            }
        )
    };
    // outer functions that do not read the time: one map of the integrals per mode
    let time_free: Vec<bool> = outer_bodies
        .iter()
        .map(|b| {
            let mut ids = HashSet::new();
            idents(b, &mut ids);
            !ids.contains("t")
        })
        .collect();
    let time_free = if time_free.iter().any(|&f| f) {
        quote!(
            fn outer_time_free(&self, order: ::vbi_core::Order) -> bool {
                [#(#time_free),*][order.index()]
            }
        )
    } else {
        quote!()
    };
    // per output: the outputs that do not read the time (a restricted request applies them
    // as one map of the integrals per mode)
    let outputs_free = lw.outputs_time_free(&e.ir.graph, e.ir.t);
    let output_free = if outputs_free.iter().any(|&f| f) {
        let n = outputs_free.len();
        quote!(
            fn output_time_free(&self, output: usize) -> bool {
                const FREE: [bool; #n] = [#(#outputs_free),*];
                matches!(FREE.get(output), Some(true))
            }
        )
    } else {
        quote!()
    };
    let three = |v: Vec<TokenStream>| -> Result<[TokenStream; 3], String> {
        v.try_into()
            .map_err(|_| "internal: three derivative orders".to_string())
    };
    let arg = |n: &'static str, m: &'static str, ty: &TokenStream| (n, m, ty.clone());
    let mode_ty = quote!(&::vbi_core::ModeContext<'_>);
    let coefs = family(
        cx,
        "coefficients",
        three(coef_bodies)?,
        &[
            arg("p", "m.p", &slice),
            arg("x", "m.x", &f64_),
            arg("j", "m.j", &f64_),
            arg("road", "m.road", &road_ty),
            arg("out", "c", &out_ty),
        ],
        &[("m", mode_ty.clone()), ("c", out_ty.clone())],
        |orders| {
            format!(
                "The coefficient slots of [`PLAN`] {orders}: rates, phases and coefficients of \
                 the integrals' terms, and per-mode factors of the outer expressions."
            )
        },
    );
    let limits = family(
        cx,
        "limits",
        three(limit_bodies)?,
        &[
            arg("p", "m.p", &slice),
            arg("x", "m.x", &f64_),
            arg("t", "t", &f64_),
            arg("j", "m.j", &f64_),
            arg("out", "l", &out_ty),
        ],
        &[
            ("m", mode_ty.clone()),
            ("t", f64_.clone()),
            ("l", out_ty.clone()),
        ],
        |orders| format!("The limit slots of [`PLAN`] (the integrals' bounds) {orders}."),
    );
    let outer = family(
        cx,
        "outer",
        three(outer_bodies)?,
        &[
            arg("p", "m.p", &slice),
            arg("x", "m.x", &f64_),
            arg("t", "t", &f64_),
            arg("j", "m.j", &f64_),
            arg("c", "c", &slice),
            arg("ints", "ints", &slice),
            arg("road", "m.road", &road_ty),
            arg("out", "out", &out_ty),
        ],
        &[
            ("m", mode_ty.clone()),
            ("t", f64_.clone()),
            ("c", slice.clone()),
            ("ints", slice.clone()),
            ("out", out_ty.clone()),
        ],
        |orders| {
            format!(
                "The mode's contribution to the outputs {orders}, from the coefficient slots `c` \
                 and the values `ints` of the integrals at the time `t`."
            )
        },
    );
    let (coef_items, coef_params, coef_call) = (coefs.items, coefs.params, coefs.call);
    let (limit_items, limit_params, limit_call) = (limits.items, limits.params, limits.call);
    let (outer_items, outer_params, outer_call) = (outer.items, outer.params, outer.call);
    let integrand = quote! {
        /// The per-mode integrand at `(x, t, tau, j)`: the response's summand with every
        /// integral replaced by its integrand.
        pub fn integrand(#value_args) -> f64 { #integ0 }
        /// Gradient of [`integrand`] with respect to every parameter.
        pub fn integrand_grad(#grad_args) { #integ1 }
        /// Hessian of [`integrand`], lower triangle row by row.
        pub fn integrand_hess(#hess_args) { #integ2 }
    };
    // the response, where it is not the model file's first (`model!(FILE, response = "A")`)
    let response = match Kernels::response(e) {
        Some(name) => quote! {
            fn response(&self) -> ::core::option::Option<&str> { ::core::option::Option::Some(#name) }
        },
        None => quote!(),
    };
    let kernels = quote! {
        #coef_items
        #limit_items
        #outer_items

        /// The generated kernels, for [`::vbi_core::eval`].
        #[derive(Clone, Copy, Debug, Default)]
        pub struct Model;

        /// The generated kernels as a value.
        pub static MODEL: Model = Model;

        impl ::vbi_core::Kernels for Model {
            fn plan(&self) -> &::vbi_core::Plan { &PLAN }
            fn check(&self, p: &[f64], x: f64) -> ::core::option::Option<usize> { check(p, x) }
            fn coefficients(&self, #coef_params) { #coef_call }
            fn limits(&self, #limit_params) { #limit_call }
            #mode_free
            #time_free
            #output_free
            #response
            fn outer(&self, #outer_params) { #outer_call }
        }
    };
    common(cx, source_path, symbols, [integrand, kernels])
}

/// The items every generated module has (the parameters, [`PLAN`](crate::Plan), `check`, the
/// model's constants) around the kernels (which read `symbols`): `[before, after]` the
/// `check` function.
fn common(
    cx: &Cx<'_>,
    source_path: Option<&str>,
    mut symbols: BTreeSet<SymId>,
    [before, kernels]: [TokenStream; 2],
) -> Result<(TokenStream, Option<String>), String> {
    let e = cx.e;
    let np = e.plan.n_params();
    let nh = np * (np + 1) / 2;
    let slice = quote!(&[f64]);
    let f64_ = quote!(f64);
    let check = check_body(cx)?;
    symbols.extend(check.symbols.iter().copied());
    let check_args = args(&[("p", slice.clone()), ("x", f64_.clone())], &check.tokens);
    let check = check.tokens;

    // the model's constants, by name, where the code uses them
    let g = &e.ir.graph;
    let mut uses_pi = false;
    let mut consts: Vec<(&str, f64)> = Vec::new();
    for &s in &symbols {
        let sym = g.symbol(s);
        match sym.kind {
            SymKind::Const(_) if sym.name == "pi" && cx.names.contains_key(&s) => uses_pi = true,
            SymKind::Const(v) if cx.names.contains_key(&s) => consts.push((&sym.name, v)),
            _ => {}
        }
    }
    let pi_use = if uses_pi {
        quote!(
            use ::core::f64::consts::PI;
        )
    } else {
        quote!()
    };
    let const_items = consts.iter().map(|(name, v)| {
        let id = format_ident!("{}", name);
        let v = super::emit::literal(*v);
        quote!(const #id: f64 = #v;)
    });
    let (allow, reason) = case_allow(cx, &consts).unzip();

    let plan = plan_tokens(&e.plan);
    let fields: Vec<_> = e
        .plan
        .params
        .iter()
        .map(|p| format_ident!("{}", p.name.as_ref()))
        .collect();
    let field_docs: Vec<String> = e
        .plan
        .params
        .iter()
        .map(|p| format!(" {} [{}], mean {}", p.doc, p.unit, p.mean))
        .collect();
    let idx: Vec<_> = (0..np).map(Literal::usize_unsuffixed).collect();
    let means: Vec<_> = e
        .plan
        .params
        .iter()
        .map(|p| Literal::f64_unsuffixed(p.mean.abs()))
        .collect();
    let mean_signs: Vec<_> = e
        .plan
        .params
        .iter()
        .zip(&means)
        .map(|(p, m)| {
            if p.mean < 0.0 {
                quote!(-#m)
            } else {
                quote!(#m)
            }
        })
        .collect();
    let np_lit = Literal::usize_unsuffixed(np);
    let nh_lit = Literal::usize_unsuffixed(nh);
    let source = match source_path {
        Some(p) => quote!(
            /// The model file this module was generated from (a change to it rebuilds the module).
            pub const SOURCE: &str = ::core::include_str!(#p);
        ),
        None => quote!(),
    };
    let items = quote! {
        #allow
        #pi_use
        #source
        /// Number of parameters.
        pub const N_PARAMS: usize = #np_lit;
        /// Number of Hessian entries stored (lower triangle).
        pub const N_HESS: usize = #nh_lit;
        #(#const_items)*
        /// The lowered model's structure.
        pub static PLAN: ::vbi_core::Plan = #plan;

        /// The model's parameters, by name.
        #[derive(Clone, Copy, Debug, PartialEq)]
        pub struct Params { #( #[doc = #field_docs] pub #fields: f64, )* }

        impl ::core::default::Default for Params {
            /// The means stated in the model file.
            fn default() -> Self { Params { #( #fields: #mean_signs, )* } }
        }

        impl Params {
            /// In plan order.
            pub fn to_array(&self) -> [f64; N_PARAMS] { [#( self.#fields ),*] }
            /// From plan order.
            pub fn from_array(p: &[f64; N_PARAMS]) -> Self { Params { #( #fields: p[#idx], )* } }
        }

        #before

        /// The index of the first `require` statement of the model file violated at `(p, x)`
        /// (a comparison with NaN is a violation).
        pub fn check(#check_args) -> ::core::option::Option<usize> { #check }

        #kernels
    };
    Ok((items, reason))
}

/// The whole `pub mod NAME { ... }` for a model, formatted with prettyplease (for snapshots
/// and `vbi derive --rust`), with each output named in a comment.
pub fn pretty(e: &Engine) -> Result<String, String> {
    let (items, reason) = items_with(&Cx::new(e, true), None)?;
    let name = format_ident!("{}", e.plan.name.as_ref());
    let file: syn::File =
        syn::parse2(quote!(pub mod #name { #items })).map_err(|er| er.to_string())?;
    let text = prettyplease::unparse(&file);
    let marker = format!("{COMMENT}!(\"");
    let mut out = String::with_capacity(text.len());
    for line in text.lines() {
        let trimmed = line.trim_start();
        let indent = &line[..line.len() - trimmed.len()];
        if let Some(c) = trimmed
            .strip_prefix(&marker)
            .and_then(|r| r.strip_suffix("\");"))
        {
            out.push_str(&format!("{indent}// {c}\n"));
            continue;
        }
        if trimmed.starts_with("#![allow(") {
            if let Some(r) = &reason {
                out.push_str(&format!("{indent}// {r}\n"));
            }
        }
        out.push_str(line);
        out.push('\n');
    }
    Ok(out)
}
