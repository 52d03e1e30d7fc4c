//! `model!("model/smooth_road.vbi")`: compiles a model file at build time into a module of
//! closed-form derivative kernels. All the work is done by `vbi_core`'s engine
//! ([`vbi_core::codegen::module`]); this crate only reads the file and reports errors.

use proc_macro::TokenStream;
use quote::{format_ident, quote};
use syn::{parse_macro_input, LitStr};

/// Expands to `pub mod <model name> { ... }` with the model's parameter struct, metadata,
/// integrand kernels and a `Model` implementing `vbi_core::Kernels`; for a coupled model (with
/// states and equations) the `SYSTEM` plan and the coefficient functions instead, and `Model`
/// also implements `vbi_core::Coupled`. The path is
/// relative to the crate being compiled (`CARGO_MANIFEST_DIR`). Errors in the model file are
/// reported as `compile_error!`s at the call site, all of them.
///
/// A closed-form model's kernels are those of its first response; `model!("FILE", response =
/// "A")` generates those of the response `A` instead (say `response A = d(W, t, 2)`), in
/// `pub mod <model name>_<response name in lower case>` (`smooth_road_a`). A coupled model's
/// module always holds every response.
#[proc_macro]
pub fn model(input: TokenStream) -> TokenStream {
    let args = parse_macro_input!(input as Args);
    expand(&args.path, args.response.as_ref()).into()
}

/// `"FILE"` or `"FILE", response = "NAME"`.
struct Args {
    path: LitStr,
    response: Option<LitStr>,
}

impl syn::parse::Parse for Args {
    fn parse(input: syn::parse::ParseStream<'_>) -> syn::Result<Self> {
        let path: LitStr = input.parse()?;
        if input.is_empty() {
            return Ok(Args {
                path,
                response: None,
            });
        }
        input.parse::<syn::Token![,]>()?;
        let key: syn::Ident = input.parse()?;
        if key != "response" {
            return Err(syn::Error::new(
                key.span(),
                "expected `response = \"NAME\"` after the model file",
            ));
        }
        input.parse::<syn::Token![=]>()?;
        let response: LitStr = input.parse()?;
        Ok(Args {
            path,
            response: Some(response),
        })
    }
}

fn expand(lit: &LitStr, response: Option<&LitStr>) -> proc_macro2::TokenStream {
    let rel = lit.value();
    let root = std::env::var("CARGO_MANIFEST_DIR").unwrap_or_else(|_| ".".into());
    let path = std::path::Path::new(&root).join(&rel);
    let errors = |msgs: Vec<String>| {
        let es = msgs
            .iter()
            .map(|m| quote::quote_spanned!(lit.span()=> ::core::compile_error!(#m);));
        quote!(#(#es)*)
    };
    let src = match std::fs::read_to_string(&path) {
        Ok(s) => s,
        Err(e) => {
            // the directory by crate name, not as an absolute path, which differs per machine
            let krate = std::env::var("CARGO_PKG_NAME").unwrap_or_else(|_| "?".into());
            return errors(vec![format!(
                "cannot read model file {rel} (relative to the directory of crate `{krate}`'s \
                 Cargo.toml): {e}"
            )]);
        }
    };
    let chosen = response.map(LitStr::value);
    let engine = match vbi_core::Engine::from_source_response(&src, &rel, chosen.as_deref()) {
        Ok(e) => e,
        Err(vbi_core::EngineError::Model(d)) => {
            return errors(d.0.iter().map(|d| d.located()).collect())
        }
        Err(e) => return errors(vec![e.to_string()]),
    };
    let path_str = path.display().to_string();
    match vbi_core::codegen::module::items(&engine, Some(&path_str)) {
        Ok(items) => {
            let name = match &chosen {
                Some(r) => format_ident!("{}_{}", engine.plan().name.as_ref(), r.to_lowercase()),
                None => format_ident!("{}", engine.plan().name.as_ref()),
            };
            // the items allow only what the model file's names need (`E`, `C_t`, `g`)
            quote!(pub mod #name { #items })
        }
        Err(e) => errors(vec![format!("{rel}: code generation failed: {e}")]),
    }
}
