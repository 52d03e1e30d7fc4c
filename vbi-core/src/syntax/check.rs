//! Checks a parsed [`Model`] for mistakes the grammar cannot catch: names defined twice, unknown
//! or misplaced names, unused definitions, bad parameter values, wrong function calls, and
//! `require` conditions that use what they may not, and the rules of coupled models (states
//! declared once, one family indexed by the model's index, one equation per state whose primes
//! give its order, uses of states with fewer primes than their order and with their index in
//! scope, no states in a `require`, no `integral` next to states).
//!
//! Every problem is collected; the checks never stop at the first one.

use std::collections::{BTreeSet, HashMap};

use super::ast::{BinOp, Diagnostic, DistKind, Equation, Expr, Ident, Model, Span, Spread, State};
use super::parse::Broken;
use super::suggest::closest;

/// The builtin constant, always defined.
const PI: &str = "pi";

/// Every builtin function with its number of arguments: the one list of the language's functions.
/// `r` and `rdot` are the road roughness profile and its time derivative, supplied as data at run
/// time; `within(u, lo, hi)` is 1 if `lo <= u <= hi`, else 0.
pub const FUNCTIONS: [(&str, usize); 12] = [
    ("sin", 1),
    ("cos", 1),
    ("exp", 1),
    ("ln", 1),
    ("sqrt", 1),
    ("min", 2),
    ("max", 2),
    ("within", 3),
    ("sum", 2),
    ("integral", 4),
    ("r", 1),
    ("rdot", 1),
];

/// How many unknown names get a "did you mean" suggestion.
const MAX_SUGGESTIONS: usize = 100;

/// The end of the message for a definition nothing uses ([`super::parse_model`] drops these
/// when the file has other errors, which often cause them).
pub const UNUSED: &str = "is defined but never used";

/// The only input a `require` may use.
const POSITION: &str = "x";

/// The functions a `require` may not use, directly or through a let: the binding forms and the
/// road roughness data.
const NOT_IN_REQUIRE: [&str; 4] = ["sum", "integral", "r", "rdot"];

/// Why a `require` may use only some names.
const REQUIRE_RULE: &str = "a 'require' is checked once per parameter point and position, so \
                            it may use only parameters, constants, pi, the input 'x' and lets of \
                            these";

/// The functions listed when an unknown one is called.
const KNOWN_FUNCTIONS: &str = "sin, cos, exp, ln, sqrt, min, max, within, sum, integral, d";

/// The derivative operator `d(e, u)`, `d(e, u, n)` (responses only).
const DERIVATIVE: &str = "d";

/// The highest order `d(e, u, n)` accepts.
pub const MAX_DERIVATIVE_ORDER: u32 = 4;

/// The input a model with states is integrated over.
const TIME: &str = "t";

/// Why `integral` is refused in a model with states.
const NO_INTEGRAL: &str =
    "integral is not supported in a model with states; write the dynamics as equations";

/// Checks a model that parsed without errors. Returns every problem found, in file order.
#[must_use]
pub fn check(model: &Model) -> Vec<Diagnostic> {
    check_parsed(model, &Broken::default())
}

/// Checks a model that may have lost statements to syntax errors: uses of the names those
/// statements defined are not reported, and if a `let` or `response` may have been lost, neither
/// are unused definitions nor a missing response.
#[must_use]
pub fn check_parsed(model: &Model, broken: &Broken) -> Vec<Diagnostic> {
    let mut checker = Checker {
        file: &model.file,
        broken,
        states: &model.states,
        state_order: vec![None; model.states.len()],
        has_states: !model.states.is_empty(),
        has_equation: vec![false; model.states.len()],
        unknown_equation: false,
        diagnostics: Vec::new(),
        globals: HashMap::new(),
        order: Vec::new(),
        let_uses: Vec::new(),
        let_free: Vec::new(),
        let_taint: Vec::new(),
        suggestions_left: MAX_SUGGESTIONS,
    };
    checker.collect_definitions(model);
    checker.check_values(model);
    checker.check_states(model);
    let targets = checker.check_equation_targets(model);
    checker.check_lets(model);
    checker.check_requires(model);
    let mut used = checker.check_responses(model);
    let equations_known = checker.check_equations(model, &targets, &mut used);
    if !model.responses.is_empty() && !broken.uncertain_usage && equations_known {
        // a coupled model is integrated in `t`: its time is used whether or not an equation
        // names it (a vehicle parked at one point)
        if !model.states.is_empty() {
            used.insert(TIME);
        }
        checker.check_unused(used);
    }
    let mut diagnostics = checker.diagnostics;
    diagnostics.sort_by_key(|d| (d.span.line, d.span.col));
    diagnostics
}

/// What kind of statement defined a name.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Kind {
    Param,
    Const,
    Input,
    Index,
    /// With its position in [`Model::lets`].
    Let(usize),
    Response,
    /// With its position in [`Model::states`].
    State(usize),
}

impl Kind {
    fn describe(self) -> &'static str {
        match self {
            Kind::Param => "a parameter",
            Kind::Const => "a constant",
            Kind::Input => "an input",
            Kind::Index => "an index",
            Kind::Let(_) => "a let",
            Kind::Response => "a response",
            Kind::State(_) => "a state",
        }
    }
}

/// The first definition of a name.
#[derive(Clone, Copy)]
struct Def<'m> {
    kind: Kind,
    ident: &'m Ident,
}

/// What binds a variable inside an expression.
#[derive(Clone, Copy, PartialEq)]
enum Binder {
    Sum,
    Integral,
}

impl Binder {
    fn name(self) -> &'static str {
        match self {
            Binder::Sum => "sum",
            Binder::Integral => "integral",
        }
    }
}

/// Where an expression is being checked.
#[derive(Default)]
struct Scope<'m> {
    /// Line of the statement whose expression this is; lets must be defined above it.
    line: u32,
    /// The name the statement defines.
    own: &'m str,
    /// In responses and equations, indices may only be used inside a sum over them (except
    /// [`member`](Self::member)).
    needs_sum: bool,
    /// In the equation of a family of states (`q[j]'' = ...`), its index is free: the member.
    member: Option<&'m str>,
    /// Variables bound by enclosing `sum`s and `integral`s, innermost last.
    bound: Vec<(&'m str, Binder)>,
    /// Integration variables whose limits are being checked (they may not use them).
    in_limits_of: Vec<&'m str>,
    /// In a `require`, only parameters, constants, `pi`, `x` and lets of these may be used.
    in_require: bool,
    /// In a `response`: earlier responses may be used by name, and `d(e, u, n)` is allowed.
    in_response: bool,
}

impl Scope<'_> {
    fn binder_of(&self, name: &str) -> Option<Binder> {
        self.bound
            .iter()
            .rev()
            .find(|(n, _)| *n == name)
            .map(|(_, b)| *b)
    }
}

/// What an expression uses.
#[derive(Default)]
struct Usage<'m> {
    /// Defined names used directly (not through a let).
    names: BTreeSet<&'m str>,
    /// Indices used, directly or through lets, outside a sum over them.
    free_indices: BTreeSet<&'m str>,
    /// The functions of [`NOT_IN_REQUIRE`] called directly.
    not_in_require: BTreeSet<&'m str>,
}

/// Why a let may not be used in a `require` (the first reason found, through any lets).
#[derive(Clone, Copy, Debug, PartialEq)]
enum Taint<'m> {
    /// It uses an input other than `x`.
    Input(&'m str),
    /// It uses an index.
    Index(&'m str),
    /// It calls one of [`NOT_IN_REQUIRE`].
    Call(&'m str),
    /// It uses a state.
    State(&'m str),
}

impl Taint<'_> {
    fn describe(self) -> String {
        match self {
            Taint::Input(n) => format!("depends on '{n}'"),
            Taint::Index(n) => format!("depends on index '{n}'"),
            Taint::Call(f) => format!("uses '{f}'"),
            Taint::State(n) => format!("depends on state '{n}'"),
        }
    }
}

/// A use of a state in an expression: `ys`, `ys'`, `q[j]''`.
#[derive(Clone, Copy)]
struct Access<'m> {
    /// The state's name as written.
    id: &'m Ident,
    /// The index written in `[...]`, if any.
    index: Option<&'m Ident>,
    /// How many primes follow.
    primes: usize,
    /// The whole use, primes included.
    span: Span,
}

struct Checker<'m> {
    file: &'m str,
    broken: &'m Broken,
    /// The model's states.
    states: &'m [State],
    /// Per state: its order (the primes of its equation's left side), once its equation is known.
    state_order: Vec<Option<usize>>,
    /// True if the model declares states (a coupled model).
    has_states: bool,
    /// Per state: whether an equation gives it.
    has_equation: Vec<bool>,
    /// True if an equation's left side names no state (so which states lack one is unknown).
    unknown_equation: bool,
    diagnostics: Vec<Diagnostic>,
    globals: HashMap<&'m str, Def<'m>>,
    /// Defined names in file order (first definitions only), for messages and suggestions.
    order: Vec<&'m str>,
    /// Per let (by position in [`Model::lets`]): the names it uses directly.
    let_uses: Vec<BTreeSet<&'m str>>,
    /// Per let: the indices it uses outside a sum over them.
    let_free: Vec<BTreeSet<&'m str>>,
    /// Per let: why it may not be used in a `require`, if it may not.
    let_taint: Vec<Option<Taint<'m>>>,
    /// How many more unknown names may get a suggestion.
    suggestions_left: usize,
}

impl<'m> Checker<'m> {
    fn error(&mut self, span: Span, message: impl Into<String>) {
        self.diagnostics.push(Diagnostic {
            file: self.file.to_string(),
            span,
            message: message.into(),
        });
    }

    /// Records every definition, reporting names defined twice or shadowing `pi`.
    fn collect_definitions(&mut self, model: &'m Model) {
        let mut defs: Vec<Def<'m>> = Vec::new();
        let mut add = |kind, ident| defs.push(Def { kind, ident });
        model.params.iter().for_each(|p| add(Kind::Param, &p.name));
        model.consts.iter().for_each(|c| add(Kind::Const, &c.name));
        model.inputs.iter().for_each(|d| add(Kind::Input, &d.name));
        model.indices.iter().for_each(|d| add(Kind::Index, &d.name));
        model
            .lets
            .iter()
            .enumerate()
            .for_each(|(i, l)| add(Kind::Let(i), &l.name));
        model
            .responses
            .iter()
            .for_each(|r| add(Kind::Response, &r.name));
        model
            .states
            .iter()
            .enumerate()
            .for_each(|(i, s)| add(Kind::State(i), &s.name));
        defs.sort_by_key(|d| (d.ident.span.line, d.ident.span.col));
        for def in defs {
            let name = def.ident.name.as_str();
            if name == PI {
                self.error(
                    def.ident.span,
                    "'pi' is a builtin constant and cannot be redefined",
                );
            } else if let Some(first) = self.globals.get(name) {
                let line = first.ident.span.line;
                self.error(
                    def.ident.span,
                    format!("'{name}' is defined twice (first at line {line})"),
                );
            } else {
                self.globals.insert(name, def);
                self.order.push(name);
            }
        }
    }

    /// Parameter means and spreads, and constant values.
    fn check_values(&mut self, model: &Model) {
        for p in &model.params {
            let name = &p.name.name;
            let span = p.name.span;
            if !p.mean.is_finite() {
                self.error(
                    span,
                    format!(
                        "parameter '{name}' has a mean that is not a finite number: {}",
                        p.mean
                    ),
                );
            } else if p.dist == DistKind::LogNormal && p.mean <= 0.0 {
                self.error(
                    span,
                    format!(
                        "parameter '{name}' is lognormal, so its mean must be positive, found {}",
                        p.mean
                    ),
                );
            }
            let (option, value) = match p.spread {
                Spread::Cov(v) => ("cov", v),
                Spread::Sd(v) => ("sd", v),
            };
            if !value.is_finite() {
                self.error(
                    span,
                    format!("parameter '{name}' has a spread that is not a finite number: {option} {value}"),
                );
            } else if value < 0.0 {
                self.error(
                    span,
                    format!("parameter '{name}' has a negative spread: {option} {value}"),
                );
            } else if value > 0.0 && option == "cov" && p.mean == 0.0 {
                self.error(
                    span,
                    format!(
                        "parameter '{name}' has mean 0 and cov {value}: a COV of a zero mean is \
                         no spread (the parameter would silently be deterministic); give its \
                         spread as sd"
                    ),
                );
            }
        }
        for c in &model.consts {
            if !c.value.is_finite() {
                let message = format!(
                    "constant '{}' has a value that is not a finite number: {}",
                    c.name.name, c.value
                );
                self.error(c.name.span, message);
            }
        }
    }

    fn check_lets(&mut self, model: &'m Model) {
        for l in &model.lets {
            let mut scope = Scope {
                line: l.span.line,
                own: &l.name.name,
                ..Scope::default()
            };
            let mut usage = Usage::default();
            self.expr(&l.value, &mut scope, &mut usage);
            let taint = self.taint(&usage);
            self.let_uses.push(usage.names);
            self.let_free.push(usage.free_indices);
            self.let_taint.push(taint);
        }
    }

    /// Why an expression with `usage` may not be used in a `require`, if it may not. Lets not
    /// yet checked (used before their definition, which is an error of its own) count as fine.
    fn taint(&self, usage: &Usage<'m>) -> Option<Taint<'m>> {
        if let Some(f) = usage.not_in_require.first() {
            return Some(Taint::Call(f));
        }
        usage
            .names
            .iter()
            .find_map(|&n| match self.globals.get(n).map(|d| d.kind) {
                Some(Kind::Input) if n != POSITION => Some(Taint::Input(n)),
                Some(Kind::Index) => Some(Taint::Index(n)),
                Some(Kind::Let(k)) => self.let_taint.get(k).copied().flatten(),
                Some(Kind::State(_)) => Some(Taint::State(n)),
                _ => None,
            })
    }

    /// The declarations of states: `input t` is declared; a family is indexed by a declared
    /// index; at most one family.
    fn check_states(&mut self, model: &'m Model) {
        let Some(first) = model.states.first() else {
            return;
        };
        let has_time = model.inputs.iter().any(|d| d.name.name == TIME);
        if !has_time && !self.broken.names.contains(TIME) {
            self.error(
                first.span,
                "a model with states needs 'input t': its equations are integrated in time",
            );
        }
        let mut family: Option<&State> = None;
        for state in &model.states {
            let Some(index) = &state.index else {
                continue;
            };
            if let Some(f) = family {
                let message = format!(
                    "a model may have at most one family of states, and '{}[{}]' (line {}) is one \
                     already; make '{}' a scalar state or merge it into '{}'",
                    f.name.name, index.name, f.span.line, state.name.name, f.name.name
                );
                self.error(state.name.span, message);
            } else {
                family = Some(state);
            }
            let name = index.name.as_str();
            match self.globals.get(name).map(|d| d.kind) {
                Some(Kind::Index) => {}
                Some(kind) => self.error(
                    index.span,
                    format!(
                        "a family of states is indexed by the model's index, but '{name}' is {}",
                        kind.describe()
                    ),
                ),
                None if self.broken.names.contains(name) => {}
                None => {
                    let hint = match self.guess(name, &Scope::default(), |k| k == Kind::Index) {
                        Some(g) => format!(" (did you mean '{g}'?)"),
                        None => format!(
                            "; declare it with 'index {name}' (a unit is written after a space: \
                             state {} [{name}])",
                            state.name.name
                        ),
                    };
                    self.error(
                        index.span,
                        format!(
                            "unknown index '{name}' of the family of states '{}'{hint}",
                            state.name.name
                        ),
                    );
                }
            }
        }
    }

    /// The state each equation gives, from its left side (`ys''`, `q[j]''`), whose primes set
    /// the state's order. Reports malformed left sides, equations of unknown states and second
    /// equations of a state. Returns, per equation, the position of its state in
    /// [`Model::states`].
    fn check_equation_targets(&mut self, model: &'m Model) -> Vec<Option<usize>> {
        let mut first_line: Vec<Option<u32>> = vec![None; model.states.len()];
        let mut targets = Vec::with_capacity(model.equations.len());
        for eq in &model.equations {
            if model.states.is_empty() {
                if !self.broken.states {
                    self.error(
                        eq.span,
                        "an 'equation' gives the derivative of a state, but the model declares \
                         no 'state'",
                    );
                }
                targets.push(None);
                continue;
            }
            let target = self.equation_target(eq);
            if target.is_none() {
                self.unknown_equation = true;
            }
            if let Some((i, primes)) = target {
                match first_line[i] {
                    Some(line) => self.error(
                        eq.lhs.span(),
                        format!(
                            "state '{}' has two equations (first at line {line})",
                            self.states[i].name.name
                        ),
                    ),
                    None => {
                        first_line[i] = Some(eq.span.line);
                        self.has_equation[i] = true;
                        self.state_order[i] = (primes > 0).then_some(primes);
                    }
                }
            }
            targets.push(target.map(|(i, _)| i));
        }
        targets
    }

    /// The state an equation's left side names and its number of primes (0 for a left side
    /// without primes, which is reported), reporting what is wrong with it. `None` if it names no
    /// state.
    fn equation_target(&mut self, eq: &'m Equation) -> Option<(usize, usize)> {
        let (base, primes) = peel_primes(&eq.lhs);
        let (id, index) = match base {
            Expr::Var(id) => (id, None),
            Expr::Index { name, index, .. } => (name, Some(index)),
            _ => {
                self.error(
                    eq.lhs.span(),
                    "the left side of an equation must be a state with one or more primes, like \
                     ys'' or q[j]''",
                );
                return None;
            }
        };
        let name = id.name.as_str();
        let i = match self.globals.get(name).map(|d| d.kind) {
            Some(Kind::State(i)) => i,
            Some(kind) => {
                self.error(
                    id.span,
                    format!(
                        "'{name}' is {}, not a state; the left side of an equation must be a \
                         state with one or more primes, like ys''",
                        kind.describe()
                    ),
                );
                return None;
            }
            None if self.broken.names.contains(name) => return None,
            None => {
                let hint = self
                    .guess(name, &Scope::default(), |k| matches!(k, Kind::State(_)))
                    .map(|g| format!(" (did you mean '{g}'?)"))
                    .unwrap_or_default();
                self.error(id.span, format!("unknown state '{name}'{hint}"));
                return None;
            }
        };
        let state = &self.states[i];
        let written = match &state.index {
            Some(f) => format!("{name}[{}]", f.name),
            None => name.to_string(),
        };
        let shape = if self.valid_family(i) {
            (&state.index, index)
        } else {
            (&None, None) // Its index is reported at its declaration.
        };
        match shape {
            (None, Some(_)) => {
                self.error(
                    id.span,
                    format!("'{name}' is a scalar state and cannot be indexed"),
                );
            }
            (Some(_), None) => {
                self.error(
                    id.span,
                    format!(
                        "'{name}' is a family of states, one per mode; write its equation as \
                         {written}{} = ...",
                        "'".repeat(primes.max(1))
                    ),
                );
            }
            (Some(f), Some(ix)) if ix.name != f.name && self.is_index(&f.name) => {
                self.error(
                    ix.span,
                    format!(
                        "the equation of '{name}' is written with its index: {written}{} = ..., \
                         found '{}'",
                        "'".repeat(primes.max(1)),
                        ix.name
                    ),
                );
            }
            _ => {}
        }
        if primes == 0 {
            self.error(
                eq.lhs.span(),
                format!(
                    "the left side of an equation is a time derivative of a state, with one prime \
                     per order: write {written}' or {written}'', found {written}"
                ),
            );
        }
        Some((i, primes))
    }

    /// Checks the right sides of the equations and that every state has one; adds the names
    /// they use to `used`. Returns false if which names the equations use cannot be known
    /// (equations in a model without states).
    fn check_equations(
        &mut self,
        model: &'m Model,
        targets: &[Option<usize>],
        used: &mut BTreeSet<&'m str>,
    ) -> bool {
        if model.states.is_empty() {
            return model.equations.is_empty() || self.broken.states;
        }
        for (eq, target) in model.equations.iter().zip(targets) {
            // The family's index (a wrong one on the left side is reported there); for a family
            // whose index is not declared, the one written on the left side.
            let member = match (*target, peel_primes(&eq.lhs).0) {
                (Some(i), lhs) if !self.valid_family(i) => match lhs {
                    Expr::Index { index, .. } => Some(index.name.as_str()),
                    _ => None,
                },
                (Some(i), _) => self.states[i].index.as_ref().map(|ix| ix.name.as_str()),
                (None, _) => None,
            };
            let mut scope = Scope {
                line: eq.span.line,
                needs_sum: true,
                member,
                ..Scope::default()
            };
            let mut usage = Usage::default();
            self.expr(&eq.value, &mut scope, &mut usage);
            used.extend(usage.names);
        }
        if !self.broken.uncertain_usage && !self.unknown_equation {
            for (i, state) in model.states.iter().enumerate() {
                let first = self.globals.get(state.name.name.as_str()).map(|d| d.kind);
                if !self.has_equation[i] && first == Some(Kind::State(i)) {
                    let written = match &state.index {
                        Some(ix) => format!("{}[{}]", state.name.name, ix.name),
                        None => state.name.name.clone(),
                    };
                    self.error(
                        state.name.span,
                        format!(
                            "state '{}' has no equation; give it one, such as \
                             'equation {written}'' = ...'",
                            state.name.name
                        ),
                    );
                }
            }
        }
        true
    }

    /// False if state `i` is a family whose index is not a declared index (reported at its
    /// declaration; its uses are then not checked for indexing).
    fn valid_family(&self, i: usize) -> bool {
        match &self.states[i].index {
            Some(ix) => self.is_index(&ix.name),
            None => true,
        }
    }

    /// True if `name` is declared by an `index` statement.
    fn is_index(&self, name: &str) -> bool {
        self.globals.get(name).map(|d| d.kind) == Some(Kind::Index)
    }

    /// Checks an indexed name (`q[j]`) or a prime (`ys'`, `q[j]''`, `f(x)'`) in an expression.
    fn state_ref(&mut self, e: &'m Expr, scope: &mut Scope<'m>, usage: &mut Usage<'m>) {
        let (base, primes) = peel_primes(e);
        match base {
            Expr::Var(id) => match self.globals.get(id.name.as_str()).map(|d| d.kind) {
                Some(Kind::State(i)) => {
                    let access = Access {
                        id,
                        index: None,
                        primes,
                        span: e.span(),
                    };
                    self.state_access(i, access, scope, usage);
                }
                Some(kind) => {
                    self.var(id, scope, usage);
                    if kind != Kind::Response {
                        self.error(
                            id.span,
                            format!(
                                "a prime (') is a time derivative and applies only to states, \
                                 but '{}' is {}",
                                id.name,
                                kind.describe()
                            ),
                        );
                    }
                }
                None => self.var(id, scope, usage),
            },
            Expr::Index { name, index, .. } => {
                match self.globals.get(name.name.as_str()).map(|d| d.kind) {
                    Some(Kind::State(i)) => {
                        let access = Access {
                            id: name,
                            index: Some(index),
                            primes,
                            span: e.span(),
                        };
                        self.state_access(i, access, scope, usage);
                    }
                    Some(kind) => self.error(
                        name.span,
                        format!(
                            "'{}' is {} and cannot be indexed; only a family of states is, like \
                             q[j]",
                            name.name,
                            kind.describe()
                        ),
                    ),
                    None if self.broken.names.contains(&name.name) => {}
                    None => {
                        let hint = self
                            .guess(&name.name, scope, |k| matches!(k, Kind::State(_)))
                            .map(|g| format!(" (did you mean '{g}'?)"))
                            .unwrap_or_default();
                        self.error(
                            name.span,
                            format!("unknown family of states '{}'{hint}", name.name),
                        );
                    }
                }
            }
            other => {
                self.error(
                    e.span(),
                    "a prime (') is a time derivative and applies only to states, like ys' or \
                     q[j]'",
                );
                self.expr(other, scope, usage);
            }
        }
    }

    /// Checks a use of state `i`: indexed if and only if it is a family, by its index, in
    /// scope; fewer primes than its order; not in a `require`.
    fn state_access(
        &mut self,
        i: usize,
        access: Access<'m>,
        scope: &mut Scope<'m>,
        usage: &mut Usage<'m>,
    ) {
        let Access {
            id,
            index,
            primes,
            span,
        } = access;
        let name = id.name.as_str();
        if scope.in_require {
            self.error(
                id.span,
                format!("'require' may not use state '{name}': {REQUIRE_RULE}"),
            );
            return;
        }
        usage.names.insert(name);
        let state = &self.states[i];
        let shape = if self.valid_family(i) {
            (&state.index, index)
        } else {
            (&None, None) // Its index is reported at its declaration.
        };
        let written = match shape {
            (None, Some(_)) => {
                self.error(
                    id.span,
                    format!("'{name}' is a scalar state and cannot be indexed"),
                );
                name.to_string()
            }
            (Some(f), None) => {
                let f = &f.name;
                self.error(
                    id.span,
                    format!(
                        "'{name}' is a family of states, one per mode; write {name}[{f}], inside \
                         sum({f}, ...) or in the equation of {name}[{f}]"
                    ),
                );
                format!("{name}[{f}]")
            }
            (Some(f), Some(ix)) => {
                let written = format!("{name}[{}]", f.name);
                let j = ix.name.as_str();
                if j != f.name {
                    if self.is_index(&f.name) {
                        let message = format!(
                            "'{name}' is indexed by its index '{}' only, found '{j}'",
                            f.name
                        );
                        self.error(ix.span, message);
                    }
                } else if scope.binder_of(j) != Some(Binder::Sum) {
                    usage.names.insert(j);
                    if scope.needs_sum && scope.member != Some(j) {
                        self.error(span, format!("'{written}' is used outside sum({j}, ...)"));
                    } else {
                        usage.free_indices.insert(j);
                    }
                }
                written
            }
            (None, None) => name.to_string(),
        };
        if let Some(order) = self.state_order[i] {
            if primes >= order {
                let allowed: Vec<String> = (0..order)
                    .map(|k| format!("{written}{}", "'".repeat(k)))
                    .collect();
                let allowed = match allowed.split_last() {
                    Some((last, [])) => last.clone(),
                    Some((last, rest)) => format!("{} and {last}", rest.join(", ")),
                    None => String::new(),
                };
                let message = format!(
                    "{written}{} cannot be used in an expression: {written} is of order {order} \
                     (its equation gives {written}{}), so expressions may use only {allowed}",
                    "'".repeat(primes),
                    "'".repeat(order)
                );
                self.error(span, message);
            }
        }
    }

    /// Checks the expressions of every `require`. What they use does not count as used.
    fn check_requires(&mut self, model: &'m Model) {
        for r in &model.requires {
            let mut scope = Scope {
                line: r.span.line,
                in_require: true,
                ..Scope::default()
            };
            let mut usage = Usage::default();
            self.expr(&r.lhs, &mut scope, &mut usage);
            self.expr(&r.rhs, &mut scope, &mut usage);
        }
    }

    /// Checks the number of responses and their expressions; returns the names they use.
    fn check_responses(&mut self, model: &'m Model) -> BTreeSet<&'m str> {
        match model.responses.first() {
            None if !self.broken.uncertain_usage => {
                self.error(
                    Span {
                        line: 1,
                        col: 1,
                        len: 1,
                    },
                    "the model has no 'response'",
                );
            }
            None => {}
            Some(_) => {}
        }
        let mut used = BTreeSet::new();
        for r in &model.responses {
            let mut scope = Scope {
                line: r.span.line,
                own: &r.name.name,
                needs_sum: true,
                in_response: true,
                ..Scope::default()
            };
            let mut usage = Usage::default();
            self.expr(&r.value, &mut scope, &mut usage);
            used.extend(usage.names);
        }
        used
    }

    /// Reports every definition that the responses do not use, directly or through lets.
    fn check_unused(&mut self, mut used: BTreeSet<&'m str>) {
        let mut pending: Vec<&str> = used.iter().copied().collect();
        while let Some(name) = pending.pop() {
            if let Some(Def {
                kind: Kind::Let(i), ..
            }) = self.globals.get(name)
            {
                for &n in &self.let_uses[*i] {
                    if used.insert(n) {
                        pending.push(n);
                    }
                }
            }
        }
        for i in 0..self.order.len() {
            let def = self.globals[self.order[i]];
            let reported = !matches!(def.kind, Kind::Response | Kind::State(_));
            if reported && !used.contains(def.ident.name.as_str()) {
                self.error(def.ident.span, format!("'{}' {UNUSED}", def.ident.name));
            }
        }
    }

    fn expr(&mut self, e: &'m Expr, scope: &mut Scope<'m>, usage: &mut Usage<'m>) {
        match e {
            Expr::Num(v, span) => {
                if !v.is_finite() {
                    self.error(*span, "this number is too large");
                }
            }
            Expr::Var(id) => self.var(id, scope, usage),
            Expr::Neg(x, _) => self.expr(x, scope, usage),
            Expr::Index { .. } | Expr::Prime(..) => self.state_ref(e, scope, usage),
            Expr::Binary { op, lhs, rhs, .. } => {
                self.expr(lhs, scope, usage);
                self.expr(rhs, scope, usage);
                if *op == BinOp::Div && matches!(**rhs, Expr::Num(v, _) if v == 0.0) {
                    self.error(rhs.span(), "division by zero");
                }
            }
            Expr::Call { func, args, .. } => self.call(func, args, scope, usage),
        }
    }

    /// The name closest to the unknown `name` among the bound variables, `pi`, and the defined
    /// names whose kind passes `wanted`. Only the first [`MAX_SUGGESTIONS`] unknown names get a
    /// suggestion, so that pathological files stay fast.
    fn guess(
        &mut self,
        name: &str,
        scope: &Scope<'m>,
        wanted: impl Fn(Kind) -> bool,
    ) -> Option<&'m str> {
        if self.suggestions_left == 0 {
            return None;
        }
        self.suggestions_left -= 1;
        let bound = scope.bound.iter().rev().map(|(n, _)| *n);
        let defined = self
            .order
            .iter()
            .copied()
            .filter(|n| wanted(self.globals[n].kind));
        let builtin = wanted(Kind::Const).then_some(PI);
        closest(name, bound.chain(defined).chain(builtin))
    }

    fn exprs(&mut self, es: &'m [Expr], scope: &mut Scope<'m>, usage: &mut Usage<'m>) {
        for e in es {
            self.expr(e, scope, usage);
        }
    }

    fn var(&mut self, id: &'m Ident, scope: &mut Scope<'m>, usage: &mut Usage<'m>) {
        let name = id.name.as_str();
        if scope.binder_of(name).is_some() || name == PI {
            return;
        }
        if scope.in_limits_of.contains(&name) {
            self.error(
                id.span,
                format!("the limits of 'integral' cannot use its integration variable '{name}'"),
            );
            return;
        }
        let Some(def) = self.globals.get(name).copied() else {
            if !self.broken.names.contains(name) {
                let guess = self.guess(name, scope, |kind| kind != Kind::Response);
                let hint = guess
                    .map(|g| format!(" (did you mean '{g}'?)"))
                    .unwrap_or_default();
                self.error(id.span, format!("unknown name '{name}'{hint}"));
                // Count the likely intended name as used, so the typo is reported only once.
                if let Some(g) = guess.filter(|g| self.globals.contains_key(g)) {
                    usage.names.insert(g);
                }
            }
            return;
        };
        match def.kind {
            Kind::Response if scope.in_response && def.ident.span.line < scope.line => {
                usage.names.insert(name);
            }
            Kind::Response if scope.in_response => {
                let message = if name == scope.own {
                    format!("'{name}' is used in its own definition")
                } else {
                    format!(
                        "'{name}' is used before its definition at line {}",
                        def.ident.span.line
                    )
                };
                self.error(id.span, message);
            }
            Kind::Response => {
                self.error(
                    id.span,
                    format!("'{name}' is a response and cannot be used in an expression"),
                );
            }
            Kind::Input if scope.in_require && name != POSITION => {
                self.error(
                    id.span,
                    format!("'require' may not use '{name}': {REQUIRE_RULE}"),
                );
            }
            Kind::Param | Kind::Const | Kind::Input => {
                usage.names.insert(name);
            }
            Kind::State(i) => {
                let access = Access {
                    id,
                    index: None,
                    primes: 0,
                    span: id.span,
                };
                self.state_access(i, access, scope, usage);
            }
            Kind::Index if scope.in_require => {
                self.error(
                    id.span,
                    format!("'require' may not use index '{name}': {REQUIRE_RULE}"),
                );
            }
            Kind::Index => {
                usage.names.insert(name);
                if scope.needs_sum && scope.member != Some(name) {
                    self.error(
                        id.span,
                        format!("index '{name}' is used outside sum({name}, ...)"),
                    );
                } else {
                    usage.free_indices.insert(name);
                }
            }
            Kind::Let(i) => {
                usage.names.insert(name);
                let def_line = def.ident.span.line;
                if def_line >= scope.line {
                    let message = if name == scope.own {
                        format!("'{name}' is used in its own definition")
                    } else {
                        format!("'{name}' is used before its definition at line {def_line}")
                    };
                    self.error(id.span, message);
                    return;
                }
                if scope.in_require {
                    if let Some(taint) = self.let_taint.get(i).copied().flatten() {
                        let why = taint.describe();
                        self.error(
                            id.span,
                            format!("'require' may not use '{name}', which {why}: {REQUIRE_RULE}"),
                        );
                    }
                    return;
                }
                let free: Vec<&'m str> = self
                    .let_free
                    .get(i)
                    .into_iter()
                    .flatten()
                    .copied()
                    .filter(|j| scope.binder_of(j) != Some(Binder::Sum))
                    .collect();
                match free.iter().find(|j| scope.member != Some(**j)) {
                    Some(j) if scope.needs_sum => self.error(
                        id.span,
                        format!(
                            "'{name}' depends on index '{j}' and is used outside sum({j}, ...)"
                        ),
                    ),
                    _ => usage.free_indices.extend(free),
                }
            }
        }
    }

    fn call(
        &mut self,
        func: &'m Ident,
        args: &'m [Expr],
        scope: &mut Scope<'m>,
        usage: &mut Usage<'m>,
    ) {
        let name = func.name.as_str();
        if let Some(&f) = NOT_IN_REQUIRE.iter().find(|f| **f == name) {
            usage.not_in_require.insert(f);
            if scope.in_require {
                let what = if matches!(name, "r" | "rdot") {
                    " (road roughness data)"
                } else {
                    ""
                };
                self.error(
                    func.span,
                    format!("'require' may not use '{name}'{what}: {REQUIRE_RULE}"),
                );
                if matches!(name, "sum" | "integral") {
                    return; // Its bound variable would give follow-on errors.
                }
            }
        }
        if name == DERIVATIVE {
            self.derivative(func, args, scope, usage);
            return;
        }
        let Some(&(_, arity)) = FUNCTIONS.iter().find(|(f, _)| *f == name) else {
            self.error(
                func.span,
                format!("unknown function '{name}'; known functions: {KNOWN_FUNCTIONS}"),
            );
            self.exprs(args, scope, usage);
            return;
        };
        if args.len() != arity {
            let plural = if arity == 1 { "" } else { "s" };
            let message = format!(
                "'{name}' takes {arity} argument{plural}, found {}",
                args.len()
            );
            self.error(func.span, message);
        }
        if name == "integral" && self.has_states {
            self.error(func.span, NO_INTEGRAL);
        }
        match (name, args) {
            ("sum", [binder, body @ ..]) => {
                let bound = self.sum_binder(binder, scope, usage);
                self.bound_body(bound, Binder::Sum, body, scope, usage);
            }
            ("integral", [binder, rest @ ..]) => {
                let bound = self.integral_binder(binder, scope);
                let (limits, body) = rest.split_at(rest.len().min(2));
                if let Some(var) = bound {
                    scope.in_limits_of.push(var);
                }
                self.exprs(limits, scope, usage);
                if bound.is_some() {
                    scope.in_limits_of.pop();
                }
                self.bound_body(bound, Binder::Integral, body, scope, usage);
            }
            _ => self.exprs(args, scope, usage),
        }
    }

    /// Checks `d(e, u)` / `d(e, u, n)`: in a response only, `u` an input, `n` a whole number
    /// from 1 to [`MAX_DERIVATIVE_ORDER`].
    fn derivative(
        &mut self,
        func: &'m Ident,
        args: &'m [Expr],
        scope: &mut Scope<'m>,
        usage: &mut Usage<'m>,
    ) {
        if !scope.in_response {
            self.error(
                func.span,
                "'d' (a derivative of a response) may be used in a 'response' only, such as \
                 `response V = d(W, t)`",
            );
        }
        if !(2..=3).contains(&args.len()) {
            self.error(
                func.span,
                format!(
                    "'d' takes 2 or 3 arguments (d(W, t), d(W, x, 2)), found {}",
                    args.len()
                ),
            );
        }
        if let Some(e) = args.first() {
            self.expr(e, scope, usage);
        }
        if let Some(u) = args.get(1) {
            match u {
                Expr::Var(id) => {
                    let name = id.name.as_str();
                    let kind = self.globals.get(name).map(|d| d.kind);
                    if let Some(b) = scope.binder_of(name) {
                        self.error(
                            id.span,
                            format!(
                                "d(.., {name}): '{name}' is bound by an enclosing {}; a \
                                 derivative is taken with respect to an input ('x' or 't')",
                                b.name()
                            ),
                        );
                    } else if kind == Some(Kind::Input) {
                        usage.names.insert(name);
                    } else if let Some(kind) = kind {
                        self.error(
                            id.span,
                            format!(
                                "d(.., {name}): '{name}' is {}; a derivative is taken with \
                                 respect to an input ('x' or 't')",
                                kind.describe()
                            ),
                        );
                    } else if !self.broken.names.contains(name) {
                        self.error(
                            id.span,
                            format!(
                                "d(.., {name}): unknown name '{name}'; a derivative is taken \
                                 with respect to an input ('x' or 't')"
                            ),
                        );
                    }
                }
                other => self.error(
                    other.span(),
                    "the second argument of 'd' must be an input ('x' or 't'), found an \
                     expression",
                ),
            }
        }
        if let Some(n) = args.get(2) {
            let max = MAX_DERIVATIVE_ORDER;
            let ok = matches!(n, Expr::Num(v, _) if v.fract() == 0.0 && *v >= 1.0 && *v <= f64::from(max));
            if !ok {
                let found = match n {
                    Expr::Num(v, _) => format!("{v}"),
                    _ => "an expression".to_string(),
                };
                self.error(
                    n.span(),
                    format!(
                        "the order of 'd' must be a whole number from 1 to {max}, found {found}"
                    ),
                );
            }
        }
        for extra in args.iter().skip(3) {
            self.expr(extra, scope, usage);
        }
    }

    /// Checks `body` with `bound` (if any) bound by `binder`.
    fn bound_body(
        &mut self,
        bound: Option<&'m str>,
        binder: Binder,
        body: &'m [Expr],
        scope: &mut Scope<'m>,
        usage: &mut Usage<'m>,
    ) {
        if let Some(var) = bound {
            scope.bound.push((var, binder));
        }
        self.exprs(body, scope, usage);
        if bound.is_some() {
            scope.bound.pop();
        }
    }

    /// Checks the first argument of `sum`, which must name an index; returns the name to bind.
    fn sum_binder(
        &mut self,
        binder: &'m Expr,
        scope: &Scope<'m>,
        usage: &mut Usage<'m>,
    ) -> Option<&'m str> {
        let Expr::Var(id) = binder else {
            self.error(
                binder.span(),
                "the first argument of 'sum' must be an index name, found an expression",
            );
            return None;
        };
        let name = id.name.as_str();
        if let Some(b) = scope.binder_of(name) {
            self.error(
                id.span,
                format!("'{name}' is already bound by an enclosing {}", b.name()),
            );
            return Some(name);
        }
        match self.globals.get(name).map(|d| d.kind) {
            Some(Kind::Index) => {
                usage.names.insert(name);
            }
            Some(kind) => self.error(
                id.span,
                format!(
                    "'sum' needs an index as its first argument, but '{name}' is {}",
                    kind.describe()
                ),
            ),
            None if self.broken.names.contains(name) => {}
            None => {
                let hint = self
                    .guess(name, &Scope::default(), |kind| kind == Kind::Index)
                    .map(|g| format!(" (did you mean '{g}'?)"))
                    .unwrap_or_default();
                self.error(
                    id.span,
                    format!("unknown index '{name}' in sum({name}, ...){hint}"),
                );
            }
        }
        Some(name)
    }

    /// Checks the first argument of `integral`, which must be a new name; returns the name to
    /// bind.
    fn integral_binder(&mut self, binder: &'m Expr, scope: &Scope<'m>) -> Option<&'m str> {
        let Expr::Var(id) = binder else {
            let message =
                "the first argument of 'integral' must be a variable name, found an expression";
            self.error(binder.span(), message);
            return None;
        };
        let name = id.name.as_str();
        if let Some(b) = scope.binder_of(name) {
            self.error(
                id.span,
                format!("'{name}' is already bound by an enclosing {}", b.name()),
            );
        } else if name == PI {
            self.error(
                id.span,
                "'pi' is a builtin constant and cannot be the integration variable",
            );
        } else if let Some(def) = self.globals.get(name) {
            let line = def.ident.span.line;
            let message = format!("'{name}' is already defined (at line {line}) and cannot be the integration variable");
            self.error(id.span, message);
        }
        Some(name)
    }
}

/// The expression under any primes around `e`, and how many there are.
fn peel_primes(e: &Expr) -> (&Expr, usize) {
    let mut e = e;
    let mut primes = 0;
    while let Expr::Prime(inner, _) = e {
        e = inner;
        primes += 1;
    }
    (e, primes)
}

#[cfg(test)]
mod tests {
    use super::super::parse::parse_file;
    use super::*;

    /// Parses `src` (which must be free of syntax errors) and checks it; returns the diagnostics
    /// as `line:col: message`.
    fn problems(src: &str) -> Vec<String> {
        let parsed = parse_file(src, "m.vbi");
        assert!(
            parsed.diagnostics.is_empty(),
            "syntax errors: {:?}",
            parsed.diagnostics
        );
        check(&parsed.model)
            .iter()
            .map(|d| format!("{}:{}: {}", d.span.line, d.span.col, d.message))
            .collect()
    }

    /// `src` followed by a response using `uses`, so that nothing else is reported as unused.
    fn with_response(src: &str, uses: &str) -> String {
        format!("{src}\nresponse R = {uses}\n")
    }

    #[test]
    fn a_small_valid_model_has_no_problems() {
        let src = "param a = 1 cov 0.1\nconst c = 2\ninput x\nindex j\nlet f = a*j\n\
                   response W = sum(j, f * r(x) + rdot(x)) + integral(s, 0, c, s*pi)";
        assert_eq!(problems(src), Vec::<String>::new());
    }

    #[test]
    fn duplicates_and_pi() {
        let src = with_response(
            "param E = 1\nconst g = 2\ninput E\nlet g = 3\nconst pi = 3",
            "E + g",
        );
        assert_eq!(
            problems(&src),
            [
                "3:7: 'E' is defined twice (first at line 1)",
                "4:5: 'g' is defined twice (first at line 2)",
                "5:7: 'pi' is a builtin constant and cannot be redefined",
            ]
        );
    }

    #[test]
    fn unknown_names_with_suggestions() {
        let src = with_response("param omega = 1", "omegaa + zzz + omega");
        assert_eq!(
            problems(&src),
            [
                "2:14: unknown name 'omegaa' (did you mean 'omega'?)",
                "2:23: unknown name 'zzz'"
            ]
        );
    }

    #[test]
    fn lets_must_be_defined_above() {
        let src = "let a = P + a\nlet P = 1\nresponse W = a + P + W";
        assert_eq!(
            problems(src),
            [
                "1:9: 'P' is used before its definition at line 2",
                "1:13: 'a' is used in its own definition",
                "3:22: 'W' is used in its own definition",
            ]
        );
    }

    #[test]
    fn unused_definitions_are_reported_transitively() {
        let src =
            "param c_s = 1\nparam k = 2\nconst g = 3\ninput x\nindex j\nlet a = k\nlet b = a\n\
                   let Omega = g\nresponse W = b";
        assert_eq!(
            problems(src),
            [
                "1:7: 'c_s' is defined but never used",
                "3:7: 'g' is defined but never used",
                "4:7: 'x' is defined but never used",
                "5:7: 'j' is defined but never used",
                "8:5: 'Omega' is defined but never used",
            ]
        );
    }

    #[test]
    fn response_count() {
        assert_eq!(
            problems("param a = 1"),
            ["1:1: the model has no 'response'"]
        );
        // several responses: a later one may use an earlier one, by name or through `d`
        assert_eq!(
            problems("param a = 1\ninput t\nresponse W = a*t\nresponse V = d(W, t) + W"),
            Vec::<String>::new()
        );
        assert_eq!(
            problems("param a = 1\ninput t\nresponse W = a*t + V\nresponse V = d(W, t)"),
            ["3:20: 'V' is used before its definition at line 4"]
        );
    }

    #[test]
    fn derivatives() {
        let src = "param a = 1\ninput x\ninput t\nlet f = d(a, t)\n\
                   response W = a*t*x + f + integral(s, 0, t, d(x, s))\n\
                   response V = d(W, a) + d(W, t, 0) + d(W, t, 5) + d(W, x, 1.5) + d(W) + d(W, t, t)";
        assert_eq!(
            problems(src),
            [
                "4:9: 'd' (a derivative of a response) may be used in a 'response' only, such as `response V = d(W, t)`",
                "5:49: d(.., s): 's' is bound by an enclosing integral; a derivative is taken with respect to an input ('x' or 't')",
                "6:19: d(.., a): 'a' is a parameter; a derivative is taken with respect to an input ('x' or 't')",
                "6:32: the order of 'd' must be a whole number from 1 to 4, found 0",
                "6:45: the order of 'd' must be a whole number from 1 to 4, found 5",
                "6:58: the order of 'd' must be a whole number from 1 to 4, found 1.5",
                "6:65: 'd' takes 2 or 3 arguments (d(W, t), d(W, x, 2)), found 1",
                "6:80: the order of 'd' must be a whole number from 1 to 4, found an expression",
            ]
        );
    }

    #[test]
    fn parameter_values() {
        let src = with_response(
            "param m_s = 1600 cov -0.05\nparam b = 1 sd -3\nparam c = -5 lognormal\nparam d = 0 lognormal\n\
             param e = 1e999\nparam f = 1 cov 1e999\nconst g = -1e999\nparam h = -5 sd 1",
            "m_s+b+c+d+e+f+g+h",
        );
        assert_eq!(
            problems(&src),
            [
                "1:7: parameter 'm_s' has a negative spread: cov -0.05",
                "2:7: parameter 'b' has a negative spread: sd -3",
                "3:7: parameter 'c' is lognormal, so its mean must be positive, found -5",
                "4:7: parameter 'd' is lognormal, so its mean must be positive, found 0",
                "5:7: parameter 'e' has a mean that is not a finite number: inf",
                "6:7: parameter 'f' has a spread that is not a finite number: cov inf",
                "7:7: constant 'g' has a value that is not a finite number: -inf",
            ]
        );
    }

    #[test]
    fn function_calls() {
        let src = with_response("input x", "sinh(x) + min(x, x, x) + sin() + ln(x) + 1e400");
        assert_eq!(
            problems(&src),
            [
                "2:14: unknown function 'sinh'; known functions: sin, cos, exp, ln, sqrt, min, max, within, sum, integral, d",
                "2:24: 'min' takes 2 arguments, found 3",
                "2:39: 'sin' takes 1 argument, found 0",
                "2:55: this number is too large",
            ]
        );
    }

    #[test]
    fn sum_binders() {
        let src = with_response(
            "index j\nindex k\ninput x",
            "sum(j, sum(j, k)) + sum(x, x) + sum(2*j, 1) + sum(q, 1) + sum(j) + x",
        );
        assert_eq!(
            problems(&src),
            [
                "4:25: 'j' is already bound by an enclosing sum",
                "4:28: index 'k' is used outside sum(k, ...)",
                "4:38: 'sum' needs an index as its first argument, but 'x' is an input",
                "4:50: the first argument of 'sum' must be an index name, found an expression",
                "4:64: unknown index 'q' in sum(q, ...)",
                "4:72: 'sum' takes 2 arguments, found 1",
            ]
        );
    }

    #[test]
    fn integral_binders() {
        let src = with_response(
            "input t",
            "integral(tau, 0, tau, integral(tau, 0, 1, tau)) + integral(t, 0, 1, t) + integral(pi, 0, 1, 1) \
             + integral(2, 0, 1, t) + integral(s, 0, 1) + tau",
        );
        assert_eq!(
            problems(&src),
            [
                "2:31: the limits of 'integral' cannot use its integration variable 'tau'",
                "2:45: 'tau' is already bound by an enclosing integral",
                "2:73: 't' is already defined (at line 1) and cannot be the integration variable",
                "2:96: 'pi' is a builtin constant and cannot be the integration variable",
                "2:120: the first argument of 'integral' must be a variable name, found an expression",
                "2:134: 'integral' takes 4 arguments, found 3",
                "2:154: unknown name 'tau' (did you mean 't'?)",
            ]
        );
    }

    #[test]
    fn indices_only_inside_their_sum() {
        let src = "index j\nindex k\nlet a = j\nlet b = sum(j, a) + k\nlet c = a * b\n\
                   response W = sum(j, a + b) + c + sum(k, sum(j, c)) + sum(k, a)";
        assert_eq!(
            problems(src),
            [
                "6:25: 'b' depends on index 'k' and is used outside sum(k, ...)",
                "6:30: 'c' depends on index 'j' and is used outside sum(j, ...)",
                "6:61: 'a' depends on index 'j' and is used outside sum(j, ...)",
            ]
        );
    }

    /// The explanation that ends every message about what a `require` may not use.
    const RULE: &str = "a 'require' is checked once per parameter point and position, so it may \
                        use only parameters, constants, pi, the input 'x' and lets of these";

    #[test]
    fn requires_may_use_params_consts_pi_x_and_their_lets() {
        let src = "param L = 40\nparam zeta = 0.05\nconst g = 9.81\ninput x\ninput t\nindex j\n\
                   let half = L / 2\nlet k = half * g\n\
                   require zeta < 1\nrequire 0 <= x\nrequire x <= L\nrequire sin(pi*x/L) >= -k\n\
                   require min(half, g) > 0\n\
                   response W = sum(j, x * t * zeta * L * g * k * j)";
        assert_eq!(problems(src), Vec::<String>::new());
    }

    #[test]
    fn a_require_does_not_make_a_name_used() {
        let src = "param L = 40\nparam zeta = 0.05\ninput x\nlet a = zeta\nrequire x <= L\n\
                   require a < 1\nresponse W = x";
        assert_eq!(
            problems(src),
            [
                "1:7: 'L' is defined but never used",
                "2:7: 'zeta' is defined but never used",
                "4:5: 'a' is defined but never used",
            ]
        );
    }

    #[test]
    fn what_a_require_may_not_use() {
        let src = "param L = 1\ninput x\ninput t\ninput u\nindex j\n\
                   let a = t * L\nlet b = j + 1\nlet c = sum(j, j) + L\nlet d = a + x\n\
                   let e = integral(s, 0, 1, s)\nlet f = r(x)\nlet g = d * 2\n\
                   require t < 1\nrequire 0 <= u\nrequire j > 0\nrequire a < 1\nrequire b < 1\n\
                   require c < 1\nrequire g < 1\nrequire e < 1\nrequire f < 1\n\
                   require sum(j, j) < 1\nrequire integral(s, 0, x, s) < 1\n\
                   require r(x) + rdot(x) < 1\nrequire W < 1\nrequire h < 1\n\
                   response W = sum(j, a + b + c + d + e + f + g + u)\nlet h = 1";
        let want = [
            "13:9: 'require' may not use 't': RULE",
            "14:14: 'require' may not use 'u': RULE",
            "15:9: 'require' may not use index 'j': RULE",
            "16:9: 'require' may not use 'a', which depends on 't': RULE",
            "17:9: 'require' may not use 'b', which depends on index 'j': RULE",
            "18:9: 'require' may not use 'c', which uses 'sum': RULE",
            "19:9: 'require' may not use 'g', which depends on 't': RULE",
            "20:9: 'require' may not use 'e', which uses 'integral': RULE",
            "21:9: 'require' may not use 'f', which uses 'r': RULE",
            "22:9: 'require' may not use 'sum': RULE",
            "23:9: 'require' may not use 'integral': RULE",
            "24:9: 'require' may not use 'r' (road roughness data): RULE",
            "24:16: 'require' may not use 'rdot' (road roughness data): RULE",
            "25:9: 'W' is a response and cannot be used in an expression",
            "26:9: 'h' is used before its definition at line 28",
            "28:5: 'h' is defined but never used",
        ]
        .map(|w| w.replace("RULE", RULE));
        assert_eq!(problems(src), want);
    }

    #[test]
    fn unknown_names_and_calls_in_a_require() {
        let src = "param zeta = 0.05\ninput x\nrequire zetaa < 1\nrequire y < sinh(x)\n\
                   require min(x) < 1\nresponse W = zeta * x";
        assert_eq!(
            problems(src),
            [
                "3:9: unknown name 'zetaa' (did you mean 'zeta'?)",
                "4:9: unknown name 'y'",
                "4:13: unknown function 'sinh'; known functions: sin, cos, exp, ln, sqrt, min, max, within, sum, integral, d",
                "5:9: 'min' takes 2 arguments, found 1",
            ]
        );
    }

    /// A small coupled model that checks clean: a second-order scalar state, a family of
    /// second-order states, a first-order state used only in its own equation, two responses,
    /// `within`, `r` and `rdot`.
    const COUPLED: &str = "\
input t
input x
index j
param c = 2
state y [m]      # a scalar state
state q[j] [m]   # a family
state z
let w = sum(j, q[j]' * within(t, 0, 1)) + r(t) + rdot(t)
equation y'' = -y - c*y' + w
equation q[j]'' = -j*q[j] - q[j]' + y
equation z' = -z
response W = sum(j, sin(j*x)*q[j])
response F = y'
";

    /// The problems of [`COUPLED`] with its line `line` (1-based) replaced by `with` (several
    /// lines allowed; an empty `with` deletes it).
    fn coupled_with(line: usize, with: &str) -> Vec<String> {
        let mut lines: Vec<&str> = COUPLED.lines().collect();
        if with.is_empty() {
            lines.remove(line - 1);
        } else {
            lines[line - 1] = with;
        }
        problems(&lines.join("\n"))
    }

    /// The problems of [`COUPLED`] followed by `more`.
    fn coupled_plus(more: &str) -> Vec<String> {
        problems(&format!("{COUPLED}{more}"))
    }

    #[test]
    fn a_small_coupled_model_has_no_problems() {
        assert_eq!(problems(COUPLED), Vec::<String>::new());
    }

    #[test]
    fn a_state_is_declared_once() {
        assert_eq!(
            coupled_plus("state y"),
            ["14:7: 'y' is defined twice (first at line 5)"]
        );
    }

    #[test]
    fn a_family_is_indexed_by_the_declared_index() {
        assert_eq!(
            coupled_with(6, "state q[jj] [m]"),
            ["6:9: unknown index 'jj' of the family of states 'q' (did you mean 'j'?)"]
        );
        assert_eq!(
            coupled_with(6, "state q[c] [m]"),
            ["6:9: a family of states is indexed by the model's index, but 'c' is a parameter"]
        );
        assert_eq!(
            coupled_with(7, "state z[m]"),
            [
                "7:7: a model may have at most one family of states, and 'q[m]' (line 6) is one \
                 already; make 'z' a scalar state or merge it into 'q'",
                "7:9: unknown index 'm' of the family of states 'z'; declare it with 'index m' \
                 (a unit is written after a space: state z [m])",
            ]
        );
    }

    #[test]
    fn a_model_has_at_most_one_family_of_states() {
        assert_eq!(
            coupled_plus("state p[j]\nequation p[j]' = -p[j]"),
            [
                "14:7: a model may have at most one family of states, and 'q[j]' (line 6) is one \
              already; make 'p' a scalar state or merge it into 'q'"
            ]
        );
    }

    #[test]
    fn every_state_has_exactly_one_equation() {
        assert_eq!(
            coupled_with(11, ""),
            ["7:7: state 'z' has no equation; give it one, such as 'equation z'' = ...'"]
        );
        assert_eq!(
            coupled_plus("equation z' = z"),
            ["14:10: state 'z' has two equations (first at line 11)"]
        );
    }

    #[test]
    fn the_left_side_of_an_equation_is_a_declared_state_with_primes() {
        let cases = [
            ("equation y = -y - c*y' + w", "9:10: the left side of an equation is a time derivative of a state, with one prime per order: write y' or y'', found y"),
            ("equation 2*y'' = -y - c*y' + w", "9:10: the left side of an equation must be a state with one or more primes, like ys'' or q[j]''"),
            ("equation yy'' = -y - c*y' + w", "9:10: unknown state 'yy' (did you mean 'y'?)"),
            ("equation c'' = -y - c*y' + w", "9:10: 'c' is a parameter, not a state; the left side of an equation must be a state with one or more primes, like ys''"),
            ("equation y[j]'' = -y - c*y' + w", "9:10: 'y' is a scalar state and cannot be indexed"),
        ];
        for (line, want) in cases {
            assert_eq!(coupled_with(9, line), [want], "{line}");
        }
        let cases = [
            ("equation q'' = -j*q[j] - q[j]' + y", "10:10: 'q' is a family of states, one per mode; write its equation as q[j]'' = ..."),
            ("equation q[x]'' = -q[j] - q[j]' + y", "10:12: the equation of 'q' is written with its index: q[j]'' = ..., found 'x'"),
        ];
        for (line, want) in cases {
            assert_eq!(coupled_with(10, line), [want], "{line}");
        }
    }

    #[test]
    fn uses_of_a_state_have_fewer_primes_than_its_order() {
        let rule = "cannot be used in an expression:";
        assert_eq!(
            coupled_with(9, "equation y'' = -y - c*y'' + w"),
            [format!("9:23: y'' {rule} y is of order 2 (its equation gives y''), so expressions may use only y and y'")]
        );
        assert_eq!(
            coupled_with(13, "response F = y'''"),
            [format!("13:14: y''' {rule} y is of order 2 (its equation gives y''), so expressions may use only y and y'")]
        );
        assert_eq!(
            coupled_with(8, "let w = sum(j, q[j]'' * within(t, 0, 1)) + r(t) + rdot(t)"),
            [format!("8:16: q[j]'' {rule} q[j] is of order 2 (its equation gives q[j]''), so expressions may use only q[j] and q[j]'")]
        );
        assert_eq!(
            coupled_with(11, "equation z' = -z'"),
            [format!("11:16: z' {rule} z is of order 1 (its equation gives z'), so expressions may use only z")]
        );
    }

    #[test]
    fn scalar_states_are_never_indexed_and_families_always_are() {
        let family = "'q' is a family of states, one per mode; write q[j], inside sum(j, ...) or \
                      in the equation of q[j]";
        let cases = [
            ("response F = sum(j, y[j])", "13:21: 'y' is a scalar state and cannot be indexed".to_string()),
            ("response F = sum(j, q)", format!("13:21: {family}")),
            ("response F = sum(j, q')", format!("13:21: {family}")),
            ("response F = q[j]", "13:14: 'q[j]' is used outside sum(j, ...)".into()),
            ("response F = sum(j, c[j])", "13:21: 'c' is a parameter and cannot be indexed; only a family of states is, like q[j]".into()),
            ("response F = sum(j, qq[j])", "13:21: unknown family of states 'qq' (did you mean 'q'?)".into()),
        ];
        for (line, want) in cases {
            assert_eq!(coupled_with(13, line), [want], "{line}");
        }
        assert_eq!(
            coupled_with(3, "index j\nindex k\nlet u = sum(k, q[k])"),
            [
                "4:7: 'k' is defined but never used",
                "5:5: 'u' is defined but never used",
                "5:18: 'q' is indexed by its index 'j' only, found 'k'",
            ]
        );
    }

    #[test]
    fn the_index_of_a_family_is_free_only_in_its_own_equation() {
        assert_eq!(
            coupled_with(9, "equation y'' = -y - c*y' + w + q[j]"),
            ["9:32: 'q[j]' is used outside sum(j, ...)"]
        );
        assert_eq!(
            coupled_with(9, "equation y'' = -y - c*y' + w + j"),
            ["9:32: index 'j' is used outside sum(j, ...)"]
        );
        // A let that uses the index or a member is checked where it is used.
        let lets = "let phi = sin(j*t)\nlet m = phi * q[j]'";
        assert_eq!(
            coupled_with(8, &format!("{lets}\nlet w = sum(j, m) + r(t) + rdot(t)")),
            Vec::<String>::new()
        );
        assert_eq!(
            coupled_with(8, &format!("{lets}\nlet w = m + r(t) + rdot(t)")),
            ["11:28: 'w' depends on index 'j' and is used outside sum(j, ...)"]
        );
        assert_eq!(
            coupled_with(
                10,
                &format!("{lets}\nequation q[j]'' = -j*q[j] - m + y + phi")
            ),
            Vec::<String>::new()
        );
        assert_eq!(
            coupled_with(13, "let phi = sin(j*t)\nresponse F = y' + phi"),
            ["14:19: 'phi' depends on index 'j' and is used outside sum(j, ...)"]
        );
    }

    #[test]
    fn primes_apply_only_to_states() {
        assert_eq!(
            coupled_with(13, "response F = y' + x'"),
            ["13:19: a prime (') is a time derivative and applies only to states, but 'x' is an input"]
        );
        assert_eq!(
            coupled_with(13, "response F = y' + sin(t)' + (y)'"),
            ["13:19: a prime (') is a time derivative and applies only to states, like ys' or q[j]'"]
        );
    }

    #[test]
    fn states_need_input_t_and_stay_out_of_require() {
        let src = COUPLED.replace("input t\n", "param t = 1\n");
        assert_eq!(
            problems(&src),
            ["5:1: a model with states needs 'input t': its equations are integrated in time"]
        );
        assert_eq!(
            coupled_plus("require y > 0\nlet a = y' * c\nrequire a < 1"),
            [
                format!("14:9: 'require' may not use state 'y': {RULE}"),
                "15:5: 'a' is defined but never used".to_string(),
                format!("16:9: 'require' may not use 'a', which depends on state 'y': {RULE}"),
            ]
        );
    }

    #[test]
    fn integral_is_refused_in_a_model_with_states() {
        assert_eq!(
            coupled_with(13, "response F = integral(s, 0, t, y)"),
            ["13:14: integral is not supported in a model with states; write the dynamics as equations"]
        );
    }

    #[test]
    fn a_coupled_model_has_at_least_one_response() {
        let src: String = COUPLED.lines().take(11).collect::<Vec<_>>().join("\n");
        assert_eq!(problems(&src), ["1:1: the model has no 'response'"]);
    }

    #[test]
    fn an_equation_needs_a_declared_state() {
        assert_eq!(
            problems("input x\nequation y'' = x\nresponse W = x"),
            ["2:1: an 'equation' gives the derivative of a state, but the model declares no 'state'"]
        );
    }

    #[test]
    fn a_definition_used_only_in_equations_is_used() {
        // `c` is used only in an equation, `z` only in its own: neither is unused; `d` is.
        assert_eq!(
            coupled_plus("param d = 1"),
            ["14:7: 'd' is defined but never used"]
        );
    }

    #[test]
    fn within_takes_three_arguments() {
        assert_eq!(
            coupled_with(13, "response F = y' * within(t, 0)"),
            ["13:19: 'within' takes 3 arguments, found 2"]
        );
    }

    #[test]
    fn broken_statements_do_not_cause_follow_on_errors() {
        let parsed = parse_file("param E = 1 kov 2\nlet a = (\nresponse W = E + a + b", "m");
        assert_eq!(parsed.diagnostics.len(), 2);
        let messages: Vec<String> = check_parsed(&parsed.model, &parsed.broken)
            .into_iter()
            .map(|d| d.message)
            .collect();
        assert_eq!(messages, ["unknown name 'b'"]);
    }
}
