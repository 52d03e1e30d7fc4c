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
use crate::lower::cache::member_time_free_parts;
use crate::lower::coupled::{LoweredSystem, SystemFn};
use crate::lower::plan::Order;
use crate::lower::system::{Rate, RoadKind, SystemPlan};
use crate::symbolic::graph::{Graph, NodeId, SymId, SymKind};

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
        SystemFn::Angles => {
            return sys.roots[SystemFn::Angles as usize]
                .iter()
                .map(|&a| format!("angle {}", crate::symbolic::print::text(g, a)))
                .collect()
        }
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

/// The roots of `roots` that are not identically zero, with their output slots.
fn live_roots(g: &Graph, roots: &[NodeId]) -> Vec<(usize, NodeId)> {
    roots
        .iter()
        .copied()
        .enumerate()
        .filter(|&(_, n)| g.as_const(n) != Some(0.0))
        .collect()
}

/// The body filling `roots` (zeros by one `fill`, unless `!zeros`: then the entries that are
/// identically zero are left as they are), and the symbols it reads; the nodes of `preset`
/// are read from the tokens given (the time-free cache, `c[k]`).
fn body(
    cx: &Cx<'_>,
    roots: &[NodeId],
    labels: &[String],
    preset: &HashMap<NodeId, TokenStream>,
    zeros: bool,
) -> Result<(TokenStream, BTreeSet<SymId>), String> {
    let g = &cx.e.ir().graph;
    let live = live_roots(g, roots);
    let nodes: Vec<NodeId> = live.iter().map(|&(_, n)| n).collect();
    let scope = Scope {
        preset,
        split: None,
        tau: None,
        names: &cx.names,
    };
    let em = emit(g, &nodes, &scope)?;
    let params = checked_params(cx, &em.symbols);
    let ls = lets(&em.lets);
    let n = Literal::usize_unsuffixed(roots.len());
    // one bounds check for every entry (the fill's, or its own)
    let fill = if zeros && live.len() < roots.len() {
        quote!(out[..#n].fill(0.0);)
    } else if !live.is_empty() {
        quote!(let out = &mut out[..#n];)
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

/// The cache function's body: `c[k]` = the time-free part `k`.
fn cache_body(cx: &Cx<'_>, parts: &[NodeId]) -> Result<(TokenStream, BTreeSet<SymId>), String> {
    let g = &cx.e.ir().graph;
    let preset = HashMap::new();
    let scope = Scope {
        preset: &preset,
        split: None,
        tau: None,
        names: &cx.names,
    };
    let em = emit(g, parts, &scope)?;
    let params = checked_params(cx, &em.symbols);
    let ls = lets(&em.lets);
    // one bounds check for all
    let n = Literal::usize_unsuffixed(parts.len());
    let ls = if parts.is_empty() {
        ls
    } else {
        quote!(let c = &mut c[..#n]; #ls)
    };
    let assigns = em.outs.iter().enumerate().map(|(k, o)| {
        let k = Literal::usize_unsuffixed(k);
        let o = o.tokens();
        quote!(c[#k] = #o;)
    });
    Ok((quote!(#params #ls #(#assigns)*), em.symbols))
}

/// The parameters' bindings (`let L = p[0]; ...`) after one bounds check of `p` for all of
/// them (where some are read).
fn checked_params(cx: &Cx<'_>, symbols: &BTreeSet<SymId>) -> TokenStream {
    let g = &cx.e.ir().graph;
    let reads = symbols
        .iter()
        .any(|&s| matches!(g.symbol(s).kind, SymKind::Param(_)));
    let bindings = cx.param_bindings(symbols);
    if !reads {
        return bindings;
    }
    let n = Literal::usize_unsuffixed(cx.e.plan().params.len());
    quote!(let p = &p[..#n]; #bindings)
}

/// A member-rows body with one bounds check of its mode shapes `ints` for all its reads
/// (where the model has some).
fn shapes_checked(sys: &LoweredSystem, body: TokenStream) -> TokenStream {
    if sys.shapes.is_empty() {
        return body;
    }
    let n = Literal::usize_unsuffixed(sys.shapes.len());
    quote!(let ints = &ints[..#n]; #body)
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
    let n_angles = Literal::usize_unsuffixed(p.n_angles);
    let nonzero = p.member_nonzero.iter();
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
        n_angles: #n_angles,
        member_nonzero: ::std::borrow::Cow::Borrowed(&[#(#nonzero),*]),
    })
}

/// The member rows' time-free cache (`member_cache_N`: its values, once per mode) and the
/// rows reading it (`member_rows_cached_N`), with the `Coupled` methods dispatching to them.
fn member_cached(
    cx: &Cx<'_>,
    sys: &LoweredSystem,
    value_labels: &[String],
) -> Result<(TokenStream, TokenStream, BTreeSet<SymId>), String> {
    let g = &cx.e.ir().graph;
    let (slice, f64_, out_ty) = (quote!(&[f64]), quote!(f64), quote!(&mut [f64]));
    let mode_ty = quote!(&::vbi_core::ModeContext<'_>);
    let arg =
        |n: &'static str, m: &'static str, ty: &TokenStream| -> ArgSpec { (n, m, ty.clone()) };
    let mut symbols = BTreeSet::new();
    let (mut cache_bodies, mut row_bodies, mut lens) = (Vec::new(), Vec::new(), Vec::new());
    let mut lens_n = Vec::new();
    for order in Order::ALL {
        let roots = sys.roots(SystemFn::MemberRows, order);
        // the parts the run-time Engine caches too (`lower::cache`)
        let parts = member_time_free_parts(g, sys, order);
        let (cb, syms) = cache_body(cx, &parts)?;
        symbols.extend(syms);
        let preset: HashMap<NodeId, TokenStream> = parts
            .iter()
            .enumerate()
            .map(|(k, &n)| {
                let k = Literal::usize_unsuffixed(k);
                (n, quote!(c[#k]))
            })
            .collect();
        // the zeros are the caller's (`Coupled::member_rows_cached`)
        let (rb, syms) = body(cx, roots, value_labels, &preset, false)?;
        let rb = shapes_checked(sys, rb);
        // one bounds check for all the cache's reads (a check between the sine and the cosine
        // of one angle would keep LLVM from computing them in one `sincos`)
        let n = Literal::usize_unsuffixed(parts.len());
        let rb = if parts.is_empty() {
            rb
        } else {
            quote!(let c = &c[..#n]; #rb)
        };
        symbols.extend(syms);
        cache_bodies.push(cb);
        row_bodies.push(rb);
        lens.push(Literal::usize_unsuffixed(parts.len()));
        lens_n.push(parts.len());
    }
    let three = |v: Vec<TokenStream>| -> Result<[TokenStream; 3], String> {
        v.try_into()
            .map_err(|_| "internal: three derivative orders".to_string())
    };
    let cache_spec = [
        arg("p", "m.p", &slice),
        arg("x", "m.x", &f64_),
        arg("j", "m.j", &f64_),
        arg("c", "cache", &out_ty),
    ];
    let cache_method = [("m", mode_ty.clone()), ("cache", out_ty.clone())];
    let cache = family(
        cx,
        "member_cache",
        three(cache_bodies)?,
        &cache_spec,
        &cache_method,
        |orders| {
            format!(
                "The time-free parts of mode `j`'s member rows (computed once per mode), \
                 {orders}, into `c` (read by `member_rows_cached`)."
            )
        },
    );
    let rows_spec = [
        arg("p", "m.p", &slice),
        arg("x", "m.x", &f64_),
        arg("t", "t", &f64_),
        arg("j", "m.j", &f64_),
        arg("c", "cache", &slice),
        arg("ints", "shapes", &slice),
        arg("out", "out", &out_ty),
    ];
    let rows_method = [
        ("m", mode_ty.clone()),
        ("t", f64_.clone()),
        ("cache", slice.clone()),
        ("shapes", slice.clone()),
        ("out", out_ty.clone()),
    ];
    let inline_bodies = row_bodies.clone();
    let rows = family(
        cx,
        "member_rows_cached",
        three(row_bodies)?,
        &rows_spec,
        &rows_method,
        |orders| {
            format!(
                "`member_rows` reading its time-free parts from `c` (`member_cache`) and the \
                 mode shapes from `ints`, {orders}: the same values, bit for bit, except that \
                 the entries that are identically zero are not written (`out` holds zeros \
                 there: the caller's)."
            )
        },
    );
    let [l0, l1, l2] = [&lens[0], &lens[1], &lens[2]];
    let (cp, cc) = (cache.params, cache.call);
    let (rp, rc) = (rows.params, rows.call);
    let items = [cache.items, rows.items];
    // every mode's rows in one loop per order, the body of `member_rows_cached_N` written in
    // it (so that the parts of the time alone are computed once): the same operations on the
    // same inputs as mode by mode
    let n_shapes = 2 * sys.plan.n_angles;
    let ns = Literal::usize_unsuffixed(n_shapes);
    // each mode's slices zipped (no index to check); a mode without time-free parts or
    // without shapes reads an empty slice, as the mode-by-mode calls do
    let modes_loop = |body: &TokenStream, len: usize| {
        let lit = Literal::usize_unsuffixed(len);
        let caches = if len == 0 {
            quote!(::std::iter::repeat(&all_cache[..0]))
        } else {
            quote!(all_cache.chunks_exact(#lit))
        };
        let shapes = if n_shapes == 0 {
            quote!(::std::iter::repeat(&all_shapes[..0]))
        } else {
            quote!(all_shapes.chunks_exact(#ns))
        };
        quote! {{
            let (p, x) = (first.p, first.x);
            let mut j = first.j;
            let slices = all_out.chunks_exact_mut(n).zip(#caches).zip(#shapes).take(modes);
            for ((out, c), ints) in slices {
                { #body }
                j += 1.0;
            }
        }}
    };
    let loops = [
        modes_loop(&inline_bodies[0], lens_n[0]),
        modes_loop(&inline_bodies[1], lens_n[1]),
        modes_loop(&inline_bodies[2], lens_n[2]),
    ];
    let [v0, v1, v2] = &loops;
    let impls = quote! {
        fn member_cache_len(&self, order: ::vbi_core::Order) -> usize {
            match order {
                ::vbi_core::Order::Value => #l0,
                ::vbi_core::Order::Gradient => #l1,
                ::vbi_core::Order::Hessian => #l2,
            }
        }
        fn member_cache(&self, #cp) { #cc }
        fn member_rows_cached(&self, #rp) { #rc }
        #[allow(unused_variables, unused_assignments, clippy::too_many_arguments)]
        fn member_rows_cached_modes(
            &self,
            order: ::vbi_core::Order,
            first: &::vbi_core::ModeContext<'_>,
            t: f64,
            modes: usize,
            all_cache: &[f64],
            all_shapes: &[f64],
            all_out: &mut [f64],
        ) {
            if modes == 0 || all_out.is_empty() {
                return;
            }
            let n = all_out.len() / modes;
            match order {
                ::vbi_core::Order::Value => #v0,
                ::vbi_core::Order::Gradient => #v1,
                ::vbi_core::Order::Hessian => #v2,
            }
        }
    };
    Ok((quote!(#(#items)*), impls, symbols))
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
    let member_method = [
        ("m", mode_ty.clone()),
        ("t", f64_.clone()),
        ("shapes", slice.clone()),
        ("out", out_ty.clone()),
    ];
    let mut symbols = BTreeSet::new();
    let mut items = Vec::new();
    let mut impls = Vec::new();
    for f in SystemFn::ALL {
        let value_labels = labels(sys, e, f);
        let mut bodies = Vec::new();
        for order in Order::ALL {
            let (b, syms) = body(
                cx,
                sys.roots(f, order),
                &value_labels,
                &HashMap::new(),
                true,
            )?;
            let b = if f == SystemFn::MemberRows {
                shapes_checked(sys, b)
            } else {
                b
            };
            symbols.extend(syms);
            bodies.push(b);
        }
        let bodies: [TokenStream; 3] = bodies
            .try_into()
            .map_err(|_| "internal: three derivative orders".to_string())?;
        let (name, what, method_name) = match f {
            SystemFn::GlobalRows => (
                "global_rows",
                "The global rows (the global equations, then the responses) over the columns of \
                 [`SYSTEM`] at time `t`",
                "global_rows",
            ),
            SystemFn::MemberRows => (
                "member_rows",
                "Mode `j`'s member rows (its equations, then the summands of the mode sums) over \
                 the columns of [`SYSTEM`] at time `t`, given its mode shapes `ints` \
                 (`sin(j a_i)`, `cos(j a_i)`: `vbi_core::mode_shapes`)",
                "member_rows_with",
            ),
            SystemFn::RoadArgs => (
                "road_args",
                "The road arguments `u_a` (slot `2a`) and their rates `du_a/dt` (slot `2a + 1`) \
                 at time `t`",
                "road_args",
            ),
            SystemFn::Angles => (
                "angles",
                "The angles `a_i` of the mode shapes `sin(j a_i)`, `cos(j a_i)` that the member \
                 rows read, at time `t` (values only)",
                "angles",
            ),
        };
        let spec = [
            arg("p", "m.p", &slice),
            arg("x", "m.x", &f64_),
            arg("t", "t", &f64_),
            arg("j", "m.j", &f64_),
            arg("ints", "shapes", &slice),
            arg("out", "out", &out_ty),
        ];
        let meth: &[(&'static str, TokenStream)] = if f == SystemFn::MemberRows {
            &member_method
        } else {
            &method
        };
        let fam = family(cx, name, bodies, &spec, meth, |orders| {
            format!(
                "{what}, {orders}: `out[d * n_slots + slot]`, `slot = row * n_cols + col`, \
                 `d` the value, then the gradient, then the Hessian's lower triangle."
            )
        });
        items.push(fam.items);
        let (id, params, call) = (
            quote::format_ident!("{}", method_name),
            fam.params,
            fam.call,
        );
        impls.push(quote!(fn #id(&self, #params) { #call }));
        if f == SystemFn::MemberRows {
            let (its, ims, syms) = member_cached(cx, sys, &value_labels)?;
            symbols.extend(syms);
            items.push(its);
            impls.push(ims);
        }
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
        // the contact point's mode shape and slope read as inputs (`ints`: sin(j a), cos(j a)
        // by angle addition), the displacement's time-free sine computed
        assert_eq!(member.matches(".sin()").count(), 1, "{member}");
        assert_eq!(member.matches(".cos()").count(), 0, "{member}");
        assert!(
            member.contains("ints[0]") && member.contains("ints[1]"),
            "{member}"
        );
        let angles = function(&text, "angles");
        assert!(angles.contains("out[0] = PI * v * t"), "{angles}");
        assert!(member.contains("if 0.0 <= "), "{member}");
        assert!(
            !member.contains("vec!") && !member.contains("Vec"),
            "{member}"
        );
        assert!(!text.contains("vbi_comment"), "every comment is a comment");
        // the cached form: the displacement's `sin(j pi x / L)` and `omega_j`'s square root
        // once per mode, the contact point's sine and cosine at every point
        let cache = function(&text, "member_cache_0");
        let cached = function(&text, "member_rows_cached_0");
        eprintln!("{cache}\n{cached}");
        assert_eq!(cache.matches(".sin()").count(), 1, "{cache}");
        assert!(cache.contains(".sqrt()"), "{cache}");
        assert!(!cache.contains(" t "), "{cache}");
        assert_eq!(cached.matches(".sin()").count(), 0, "{cached}");
        assert_eq!(cached.matches(".cos()").count(), 0, "{cached}");
        assert!(!cache.contains("ints["), "{cache}");
        assert!(
            !cached.contains(".sqrt()") && !cached.contains(".powi("),
            "{cached}"
        );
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
            "angles",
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
