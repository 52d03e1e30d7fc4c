//! [`Engine`]: a model file taken through the whole pipeline at run time. It implements
//! [`Kernels`] (and [`Coupled`]) by running its slot functions compiled at run time into a
//! register bytecode ([`crate::interp::program`]: the generated kernels' operations, in their
//! order), and it is what `vbi derive` prints from. [`Interpreted`] evaluates the same slot
//! functions by walking the lowered DAG node by node: the slow, independent oracle the
//! compiled programs are tested against.

use std::collections::HashMap;

use crate::interp::dual::{Env, Interp};
use crate::interp::program::{Inputs, Program, Scope, Uncompiled};
use crate::lower::cache::member_time_free_parts;
use crate::lower::coupled::{self, LoweredSystem, SystemFn};
use crate::lower::plan::{
    IntegralPlan, Kernels, ModeContext, Order, OscPlan, ParamMeta, Plan, Requirement, TermPlan,
};
use crate::lower::system::{member_rows_mode_by_mode, Coupled, SystemPlan};
use crate::lower::{self, LowerError, Lowered};
use crate::symbolic::build::{self, Derived, ModelIr};
use crate::symbolic::diff::Differ;
use crate::symbolic::graph::{Graph, Node, NodeId, SymId, SymKind};
use crate::syntax::ast::CmpOp;
use crate::syntax::ast::Diagnostics;

/// Why a model file could not be compiled.
#[derive(Debug, thiserror::Error)]
pub enum EngineError {
    /// The model file does not parse or does not check (every problem found).
    #[error("{0}")]
    Model(#[from] Diagnostics),
    /// The model's response or one of its derivatives cannot be lowered.
    #[error("{file}:{line}:{col}: {source}")]
    Lower {
        /// The model file, as given to [`Engine::from_source`].
        file: String,
        /// Where the response is defined (the lowering works on the whole response).
        line: u32,
        /// The column of that place, counted from 1.
        col: u32,
        /// Why the lowering failed.
        #[source]
        source: LowerError,
    },
}

/// A compiled model: its DAG, derivatives, lowered form and plan, built together by
/// [`Engine::from_source`] (the plan and the integrand are derived from the DAG and the lowered
/// form, so the parts are read-only outside the crate).
#[derive(Clone, Debug)]
pub struct Engine {
    pub(crate) ir: ModelIr,
    pub(crate) derived: Derived,
    pub(crate) lowered: Lowered,
    pub(crate) plan: Plan,
    /// The per-mode integrand (every integral replaced by its body, all on one variable `tau`)
    /// and its gradient and Hessian (lower triangle): `[value, grad..., hess...]`.
    pub(crate) integrand: Vec<NodeId>,
    pub(crate) tau: SymId,
    /// A coupled model's rows (then `derived`, `lowered` and `integrand` are empty).
    pub(crate) system: Option<LoweredSystem>,
    /// The slot functions compiled to register bytecode; `None` if some function could not be
    /// compiled (then every one is interpreted).
    pub(crate) compiled: Option<Box<Compiled>>,
}

/// The slot functions of an [`Engine`] as [`Program`]s, per derivative order.
#[derive(Clone, Debug)]
pub(crate) struct Compiled {
    /// Both sides of every `require`, in file order.
    check: Program,
    coefs: [Program; 3],
    limits: [Program; 3],
    outer: [Program; 3],
    /// A coupled model's functions, `[SystemFn as usize][order]` (empty otherwise).
    system: Vec<[Program; 3]>,
    /// A coupled model's member rows split into their time-free parts and the rest (`None`
    /// for a closed-form model, or where that form does not compile: then the rows are not
    /// cached).
    member: Option<Box<MemberCache>>,
}

/// The member rows' cached form, per derivative order: the time-free parts
/// ([`crate::lower::cache::member_time_free_parts`], the nodes the generated kernels cache)
/// computed once per mode, and the rows reading them as presets (`c[k]`), the identically zero
/// entries not written.
#[derive(Clone, Debug)]
struct MemberCache {
    /// The number of parts.
    len: [usize; 3],
    /// `cache[k]` = part `k` (reads `p`, `x`, `j`).
    cache: [Program; 3],
    /// The rows, reading the parts from `c` and the mode shapes from `ints`.
    rows: [Program; 3],
}

impl MemberCache {
    fn new(g: &Graph, sys: &LoweredSystem) -> Result<Self, Uncompiled> {
        let mut len = [0; 3];
        let mut cache = Vec::new();
        let mut rows = Vec::new();
        for (o, order) in Order::ALL.into_iter().enumerate() {
            let parts = member_time_free_parts(g, sys, order);
            len[o] = parts.len();
            cache.push(Program::compile(g, &parts, Scope::default())?);
            let preset: HashMap<NodeId, usize> =
                parts.iter().enumerate().map(|(k, &n)| (n, k)).collect();
            let scope = Scope {
                preset: Some(&preset),
                skip_zeros: true,
                hoist_mode_free: true,
                ..Scope::default()
            };
            rows.push(Program::compile(
                g,
                sys.roots(SystemFn::MemberRows, order),
                scope,
            )?);
        }
        let three = |v: Vec<Program>| -> Result<[Program; 3], Uncompiled> {
            v.try_into()
                .map_err(|_| Uncompiled("three derivative orders".into()))
        };
        Ok(MemberCache {
            len,
            cache: three(cache)?,
            rows: three(rows)?,
        })
    }
}

impl Compiled {
    fn new(ir: &ModelIr, lw: &Lowered, sys: Option<&LoweredSystem>) -> Result<Self, Uncompiled> {
        let g = &ir.graph;
        let plain = Scope::default();
        let sides: Vec<NodeId> = ir.requires.iter().flat_map(|r| [r.lhs, r.rhs]).collect();
        let check = Program::compile(g, &sides, plain)?;
        let per_order =
            |f: &dyn Fn(usize) -> Result<Program, Uncompiled>| -> Result<[Program; 3], Uncompiled> {
                Ok([f(0)?, f(1)?, f(2)?])
            };
        let coefs = per_order(&|o| Program::compile(g, &lw.coefs[..lw.n_coefs[o]], plain))?;
        let limits = per_order(&|o| Program::compile(g, &lw.limits[..lw.n_limits[o]], plain))?;
        let outer = per_order(&|o| {
            let preset: HashMap<NodeId, usize> = lw
                .hoisted
                .iter()
                .filter(|(_, &k)| k < lw.n_coefs[o])
                .map(|(&n, &k)| (n, k))
                .collect();
            let split: HashMap<NodeId, (usize, Vec<NodeId>)> = lw
                .split
                .iter()
                .filter(|(_, (k, _))| *k < lw.n_coefs[o])
                .map(|(&n, v)| (n, v.clone()))
                .collect();
            let scope = Scope {
                preset: Some(&preset),
                split: Some(&split),
                ..Scope::default()
            };
            Program::compile(g, &lw.outer[..lw.n_outer[o]], scope)
        })?;
        let system = match sys {
            None => Vec::new(),
            Some(sys) => {
                let rows = Scope {
                    zero_fill: true,
                    ..Scope::default()
                };
                SystemFn::ALL
                    .iter()
                    .map(|&f| {
                        per_order(&|o| Program::compile(g, sys.roots(f, Order::ALL[o]), rows))
                    })
                    .collect::<Result<_, _>>()?
            }
        };
        // a cached form that does not compile leaves the rows uncached (the trait's defaults)
        let member = sys.and_then(|sys| MemberCache::new(g, sys).ok().map(Box::new));
        Ok(Compiled {
            check,
            coefs,
            limits,
            outer,
            system,
            member,
        })
    }
}

impl Engine {
    /// Parses, checks, builds, differentiates and lowers a model file's text (a closed-form
    /// model's first response).
    pub fn from_source(src: &str, file: &str) -> Result<Self, EngineError> {
        Self::from_source_response(src, file, None)
    }

    /// [`Engine::from_source`] with the closed-form response named `response` (`None`: the
    /// first; say `Some("A")` for `response A = d(W, t, 2)`). A coupled model's system holds its
    /// responses up to the chosen one, at least those not derived by `d(...)` (a study picks
    /// one by name; [`build::build_for`]).
    pub fn from_source_response(
        src: &str,
        file: &str,
        response: Option<&str>,
    ) -> Result<Self, EngineError> {
        let model = crate::syntax::parse_model(src, file)?;
        let mut ir = build::build_for(&model, response)?;
        if ir.is_coupled() {
            return Self::coupled(ir, file);
        }
        let derived = ir.derive();
        let span = model
            .responses
            .iter()
            .find(|r| r.name.name == ir.response_name)
            .map(|r| r.span)
            .unwrap_or_default();
        let lowered = lower::lower(&mut ir, &derived).map_err(|source| EngineError::Lower {
            file: file.to_string(),
            line: span.line,
            col: span.col,
            source,
        })?;
        let (integrand, tau) = integrand(&mut ir, &lowered);
        let plan = plan_of(&ir, &lowered);
        let compiled = Compiled::new(&ir, &lowered, None).ok().map(Box::new);
        Ok(Engine {
            ir,
            derived,
            lowered,
            plan,
            integrand,
            tau,
            system: None,
            compiled,
        })
    }

    /// A coupled model: its rows lowered ([`coupled::lower_system`]) and a [`Plan`] without
    /// integrals or slots.
    fn coupled(mut ir: ModelIr, file: &str) -> Result<Self, EngineError> {
        let system = coupled::lower_system(&mut ir).map_err(|e| EngineError::Lower {
            file: file.to_string(),
            line: e.span.line,
            col: e.span.col,
            source: e.error,
        })?;
        let lowered = Lowered {
            integrals: Vec::new(),
            int_syms: Vec::new(),
            coefs: Vec::new(),
            limits: Vec::new(),
            outer: Vec::new(),
            n_integrals: [0; 3],
            n_coefs: [0; 3],
            n_limits: [0; 3],
            n_outer: [0; 3],
            hoisted: HashMap::new(),
            split: HashMap::new(),
        };
        let mut plan = plan_of(&ir, &lowered);
        plan.uses_road = !system.plan.roads.is_empty();
        let tau = ir.graph.add_symbol("tau", SymKind::Bound);
        let compiled = Compiled::new(&ir, &lowered, Some(&system))
            .ok()
            .map(Box::new);
        Ok(Engine {
            compiled,
            derived: Derived {
                value: ir.response,
                grad: Vec::new(),
                hess: Vec::new(),
            },
            ir,
            lowered,
            plan,
            integrand: Vec::new(),
            tau,
            system: Some(system),
        })
    }

    /// Whether the model has states and equations of motion (then [`Kernels::coupled`] is
    /// `Some` and [`Engine::lowered_system`] holds its rows).
    pub fn is_coupled(&self) -> bool {
        self.system.is_some()
    }

    /// A coupled model's lowered rows and their derivatives; `None` for a closed-form model.
    pub fn lowered_system(&self) -> Option<&LoweredSystem> {
        self.system.as_ref()
    }

    /// Reads and compiles a model file. The file is read as every input file is
    /// ([`crate::analysis::limits::read_text_file`]: at most 1 MiB, text, UTF-8).
    #[cfg(feature = "numerics")]
    pub fn from_file(path: &std::path::Path) -> Result<Self, EngineError> {
        let file = path.display().to_string();
        let src = crate::analysis::limits::read_text_file(path, "the model file").map_err(|e| {
            EngineError::Model(Diagnostics(vec![crate::syntax::ast::Diagnostic {
                file: file.clone(),
                span: Default::default(),
                message: e.to_string(),
            }]))
        })?;
        Self::from_source(&src, &file)
    }

    /// The model's DAG, parameters and requirements.
    pub fn ir(&self) -> &ModelIr {
        &self.ir
    }

    /// The response's value, gradient and Hessian nodes.
    pub fn derived(&self) -> &Derived {
        &self.derived
    }

    /// The lowered form: integrals, coefficient, limit and outer slots.
    pub fn lowered(&self) -> &Lowered {
        &self.lowered
    }

    /// The static structure (the same as [`Kernels::plan`]).
    pub fn plan(&self) -> &Plan {
        &self.plan
    }

    /// The per-mode integrand (every integral replaced by its body, all on the variable
    /// [`Engine::tau`]) and its gradient and Hessian (lower triangle): `[value, grad...,
    /// hess...]`.
    pub fn integrand(&self) -> &[NodeId] {
        &self.integrand
    }

    /// The integration variable of [`Engine::integrand`].
    pub fn tau(&self) -> SymId {
        self.tau
    }

    /// Names and nodes of every derived output: `W`, `dW/dp`, `d2W/dp dq` (lower triangle).
    /// For a coupled model: each equation (`ys''`) and each response, as built.
    pub fn outputs(&self) -> Vec<(String, NodeId)> {
        if self.is_coupled() {
            let eqs = self.ir.equations.iter().map(|eq| {
                let st = &self.ir.states[eq.state];
                (st.label(st.syms.len()), eq.rhs)
            });
            let rs = self.ir.responses.iter().map(|r| (r.name.clone(), r.node));
            return eqs.chain(rs).collect();
        }
        let w = &self.ir.response_name;
        let names: Vec<&str> = self.ir.params.iter().map(|p| p.name.as_str()).collect();
        let mut out = vec![(w.clone(), self.derived.value)];
        for (i, &n) in self.derived.grad.iter().enumerate() {
            out.push((format!("d{w}/d{}", names[i]), n));
        }
        let mut k = 0;
        for a in 0..names.len() {
            for b in 0..=a {
                out.push((
                    format!("d2{w}/d{}d{}", names[a], names[b]),
                    self.derived.hess[k],
                ));
                k += 1;
            }
        }
        out
    }
}

fn env<'a>(p: &'a [f64], x: f64, t: f64, j: f64, ints: &'a [f64]) -> Env<'a, f64> {
    Env {
        params: p,
        x,
        t,
        j,
        modes: 0,
        ints,
    }
}

/// An [`Engine`]'s slot functions evaluated by walking the lowered DAG node by node (a fresh
/// evaluation cache per call): slow, but it shares nothing with the compiled programs, so it
/// is their oracle. Get one with [`Engine::interpreted`].
#[derive(Clone, Copy, Debug)]
pub struct Interpreted<'e>(&'e Engine);

impl Engine {
    /// The same model evaluated by walking its DAG ([`Interpreted`]), the oracle of the
    /// compiled slot functions the engine runs.
    pub fn interpreted(&self) -> Interpreted<'_> {
        Interpreted(self)
    }

    /// Whether every slot function was compiled to register bytecode (otherwise the engine
    /// interprets them all, as [`Interpreted`]).
    pub fn is_compiled(&self) -> bool {
        self.compiled.is_some()
    }

    /// The size of each compiled function, by name (`outer_2`, `member_rows_0`, ...): its
    /// instructions and its registers; empty when not compiled.
    pub fn program_sizes(&self) -> Vec<(String, usize, usize)> {
        let Some(c) = &self.compiled else {
            return Vec::new();
        };
        let size = |name: String, p: &Program| (name, p.len(), p.n_regs());
        let mut v = vec![size("check".into(), &c.check)];
        for (name, ps) in [
            ("coefficients", &c.coefs),
            ("limits", &c.limits),
            ("outer", &c.outer),
        ] {
            v.extend(
                ps.iter()
                    .enumerate()
                    .map(|(o, p)| size(format!("{name}_{o}"), p)),
            );
        }
        for (f, ps) in ["global_rows", "member_rows", "road_args", "angles"]
            .iter()
            .zip(&c.system)
        {
            v.extend(
                ps.iter()
                    .enumerate()
                    .map(|(o, p)| size(format!("{f}_{o}"), p)),
            );
        }
        if let Some(mc) = &c.member {
            for (name, ps) in [
                ("member_cache", &mc.cache),
                ("member_rows_cached", &mc.rows),
            ] {
                v.extend(
                    ps.iter()
                        .enumerate()
                        .map(|(o, p)| size(format!("{name}_{o}"), p)),
                );
            }
        }
        v
    }
}

/// The inputs of a compiled function of mode `m` at time `t`.
fn inputs<'a>(m: &ModeContext<'a>, t: f64, c: &'a [f64], ints: &'a [f64]) -> Inputs<'a> {
    Inputs {
        p: m.p,
        x: m.x,
        t,
        j: m.j,
        c,
        ints,
        road: m.road,
    }
}

/// [`inputs`] without the road: for the functions that do not read it (limits, the coupled
/// models' rows and their cache).
fn roadless_inputs<'a>(m: &ModeContext<'a>, t: f64, c: &'a [f64], ints: &'a [f64]) -> Inputs<'a> {
    Inputs {
        road: None,
        ..inputs(m, t, c, ints)
    }
}

/// Whether output `output` of a closed-form engine's outer expressions does not depend on `t`
/// ([`Lowered::outputs_time_free`], one output).
fn output_time_free(e: &Engine, output: usize) -> bool {
    !e.is_coupled()
        && e.lowered
            .outer
            .get(output)
            .is_some_and(|&n| !e.ir.graph.depends_on(n, e.ir.t))
}

impl Kernels for Engine {
    fn plan(&self) -> &Plan {
        &self.plan
    }

    fn response(&self) -> Option<&str> {
        let first = self.ir.responses.first().map(|r| r.name.as_str());
        (!self.is_coupled() && first != Some(self.ir.response_name.as_str()))
            .then_some(self.ir.response_name.as_str())
    }

    fn check(&self, p: &[f64], x: f64) -> Option<usize> {
        let Some(c) = &self.compiled else {
            return self.interpreted().check(p, x);
        };
        let n = 2 * self.ir.requires.len();
        if n == 0 {
            return None;
        }
        let io = Inputs {
            p,
            x,
            t: f64::NAN,
            j: f64::NAN,
            c: &[],
            ints: &[],
            road: None,
        };
        let mut small = [0.0; 32];
        let mut large = Vec::new();
        let sides: &mut [f64] = if n <= small.len() {
            &mut small[..n]
        } else {
            large.resize(n, 0.0);
            &mut large
        };
        c.check.run(&io, sides);
        self.ir
            .requires
            .iter()
            .zip(sides.chunks_exact(2))
            .position(|(r, ab)| !holds(ab[0], r.op, ab[1]))
    }

    fn coefficients(&self, order: Order, m: &ModeContext<'_>, c: &mut [f64]) {
        match &self.compiled {
            Some(k) => k.coefs[order.index()].run(&inputs(m, f64::NAN, &[], &[]), c),
            None => self.interpreted().coefficients(order, m, c),
        }
    }

    fn limits(&self, order: Order, m: &ModeContext<'_>, t: f64, l: &mut [f64]) {
        match &self.compiled {
            // limits do not read the road
            Some(k) => {
                let io = roadless_inputs(m, t, &[], &[]);
                k.limits[order.index()].run(&io, l)
            }
            None => self.interpreted().limits(order, m, t, l),
        }
    }

    /// As the generated kernels say it (no limit function names `j`): no compiled limits
    /// program loads `j`. An interpreted model and a coupled one (no limits) say `false`.
    fn limits_mode_free(&self) -> bool {
        !self.is_coupled()
            && self
                .compiled
                .as_ref()
                .is_some_and(|k| k.limits.iter().all(|l| !l.reads_j()))
    }

    /// As the generated kernels say it (their outer function's body does not name `t`): the
    /// compiled outer program loads no `t`. An interpreted model and a coupled one (no outer
    /// expressions) say `false`, which keeps them on the exact path.
    fn outer_time_free(&self, order: Order) -> bool {
        !self.is_coupled()
            && self
                .compiled
                .as_ref()
                .is_some_and(|k| !k.outer[order.index()].reads_t())
    }

    /// As the generated kernels say it: from the output's expression (whether it depends on
    /// `t`), compiled or not. A coupled model (no outer expressions) says `false`.
    fn output_time_free(&self, output: usize) -> bool {
        output_time_free(self, output)
    }

    fn outer(
        &self,
        order: Order,
        m: &ModeContext<'_>,
        t: f64,
        c: &[f64],
        ints: &[f64],
        out: &mut [f64],
    ) {
        match &self.compiled {
            Some(k) => k.outer[order.index()].run(&inputs(m, t, c, ints), out),
            None => self.interpreted().outer(order, m, t, c, ints, out),
        }
    }

    fn coupled(&self) -> Option<&dyn Coupled> {
        self.system.as_ref().map(|_| self as &dyn Coupled)
    }
}

impl Engine {
    /// Runs one compiled function of a coupled model (or interprets it); the member rows read
    /// the mode's `shapes` (as `ints`).
    fn system_fn(
        &self,
        f: SystemFn,
        order: Order,
        m: &ModeContext<'_>,
        t: f64,
        shapes: &[f64],
        out: &mut [f64],
    ) {
        match self
            .compiled
            .as_ref()
            .and_then(|k| k.system.get(f as usize))
        {
            Some(ps) => {
                // coupled models' rows read neither the road (a column) nor the slots
                let io = roadless_inputs(m, t, &[], shapes);
                ps[order.index()].run(&io, out)
            }
            None => self.interpreted().system_fn(f, order, m, t, shapes, out),
        }
    }
}

/// An empty system plan (a closed-form model's [`Coupled::system`], never asked for).
static EMPTY_SYSTEM: SystemPlan = SystemPlan {
    globals: std::borrow::Cow::Borrowed(&[]),
    global_rates: std::borrow::Cow::Borrowed(&[]),
    members: std::borrow::Cow::Borrowed(&[]),
    member_rates: std::borrow::Cow::Borrowed(&[]),
    n_global_eqs: 0,
    n_member_eqs: 0,
    n_sums: 0,
    roads: std::borrow::Cow::Borrowed(&[]),
    n_road_args: 0,
    switch_params: std::borrow::Cow::Borrowed(&[]),
    late_sums: std::borrow::Cow::Borrowed(&[]),
    responses: std::borrow::Cow::Borrowed(&[]),
    n_angles: 0,
    member_nonzero: std::borrow::Cow::Borrowed(&[]),
};

/// The four functions of [`Coupled`], each one call of `self.system_fn` (the compiled
/// programs' for [`Engine`], the DAG walk's for [`Interpreted`]).
macro_rules! rows_by_system_fn {
    () => {
        fn global_rows(&self, order: Order, m: &ModeContext<'_>, t: f64, out: &mut [f64]) {
            self.system_fn(SystemFn::GlobalRows, order, m, t, &[], out);
        }

        fn member_rows_with(
            &self,
            order: Order,
            m: &ModeContext<'_>,
            t: f64,
            shapes: &[f64],
            out: &mut [f64],
        ) {
            self.system_fn(SystemFn::MemberRows, order, m, t, shapes, out);
        }

        fn road_args(&self, order: Order, m: &ModeContext<'_>, t: f64, out: &mut [f64]) {
            self.system_fn(SystemFn::RoadArgs, order, m, t, &[], out);
        }

        fn angles(&self, order: Order, m: &ModeContext<'_>, t: f64, out: &mut [f64]) {
            self.system_fn(SystemFn::Angles, order, m, t, &[], out);
        }
    };
}

impl Engine {
    /// The member rows' cached form, where the rows are compiled.
    fn member_cached(&self) -> Option<&MemberCache> {
        self.compiled.as_ref().and_then(|k| k.member.as_deref())
    }
}

impl Coupled for Engine {
    fn system(&self) -> &SystemPlan {
        self.system.as_ref().map_or(&EMPTY_SYSTEM, |s| &s.plan)
    }

    rows_by_system_fn!();

    /// The number of time-free parts (those the generated kernels cache: the same nodes); 0
    /// when the rows are interpreted (then the cached rows are the uncached ones).
    fn member_cache_len(&self, order: Order) -> usize {
        self.member_cached().map_or(0, |mc| mc.len[order.index()])
    }

    fn member_cache(&self, order: Order, m: &ModeContext<'_>, cache: &mut [f64]) {
        if let Some(mc) = self.member_cached() {
            // the parts read neither `t` nor the road nor the mode shapes
            let io = roadless_inputs(m, f64::NAN, &[], &[]);
            mc.cache[order.index()].run(&io, cache);
        }
    }

    fn member_rows_cached(
        &self,
        order: Order,
        m: &ModeContext<'_>,
        t: f64,
        cache: &[f64],
        shapes: &[f64],
        out: &mut [f64],
    ) {
        match self.member_cached() {
            Some(mc) => {
                let io = roadless_inputs(m, t, cache, shapes);
                mc.rows[order.index()].run(&io, out)
            }
            None => self.member_rows_with(order, m, t, shapes, out),
        }
    }

    /// One call of the rows program for all the modes: what reads neither the mode number nor
    /// the cache nor the shapes (functions of `t` alone, ...) computed once, the register file
    /// taken once; the same values as mode by mode.
    fn member_rows_cached_modes(
        &self,
        order: Order,
        m: &ModeContext<'_>,
        t: f64,
        modes: usize,
        cache: &[f64],
        shapes: &[f64],
        out: &mut [f64],
    ) {
        match self.member_cached() {
            Some(mc) => {
                let io = roadless_inputs(m, t, &[], &[]);
                let n_shapes = self.system().n_shapes();
                mc.rows[order.index()].run_modes(&io, modes, cache, shapes, n_shapes, out)
            }
            // the rows interpreted: the trait's default, mode by mode (without a cache)
            None => member_rows_mode_by_mode(self, order, m, t, modes, cache, shapes, out),
        }
    }
}

impl<'e> Interpreted<'e> {
    fn interp(&self, env: Env<'e, f64>) -> Interp<'e, 'e, f64> {
        Interp::new(&self.0.ir.graph, env)
    }

    /// Evaluates one function's roots for `order` into `out` (the output layout of
    /// [`crate::lower::system`]), the mode shapes read from `shapes`.
    fn system_fn(
        &self,
        f: SystemFn,
        order: Order,
        m: &ModeContext<'_>,
        t: f64,
        shapes: &[f64],
        out: &mut [f64],
    ) {
        let Some(sys) = &self.0.system else {
            return;
        };
        let mut it = Interp::new(&self.0.ir.graph, env(m.p, m.x, t, m.j, shapes));
        for (o, &n) in out.iter_mut().zip(sys.roots(f, order)) {
            *o = it.eval(n);
        }
    }
}

impl Kernels for Interpreted<'_> {
    fn plan(&self) -> &Plan {
        &self.0.plan
    }

    fn output_time_free(&self, output: usize) -> bool {
        output_time_free(self.0, output)
    }

    fn check(&self, p: &[f64], x: f64) -> Option<usize> {
        let mut it = self.interp(env(p, x, f64::NAN, f64::NAN, &[]));
        self.0.ir.requires.iter().position(|r| {
            let (a, b) = (it.eval(r.lhs), it.eval(r.rhs));
            !holds(a, r.op, b)
        })
    }

    fn coefficients(&self, order: Order, m: &ModeContext<'_>, c: &mut [f64]) {
        let lw = &self.0.lowered;
        let mut it = self
            .interp(env(m.p, m.x, f64::NAN, m.j, &[]))
            .with_road(m.road);
        for (k, &n) in lw.coefs[..lw.n_coefs[order.index()]].iter().enumerate() {
            c[k] = it.eval(n);
        }
    }

    fn limits(&self, order: Order, m: &ModeContext<'_>, t: f64, l: &mut [f64]) {
        let lw = &self.0.lowered;
        let mut it = self.interp(env(m.p, m.x, t, m.j, &[]));
        for (k, &n) in lw.limits[..lw.n_limits[order.index()]].iter().enumerate() {
            l[k] = it.eval(n);
        }
    }

    fn outer(
        &self,
        order: Order,
        m: &ModeContext<'_>,
        t: f64,
        c: &[f64],
        ints: &[f64],
        out: &mut [f64],
    ) {
        let lw = &self.0.lowered;
        let mut it = self.interp(env(m.p, m.x, t, m.j, ints)).with_road(m.road);
        let o = order.index();
        for (&n, &k) in &lw.hoisted {
            if k < lw.n_coefs[o] {
                it.preset(n, c[k]);
            }
        }
        for (k, &n) in lw.outer[..lw.n_outer[o]].iter().enumerate() {
            out[k] = it.eval(n);
        }
    }

    fn coupled(&self) -> Option<&dyn Coupled> {
        self.0.system.as_ref().map(|_| self as &dyn Coupled)
    }
}

impl Coupled for Interpreted<'_> {
    fn system(&self) -> &SystemPlan {
        self.0.system()
    }

    rows_by_system_fn!();
}

/// Whether `a op b` (false when either is NaN).
pub fn holds(a: f64, op: CmpOp, b: f64) -> bool {
    match op {
        CmpOp::Lt => a < b,
        CmpOp::Le => a <= b,
        CmpOp::Gt => a > b,
        CmpOp::Ge => a >= b,
    }
}

/// The integrand of the per-mode value body and its derivatives.
fn integrand(ir: &mut ModelIr, lw: &Lowered) -> (Vec<NodeId>, SymId) {
    let tau = ir.graph.add_symbol("tau", SymKind::Bound);
    let tau_n = ir.graph.sym(tau);
    let mut d = Differ::new();
    // the value body: outer[0] with each integral value symbol replaced by its integrand
    let mut body = lw.outer[0];
    for (k, i) in lw.integrals.iter().enumerate() {
        let Node::Integral { var, body: ib, .. } = ir.graph.node(i.node).clone() else {
            continue;
        };
        let f = d.subst(&mut ir.graph, ib, var, tau_n);
        body = d.subst(&mut ir.graph, body, lw.int_syms[k], f);
    }
    let syms: Vec<SymId> = ir.params.iter().map(|p| p.sym).collect();
    let mut out = vec![body];
    let grad: Vec<NodeId> = syms
        .iter()
        .map(|&s| d.diff(&mut ir.graph, body, s))
        .collect();
    out.extend_from_slice(&grad);
    // the lower triangle of the Hessian, row by row: d(grad[a])/d(syms[b]) for b <= a
    for (a, &ga) in grad.iter().enumerate() {
        for &sb in &syms[..=a] {
            out.push(d.diff(&mut ir.graph, ga, sb));
        }
    }
    (out, tau)
}

fn plan_of(ir: &ModelIr, lw: &Lowered) -> Plan {
    let coef_pos: HashMap<NodeId, u32> = lw
        .coefs
        .iter()
        .enumerate()
        .map(|(k, &n)| (n, k as u32))
        .collect();
    let lim_pos: HashMap<NodeId, u32> = lw
        .limits
        .iter()
        .enumerate()
        .map(|(k, &n)| (n, k as u32))
        .collect();
    let integrals = lw
        .integrals
        .iter()
        .map(|i| IntegralPlan {
            lo: lim_pos[&i.lo],
            hi: lim_pos[&i.hi],
            terms: i
                .terms
                .iter()
                .map(|t| TermPlan {
                    coef: coef_pos[&t.coef],
                    t_pow: t.t_pow,
                    tau_pow: t.tau_pow,
                    osc: t
                        .osc
                        .iter()
                        .map(|o| OscPlan {
                            kind: o.kind,
                            rate_t: coef_pos[&o.rate_t],
                            rate_tau: coef_pos[&o.rate_tau],
                            phase: coef_pos[&o.phase],
                        })
                        .collect::<Vec<_>>()
                        .into(),
                })
                .collect::<Vec<_>>()
                .into(),
        })
        .collect::<Vec<_>>();
    Plan {
        name: ir.name.clone().into(),
        params: ir
            .params
            .iter()
            .map(|p| ParamMeta {
                name: p.name.clone().into(),
                mean: p.mean,
                sd: p.sd(),
                dist: p.dist,
                unit: p.unit.clone().unwrap_or_default().into(),
                doc: p.doc.clone().unwrap_or_default().into(),
            })
            .collect::<Vec<_>>()
            .into(),
        file: ir.file.clone().into(),
        constants: ir
            .consts
            .iter()
            .map(|(n, v)| (n.clone().into(), *v))
            .collect::<Vec<_>>()
            .into(),
        requires: ir
            .requires
            .iter()
            .map(|r| Requirement {
                text: r.text.clone().into(),
                line: r.line,
            })
            .collect::<Vec<_>>()
            .into(),
        integrals: integrals.into(),
        n_integrals: lw.n_integrals,
        n_coefs: lw.n_coefs,
        n_limits: lw.n_limits,
        uses_road: ir.graph.topo(&[ir.response]).iter().any(|&n| {
            matches!(
                ir.graph.node(n),
                Node::Func(crate::symbolic::graph::Func::Road(_), _)
            )
        }),
    }
}
