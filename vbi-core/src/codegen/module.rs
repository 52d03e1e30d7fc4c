//! The expansion of `model!("path")`: a module with the parameter struct and metadata, the
//! integrand kernels, and an implementation of [`crate::lower::plan::Kernels`].

use std::collections::HashMap;

use proc_macro2::{Literal, TokenStream};
use quote::{format_ident, quote};

use super::emit::{emit, Scope};
use crate::interp::engine::Engine;
use crate::lower::plan::{OscKind, Plan};
use crate::symbolic::graph::NodeId;

fn lets(bindings: &[(String, TokenStream)]) -> TokenStream {
    let ls = bindings.iter().map(|(name, e)| {
        let id = format_ident!("{}", name);
        quote!(let #id = #e;)
    });
    quote!(#(#ls)*)
}

/// A function body evaluating `roots` into `out[0..]`.
fn body_into(
    e: &Engine,
    roots: &[NodeId],
    preset: &HashMap<NodeId, TokenStream>,
    tau: bool,
) -> Result<TokenStream, String> {
    body_split(e, roots, preset, tau, None)
}

fn body_split(
    e: &Engine,
    roots: &[NodeId],
    preset: &HashMap<NodeId, TokenStream>,
    tau: bool,
    split: Option<&HashMap<NodeId, (usize, Vec<NodeId>)>>,
) -> Result<TokenStream, String> {
    let scope = Scope {
        preset,
        split,
        tau: tau.then_some("tau"),
    };
    let (bindings, outs) = emit(&e.ir.graph, roots, &scope)?;
    let ls = lets(&bindings);
    let assigns = outs.iter().enumerate().map(|(k, o)| {
        let k = Literal::usize_unsuffixed(k);
        quote!(out[#k] = #o;)
    });
    Ok(quote!(#ls #(#assigns)*))
}

/// The body of `check(p, x)`: each requirement's comparison, in file order.
fn check_body(e: &Engine) -> Result<TokenStream, String> {
    use crate::syntax::ast::CmpOp;
    let roots: Vec<NodeId> = e.ir.requires.iter().flat_map(|r| [r.lhs, r.rhs]).collect();
    let empty = HashMap::new();
    let scope = Scope {
        preset: &empty,
        split: None,
        tau: None,
    };
    let (bindings, outs) = emit(&e.ir.graph, &roots, &scope)?;
    let ls = lets(&bindings);
    let tests = e.ir.requires.iter().enumerate().map(|(k, r)| {
        let (a, b) = (&outs[2 * k], &outs[2 * k + 1]);
        let cmp = match r.op {
            CmpOp::Lt => quote!(#a < #b),
            CmpOp::Le => quote!(#a <= #b),
            CmpOp::Gt => quote!(#a > #b),
            CmpOp::Ge => quote!(#a >= #b),
        };
        let k = Literal::usize_unsuffixed(k);
        quote!(if !(#cmp) { return ::core::option::Option::Some(#k); })
    });
    Ok(quote!(#ls #(#tests)* ::core::option::Option::None))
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
        quote!(::vbi_core::lower::plan::ParamMeta {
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
                    OscKind::Exp => quote!(::vbi_core::lower::plan::OscKind::Exp),
                    OscKind::Cos => quote!(::vbi_core::lower::plan::OscKind::Cos),
                    OscKind::Sin => quote!(::vbi_core::lower::plan::OscKind::Sin),
                    OscKind::Road(n) => quote!(::vbi_core::lower::plan::OscKind::Road(#n)),
                };
                let (a, b, c) = (o.rate_t, o.rate_tau, o.phase);
                quote!(::vbi_core::lower::plan::OscPlan { kind: #kind, rate_t: #a, rate_tau: #b, phase: #c })
            });
            let (coef, tp, taup) = (t.coef, t.t_pow, t.tau_pow);
            quote!(::vbi_core::lower::plan::TermPlan {
                coef: #coef, t_pow: #tp, tau_pow: #taup,
                osc: ::std::borrow::Cow::Borrowed(&[#(#osc),*]),
            })
        });
        let (lo, hi) = (i.lo, i.hi);
        quote!(::vbi_core::lower::plan::IntegralPlan {
            lo: #lo, hi: #hi,
            terms: ::std::borrow::Cow::Borrowed(&[#(#terms),*]),
        })
    });
    let name = plan.name.as_ref();
    let file = plan.file.as_ref();
    let requires = plan.requires.iter().map(|r| {
        let (text, line) = (r.text.as_ref(), r.line);
        quote!(::vbi_core::lower::plan::Requirement { text: ::std::borrow::Cow::Borrowed(#text), line: #line })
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
    quote!(::vbi_core::lower::plan::Plan {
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

/// The items of the generated module (without the `mod` wrapper).
pub fn items(e: &Engine, source_path: Option<&str>) -> Result<TokenStream, String> {
    let lw = &e.lowered;
    let np = e.plan.n_params();
    let nh = np * (np + 1) / 2;
    let empty = HashMap::new();
    // models that use the road profile take it as an argument (`r = 0` when `None`)
    let (rp, ra, mra) = if e.plan.uses_road {
        (
            quote!(road: ::vbi_core::lower::plan::Road<'_>,),
            quote!(road,),
            quote!(m.road,),
        )
    } else {
        (quote!(), quote!(), quote!())
    };
    // integrand kernels
    let integ0 = body_into(e, &e.integrand[..1], &empty, true)?;
    let integ1 = body_into(e, &e.integrand[1..1 + np], &empty, true)?;
    let integ2 = body_into(e, &e.integrand[1 + np..], &empty, true)?;
    // per-order slot functions
    let mut coef_fns = Vec::new();
    let mut limit_fns = Vec::new();
    let mut outer_fns = Vec::new();
    for order in 0..3 {
        let c = body_into(e, &lw.coefs[..lw.n_coefs[order]], &empty, false)?;
        let l = body_into(e, &lw.limits[..lw.n_limits[order]], &empty, false)?;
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
        let o = body_split(
            e,
            &lw.outer[..lw.n_outer[order]],
            &preset,
            false,
            Some(&split),
        )?;
        let (cf, lf, of) = (
            format_ident!("coefficients_{}", order),
            format_ident!("limits_{}", order),
            format_ident!("outer_{}", order),
        );
        coef_fns.push(quote! {
            #[allow(unused_variables)]
            pub fn #cf(p: &[f64], x: f64, j: f64, #rp out: &mut [f64]) { #c }
        });
        limit_fns.push(quote! {
            #[allow(unused_variables)]
            pub fn #lf(p: &[f64], x: f64, t: f64, j: f64, out: &mut [f64]) { #l }
        });
        outer_fns.push(quote! {
            #[allow(unused_variables)]
            pub fn #of(p: &[f64], x: f64, t: f64, j: f64, c: &[f64], ints: &[f64], #rp out: &mut [f64]) { #o }
        });
    }
    let plan = plan_tokens(&e.plan);
    let check = check_body(e)?;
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
        .map(|p| format!("{} [{}], mean {}", p.doc, p.unit, p.mean))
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
    Ok(quote! {
        #source
        /// Number of parameters.
        pub const N_PARAMS: usize = #np_lit;
        /// Number of Hessian entries stored (lower triangle).
        pub const N_HESS: usize = #nh_lit;
        /// The lowered model's structure.
        pub static PLAN: ::vbi_core::lower::plan::Plan = #plan;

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

        /// The per-mode integrand at `(x, t, tau, j)`: the response's summand with every
        /// integral replaced by its integrand.
        pub fn integrand(p: &[f64], x: f64, t: f64, tau: f64, j: f64, #rp) -> f64 {
            let mut out = [0.0; 1];
            integrand_into(p, x, t, tau, j, #ra &mut out);
            out[0]
        }
        #[allow(unused_variables)]
        fn integrand_into(p: &[f64], x: f64, t: f64, tau: f64, j: f64, #rp out: &mut [f64]) { #integ0 }
        /// Gradient of [`integrand`] with respect to every parameter.
        #[allow(unused_variables)]
        pub fn integrand_grad(p: &[f64], x: f64, t: f64, tau: f64, j: f64, #rp out: &mut [f64]) { #integ1 }
        /// Hessian of [`integrand`], lower triangle row by row.
        #[allow(unused_variables)]
        pub fn integrand_hess(p: &[f64], x: f64, t: f64, tau: f64, j: f64, #rp out: &mut [f64]) { #integ2 }

        /// The index of the first `require` statement of the model file violated at `(p, x)`.
        #[allow(unused_variables)]
        pub fn check(p: &[f64], x: f64) -> ::core::option::Option<usize> { #check }

        #(#coef_fns)*
        #(#limit_fns)*
        #(#outer_fns)*

        /// The generated kernels, for [`::vbi_core::eval`].
        #[derive(Clone, Copy, Debug, Default)]
        pub struct Model;

        /// The generated kernels as a value.
        pub static MODEL: Model = Model;

        impl ::vbi_core::lower::plan::Kernels for Model {
            fn plan(&self) -> &::vbi_core::lower::plan::Plan { &PLAN }
            fn check(&self, p: &[f64], x: f64) -> ::core::option::Option<usize> { check(p, x) }
            fn coefficients(&self, order: ::vbi_core::lower::plan::Order, m: &::vbi_core::lower::plan::ModeContext<'_>, c: &mut [f64]) {
                use ::vbi_core::lower::plan::Order;
                match order { Order::Value => coefficients_0(m.p, m.x, m.j, #mra c), Order::Gradient => coefficients_1(m.p, m.x, m.j, #mra c), Order::Hessian => coefficients_2(m.p, m.x, m.j, #mra c) }
            }
            fn limits(&self, order: ::vbi_core::lower::plan::Order, m: &::vbi_core::lower::plan::ModeContext<'_>, t: f64, l: &mut [f64]) {
                use ::vbi_core::lower::plan::Order;
                match order { Order::Value => limits_0(m.p, m.x, t, m.j, l), Order::Gradient => limits_1(m.p, m.x, t, m.j, l), Order::Hessian => limits_2(m.p, m.x, t, m.j, l) }
            }
            fn outer(&self, order: ::vbi_core::lower::plan::Order, m: &::vbi_core::lower::plan::ModeContext<'_>, t: f64, c: &[f64], ints: &[f64], out: &mut [f64]) {
                use ::vbi_core::lower::plan::Order;
                match order { Order::Value => outer_0(m.p, m.x, t, m.j, c, ints, #mra out), Order::Gradient => outer_1(m.p, m.x, t, m.j, c, ints, #mra out), Order::Hessian => outer_2(m.p, m.x, t, m.j, c, ints, #mra out) }
            }
        }
    })
}

/// The whole `pub mod NAME { ... }` for a model, formatted with prettyplease (for snapshots
/// and `vbi derive --rust`).
pub fn pretty(e: &Engine) -> Result<String, String> {
    let items = items(e, None)?;
    let name = format_ident!("{}", e.plan.name.as_ref());
    let file: syn::File =
        syn::parse2(quote!(pub mod #name { #items })).map_err(|er| er.to_string())?;
    Ok(prettyplease::unparse(&file))
}
