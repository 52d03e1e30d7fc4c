//! The kernels of a coupled model's module: the static [`SystemPlan`](crate::SystemPlan)
//! `SYSTEM`, the three coefficient functions ([`Coupled::global_rows`](crate::Coupled),
//! `member_rows`, `road_args`), one function per derivative order (or fewer where orders share a
//! body), and `Model` implementing [`crate::Kernels`] (no integrals or slots) and
//! [`crate::Coupled`].
//!
//! Each function evaluates its roots in the output layout of [`crate::lower::system`]
//! (`out[d * n_slots + slot]`) with common subexpressions bound once ([`super::emit`]); the
//! output prefix is zeroed first and only the entries that are not identically zero are
//! written.

use std::collections::{BTreeSet, HashMap};

use proc_macro2::{Literal, TokenStream};
use quote::quote;

use super::emit::{emit, Scope};
use super::module::{family, lets, ArgSpec, Cx};
use crate::lower::coupled::{LoweredSystem, SystemFn};
use crate::lower::plan::Order;
use crate::lower::system::{Rate, RoadKind, SystemPlan};
use crate::symbolic::graph::{NodeId, SymId};

/// `[row label, ...]` and `[column label, ...]` of the value block, for comments.
fn labels(sys: &LoweredSystem, e: &crate::Engine, f: SystemFn) -> Vec<String> {
    let p = &sys.plan;
    let g = &e.ir().graph;
    let mut cols: Vec<String> = p.members.iter().map(|m| m.name.to_string()).collect();
    cols.extend(p.globals.iter().map(|m| m.name.to_string()));
    cols.extend((1..=p.n_sums).map(|k| format!("S{k}")));
    cols.extend(
        sys.columns[cols.len()..]
            .iter()
            .map(|&s| g.symbol(s).name.clone()),
    );
    cols.push("1".into());
    let eq_label = |rates: &[Rate], metas: &[crate::StateMeta], k: usize| {
        rates
            .iter()
            .position(|r| *r == Rate::Equation(k as u32))
            .map_or_else(
                || format!("equation {k}"),
                |i| format!("{}'", metas[i].name),
            )
    };
    let rows: Vec<String> = match f {
        SystemFn::GlobalRows => (0..p.n_global_eqs)
            .map(|k| eq_label(&p.global_rates, &p.globals, k))
            .chain(p.responses.iter().map(|r| r.to_string()))
            .collect(),
        SystemFn::MemberRows => (0..p.n_member_eqs)
            .map(|k| eq_label(&p.member_rates, &p.members, k))
            .chain((1..=sys.sums.len()).map(|k| format!("summand of S{k}")))
            .collect(),
        SystemFn::RoadArgs => {
            return sys
                .road_args
                .iter()
                .flat_map(|&u| {
                    let u = crate::symbolic::print::text(g, u);
                    [u.clone(), format!("d({u})/dt")]
                })
                .collect()
        }
    };
    rows.iter()
        .flat_map(|r| cols.iter().map(move |c| format!("{r}: {c}")))
        .collect()
}

/// The body filling `roots` (zeros by one `fill`), and the symbols it reads.
fn body(
    cx: &Cx<'_>,
    roots: &[NodeId],
    labels: &[String],
) -> Result<(TokenStream, BTreeSet<SymId>), String> {
    let g = &cx.e.ir().graph;
    let live: Vec<(usize, NodeId)> = roots
        .iter()
        .copied()
        .enumerate()
        .filter(|&(_, n)| g.as_const(n) != Some(0.0))
        .collect();
    let nodes: Vec<NodeId> = live.iter().map(|&(_, n)| n).collect();
    let preset = HashMap::new();
    let scope = Scope {
        preset: &preset,
        split: None,
        tau: None,
        names: &cx.names,
    };
    let em = emit(g, &nodes, &scope)?;
    let params = cx.param_bindings(&em.symbols);
    let ls = lets(&em.lets);
    let n = Literal::usize_unsuffixed(roots.len());
    let fill = if live.len() < roots.len() {
        quote!(out[..#n].fill(0.0);)
    } else {
        quote!()
    };
    let assigns = live.iter().zip(&em.outs).map(|(&(k, _), o)| {
        let c = labels.get(k).map_or_else(|| quote!(), |l| cx.comment(l));
        let k = Literal::usize_unsuffixed(k);
        let o = o.tokens();
        quote!(#c out[#k] = #o;)
    });
    Ok((quote!(#params #ls #fill #(#assigns)*), em.symbols))
}

/// `::vbi_core::SystemPlan { ... }` for a `static`.
fn system_tokens(p: &SystemPlan) -> TokenStream {
    let metas = |ms: &[crate::StateMeta]| {
        let ms = ms.iter().map(|m| {
            let (n, u) = (m.name.as_ref(), m.unit.as_ref());
            quote!(::vbi_core::StateMeta {
                name: ::std::borrow::Cow::Borrowed(#n),
                unit: ::std::borrow::Cow::Borrowed(#u),
            })
        });
        quote!(::std::borrow::Cow::Borrowed(&[#(#ms),*]))
    };
    let rates = |rs: &[Rate]| {
        let rs = rs.iter().map(|r| match r {
            Rate::Next => quote!(::vbi_core::Rate::Next),
            Rate::Equation(k) => quote!(::vbi_core::Rate::Equation(#k)),
        });
        quote!(::std::borrow::Cow::Borrowed(&[#(#rs),*]))
    };
    let (globals, members) = (metas(&p.globals), metas(&p.members));
    let (global_rates, member_rates) = (rates(&p.global_rates), rates(&p.member_rates));
    let roads = p.roads.iter().map(|r| {
        let kind = match r.kind {
            RoadKind::Elevation => quote!(::vbi_core::RoadKind::Elevation),
            RoadKind::Rate => quote!(::vbi_core::RoadKind::Rate),
        };
        let arg = r.arg;
        quote!(::vbi_core::RoadInput { kind: #kind, arg: #arg })
    });
    let responses = p.responses.iter().map(|r| {
        let r = r.as_ref();
        quote!(::std::borrow::Cow::Borrowed(#r))
    });
    let switch = p.switch_params.iter().map(|&i| Literal::u32_unsuffixed(i));
    let late = p.late_sums.iter().map(|&i| Literal::u32_unsuffixed(i));
    let [nge, nme, ns, nra] =
        [p.n_global_eqs, p.n_member_eqs, p.n_sums, p.n_road_args].map(Literal::usize_unsuffixed);
    quote!(::vbi_core::SystemPlan {
        globals: #globals,
        global_rates: #global_rates,
        members: #members,
        member_rates: #member_rates,
        n_global_eqs: #nge,
        n_member_eqs: #nme,
        n_sums: #ns,
        roads: ::std::borrow::Cow::Borrowed(&[#(#roads),*]),
        n_road_args: #nra,
        responses: ::std::borrow::Cow::Borrowed(&[#(#responses),*]),
        switch_params: ::std::borrow::Cow::Borrowed(&[#(#switch),*]),
        late_sums: ::std::borrow::Cow::Borrowed(&[#(#late),*]),
    })
}

/// The coupled model's kernel items and the symbols they read.
pub(super) fn kernels(cx: &Cx<'_>) -> Result<(TokenStream, BTreeSet<SymId>), String> {
    let e = cx.e;
    let sys = e.lowered_system().ok_or("internal: not a coupled model")?;
    let (slice, f64_, out_ty) = (quote!(&[f64]), quote!(f64), quote!(&mut [f64]));
    let mode_ty = quote!(&::vbi_core::ModeContext<'_>);
    let arg =
        |n: &'static str, m: &'static str, ty: &TokenStream| -> ArgSpec { (n, m, ty.clone()) };
    let method = [
        ("m", mode_ty.clone()),
        ("t", f64_.clone()),
        ("out", out_ty.clone()),
    ];
    let mut symbols = BTreeSet::new();
    let mut items = Vec::new();
    let mut impls = Vec::new();
    for f in SystemFn::ALL {
        let value_labels = labels(sys, e, f);
        let mut bodies = Vec::new();
        for order in Order::ALL {
            let (b, syms) = body(cx, sys.roots(f, order), &value_labels)?;
            symbols.extend(syms);
            bodies.push(b);
        }
        let bodies: [TokenStream; 3] = bodies
            .try_into()
            .map_err(|_| "internal: three derivative orders".to_string())?;
        let (name, what) = match f {
            SystemFn::GlobalRows => (
                "global_rows",
                "The global rows (the global equations, then the responses) over the columns of \
                 [`SYSTEM`] at time `t`",
            ),
            SystemFn::MemberRows => (
                "member_rows",
                "Mode `j`'s member rows (its equations, then the summands of the mode sums) over \
                 the columns of [`SYSTEM`] at time `t`",
            ),
            SystemFn::RoadArgs => (
                "road_args",
                "The road arguments `u_a` (slot `2a`) and their rates `du_a/dt` (slot `2a + 1`) \
                 at time `t`",
            ),
        };
        let spec = [
            arg("p", "m.p", &slice),
            arg("x", "m.x", &f64_),
            arg("t", "t", &f64_),
            arg("j", "m.j", &f64_),
            arg("out", "out", &out_ty),
        ];
        let fam = family(cx, name, bodies, &spec, &method, |orders| {
            format!(
                "{what}, {orders}: `out[d * n_slots + slot]`, `slot = row * n_cols + col`, \
                 `d` the value, then the gradient, then the Hessian's lower triangle."
            )
        });
        items.push(fam.items);
        let (id, params, call) = (quote::format_ident!("{}", name), fam.params, fam.call);
        impls.push(quote!(fn #id(&self, #params) { #call }));
    }
    let system = system_tokens(&sys.plan);
    let g = &e.ir().graph;
    let sums: Vec<String> = sys
        .sums
        .iter()
        .enumerate()
        .map(|(k, &n)| format!("`S{} = {}`", k + 1, crate::symbolic::print::text(g, n)))
        .collect();
    let sums_doc = if sums.is_empty() {
        String::new()
    } else {
        format!(" The mode sums: {}.", sums.join(", "))
    };
    let doc = format!(
        " The coupled model's structure: states, rates, sums, road inputs, responses.{sums_doc}"
    );
    let tokens = quote! {
        #[doc = #doc]
        pub static SYSTEM: ::vbi_core::SystemPlan = #system;

        #(#items)*

        /// The generated kernels, for the time integration of [`::vbi_core::Coupled`] models.
        #[derive(Clone, Copy, Debug, Default)]
        pub struct Model;

        /// The generated kernels as a value.
        pub static MODEL: Model = Model;

        impl ::vbi_core::Kernels for Model {
            fn plan(&self) -> &::vbi_core::Plan { &PLAN }
            fn check(&self, p: &[f64], x: f64) -> ::core::option::Option<usize> { check(p, x) }
            fn coefficients(
                &self,
                _order: ::vbi_core::Order,
                _m: &::vbi_core::ModeContext<'_>,
                _c: &mut [f64],
            ) {
            }
            fn limits(
                &self,
                _order: ::vbi_core::Order,
                _m: &::vbi_core::ModeContext<'_>,
                _t: f64,
                _l: &mut [f64],
            ) {
            }
            fn outer(
                &self,
                _order: ::vbi_core::Order,
                _m: &::vbi_core::ModeContext<'_>,
                _t: f64,
                _c: &[f64],
                _ints: &[f64],
                _out: &mut [f64],
            ) {
            }
            fn coupled(&self) -> ::core::option::Option<&dyn ::vbi_core::Coupled> {
                ::core::option::Option::Some(self)
            }
        }

        impl ::vbi_core::Coupled for Model {
            fn system(&self) -> &::vbi_core::SystemPlan { &SYSTEM }
            #(#impls)*
        }
    };
    Ok((tokens, symbols))
}

#[cfg(test)]
mod tests {
    use crate::Engine;

    fn quarter_car() -> Engine {
        Engine::from_source(
            include_str!("../../../model/quarter_car.vbi"),
            "quarter_car.vbi",
        )
        .expect("the quarter car lowers")
    }

    /// The body of `pub fn NAME(...) { ... }` in the pretty-printed module.
    fn function<'a>(text: &'a str, name: &str) -> &'a str {
        let start = text
            .find(&format!("pub fn {name}("))
            .unwrap_or_else(|| panic!("no function {name}"));
        let rest = &text[start..];
        let end = rest.find("\n    }\n").expect("the function's end");
        &rest[..end]
    }

    #[test]
    fn the_quarter_car_module_has_its_system_and_lean_coefficient_functions() {
        let text = super::super::module::pretty(&quarter_car()).expect("generates");
        assert!(text.contains("pub static SYSTEM: ::vbi_core::SystemPlan"));
        assert!(text.contains("impl ::vbi_core::Coupled for Model"));
        let member = function(&text, "member_rows_0");
        // the contact point's mode shape and slope: one sine and one cosine of one argument
        assert_eq!(member.matches(".sin()").count(), 2, "{member}");
        assert_eq!(member.matches(".cos()").count(), 1, "{member}");
        assert!(member.contains("if 0.0 <= "), "{member}");
        assert!(
            !member.contains("vec!") && !member.contains("Vec"),
            "{member}"
        );
        assert!(!text.contains("vbi_comment"), "every comment is a comment");
        for name in [
            "global_rows_0",
            "global_rows_1",
            "global_rows_2",
            "member_rows_0",
            "member_rows_1",
            "member_rows_2",
            "road_args_0",
            "road_args_1",
            "road_args_2",
        ] {
            let f = function(&text, name);
            eprintln!(
                "{name}: {} lets, {} lines",
                f.matches("let s").count(),
                f.lines().count()
            );
        }
    }
}
