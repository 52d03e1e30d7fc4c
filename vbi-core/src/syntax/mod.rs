//! The model language: syntax tree, parser and checks.
//!
//! A model file declares parameters, constants, inputs, indices and named intermediate
//! quantities, one response expression, and validity conditions (`require x <= L`); see
//! [`parse_model`]. A coupled model also declares states (`state ys [m]`, `state q[j] [m]`) and
//! their equations of motion (`equation ys'' = ...`, with postfix primes for time derivatives),
//! and may have several responses (docs/model.md, "Coupled models: states and equations").
//! Formula files hold a single expression of the same grammar; see [`parse_expr`].

pub mod ast;
pub mod check;
pub mod formulas;
mod lexer;
pub mod parse;
pub mod suggest;

/// Parses and checks a whole model file.
///
/// On error, returns every problem found, in file order, each naming `file`, line and column. A
/// syntax error stops the parse of its statement, and parsing resumes with the next statement;
/// all check errors are collected, except that "defined but never used" is reported only when
/// nothing else is wrong (other errors often cause it). A leading UTF-8 byte-order mark is
/// ignored.
///
/// # Errors
///
/// Every syntax and check error, in file order (never an empty list).
pub fn parse_model(src: &str, file: &str) -> Result<ast::Model, ast::Diagnostics> {
    let src = src.strip_prefix('\u{feff}').unwrap_or(src);
    let parsed = parse::parse_file(src, file);
    let mut diagnostics = parsed.diagnostics;
    diagnostics.extend(check::check_parsed(&parsed.model, &parsed.broken));
    // a definition "never used" is often the consequence of another error (a broken argument
    // drops the uses inside it): reported only when nothing else is wrong
    if diagnostics
        .iter()
        .any(|d| !d.message.ends_with(check::UNUSED))
    {
        diagnostics.retain(|d| !d.message.ends_with(check::UNUSED));
    }
    diagnostics.sort_by_key(|d| (d.span.line, d.span.col));
    if diagnostics.is_empty() {
        Ok(parsed.model)
    } else {
        Err(ast::Diagnostics(diagnostics))
    }
}

/// Parses a single expression (as found in formula files) with the grammar of model files. The
/// expression may span several lines. Spans are placed in `file`, with line numbers
/// `line_offset` + the line within `src`. Names and function calls are not checked.
///
/// # Errors
///
/// The first syntax error (an expression has no statements to resume at).
pub fn parse_expr(src: &str, file: &str, line_offset: u32) -> Result<ast::Expr, ast::Diagnostics> {
    parse::parse_expression(src, file, line_offset).map_err(ast::Diagnostics)
}

#[cfg(test)]
mod tests {
    use super::ast::{BinOp, CmpOp, DistKind, Expr, Span, Spread};
    use super::*;

    const SMOOTH_ROAD: &str = "\
# Smooth-road moving-force model (paper eq 15)
model smooth_road

param L    = 40     [m]      cov 0     # span
param I    = 0.15   [m^4]    cov 0.05  # second moment of area
param zeta = 0.05   [-]                # modal damping ratio
param E    = 3.2e10 [N/m^2]  cov 0.05  # Young's modulus
param rho  = 5200   [kg/m]   cov 0.05  # mass per unit length
param m_s  = 1600   [kg]     cov 0.05 lognormal  # sprung mass
param m_u  = 160    [kg]     sd 8      # unsprung mass
param v    = 5      [m/s]              # speed
const g    = 9.81   [m/s^2]            # gravity
input x    [m]                         # position along the span
input t    [s]                         # time
index j                                # mode number, summed 1..N

let omega   = (j*pi/L)^2 * sqrt(E*I/rho)   # natural frequency [rad/s]
let omega_d = omega * sqrt(1 - zeta^2)     # damped frequency [rad/s]
let Omega   = j*pi*v/L                     # driving frequency [rad/s]
let P       = (m_s + m_u) * g              # weight [N]

response W = sum(j, sin(j*pi*x/L) * (-2*P/(rho*L*omega_d)) *
    integral(tau, 0, min(t, L/v),
        exp(-zeta*omega*(t - tau)) * sin(omega_d*(t - tau)) * sin(Omega*tau)))

require zeta < 1        # the modal damping must be below critical
require 0 <= x          # the point must lie on the span
require x <= L
require m_s + m_u > 0
";

    fn sp(line: u32, col: u32, len: u32) -> Span {
        Span { line, col, len }
    }

    /// The messages for `src`, as `file:line:col: error: message` lines.
    fn errors(src: &str) -> Vec<String> {
        match parse_model(src, "m.vbi") {
            Ok(_) => Vec::new(),
            Err(d) => d.0.iter().map(ToString::to_string).collect(),
        }
    }

    #[test]
    fn the_smooth_road_model_parses() {
        let m = match parse_model(SMOOTH_ROAD, "smooth.vbi") {
            Ok(m) => m,
            Err(d) => panic!("{d}"),
        };
        assert_eq!(m.file, "smooth.vbi");
        assert_eq!(
            m.name.as_ref().map(|n| (n.name.as_str(), n.span)),
            Some(("smooth_road", sp(2, 7, 11)))
        );

        let params: Vec<_> = m
            .params
            .iter()
            .map(|p| {
                (
                    p.name.name.as_str(),
                    p.mean,
                    p.unit.as_deref(),
                    p.spread,
                    p.dist,
                    p.doc.as_deref(),
                )
            })
            .collect();
        let n = DistKind::Normal;
        assert_eq!(
            params,
            [
                ("L", 40.0, Some("m"), Spread::Cov(0.0), n, Some("span")),
                (
                    "I",
                    0.15,
                    Some("m^4"),
                    Spread::Cov(0.05),
                    n,
                    Some("second moment of area")
                ),
                (
                    "zeta",
                    0.05,
                    Some("-"),
                    Spread::Cov(0.0),
                    n,
                    Some("modal damping ratio")
                ),
                (
                    "E",
                    3.2e10,
                    Some("N/m^2"),
                    Spread::Cov(0.05),
                    n,
                    Some("Young's modulus")
                ),
                (
                    "rho",
                    5200.0,
                    Some("kg/m"),
                    Spread::Cov(0.05),
                    n,
                    Some("mass per unit length")
                ),
                (
                    "m_s",
                    1600.0,
                    Some("kg"),
                    Spread::Cov(0.05),
                    DistKind::LogNormal,
                    Some("sprung mass")
                ),
                (
                    "m_u",
                    160.0,
                    Some("kg"),
                    Spread::Sd(8.0),
                    n,
                    Some("unsprung mass")
                ),
                ("v", 5.0, Some("m/s"), Spread::Cov(0.0), n, Some("speed")),
            ]
        );
        assert_eq!(m.params[0].span, sp(4, 1, 5));
        assert_eq!(m.params[0].name.span, sp(4, 7, 1));

        assert_eq!(m.consts.len(), 1);
        let g = &m.consts[0];
        assert_eq!(
            (
                g.name.name.as_str(),
                g.value,
                g.unit.as_deref(),
                g.doc.as_deref()
            ),
            ("g", 9.81, Some("m/s^2"), Some("gravity"))
        );

        let decls = |ds: &[ast::Decl]| -> Vec<(String, Option<String>, Option<String>)> {
            ds.iter()
                .map(|d| (d.name.name.clone(), d.unit.clone(), d.doc.clone()))
                .collect()
        };
        let s = |x: &str| Some(x.to_string());
        assert_eq!(
            decls(&m.inputs),
            [
                ("x".into(), s("m"), s("position along the span")),
                ("t".into(), s("s"), s("time"))
            ]
        );
        assert_eq!(
            decls(&m.indices),
            [("j".into(), None, s("mode number, summed 1..N"))]
        );

        let lets: Vec<_> = m
            .lets
            .iter()
            .map(|l| (l.name.name.as_str(), l.doc.as_deref()))
            .collect();
        assert_eq!(
            lets,
            [
                ("omega", Some("natural frequency [rad/s]")),
                ("omega_d", Some("damped frequency [rad/s]")),
                ("Omega", Some("driving frequency [rad/s]")),
                ("P", Some("weight [N]")),
            ]
        );
        // omega = (j*pi/L)^2 * sqrt(E*I/rho)
        let Expr::Binary {
            op: BinOp::Mul,
            lhs,
            rhs,
            span,
        } = &m.lets[0].value
        else {
            panic!("{:?}", m.lets[0].value)
        };
        assert_eq!(*span, sp(17, 15, 26));
        assert!(
            matches!(&**lhs, Expr::Binary { op: BinOp::Pow, span, .. } if *span == sp(17, 15, 10))
        );
        assert!(
            matches!(&**rhs, Expr::Call { func, args, .. } if func.name == "sqrt" && args.len() == 1)
        );

        assert_eq!(m.responses.len(), 1);
        let w = &m.responses[0];
        assert_eq!(
            (w.name.name.as_str(), w.doc.as_deref(), w.span),
            ("W", None, sp(22, 1, 8))
        );
        let Expr::Call { func, args, span } = &w.value else {
            panic!("{:?}", w.value)
        };
        assert_eq!((func.name.as_str(), args.len()), ("sum", 2));
        // A multi-line construct's span runs to the end of its first line.
        assert_eq!(*span, sp(22, 14, 47));
        // sin(...) * (-2*P/(...)) * integral(...): left-associative products.
        let Expr::Binary {
            op: BinOp::Mul,
            lhs,
            rhs,
            ..
        } = &args[1]
        else {
            panic!("{:?}", args[1])
        };
        assert!(
            matches!(&**rhs, Expr::Call { func, args, span } if func.name == "integral" && args.len() == 4 && *span == sp(23, 5, 29))
        );
        let Expr::Binary {
            op: BinOp::Mul,
            rhs: factor,
            ..
        } = &**lhs
        else {
            panic!("{lhs:?}")
        };
        // (-2*P/(...)) is ((-2)*P)/(...): unary minus binds tighter than `*`.
        let Expr::Binary {
            op: BinOp::Div,
            lhs: product,
            ..
        } = &**factor
        else {
            panic!("{factor:?}")
        };
        assert!(
            matches!(&**product, Expr::Binary { op: BinOp::Mul, lhs, .. } if matches!(&**lhs, Expr::Neg(..)))
        );

        let requires: Vec<_> = m
            .requires
            .iter()
            .map(|r| (r.text.as_str(), r.op, r.doc.as_deref(), r.span))
            .collect();
        assert_eq!(
            requires,
            [
                (
                    "zeta < 1",
                    CmpOp::Lt,
                    Some("the modal damping must be below critical"),
                    sp(26, 1, 7)
                ),
                (
                    "0 <= x",
                    CmpOp::Le,
                    Some("the point must lie on the span"),
                    sp(27, 1, 7)
                ),
                ("x <= L", CmpOp::Le, None, sp(28, 1, 7)),
                ("m_s + m_u > 0", CmpOp::Gt, None, sp(29, 1, 7)),
            ]
        );
        assert!(matches!(&m.requires[0].lhs, Expr::Var(id) if id.name == "zeta"));
        assert!(matches!(m.requires[0].rhs, Expr::Num(v, _) if v == 1.0));
        assert!(matches!(
            &m.requires[3].lhs,
            Expr::Binary { op: BinOp::Add, .. }
        ));
    }

    #[test]
    fn require_errors() {
        let rule = "a 'require' is checked once per parameter point and position, so it may use \
                    only parameters, constants, pi, the input 'x' and lets of these";
        let base = "param L = 1\ninput x\ninput t\nindex j\nlet a = t\nlet b = j*L\n\
                    response W = sum(j, a*b*x)\n";
        let cases = [
            ("require 0 <= x <= L", "8:16: error: only one comparison per 'require'; write two 'require' lines".to_string()),
            ("require x <=", "8:13: error: expected an expression after '<=', found end of line".into()),
            ("require x <= LL", "8:14: error: unknown name 'LL' (did you mean 'L'?)".into()),
            ("require t > 0", format!("8:9: error: 'require' may not use 't': {rule}")),
            ("require j > 0", format!("8:9: error: 'require' may not use index 'j': {rule}")),
            ("require a > 0", format!("8:9: error: 'require' may not use 'a', which depends on 't': {rule}")),
            ("require b > 0", format!("8:9: error: 'require' may not use 'b', which depends on index 'j': {rule}")),
            ("require sum(j, 1) > 0", format!("8:9: error: 'require' may not use 'sum': {rule}")),
            ("let c = x < L", "8:11: error: unexpected '<': comparisons are only allowed in a 'require' statement".into()),
        ];
        for (line, want) in cases {
            let src = format!("{base}{line}");
            assert_eq!(errors(&src), [format!("m.vbi:{want}")], "{line}");
        }
    }

    #[test]
    fn parse_expr_positions_spans_by_line_offset() {
        let e = match parse_expr("-x^2", "f.txt", 41) {
            Ok(e) => e,
            Err(d) => panic!("{d}"),
        };
        let Expr::Neg(inner, span) = &e else {
            panic!("{e:?}")
        };
        assert_eq!(*span, sp(42, 1, 4));
        assert!(matches!(&**inner, Expr::Binary { op: BinOp::Pow, .. }));
        let err = parse_expr("1 +\n 2 *", "f.txt", 41)
            .map(|_| ())
            .map_err(|d| d.to_string());
        assert_eq!(
            err,
            Err("f.txt:43:5: error: expected an expression after '*', found end of input".into())
        );
    }

    #[test]
    fn each_kind_of_error() {
        let cases = [
            ("input x\nlet omega = x\nresponse W = omegaa", "3:14: error: unknown name 'omegaa' (did you mean 'omega'?)"),
            ("param E = 1\nparam E = 2\nresponse W = E", "2:7: error: 'E' is defined twice (first at line 1)"),
            ("param m_s = 1 cov -0.05\nresponse W = m_s", "1:7: error: parameter 'm_s' has a negative spread: cov -0.05"),
            ("index j\nlet Omega = j\nresponse W = sum(j, 1)", "2:5: error: 'Omega' is defined but never used"),
            ("input x\nresponse W = 2 * x *", "2:21: error: expected an expression after '*', found end of line"),
            ("input x\nresponse W = sinh(x)", "2:14: error: unknown function 'sinh'; known functions: sin, cos, exp, ln, sqrt, min, max, within, sum, integral, d"),
            ("let a = P\nlet P = 1\nresponse W = a", "1:9: error: 'P' is used before its definition at line 2"),
            ("input x\n", "1:1: error: the model has no 'response'"),
            ("input x\nresponse W = x\nresponse V = d(W, x, 5)", "3:22: error: the order of 'd' must be a whole number from 1 to 4, found 5"),
            ("input x\nresponse W = min(x, x, x)", "2:14: error: 'min' takes 2 arguments, found 3"),
            ("index j\nresponse W = j", "2:14: error: index 'j' is used outside sum(j, ...)"),
            ("param pi = 3\nresponse W = pi", "1:7: error: 'pi' is a builtin constant and cannot be redefined"),
            ("param a = 1 sd 1 cov 1\nresponse W = a", "1:18: error: parameter 'a' has both 'sd' and 'cov'; give only one"),
            ("param a = -1 lognormal\nresponse W = a", "1:7: error: parameter 'a' is lognormal, so its mean must be positive, found -1"),
        ];
        for (src, want) in cases {
            assert_eq!(errors(src), [format!("m.vbi:{want}")], "{src}");
        }
    }

    #[test]
    fn three_mistakes_give_three_diagnostics() {
        let src = SMOOTH_ROAD
            .replace(
                "param v    = 5      [m/s]  ",
                "param v    = 5      [m/s] kov 0.1",
            )
            .replace("cov 0.05 lognormal", "cov -0.05 lognormal")
            .replace("omega * sqrt(1 - zeta^2)", "omegaa * sqrt(1 - zeta^2)");
        assert_eq!(
            errors(&src),
            [
                "m.vbi:9:7: error: parameter 'm_s' has a negative spread: cov -0.05",
                "m.vbi:11:27: error: unknown option 'kov' for parameter 'v'; expected cov, sd, normal or lognormal (did you mean 'cov'?)",
                "m.vbi:18:15: error: unknown name 'omegaa' (did you mean 'omega'?)",
            ]
        );
    }

    #[test]
    fn syntax_errors_on_several_lines_are_all_reported() {
        let src = "param = 1\nconst g = \nlet a = (1 + \ninput x\nresponse W = x +* 2\n";
        let got = errors(src);
        assert_eq!(
            got,
            [
                "m.vbi:1:7: error: expected a name after 'param', found '='",
                "m.vbi:2:10: error: expected a number after '=', found end of line",
                "m.vbi:3:13: error: expected an expression after '+', found end of line",
                "m.vbi:5:17: error: expected an expression after '+', found '*'",
            ]
        );
    }

    /// Every way of deleting one character of the valid model, or cutting it short, must be
    /// handled without a panic.
    #[test]
    fn damaged_models_do_not_panic() {
        let chars: Vec<char> = SMOOTH_ROAD.chars().collect();
        for i in 0..chars.len() {
            let damaged: String = chars[..i].iter().chain(&chars[i + 1..]).collect();
            let _ = parse_model(&damaged, "m");
            let cut: String = chars[..i].iter().collect();
            let _ = parse_model(&cut, "m");
        }
    }

    #[test]
    fn deep_nesting_is_an_error_not_a_crash() {
        let deep = format!(
            "input x\nresponse W = {}x{}",
            "sin(".repeat(100_000),
            ")".repeat(100_000)
        );
        assert!(errors(&deep)
            .iter()
            .any(|e| e.ends_with("expression nested too deeply")));
        let limit = (parse::MAX_DEPTH - 1) as usize;
        let ok = format!(
            "input x\nresponse W = {}x{}",
            "sin(".repeat(limit),
            ")".repeat(limit)
        );
        assert_eq!(errors(&ok), Vec::<String>::new());
        let ok = format!(
            "input x\nresponse W = {}x{}",
            "(".repeat(limit),
            ")".repeat(limit)
        );
        assert_eq!(errors(&ok), Vec::<String>::new());
    }

    #[test]
    fn long_flat_chains_are_not_nesting() {
        let terms = |n: usize, op: &str| vec!["x"; n].join(op);
        for op in [" + ", " - ", " * ", " / "] {
            let src = format!("input x\nresponse W = {}", terms(300, op));
            assert_eq!(errors(&src), Vec::<String>::new(), "{op}");
        }
        let src = format!("input x\nresponse W = {}", terms(3000, " + "));
        let e = errors(&src);
        assert_eq!(e.len(), 1, "{e:?}");
        assert!(e[0].contains("expression too long"), "{e:?}");
        assert!(e[0].contains("split it into 'let's"), "{e:?}");
    }

    #[test]
    fn messages_that_used_to_mislead() {
        // a byte-order mark is ignored
        assert_eq!(
            errors("\u{feff}input x\nresponse W = x"),
            Vec::<String>::new()
        );
        // a division by a literal zero is reported where it is, not at the response
        let e = errors("input x\nlet a = x / 0\nresponse W = a");
        assert_eq!(e, ["m.vbi:2:13: error: division by zero"]);
        // one real error, no follow-on "never used" lines
        let e = errors("param a = 1\nparam b = 2\nindex j\nresponse W = sum(j, a + b +)");
        assert_eq!(e.len(), 1, "{e:?}");
        assert!(!e[0].contains("never used"), "{e:?}");
        // a zero mean with a COV is refused, not silently deterministic
        let e = errors("param a = 0 cov 0.1\nresponse W = a");
        assert_eq!(e.len(), 1, "{e:?}");
        assert!(
            e[0].starts_with("m.vbi:1:7: error: parameter 'a' has mean 0 and cov 0.1"),
            "{e:?}"
        );
    }

    mod random_input {
        use super::*;
        use proptest::prelude::*;

        const TOKENS: [&str; 47] = [
            "model",
            "param",
            "const",
            "input",
            "index",
            "let",
            "response",
            "require",
            "x",
            "t",
            "j",
            "tau",
            "pi",
            "sum",
            "integral",
            "min",
            "sin",
            "r",
            "cov",
            "sd",
            "lognormal",
            "normal",
            "=",
            "<",
            "<=",
            ">",
            ">=",
            "+",
            "-",
            "*",
            "/",
            "^",
            "(",
            ")",
            ",",
            "[m]",
            "# c",
            "1.5e3",
            "\n",
            "-2",
            "state",
            "equation",
            "'",
            "q[j]",
            "[j]",
            "within",
            "ys''",
        ];

        fn token_soup() -> impl Strategy<Value = String> {
            let token = proptest::sample::select(&TOKENS[..]);
            let sep = proptest::sample::select(&[" ", "", "\n", "\t"][..]);
            proptest::collection::vec((token, sep), 0..60)
                .prop_map(|v| v.into_iter().flat_map(|(t, s)| [t, s]).collect())
        }

        proptest! {
            #[test]
            fn random_strings_do_not_panic(src in "\\PC*", offset in any::<u32>()) {
                let _ = parse_model(&src, "m");
                let _ = parse_expr(&src, "m", offset);
            }

            #[test]
            fn random_token_soups_do_not_panic(src in token_soup()) {
                if let Err(d) = parse_model(&src, "m") {
                    prop_assert!(!d.0.is_empty());
                }
                let _ = parse_expr(&src, "m", 0);
            }

            #[test]
            fn edited_models_do_not_panic(at in 0usize..2000, insert in token_soup()) {
                let at = SMOOTH_ROAD.char_indices().map(|(i, _)| i).nth(at).unwrap_or(SMOOTH_ROAD.len());
                let src = format!("{}{insert}{}", &SMOOTH_ROAD[..at], &SMOOTH_ROAD[at..]);
                let _ = parse_model(&src, "m");
            }
        }
    }
}

#[cfg(test)]
mod coupled_tests {
    use super::ast::Expr;
    use super::*;

    const QUARTER_CAR: &str = include_str!("../../../model/quarter_car.vbi");
    const SPRUNG_MASS: &str = include_str!("../../../model/sprung_mass.vbi");

    /// The messages for `src`, as `file:line:col: error: message` lines.
    fn errors(src: &str) -> Vec<String> {
        match parse_model(src, "m.vbi") {
            Ok(_) => Vec::new(),
            Err(d) => d.0.iter().map(ToString::to_string).collect(),
        }
    }

    #[test]
    fn both_coupled_model_files_check_clean() {
        for (src, file) in [
            (QUARTER_CAR, "quarter_car.vbi"),
            (SPRUNG_MASS, "sprung_mass.vbi"),
        ] {
            if let Err(d) = parse_model(src, file) {
                panic!("{d}");
            }
        }
    }

    #[test]
    fn the_quarter_car_has_three_states_three_equations_and_five_responses() {
        let m = match parse_model(QUARTER_CAR, "quarter_car.vbi") {
            Ok(m) => m,
            Err(d) => panic!("{d}"),
        };
        let states: Vec<_> = m
            .states
            .iter()
            .map(|s| {
                (
                    s.name.name.as_str(),
                    s.index.as_ref().map(|i| i.name.as_str()),
                    s.unit.as_deref(),
                )
            })
            .collect();
        assert_eq!(
            states,
            [
                ("ys", None, Some("m")),
                ("yu", None, Some("m")),
                ("q", Some("j"), Some("m"))
            ]
        );
        // Each left side: the state and its number of primes (the order).
        let lhs: Vec<(String, usize)> = m
            .equations
            .iter()
            .map(|e| {
                let mut x = &e.lhs;
                let mut primes = 0;
                while let Expr::Prime(inner, _) = x {
                    x = inner;
                    primes += 1;
                }
                let name = match x {
                    Expr::Var(id) => id.name.clone(),
                    Expr::Index { name, index, .. } => format!("{}[{}]", name.name, index.name),
                    other => panic!("{other:?}"),
                };
                (name, primes)
            })
            .collect();
        assert_eq!(
            lhs,
            [("ys".into(), 2), ("yu".into(), 2), ("q[j]".to_string(), 2)]
        );
        let responses: Vec<_> = m.responses.iter().map(|r| r.name.name.as_str()).collect();
        assert_eq!(responses, ["W", "F_c", "V", "M", "A"]);
    }

    #[test]
    fn three_mistakes_in_the_quarter_car_give_three_diagnostics() {
        let src = QUARTER_CAR
            .replace(
                "equation ys''   = -F_s / m_s",
                "equation ys''   = -F_s / m_s + ys''",
            )
            .replace("- omega^2*q[j] -", "- omega^2*q -")
            .replace(
                "response F_c = on * ((m_s + m_u)*g + F_t)",
                "response F_c = on * ((m_s + m_u)*g + F_t) + integral(s, 0, t, s)",
            );
        assert_eq!(
            errors(&src),
            [
                "m.vbi:60:32: error: ys'' cannot be used in an expression: ys is of order 2 (its \
                 equation gives ys''), so expressions may use only ys and ys'",
                "m.vbi:62:49: error: 'q' is a family of states, one per mode; write q[j], inside \
                 sum(j, ...) or in the equation of q[j]",
                "m.vbi:65:45: error: integral is not supported in a model with states; write the \
                 dynamics as equations",
            ]
        );
    }

    /// Every way of deleting one character of the quarter car, or cutting it short, is handled
    /// without a panic.
    #[test]
    fn damaged_coupled_models_do_not_panic() {
        let chars: Vec<char> = QUARTER_CAR.chars().collect();
        for i in 0..chars.len() {
            let damaged: String = chars[..i].iter().chain(&chars[i + 1..]).collect();
            let _ = parse_model(&damaged, "m");
            let cut: String = chars[..i].iter().collect();
            let _ = parse_model(&cut, "m");
        }
    }
}
