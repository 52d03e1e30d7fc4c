//! Turns model source text into a [`Model`] syntax tree.
//!
//! The source is first cut into statements: a statement is one line, continued onto the next
//! line while a parenthesis is open or when the line ends with `+ - * / ^`, `,` or a comparison
//! `< <= > >=`. A line that starts with a statement keyword followed by a name (`let x`,
//! `param E`, …), or with `require` followed by a number, always starts a new statement, so one
//! unclosed parenthesis does not swallow the rest of the file.
//!
//! Each statement is then parsed on its own. A syntax error ends the parse of its statement and is
//! reported; parsing resumes with the next statement. What the broken statements would have
//! defined is recorded in [`Broken`] so that the checker can avoid follow-on errors.

use std::collections::{HashMap, HashSet};
use std::mem::discriminant;

use super::ast::{
    BinOp, Const, Decl, Diagnostic, DistKind, Equation, Expr, Ident, Let, Model, Param, Require,
    Span, Spread, State,
};
use super::lexer::{to_u32, tokenize, Token, TokenKind};
use super::suggest::did_you_mean;

/// The deepest an expression may nest (parentheses, operators, function calls). Deeper input is
/// rejected with "expression nested too deeply" rather than risking a stack overflow, here or in
/// the later stages that walk the tree recursively.
pub const MAX_DEPTH: u32 = 256;

/// The deepest an expression's tree may be, counting each operation of a chain such as
/// `a + b + c` (which does not nest: a flat sum of 300 terms is fine) as one level. Longer chains
/// are rejected with a message asking to split them into `let`s.
pub const MAX_TREE_DEPTH: u32 = 2048;

/// The statement keywords, in the order they are listed in messages.
const KEYWORDS: [&str; 10] = [
    "model", "param", "const", "input", "index", "state", "let", "equation", "response", "require",
];

/// The message for a line that does not start with a statement keyword.
const EXPECTED_STATEMENT: &str =
    "a statement (model, param, const, input, index, state, let, equation, response, require)";

/// Explains where a comparison may appear.
const ONLY_IN_REQUIRE: &str = "comparisons are only allowed in a 'require' statement";

/// What could not be parsed, as far as the checker needs to know.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Broken {
    /// Names defined by statements that had a syntax error (after the name was read). Uses of
    /// these names are not reported as unknown.
    pub names: HashSet<String>,
    /// True if a broken statement may have been a `let` or `response`, so that which names the
    /// response uses, and whether there is a response, cannot be known.
    pub uncertain_usage: bool,
    /// True if a broken statement was a `state`, so that whether the model is coupled, and which
    /// states it has, cannot be known.
    pub states: bool,
}

/// The result of parsing a model file: the statements that parsed, and the syntax errors.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ParsedFile {
    /// The statements that parsed, unchecked.
    pub model: Model,
    /// Syntax errors, in file order.
    pub diagnostics: Vec<Diagnostic>,
    /// What the statements with syntax errors would have defined.
    pub broken: Broken,
}

/// Parses a whole model file without checking it (see [`super::check`]).
#[must_use]
pub fn parse_file(src: &str, file: &str) -> ParsedFile {
    let mut out = ParsedFile {
        model: Model {
            file: file.to_string(),
            ..Model::default()
        },
        ..ParsedFile::default()
    };
    let mut model_line = None;
    let lines: Vec<&str> = src.split('\n').collect();
    for stmt in split_statements(&tokenize(src, 1)) {
        let mut p = Parser::new(&stmt.tokens, stmt.end, "end of line");
        p.lines = &lines;
        let result = p.statement(stmt.doc());
        let to_diag = |e: SyntaxError| Diagnostic {
            file: file.to_string(),
            span: e.span,
            message: e.message,
        };
        out.diagnostics.extend(p.extra.drain(..).map(to_diag));
        match result {
            Ok(Statement::Model(name, span)) => match model_line {
                Some(line) => out.diagnostics.push(to_diag(SyntaxError::new(
                    span,
                    format!("the model is named twice (first at line {line})"),
                ))),
                None => {
                    model_line = Some(span.line);
                    out.model.name = Some(name);
                }
            },
            Ok(Statement::Param(x)) => out.model.params.push(x),
            Ok(Statement::Const(x)) => out.model.consts.push(x),
            Ok(Statement::Input(x)) => out.model.inputs.push(x),
            Ok(Statement::Index(x)) => out.model.indices.push(x),
            Ok(Statement::Let(x)) => out.model.lets.push(x),
            Ok(Statement::Response(x)) => out.model.responses.push(x),
            Ok(Statement::Require(x)) => out.model.requires.push(x),
            Ok(Statement::State(x)) => out.model.states.push(x),
            Ok(Statement::Equation(x)) => out.model.equations.push(x),
            Err(e) => {
                out.diagnostics.push(to_diag(e));
                if let Some(name) = p.name {
                    out.broken.names.insert(name);
                }
                out.broken.states |= matches!(p.keyword, Some("state"));
                if !matches!(
                    p.keyword,
                    Some("model" | "param" | "const" | "input" | "index" | "require" | "state")
                ) {
                    out.broken.uncertain_usage = true;
                }
            }
        }
    }
    out.diagnostics.sort_by_key(|d| (d.span.line, d.span.col));
    out
}

/// Parses a single expression, which may span several lines (line breaks and `# comments` are
/// ignored). Lines are numbered from `line_offset + 1`.
///
/// # Errors
///
/// The first syntax error, as the only diagnostic.
pub fn parse_expression(src: &str, file: &str, line_offset: u32) -> Result<Expr, Vec<Diagnostic>> {
    let tokens: Vec<Token> = tokenize(src, line_offset.saturating_add(1))
        .into_iter()
        .filter(|t| !matches!(t.kind, TokenKind::Newline | TokenKind::Comment(_)))
        .collect();
    let end = end_of(&tokens).unwrap_or(Span {
        line: line_offset.saturating_add(1),
        col: 1,
        len: 1,
    });
    let mut p = Parser::new(&tokens, end, "end of input");
    p.expr()
        .and_then(|node| {
            p.expect_end("an operator or end of input")
                .map(|()| node.expr)
        })
        .map_err(|e| {
            vec![Diagnostic {
                file: file.to_string(),
                span: e.span,
                message: e.message,
            }]
        })
}

/// The position just after the last token, where "end of line" is reported.
fn end_of(tokens: &[Token]) -> Option<Span> {
    tokens.last().map(|t| Span {
        line: t.span.line,
        col: t.span.col.saturating_add(t.span.len),
        len: 1,
    })
}

/// The tokens of one statement (without line breaks and comments) and its comments.
struct RawStatement {
    tokens: Vec<Token>,
    comments: Vec<String>,
    end: Span,
}

impl RawStatement {
    /// The statement's documentation: its non-empty comments, joined by spaces.
    fn doc(&self) -> Option<String> {
        let parts: Vec<&str> = self
            .comments
            .iter()
            .map(String::as_str)
            .filter(|c| !c.is_empty())
            .collect();
        (!parts.is_empty()).then(|| parts.join(" "))
    }
}

/// True if `rest` (the tokens after a line break) starts with a keyword followed by a name, or
/// with `require` followed by a number (neither can continue an expression).
fn starts_statement(rest: &[Token]) -> bool {
    match rest {
        [kw, next, ..] => {
            kw.kind == TokenKind::Ident
                && KEYWORDS.contains(&kw.text.as_str())
                && (next.kind == TokenKind::Ident
                    || (kw.text == "require" && matches!(next.kind, TokenKind::Num(_))))
        }
        _ => false,
    }
}

/// Cuts the token stream into statements (see the module documentation).
fn split_statements(tokens: &[Token]) -> Vec<RawStatement> {
    let mut statements = Vec::new();
    let mut tokens_of_stmt: Vec<Token> = Vec::new();
    let mut comments = Vec::new();
    let mut depth: usize = 0;
    let mut finish = |toks: &mut Vec<Token>, comments: &mut Vec<String>| {
        if let Some(end) = end_of(toks) {
            statements.push(RawStatement {
                tokens: std::mem::take(toks),
                comments: std::mem::take(comments),
                end,
            });
        }
    };
    for (i, tok) in tokens.iter().enumerate() {
        match &tok.kind {
            TokenKind::Newline => {
                let continues =
                    depth > 0 || tokens_of_stmt.last().is_some_and(Token::continues_line);
                if !continues || starts_statement(&tokens[i + 1..]) {
                    finish(&mut tokens_of_stmt, &mut comments);
                    depth = 0;
                }
            }
            TokenKind::Comment(text) => {
                if !tokens_of_stmt.is_empty() {
                    comments.push(text.clone());
                }
            }
            kind => {
                match kind {
                    TokenKind::LParen => depth += 1,
                    TokenKind::RParen => depth = depth.saturating_sub(1),
                    _ => {}
                }
                tokens_of_stmt.push(tok.clone());
            }
        }
    }
    finish(&mut tokens_of_stmt, &mut comments);
    statements
}

/// A syntax error: where, and what.
#[derive(Clone, Debug, PartialEq)]
struct SyntaxError {
    span: Span,
    message: String,
}

impl SyntaxError {
    fn new(span: Span, message: impl Into<String>) -> Self {
        SyntaxError {
            span,
            message: message.into(),
        }
    }
}

type PResult<T> = Result<T, SyntaxError>;

/// One parsed statement.
enum Statement {
    Model(Ident, Span),
    Param(Param),
    Const(Const),
    Input(Decl),
    Index(Decl),
    Let(Let),
    Response(Let),
    Require(Require),
    State(State),
    Equation(Equation),
}

/// A parsed expression with its extent in tokens (which, unlike the expression's span, includes
/// enclosing parentheses), its tree depth and its nesting depth (the tree depth without the
/// links of a chain of operators of one associativity).
struct Node {
    expr: Expr,
    first: Span,
    last: Span,
    depth: u32,
    nest: u32,
}

/// A recursive-descent parser over the tokens of one statement (or one formula).
struct Parser<'t> {
    tokens: &'t [Token],
    pos: usize,
    /// Stands for the end of the tokens.
    end: Token,
    /// Per line, the column just after its last token: multi-line spans end there.
    line_ends: HashMap<u32, u32>,
    /// Current recursion depth of the expression parser.
    depth: u32,
    /// The statement keyword, once read.
    keyword: Option<&'static str>,
    /// The name the statement defines, once read.
    name: Option<String>,
    /// Errors that do not stop the statement's parse (e.g. an option given twice).
    extra: Vec<SyntaxError>,
    /// The lines of the source (the first is line 1), for quoting a `require`'s condition; empty
    /// when parsing a lone expression.
    lines: &'t [&'t str],
}

impl<'t> Parser<'t> {
    fn new(tokens: &'t [Token], end: Span, end_name: &str) -> Self {
        let mut line_ends = HashMap::new();
        for t in tokens {
            line_ends.insert(t.span.line, t.span.col.saturating_add(t.span.len));
        }
        Parser {
            tokens,
            pos: 0,
            end: Token {
                kind: TokenKind::Newline,
                text: end_name.to_string(),
                span: end,
            },
            line_ends,
            depth: 0,
            keyword: None,
            name: None,
            extra: Vec::new(),
            lines: &[],
        }
    }

    fn peek(&self) -> &Token {
        self.tokens.get(self.pos).unwrap_or(&self.end)
    }

    fn at_end(&self) -> bool {
        self.pos >= self.tokens.len()
    }

    fn bump(&mut self) -> Token {
        let t = self.peek().clone();
        self.pos = (self.pos + 1).min(self.tokens.len());
        t
    }

    fn eat(&mut self, kind: &TokenKind) -> Option<Token> {
        (self.peek().kind == *kind).then(|| self.bump())
    }

    /// The error for finding something other than `expected` at the current token.
    fn unexpected(&self, expected: &str) -> SyntaxError {
        let found = self.peek();
        if let TokenKind::Error(message) = &found.kind {
            return SyntaxError::new(found.span, message.clone());
        }
        if let Some(error) = self.misplaced_comparison() {
            return error;
        }
        let found_text = if self.at_end() {
            self.end.text.clone()
        } else {
            found.describe()
        };
        let message = match self.pos.checked_sub(1).and_then(|i| self.tokens.get(i)) {
            Some(prev) => format!(
                "expected {expected} after '{}', found {found_text}",
                prev.text
            ),
            None => format!("expected {expected}, found {found_text}"),
        };
        SyntaxError::new(found.span, message)
    }

    /// The error for a comparison at the current token used like an operator (after a name,
    /// number, `)` or unit) where none may stand: outside a `require`, or inside parentheses or
    /// function arguments within one. `None` if the current token is no such comparison.
    fn misplaced_comparison(&self) -> Option<SyntaxError> {
        let found = self.peek();
        let op = found.comparison()?;
        if self.keyword.is_some() && self.pos <= 1 {
            return None; // Right after the statement keyword.
        }
        let prev = self.tokens.get(self.pos.checked_sub(1)?)?;
        if !matches!(
            prev.kind,
            TokenKind::Ident | TokenKind::Num(_) | TokenKind::RParen | TokenKind::Unit(_)
        ) {
            return None;
        }
        let op = op.symbol();
        let message = if self.keyword == Some("require") {
            format!(
                "the comparison '{op}' of a 'require' cannot be inside parentheses or function \
                 arguments; write 'require A {op} B'"
            )
        } else {
            format!("unexpected '{op}': {ONLY_IN_REQUIRE}")
        };
        Some(SyntaxError::new(found.span, message))
    }

    fn expect(&mut self, kind: &TokenKind, expected: &str) -> PResult<Token> {
        self.eat(kind).ok_or_else(|| self.unexpected(expected))
    }

    fn expect_end(&self, expected: &str) -> PResult<()> {
        if self.at_end() {
            Ok(())
        } else {
            Err(self.unexpected(expected))
        }
    }

    fn ident(&mut self, expected: &str) -> PResult<Ident> {
        let t = self.expect(&TokenKind::Ident, expected)?;
        Ok(Ident {
            name: t.text,
            span: t.span,
        })
    }

    /// The span from the start of `first` to the end of `last`, or to the end of `first`'s line
    /// if `last` is on a later line.
    fn span_between(&self, first: Span, last: Span) -> Span {
        let end = if first.line == last.line {
            last.col.saturating_add(last.len)
        } else {
            self.line_ends
                .get(&first.line)
                .copied()
                .unwrap_or(first.col)
        };
        Span {
            len: end.saturating_sub(first.col).max(1),
            ..first
        }
    }

    // ----- statements -----

    fn statement(&mut self, doc: Option<String>) -> PResult<Statement> {
        let kw = self.peek().clone();
        let keyword = KEYWORDS
            .iter()
            .copied()
            .find(|k| kw.kind == TokenKind::Ident && kw.text == *k);
        let Some(keyword) = keyword else {
            let mut message = self.unexpected(EXPECTED_STATEMENT);
            if kw.kind == TokenKind::Ident {
                message.message += &did_you_mean(&kw.text, KEYWORDS);
            }
            return Err(message);
        };
        self.keyword = Some(keyword);
        self.bump();
        let span = kw.span;
        let stmt = match keyword {
            "model" => {
                let name = self.ident("a model name")?;
                Statement::Model(name, span)
            }
            "param" => Statement::Param(self.param(span, doc)?),
            "const" => {
                let name = self.defined_name()?;
                self.expect(&TokenKind::Eq, "'='")?;
                let value = self.number()?;
                let unit = self.unit();
                Statement::Const(Const {
                    name,
                    value,
                    unit,
                    doc,
                    span,
                })
            }
            "input" | "index" => {
                let name = self.defined_name()?;
                let unit = self.unit();
                let decl = Decl {
                    name,
                    unit,
                    doc,
                    span,
                };
                if keyword == "input" {
                    Statement::Input(decl)
                } else {
                    Statement::Index(decl)
                }
            }
            "require" => Statement::Require(self.require(span, doc)?),
            "state" => Statement::State(self.state(span, doc)?),
            "equation" => {
                let lhs = self.expr()?.expr;
                self.expect(&TokenKind::Eq, "'='")?;
                let value = self.expr()?.expr;
                self.expect_end("an operator or end of line")?;
                Statement::Equation(Equation {
                    lhs,
                    value,
                    doc,
                    span,
                })
            }
            _ => {
                let name = self.defined_name()?;
                self.expect(&TokenKind::Eq, "'='")?;
                let value = self.expr()?.expr;
                let def = Let {
                    name,
                    value,
                    doc,
                    span,
                };
                self.expect_end("an operator or end of line")?;
                if keyword == "let" {
                    Statement::Let(def)
                } else {
                    Statement::Response(def)
                }
            }
        };
        self.expect_end("end of line")?;
        Ok(stmt)
    }

    /// The rest of `state NAME [unit]` or `state NAME[INDEX] [unit]`, after the keyword at `span`.
    /// A `[...]` written right after the name, without a space, is the family's index; after a
    /// space it is the unit.
    fn state(&mut self, span: Span, doc: Option<String>) -> PResult<State> {
        let name = self.defined_name()?;
        let adjacent = self.peek().span.line == name.span.line
            && self.peek().span.col == name.span.col.saturating_add(name.span.len);
        let index = match &self.peek().kind {
            TokenKind::Unit(_) if adjacent => {
                let token = self.bump();
                Some(index_name(&token, &name.name)?)
            }
            _ => None,
        };
        let unit = self.unit();
        Ok(State {
            name,
            index,
            unit,
            doc,
            span,
        })
    }

    /// The rest of `require LHS OP RHS`, after the keyword at `span`.
    fn require(&mut self, span: Span, doc: Option<String>) -> PResult<Require> {
        let first = self.pos;
        let lhs = self.expr()?.expr;
        let Some(op) = self.peek().comparison() else {
            return Err(self.unexpected("a comparison (<, <=, >, >=)"));
        };
        self.bump();
        let rhs = self.expr()?.expr;
        if self.peek().comparison().is_some() {
            return Err(SyntaxError::new(
                self.peek().span,
                "only one comparison per 'require'; write two 'require' lines",
            ));
        }
        self.expect_end("an operator or end of line")?;
        let text = self.quote(&self.tokens[first..self.pos]);
        Ok(Require {
            lhs,
            op,
            rhs,
            text,
            doc,
            span,
        })
    }

    /// The source text of `tokens` (which are in file order) as written, without comments: per
    /// line, from the start of its first token to the end of its last, joined by single spaces.
    /// Without the source lines, the token texts joined by spaces.
    fn quote(&self, tokens: &[Token]) -> String {
        let mut pieces: Vec<String> = Vec::new();
        let mut i = 0;
        while i < tokens.len() {
            let line = tokens[i].span.line;
            let mut j = i;
            while j + 1 < tokens.len() && tokens[j + 1].span.line == line {
                j += 1;
            }
            let source = usize::try_from(line)
                .ok()
                .and_then(|l| l.checked_sub(1))
                .and_then(|l| self.lines.get(l));
            let piece = match source {
                Some(source) => {
                    let start = tokens[i].span.col.saturating_sub(1) as usize;
                    let end =
                        tokens[j].span.col.saturating_sub(1) as usize + tokens[j].span.len as usize;
                    source
                        .chars()
                        .skip(start)
                        .take(end.saturating_sub(start))
                        .collect()
                }
                None => tokens[i..=j]
                    .iter()
                    .map(|t| t.text.as_str())
                    .collect::<Vec<_>>()
                    .join(" "),
            };
            pieces.push(piece);
            i = j + 1;
        }
        pieces.join(" ").trim().to_string()
    }

    /// The name after a defining keyword; remembered in case the statement breaks later.
    fn defined_name(&mut self) -> PResult<Ident> {
        let name = self.ident("a name")?;
        self.name = Some(name.name.clone());
        Ok(name)
    }

    /// A number with an optional leading minus sign.
    fn number(&mut self) -> PResult<f64> {
        let negative = self.eat(&TokenKind::Minus).is_some();
        match self.peek().kind {
            TokenKind::Num(v) => {
                self.bump();
                Ok(if negative { -v } else { v })
            }
            _ => Err(self.unexpected("a number")),
        }
    }

    /// An optional `[unit]`; an empty unit counts as none.
    fn unit(&mut self) -> Option<String> {
        match &self.peek().kind {
            TokenKind::Unit(text) => {
                let text = text.clone();
                self.bump();
                (!text.is_empty()).then_some(text)
            }
            _ => None,
        }
    }

    fn param(&mut self, span: Span, doc: Option<String>) -> PResult<Param> {
        let name = self.defined_name()?;
        self.expect(&TokenKind::Eq, "'='")?;
        let mean = self.number()?;
        let unit = self.unit();
        let mut spread: Option<Spread> = None;
        let mut dist: Option<DistKind> = None;
        while !self.at_end() {
            let opt = self.peek().clone();
            if opt.kind != TokenKind::Ident {
                return Err(
                    self.unexpected("an option (cov, sd, normal, lognormal) or end of line")
                );
            }
            let (text, who) = (opt.text.as_str(), &name.name);
            let twice = || format!("option '{text}' is given twice for parameter '{who}'");
            match text {
                "cov" | "sd" => {
                    self.bump();
                    let value = self.number()?;
                    let given = if text == "cov" {
                        Spread::Cov(value)
                    } else {
                        Spread::Sd(value)
                    };
                    match spread {
                        None => spread = Some(given),
                        Some(first) if discriminant(&first) == discriminant(&given) => {
                            self.extra.push(SyntaxError::new(opt.span, twice()));
                        }
                        Some(_) => self.extra.push(SyntaxError::new(
                            opt.span,
                            format!("parameter '{who}' has both 'sd' and 'cov'; give only one"),
                        )),
                    }
                }
                "normal" | "lognormal" => {
                    self.bump();
                    let given = if text == "normal" {
                        DistKind::Normal
                    } else {
                        DistKind::LogNormal
                    };
                    match dist {
                        None => dist = Some(given),
                        Some(first) if first == given => {
                            self.extra.push(SyntaxError::new(opt.span, twice()));
                        }
                        Some(_) => self.extra.push(SyntaxError::new(
                            opt.span,
                            format!(
                                "parameter '{who}' has both 'normal' and 'lognormal'; give only one"
                            ),
                        )),
                    }
                }
                _ => {
                    let hint = did_you_mean(text, ["cov", "sd", "normal", "lognormal"]);
                    return Err(SyntaxError::new(
                        opt.span,
                        format!(
                            "unknown option '{text}' for parameter '{who}'; \
                             expected cov, sd, normal or lognormal{hint}"
                        ),
                    ));
                }
            }
        }
        Ok(Param {
            name,
            mean,
            unit,
            spread: spread.unwrap_or(Spread::Cov(0.0)),
            dist: dist.unwrap_or(DistKind::Normal),
            doc,
            span,
        })
    }

    // ----- expressions -----

    /// An expression: `+ -` (left-associative), then `* /` (left-associative), then prefix `-`,
    /// then `^` (right-associative, and binding tighter than a `-` in front of its base), then
    /// primaries.
    fn expr(&mut self) -> PResult<Node> {
        self.expr_bp(0)
    }

    /// Parses an expression whose operators all bind at least as tightly as `min_bp` (Pratt
    /// parsing; see [`binding_power`]). Each call is one level of recursion; on an error the
    /// parser is abandoned, so `depth` need not be restored then.
    fn expr_bp(&mut self, min_bp: u8) -> PResult<Node> {
        if self.depth >= MAX_DEPTH {
            return Err(SyntaxError::new(
                self.peek().span,
                "expression nested too deeply",
            ));
        }
        self.depth += 1;
        let mut lhs = if self.peek().kind == TokenKind::Minus {
            self.negation()?
        } else {
            self.primary()?
        };
        while let Some((op, left_bp, right_bp)) = binding_power(&self.peek().kind) {
            if left_bp < min_bp {
                break;
            }
            self.bump();
            let rhs = self.expr_bp(right_bp)?;
            lhs = self.binary(op, lhs, rhs)?;
        }
        self.depth -= 1;
        Ok(lhs)
    }

    /// A prefix `-` and its operand.
    fn negation(&mut self) -> PResult<Node> {
        let minus = self.bump().span;
        let operand = self.expr_bp(NEG_BP)?;
        let span = self.span_between(minus, operand.last);
        let expr = Expr::Neg(Box::new(operand.expr), span);
        node(
            expr,
            minus,
            operand.last,
            operand.depth + 1,
            operand.nest + 1,
        )
    }

    fn binary(&self, op: BinOp, lhs: Node, rhs: Node) -> PResult<Node> {
        let span = self.span_between(lhs.first, rhs.last);
        let depth = lhs.depth.max(rhs.depth) + 1;
        // a chain continues on the left (`a + b + c`) or, for `^`, on the right
        let nest = if op == BinOp::Pow {
            (lhs.nest + 1).max(rhs.nest)
        } else {
            lhs.nest.max(rhs.nest + 1)
        };
        let (first, last) = (lhs.first, rhs.last);
        let expr = Expr::Binary {
            op,
            lhs: Box::new(lhs.expr),
            rhs: Box::new(rhs.expr),
            span,
        };
        node(expr, first, last, depth, nest)
    }

    /// A primary followed by any number of postfix primes (`ys''`, `q[j]'`): a prime binds
    /// tighter than `^` and applies to whatever stands before it (the checker allows only
    /// states).
    fn primary(&mut self) -> PResult<Node> {
        let mut atom = self.atom()?;
        while let Some(prime) = self.eat(&TokenKind::Prime) {
            let span = self.span_between(atom.first, prime.span);
            let expr = Expr::Prime(Box::new(atom.expr), span);
            atom = node(expr, atom.first, prime.span, atom.depth + 1, atom.nest + 1)?;
        }
        Ok(atom)
    }

    /// A number, a name, an indexed name `name[index]`, a call `name(args)`, or a parenthesised
    /// expression.
    fn atom(&mut self) -> PResult<Node> {
        let span = self.peek().span;
        match self.peek().kind {
            TokenKind::Num(v) => {
                self.bump();
                node(Expr::Num(v, span), span, span, 1, 1)
            }
            TokenKind::Ident => {
                let name = self.bump().text;
                let id = Ident { name, span };
                match self.peek().kind {
                    TokenKind::LParen => self.call(id),
                    TokenKind::Unit(_) => {
                        let bracket = self.bump();
                        let index = index_name(&bracket, &id.name)?;
                        let span = self.span_between(span, bracket.span);
                        let expr = Expr::Index {
                            name: id,
                            index,
                            span,
                        };
                        node(expr, span, bracket.span, 1, 1)
                    }
                    _ => node(Expr::Var(id), span, span, 1, 1),
                }
            }
            TokenKind::LParen => {
                self.bump();
                let inner = self.expr()?;
                let close = self.expect(&TokenKind::RParen, "')'")?;
                node(inner.expr, span, close.span, inner.depth, inner.nest)
            }
            _ => Err(self.unexpected("an expression")),
        }
    }

    /// The argument list of a call, from its `(`.
    fn call(&mut self, func: Ident) -> PResult<Node> {
        self.bump();
        let mut args = Vec::new();
        let (mut depth, mut nest) = (0, 0);
        let close = match self.eat(&TokenKind::RParen) {
            Some(close) => close,
            None => loop {
                let arg = self.expr()?;
                depth = depth.max(arg.depth);
                nest = nest.max(arg.nest);
                args.push(arg.expr);
                if self.eat(&TokenKind::Comma).is_none() {
                    break self.expect(&TokenKind::RParen, "',' or ')'")?;
                }
            },
        };
        let first = func.span;
        let span = self.span_between(first, close.span);
        node(
            Expr::Call { func, args, span },
            first,
            close.span,
            depth + 1,
            nest + 1,
        )
    }
}

/// The index name inside the `[...]` token `bracket` written after `family`: a single name
/// (`q[j]`), with its own span.
fn index_name(bracket: &Token, family: &str) -> PResult<Ident> {
    let TokenKind::Unit(inner) = &bracket.kind else {
        return Err(SyntaxError::new(bracket.span, "expected '[index]'"));
    };
    let mut chars = inner.chars();
    let is_name = chars
        .next()
        .is_some_and(|c| c.is_ascii_alphabetic() || c == '_')
        && chars.all(|c| c.is_ascii_alphanumeric() || c == '_');
    if !is_name {
        return Err(SyntaxError::new(
            bracket.span,
            format!(
                "a family of states is indexed by the index name alone, like {family}[j]; \
                 found {}",
                bracket.describe()
            ),
        ));
    }
    // Columns of the name: after the `[` and any spaces before it.
    let leading = bracket
        .text
        .chars()
        .skip(1)
        .take_while(|c| c.is_whitespace())
        .count();
    let col = bracket
        .span
        .col
        .saturating_add(1)
        .saturating_add(to_u32(leading));
    Ok(Ident {
        name: inner.clone(),
        span: Span {
            line: bracket.span.line,
            col,
            len: to_u32(inner.chars().count()).max(1),
        },
    })
}

/// Builds a node of tree depth `depth` and nesting `nest`, failing if either is too deep.
fn node(expr: Expr, first: Span, last: Span, depth: u32, nest: u32) -> PResult<Node> {
    if nest > MAX_DEPTH {
        return Err(SyntaxError::new(first, "expression nested too deeply"));
    }
    if depth > MAX_TREE_DEPTH {
        return Err(SyntaxError::new(
            first,
            format!(
                "expression too long: more than {MAX_TREE_DEPTH} operations in a row; split it \
                 into 'let's"
            ),
        ));
    }
    Ok(Node {
        expr,
        first,
        last,
        depth,
        nest,
    })
}

/// How tightly a prefix `-` binds its operand: tighter than `*`, looser than `^`.
const NEG_BP: u8 = 5;

/// For a binary operator token: the operator and its left and right binding powers. Left
/// associativity has right > left, right associativity right < left.
fn binding_power(kind: &TokenKind) -> Option<(BinOp, u8, u8)> {
    match kind {
        TokenKind::Plus => Some((BinOp::Add, 1, 2)),
        TokenKind::Minus => Some((BinOp::Sub, 1, 2)),
        TokenKind::Star => Some((BinOp::Mul, 3, 4)),
        TokenKind::Slash => Some((BinOp::Div, 3, 4)),
        TokenKind::Caret => Some((BinOp::Pow, 7, 6)),
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::super::ast::CmpOp;
    use super::*;

    fn sp(line: u32, col: u32, len: u32) -> Span {
        Span { line, col, len }
    }

    fn expr(src: &str) -> Expr {
        match parse_expression(src, "f", 0) {
            Ok(e) => e,
            Err(d) => panic!("{src}: {d:?}"),
        }
    }

    fn expr_err(src: &str) -> String {
        match parse_expression(src, "f", 0) {
            Ok(e) => panic!("{src} parsed as {e:?}"),
            Err(d) => format!("{}:{}: {}", d[0].span.line, d[0].span.col, d[0].message),
        }
    }

    /// Writes an expression fully parenthesised, to compare structure.
    fn show(e: &Expr) -> String {
        match e {
            Expr::Num(v, _) => v.to_string(),
            Expr::Var(id) => id.name.clone(),
            Expr::Neg(x, _) => format!("(-{})", show(x)),
            Expr::Binary { op, lhs, rhs, .. } => {
                let op = match op {
                    BinOp::Add => "+",
                    BinOp::Sub => "-",
                    BinOp::Mul => "*",
                    BinOp::Div => "/",
                    BinOp::Pow => "^",
                };
                format!("({} {op} {})", show(lhs), show(rhs))
            }
            Expr::Call { func, args, .. } => {
                let args: Vec<String> = args.iter().map(show).collect();
                format!("{}({})", func.name, args.join(", "))
            }
            Expr::Index { name, index, .. } => format!("{}[{}]", name.name, index.name),
            Expr::Prime(x, _) => format!("{}'", show(x)),
        }
    }

    #[test]
    fn precedence_and_associativity() {
        for (src, want) in [
            ("-x^2", "(-(x ^ 2))"),
            ("a-b-c", "((a - b) - c)"),
            ("2^3^2", "(2 ^ (3 ^ 2))"),
            ("2^-1", "(2 ^ (-1))"),
            ("a+b*c", "(a + (b * c))"),
            ("a/b*c", "((a / b) * c)"),
            ("-a*b", "((-a) * b)"),
            ("--a", "(-(-a))"),
            ("(a+b)*c", "((a + b) * c)"),
            ("f()", "f()"),
            ("min(a, b+1)", "min(a, (b + 1))"),
            ("2^-x^2", "(2 ^ (-(x ^ 2)))"),
        ] {
            assert_eq!(show(&expr(src)), want, "{src}");
        }
    }

    #[test]
    fn expression_spans() {
        let e = expr("  (j*pi/L)^2 * sqrt(E)");
        let Expr::Binary { span, lhs, rhs, .. } = &e else {
            panic!("{e:?}")
        };
        assert_eq!(*span, sp(1, 3, 20));
        assert_eq!(lhs.span(), sp(1, 3, 10));
        let Expr::Binary { lhs: inner, .. } = &**lhs else {
            panic!()
        };
        assert_eq!(inner.span(), sp(1, 4, 6));
        assert_eq!(rhs.span(), sp(1, 16, 7));
        assert_eq!(expr("- x").span(), sp(1, 1, 3));
    }

    #[test]
    fn multi_line_spans_end_at_the_end_of_the_first_line() {
        let e = expr("a +  # c\n   b");
        assert_eq!(e.span(), sp(1, 1, 3));
        let e = parse_expression("f(a,\n b)", "f", 10).unwrap_or_else(|d| panic!("{d:?}"));
        assert_eq!(e.span(), sp(11, 1, 4));
    }

    #[test]
    fn expression_errors() {
        assert_eq!(
            expr_err("2 *"),
            "1:4: expected an expression after '*', found end of input"
        );
        assert_eq!(
            expr_err(""),
            "1:1: expected an expression, found end of input"
        );
        assert_eq!(
            expr_err("a b"),
            "1:3: expected an operator or end of input after 'a', found 'b'"
        );
        assert_eq!(
            expr_err("(a"),
            "1:3: expected ')' after 'a', found end of input"
        );
        assert_eq!(
            expr_err("f(a b)"),
            "1:5: expected ',' or ')' after 'a', found 'b'"
        );
        assert_eq!(
            expr_err("f(a,)"),
            "1:5: expected an expression after ',', found ')'"
        );
        assert_eq!(expr_err("a @ b"), "1:3: unexpected character '@'");
        assert_eq!(expr_err("2pi"), "1:1: invalid number '2pi'");
    }

    #[test]
    fn deep_nesting_is_rejected() {
        for src in [
            "(".repeat(10_000) + "x" + &")".repeat(10_000),
            "-".repeat(10_000) + "x",
            vec!["x"; 10_000].join("^"),
            "f(".repeat(10_000) + "x" + &")".repeat(10_000),
        ] {
            assert!(expr_err(&src).ends_with("expression nested too deeply"));
        }
        let ok = "(".repeat(200) + "x" + &")".repeat(200);
        expr(&ok);
        // a flat chain is not nesting; a very long one is refused as too long
        expr(&vec!["x"; 300].join("+"));
        assert!(expr_err(&vec!["x"; 10_000].join("+")).contains("expression too long"));
    }

    #[test]
    fn statements_continue_after_operators_commas_and_open_parens() {
        let src = "let a = 1 +\n  2 # one\nlet b = f(1,\n\n 2)\nlet c = (1\nlet d = 4\n";
        let out = parse_file(src, "m");
        let names: Vec<_> = out
            .model
            .lets
            .iter()
            .map(|l| l.name.name.as_str())
            .collect();
        assert_eq!(names, ["a", "b", "d"]);
        assert_eq!(out.model.lets[0].doc.as_deref(), Some("one"));
        assert_eq!(out.diagnostics.len(), 1);
        assert_eq!(
            out.diagnostics[0].message,
            "expected ')' after '1', found end of line"
        );
        assert_eq!(out.diagnostics[0].span, sp(6, 11, 1));
        assert_eq!(out.broken.names, HashSet::from(["c".to_string()]));
        assert!(out.broken.uncertain_usage);
    }

    #[test]
    fn statement_errors() {
        let cases = [
            ("lett a = 1", "1:1: expected a statement (model, param, const, input, index, state, let, equation, response, require), found 'lett' (did you mean 'let'?)"),
            ("(", "1:1: expected a statement (model, param, const, input, index, state, let, equation, response, require), found '('"),
            ("let = 1", "1:5: expected a name after 'let', found '='"),
            ("let a 1", "1:7: expected '=' after 'a', found '1'"),
            ("let a = b *", "1:12: expected an expression after '*', found end of line"),
            ("let a = b c", "1:11: expected an operator or end of line after 'b', found 'c'"),
            ("param x = y", "1:11: expected a number after '=', found 'y'"),
            ("param x = -", "1:12: expected a number after '-', found end of line"),
            ("param x = 1 kov 0.1", "1:13: unknown option 'kov' for parameter 'x'; expected cov, sd, normal or lognormal (did you mean 'cov'?)"),
            ("param x = 1 cov", "1:16: expected a number after 'cov', found end of line"),
            ("param x = 1 cov 1 [m]", "1:19: expected an option (cov, sd, normal, lognormal) or end of line after '1', found '[m]'"),
            ("param x = 1 [m", "1:13: unclosed '[': a unit must end with ']' on the same line"),
            ("const g = 9.81 [m] x", "1:20: expected end of line after '[m]', found 'x'"),
            ("input x y", "1:9: expected end of line after 'x', found 'y'"),
            ("model", "1:6: expected a model name after 'model', found end of line"),
            ("model a\nmodel b", "2:1: the model is named twice (first at line 1)"),
            ("param x = 1 cov 0.1 cov 0.2", "1:21: option 'cov' is given twice for parameter 'x'"),
            ("param x = 1 sd 1 cov 0.2", "1:18: parameter 'x' has both 'sd' and 'cov'; give only one"),
            ("param x = 1 normal normal", "1:20: option 'normal' is given twice for parameter 'x'"),
            ("param x = 1 lognormal normal", "1:23: parameter 'x' has both 'normal' and 'lognormal'; give only one"),
        ];
        for (src, want) in cases {
            let out = parse_file(src, "m");
            let got: Vec<String> = out
                .diagnostics
                .iter()
                .map(|d| format!("{}:{}: {}", d.span.line, d.span.col, d.message))
                .collect();
            assert_eq!(got, [want], "{src}");
        }
    }

    #[test]
    fn param_options_in_any_order_with_defaults() {
        let out = parse_file(
            "param a = 1\nparam b = -2 [kg] lognormal sd 0.5 # d\nparam c = .5 [] cov -0.1 normal",
            "m",
        );
        assert!(out.diagnostics.is_empty(), "{:?}", out.diagnostics);
        let p = &out.model.params;
        assert_eq!(
            (p[0].mean, p[0].spread, p[0].dist, &p[0].unit),
            (1.0, Spread::Cov(0.0), DistKind::Normal, &None)
        );
        assert_eq!(
            (p[1].mean, p[1].spread, p[1].dist),
            (-2.0, Spread::Sd(0.5), DistKind::LogNormal)
        );
        assert_eq!(
            (p[1].unit.as_deref(), p[1].doc.as_deref()),
            (Some("kg"), Some("d"))
        );
        assert_eq!(
            (p[2].mean, p[2].spread, &p[2].unit),
            (0.5, Spread::Cov(-0.1), &None)
        );
    }

    /// Parses `src` (which must be free of syntax errors) and returns its requirements.
    fn requires(src: &str) -> Vec<Require> {
        let out = parse_file(src, "m");
        assert!(out.diagnostics.is_empty(), "{src}: {:?}", out.diagnostics);
        out.model.requires
    }

    /// The syntax errors of `src` as `line:col: message`.
    fn syntax_errors(src: &str) -> Vec<String> {
        parse_file(src, "m")
            .diagnostics
            .iter()
            .map(|d| format!("{}:{}: {}", d.span.line, d.span.col, d.message))
            .collect()
    }

    #[test]
    fn require_with_each_operator() {
        for (src, lhs, op, rhs) in [
            ("require zeta < 1", "zeta", CmpOp::Lt, "1"),
            ("require 0 <= x", "0", CmpOp::Le, "x"),
            ("require m_s + m_u > 0", "(m_s + m_u)", CmpOp::Gt, "0"),
            (
                "require -x^2 >= min(a, b) * 2",
                "(-(x ^ 2))",
                CmpOp::Ge,
                "(min(a, b) * 2)",
            ),
        ] {
            let r = requires(src);
            assert_eq!(r.len(), 1, "{src}");
            assert_eq!(
                (show(&r[0].lhs), r[0].op, show(&r[0].rhs)),
                (lhs.to_string(), op, rhs.to_string()),
                "{src}"
            );
        }
    }

    #[test]
    fn require_text_doc_and_spans() {
        let src = "param zeta = 0.05\n  require   zeta  <  1    # below critical  \n\
                   require 0 <= x\nrequire x <=  # on the span\n    L   # right end\n\
                   require\tx>=0";
        let r = requires(src);
        let got: Vec<_> = r
            .iter()
            .map(|r| (r.text.as_str(), r.doc.as_deref(), r.span))
            .collect();
        assert_eq!(
            got,
            [
                ("zeta  <  1", Some("below critical"), sp(2, 3, 7)),
                ("0 <= x", None, sp(3, 1, 7)),
                ("x <= L", Some("on the span right end"), sp(4, 1, 7)),
                ("x>=0", None, sp(6, 1, 7)),
            ]
        );
        assert_eq!(r[0].lhs.span(), sp(2, 13, 4));
        assert_eq!(r[0].rhs.span(), sp(2, 22, 1));
        // A multi-line condition's spans run to the end of their first line.
        assert!(matches!(&r[2].rhs, Expr::Var(id) if id.name == "L" && id.span == sp(5, 5, 1)));
    }

    #[test]
    fn require_starts_a_new_statement() {
        let out = parse_file(
            "let a = (1
require 0 <= x
require x < 1
",
            "m",
        );
        assert_eq!(out.diagnostics.len(), 1, "{:?}", out.diagnostics);
        assert_eq!(out.model.requires.len(), 2);
        // A broken require does not make the use of names uncertain.
        let out = parse_file(
            "require x <
response W = 1",
            "m",
        );
        assert_eq!(out.diagnostics.len(), 1);
        assert!(!out.broken.uncertain_usage);
        assert!(out.broken.names.is_empty());
    }

    #[test]
    fn require_errors() {
        let cases = [
            ("require 0 <= x <= L", "1:16: only one comparison per 'require'; write two 'require' lines"),
            ("require a < b > c < d", "1:15: only one comparison per 'require'; write two 'require' lines"),
            ("require x <", "1:12: expected an expression after '<', found end of line"),
            ("require x < # c", "1:12: expected an expression after '<', found end of line"),
            ("require x", "1:10: expected a comparison (<, <=, >, >=) after 'x', found end of line"),
            ("require", "1:8: expected an expression after 'require', found end of line"),
            ("require < 1", "1:9: expected an expression after 'require', found '<'"),
            ("require x = 1", "1:11: expected a comparison (<, <=, >, >=) after 'x', found '='"),
            ("require x 1", "1:11: expected a comparison (<, <=, >, >=) after 'x', found '1'"),
            ("require x < 1 2", "1:15: expected an operator or end of line after '1', found '2'"),
            ("require x < < 1", "1:13: expected an expression after '<', found '<'"),
            ("require x << 1", "1:12: expected an expression after '<', found '<'"),
            ("require (x < 1)", "1:12: the comparison '<' of a 'require' cannot be inside parentheses or function arguments; write 'require A < B'"),
            ("require min(x >= 1, 2) < 3", "1:15: the comparison '>=' of a 'require' cannot be inside parentheses or function arguments; write 'require A >= B'"),
            ("requir x < 1", "1:1: expected a statement (model, param, const, input, index, state, let, equation, response, require), found 'requir' (did you mean 'require'?)"),
            ("let a = b < c", "1:11: unexpected '<': comparisons are only allowed in a 'require' statement"),
            ("response W = (b >= c)", "1:17: unexpected '>=': comparisons are only allowed in a 'require' statement"),
            ("let a = f(b > c)", "1:13: unexpected '>': comparisons are only allowed in a 'require' statement"),
            ("param a = 1 <= 2", "1:13: unexpected '<=': comparisons are only allowed in a 'require' statement"),
            ("param a = 1 [m] > 2", "1:17: unexpected '>': comparisons are only allowed in a 'require' statement"),
            ("input x >", "1:9: unexpected '>': comparisons are only allowed in a 'require' statement"),
            ("param a = <", "1:11: expected a number after '=', found '<'"),
            ("let < = 1", "1:5: expected a name after 'let', found '<'"),
            ("< x", "1:1: expected a statement (model, param, const, input, index, state, let, equation, response, require), found '<'"),
        ];
        for (src, want) in cases {
            assert_eq!(syntax_errors(src), [want], "{src}");
        }
    }

    #[test]
    fn comparisons_in_lone_expressions_are_errors() {
        assert_eq!(
            expr_err("a <= b"),
            "1:3: unexpected '<=': comparisons are only allowed in a 'require' statement"
        );
        assert_eq!(
            expr_err("a +\n< b"),
            "2:1: expected an expression after '+', found '<'"
        );
    }

    #[test]
    fn primes_bind_tighter_than_powers_and_apply_to_indexed_names() {
        for (src, want) in [
            ("ys''", "ys''"),
            ("q[j]'", "q[j]'"),
            ("-ys'^2", "(-(ys' ^ 2))"),
            ("2^ys'", "(2 ^ ys')"),
            ("a*q[ j ]''", "(a * q[j]'')"),
            ("sin(x)'", "sin(x)'"),
            ("(a+b)'", "(a + b)'"),
            ("sum(j, phi*q[j]')", "sum(j, (phi * q[j]'))"),
        ] {
            assert_eq!(show(&expr(src)), want, "{src}");
        }
    }

    #[test]
    fn spans_of_indexed_names_and_primes() {
        let e = expr(" q[ j ]''");
        let Expr::Prime(inner, span) = &e else {
            panic!("{e:?}")
        };
        assert_eq!(*span, sp(1, 2, 8));
        let Expr::Prime(index, span) = &**inner else {
            panic!("{inner:?}")
        };
        assert_eq!(*span, sp(1, 2, 7));
        let Expr::Index { name, index, span } = &**index else {
            panic!("{index:?}")
        };
        assert_eq!(
            (name.span, index.span, *span),
            (sp(1, 2, 1), sp(1, 5, 1), sp(1, 2, 6))
        );
        assert_eq!(index.name, "j");
    }

    #[test]
    fn an_index_is_a_single_name() {
        assert_eq!(
            expr_err("q[j+1]"),
            "1:2: a family of states is indexed by the index name alone, like q[j]; found '[j+1]'"
        );
        assert_eq!(
            expr_err("q[]"),
            "1:2: a family of states is indexed by the index name alone, like q[j]; found '[]'"
        );
        assert_eq!(
            expr_err("2 [m]"),
            "1:3: expected an operator or end of input after '2', found '[m]'"
        );
        assert_eq!(expr_err("ys\""), "1:3: unexpected character '\"'");
    }

    #[test]
    fn state_and_equation_statements() {
        let src = "state ys   [m]   # sprung\nstate q[j] [m]  # modal\nstate z\n\
                   equation ys'' = -k*ys  # motion\nequation q[j]'' = -q[j]' -\n  q[j]\n";
        let out = parse_file(src, "m");
        assert!(out.diagnostics.is_empty(), "{:?}", out.diagnostics);
        let states: Vec<_> = out
            .model
            .states
            .iter()
            .map(|s| {
                (
                    s.name.name.as_str(),
                    s.index.as_ref().map(|i| (i.name.as_str(), i.span)),
                    s.unit.as_deref(),
                    s.doc.as_deref(),
                    s.span,
                )
            })
            .collect();
        assert_eq!(
            states,
            [
                ("ys", None, Some("m"), Some("sprung"), sp(1, 1, 5)),
                (
                    "q",
                    Some(("j", sp(2, 9, 1))),
                    Some("m"),
                    Some("modal"),
                    sp(2, 1, 5)
                ),
                ("z", None, None, None, sp(3, 1, 5)),
            ]
        );
        let eqs: Vec<_> = out
            .model
            .equations
            .iter()
            .map(|e| (show(&e.lhs), show(&e.value), e.doc.as_deref(), e.span))
            .collect();
        assert_eq!(
            eqs,
            [
                (
                    "ys''".to_string(),
                    "((-k) * ys)".to_string(),
                    Some("motion"),
                    sp(4, 1, 8)
                ),
                (
                    "q[j]''".into(),
                    "((-q[j]') - q[j])".into(),
                    None,
                    sp(5, 1, 8)
                ),
            ]
        );
    }

    #[test]
    fn state_and_equation_errors() {
        let cases = [
            ("state", "1:6: expected a name after 'state', found end of line"),
            ("state q[j] [m] x", "1:16: expected end of line after '[m]', found 'x'"),
            ("state q[j k]", "1:8: a family of states is indexed by the index name alone, like q[j]; found '[j k]'"),
            ("equation ys''", "1:14: expected '=' after ''', found end of line"),
            ("equation ys'' = ", "1:16: expected an expression after '=', found end of line"),
            ("equation ys'' = 1 = 2", "1:19: expected an operator or end of line after '1', found '='"),
            ("equation = 1", "1:10: expected an expression after 'equation', found '='"),
        ];
        for (src, want) in cases {
            assert_eq!(syntax_errors(src), [want], "{src}");
        }
        // A broken state makes whether the model is coupled unknown; a broken equation, which
        // names the model uses.
        let out = parse_file("state q[j k]\nequation y'' = (", "m");
        assert!(out.broken.states && out.broken.uncertain_usage);
        assert_eq!(out.broken.names, HashSet::from(["q".to_string()]));
    }

    #[test]
    fn keywords_are_names_inside_expressions() {
        let out = parse_file("let model = let + index\n", "m");
        assert!(out.diagnostics.is_empty(), "{:?}", out.diagnostics);
        assert_eq!(show(&out.model.lets[0].value), "(let + index)");
    }
}
