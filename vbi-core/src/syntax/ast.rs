//! The typed syntax tree of a model file, as the parser produces it and the checker validates it.
//!
//! Every name and expression carries a [`Span`] so that later stages can point at the place in the
//! file where something is wrong.

use std::fmt;

/// A place in a model file: 1-based line and column of the first character, and its length in
/// characters (at least 1).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Default)]
pub struct Span {
    pub line: u32,
    pub col: u32,
    pub len: u32,
}

/// A name as written in the file.
#[derive(Clone, Debug, PartialEq)]
pub struct Ident {
    pub name: String,
    pub span: Span,
}

/// How a parameter's spread is given (`cov X` or `sd X`; always `>= 0`, 0 means deterministic)
/// and its distribution: the types shared with the plan and the scenario.
pub use crate::stats::{DistKind, Spread};

/// `param NAME = MEAN [unit] (cov X | sd X)? (normal | lognormal)?   # doc`
#[derive(Clone, Debug, PartialEq)]
pub struct Param {
    pub name: Ident,
    pub mean: f64,
    pub unit: Option<String>,
    pub spread: Spread,
    pub dist: DistKind,
    /// The trailing `# comment` on the line, trimmed, if any.
    pub doc: Option<String>,
    pub span: Span,
}

/// `const NAME = VALUE [unit]   # doc`
#[derive(Clone, Debug, PartialEq)]
pub struct Const {
    pub name: Ident,
    pub value: f64,
    pub unit: Option<String>,
    pub doc: Option<String>,
    pub span: Span,
}

/// `input NAME [unit]` (evaluation inputs such as `x`, `t`) and `index NAME` (the mode index `j`).
#[derive(Clone, Debug, PartialEq)]
pub struct Decl {
    pub name: Ident,
    pub unit: Option<String>,
    pub doc: Option<String>,
    pub span: Span,
}

/// `let NAME = EXPR   # doc` (named intermediate quantity), and `response NAME = EXPR`.
#[derive(Clone, Debug, PartialEq)]
pub struct Let {
    pub name: Ident,
    pub value: Expr,
    pub doc: Option<String>,
    pub span: Span,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum BinOp {
    Add,
    Sub,
    Mul,
    Div,
    Pow,
}

/// An expression. Function calls cover the elementary functions (`sin cos exp ln sqrt`), `min`,
/// `max`, and the binding forms `sum(j, body)` and `integral(tau, lo, hi, body)`, whose first
/// argument is a [`Expr::Var`] naming the bound variable.
#[derive(Clone, Debug, PartialEq)]
pub enum Expr {
    Num(f64, Span),
    Var(Ident),
    Neg(Box<Expr>, Span),
    Binary {
        op: BinOp,
        lhs: Box<Expr>,
        rhs: Box<Expr>,
        span: Span,
    },
    Call {
        func: Ident,
        args: Vec<Expr>,
        span: Span,
    },
}

impl Expr {
    pub fn span(&self) -> Span {
        match self {
            Expr::Num(_, s) | Expr::Neg(_, s) => *s,
            Expr::Var(id) => id.span,
            Expr::Binary { span, .. } | Expr::Call { span, .. } => *span,
        }
    }
}

/// A comparison operator of a `require` statement.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum CmpOp {
    Lt,
    Le,
    Gt,
    Ge,
}

impl CmpOp {
    pub fn symbol(self) -> &'static str {
        match self {
            CmpOp::Lt => "<",
            CmpOp::Le => "<=",
            CmpOp::Gt => ">",
            CmpOp::Ge => ">=",
        }
    }
}

/// `require LHS OP RHS   # doc`: a condition on the parameters and `x` that must hold for the
/// model to be valid (e.g. `require zeta < 1`, `require x <= L`). Checked before every
/// evaluation; a violation is an error naming the statement and the values.
#[derive(Clone, Debug, PartialEq)]
pub struct Require {
    pub lhs: Expr,
    pub op: CmpOp,
    pub rhs: Expr,
    /// The condition as written in the file (trimmed, without the comment).
    pub text: String,
    pub doc: Option<String>,
    pub span: Span,
}

/// A whole model file.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct Model {
    /// The file name as given to the parser (used in messages).
    pub file: String,
    /// `model NAME`, if present.
    pub name: Option<Ident>,
    pub params: Vec<Param>,
    pub consts: Vec<Const>,
    pub inputs: Vec<Decl>,
    pub indices: Vec<Decl>,
    /// In file order; a `let` may only use names defined above it.
    pub lets: Vec<Let>,
    /// Exactly one after a successful check.
    pub responses: Vec<Let>,
    /// Validity conditions, in file order.
    pub requires: Vec<Require>,
}

/// One problem found in a model file.
#[derive(Clone, Debug, PartialEq)]
pub struct Diagnostic {
    pub file: String,
    pub span: Span,
    pub message: String,
}

impl Diagnostic {
    /// `file:line:col: message`, without the `error:` of [`Display`](fmt::Display) (for tools
    /// that add their own, like `compile_error!`).
    pub fn located(&self) -> String {
        format!(
            "{}:{}:{}: {}",
            self.file, self.span.line, self.span.col, self.message
        )
    }
}

impl fmt::Display for Diagnostic {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{}:{}:{}: error: {}",
            self.file, self.span.line, self.span.col, self.message
        )
    }
}

/// Every problem found in a model file, in file order. Never empty when returned as an error.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct Diagnostics(pub Vec<Diagnostic>);

impl fmt::Display for Diagnostics {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for (i, d) in self.0.iter().enumerate() {
            if i > 0 {
                writeln!(f)?;
            }
            write!(f, "{d}")?;
        }
        Ok(())
    }
}

impl std::error::Error for Diagnostics {}
