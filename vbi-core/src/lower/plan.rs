//! The interface between a lowered model and the numerics: a static [`Plan`] (what the
//! integrals look like, where their coefficients live) and the [`Kernels`] that evaluate the
//! slots. The `model!` macro implements [`Kernels`] with generated Rust; [`crate::Engine`]
//! implements it by interpreting the same lowered DAG.

use std::borrow::Cow;

pub use crate::lower::OscKind;
pub use crate::stats::DistKind;

/// A parameter's metadata, as stated in the model file.
#[derive(Clone, Debug, PartialEq)]
pub struct ParamMeta {
    /// The parameter's name.
    pub name: Cow<'static, str>,
    /// The mean given in the model file, in the parameter's unit.
    pub mean: f64,
    /// Standard deviation implied by the model file (COV times |mean|, or the given SD).
    pub sd: f64,
    /// The distribution (normal unless the model file says `lognormal`).
    pub dist: DistKind,
    /// The unit written in brackets, e.g. `m^4`; empty if none was given.
    pub unit: Cow<'static, str>,
    /// The `#` comment after the declaration; empty if none was given.
    pub doc: Cow<'static, str>,
}

/// `kind(c[rate_t] * t + c[rate_tau] * tau + c[phase])`, indices into the coefficient slots.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct OscPlan {
    /// Which oscillator it is.
    pub kind: OscKind,
    /// The coefficient slot of the argument's rate in `t`.
    pub rate_t: u32,
    /// The coefficient slot of the argument's rate in `tau`.
    pub rate_tau: u32,
    /// The coefficient slot of the argument's constant part.
    pub phase: u32,
}

impl OscPlan {
    /// Its argument's `[rate_t, rate_tau, phase]` from the coefficient slots `c`.
    pub fn args(&self, c: &[f64]) -> [f64; 3] {
        [
            c[self.rate_t as usize],
            c[self.rate_tau as usize],
            c[self.phase as usize],
        ]
    }
}

/// `c[coef] * t^t_pow * tau^tau_pow * prod(osc)`.
#[derive(Clone, Debug, PartialEq)]
pub struct TermPlan {
    /// The coefficient slot of the term's factor.
    pub coef: u32,
    /// The power of `t`.
    pub t_pow: u32,
    /// The power of the integration variable `tau`.
    pub tau_pow: u32,
    /// The oscillating factors, multiplied together (empty: none).
    pub osc: Cow<'static, [OscPlan]>,
}

/// `integral(tau, l[lo], l[hi], sum(terms))`, indices into the limit slots.
#[derive(Clone, Debug, PartialEq)]
pub struct IntegralPlan {
    /// The limit slot of the lower limit.
    pub lo: u32,
    /// The limit slot of the upper limit.
    pub hi: u32,
    /// The integrand's terms, summed.
    pub terms: Cow<'static, [TermPlan]>,
}

/// A `require` statement of the model file.
#[derive(Clone, Debug, PartialEq)]
pub struct Requirement {
    /// The condition as written, e.g. `zeta < 1`.
    pub text: Cow<'static, str>,
    /// Line of the model file.
    pub line: u32,
}

/// The static structure of a lowered model.
#[derive(Clone, Debug, PartialEq)]
pub struct Plan {
    /// The model's name (its `model NAME` line, `model` if it has none).
    pub name: Cow<'static, str>,
    /// The parameters, in file order (the order of every parameter vector).
    pub params: Cow<'static, [ParamMeta]>,
    /// The model file, as given to the engine (for messages).
    pub file: Cow<'static, str>,
    /// The model file's `const` declarations, name and value, in file order (say `g = 9.81`).
    pub constants: Cow<'static, [(Cow<'static, str>, f64)]>,
    /// The model file's `require` statements, in file order.
    pub requires: Cow<'static, [Requirement]>,
    /// Every integral of the per-mode bodies, those of lower orders first.
    pub integrals: Cow<'static, [IntegralPlan]>,
    /// Per derivative order (indexed by [`Order::index`]): the prefix of integrals,
    /// coefficient and limit slots it uses.
    pub n_integrals: [usize; 3],
    /// Per derivative order (indexed by [`Order::index`]): the number of coefficient slots it uses.
    pub n_coefs: [usize; 3],
    /// Per derivative order (indexed by [`Order::index`]): the number of limit slots it uses.
    pub n_limits: [usize; 3],
    /// Whether the model uses the road profile `r` (then evaluations take one).
    pub uses_road: bool,
}

impl Plan {
    /// The number of parameters.
    pub fn n_params(&self) -> usize {
        self.params.len()
    }

    /// Outputs of an order: 1, `1 + n`, or `1 + n + n(n+1)/2`.
    pub fn n_outputs(&self, order: Order) -> usize {
        order.n_outputs(self.n_params())
    }

    /// The integrals an order uses (a prefix of [`Plan::integrals`]).
    pub fn integrals_for(&self, order: Order) -> &[IntegralPlan] {
        &self.integrals[..self.n_integrals[order.index()]]
    }

    /// The value of a `const` of the model file.
    pub fn constant(&self, name: &str) -> Option<f64> {
        self.constants
            .iter()
            .find(|(n, _)| n == name)
            .map(|&(_, v)| v)
    }

    /// The position of the parameter `name` in [`Plan::params`], if the model has it.
    pub fn param_index(&self, name: &str) -> Option<usize> {
        self.params.iter().position(|p| p.name == name)
    }

    /// Every parameter's model-file mean, in plan order.
    pub fn means(&self) -> Vec<f64> {
        self.params.iter().map(|p| p.mean).collect()
    }
}

/// Which derivatives with respect to the parameters an evaluation takes. Ordered, so that
/// `order >= Order::Gradient` reads "with the gradient".
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Order {
    /// The value only.
    Value,
    /// The value and the gradient.
    Gradient,
    /// The value, the gradient and the Hessian (lower triangle).
    Hessian,
}

impl Order {
    /// Every order, lowest first (`ALL[o.index()] == o`).
    pub const ALL: [Order; 3] = [Order::Value, Order::Gradient, Order::Hessian];

    /// Its position in the per-order arrays of [`Plan`] (`n_integrals`, `n_coefs`, `n_limits`):
    /// 0, 1, 2, the number of derivatives taken.
    pub const fn index(self) -> usize {
        self as usize
    }

    /// Outputs for `n` parameters: 1, `1 + n`, or `1 + n + n(n+1)/2`.
    pub const fn n_outputs(self, n: usize) -> usize {
        match self {
            Order::Value => 1,
            Order::Gradient => 1 + n,
            Order::Hessian => 1 + n + n * (n + 1) / 2,
        }
    }
}

/// What the kernels of one mode read besides the time: the parameters `p` (every one, in plan
/// order), the position `x`, the mode number `j` (as `f64`) and the road profile. The same for
/// every time point of an evaluation.
#[derive(Clone, Copy, Debug)]
pub struct ModeContext<'a> {
    /// The parameter values, every one, in plan order.
    pub p: &'a [f64],
    /// The position along the span (the model's `input x`).
    pub x: f64,
    /// The mode number, 1 for the first mode, as `f64`.
    pub j: f64,
    /// Read by models that use `r` (see [`Plan::uses_road`]); ignored by the others.
    pub road: Road<'a>,
}

/// The per-mode kernels of a lowered model. Each slot function fills the prefix its
/// [`Order`] uses; `m` is the mode and `t` the time.
pub trait Kernels: Sync {
    /// The static structure these kernels evaluate.
    fn plan(&self) -> &Plan;
    /// The index of the first `require` statement that fails at `(p, x)`, if any (a NaN
    /// comparison fails).
    fn check(&self, p: &[f64], x: f64) -> Option<usize>;
    /// Fills the first `plan().n_coefs[order.index()]` coefficient slots (they do not depend on
    /// the time).
    fn coefficients(&self, order: Order, m: &ModeContext<'_>, c: &mut [f64]);
    /// Fills the first `plan().n_limits[order.index()]` limit slots at time `t` (limits do not
    /// read the road).
    fn limits(&self, order: Order, m: &ModeContext<'_>, t: f64, l: &mut [f64]);
    /// Whether the limit slots are the same for every mode (they do not read `j`), so that an
    /// evaluation computes them once per time for all its modes. The default, `false`, is
    /// always correct; generated kernels say `true` where their limit functions do not read `j`.
    fn limits_mode_free(&self) -> bool {
        false
    }
    /// Whether the outer expressions of `order` do not read the time `t`, so that within one
    /// mode they are the same map of the integral values at every time (the lean value-only
    /// path of `eval` applies that map once per mode). The default, `false`, is always correct;
    /// generated kernels say `true` for the orders whose outer functions do not read `t`.
    fn outer_time_free(&self, order: Order) -> bool {
        let _ = order;
        false
    }
    /// Whether output number `output` of the outer expressions (numbered as the Hessian order's
    /// `[value, grad..., hess (lower triangle)...]`, of which the lower orders' outputs are
    /// prefixes) does not read the time `t`, so that within one mode it is the same linear map
    /// of the integral values at every time (a request restricted to such outputs,
    /// [`Request::with_wrt`](crate::eval::Request::with_wrt), applies that map instead of
    /// calling [`outer`](Kernels::outer) at every time). The default, `false`, is always
    /// correct; generated kernels and the run-time engine say it from the output's expression
    /// ([`Lowered::outputs_time_free`](super::Lowered::outputs_time_free)).
    fn output_time_free(&self, output: usize) -> bool {
        let _ = output;
        false
    }
    /// Writes this mode's contribution to `[value, grad..., hess (lower triangle)...]`, the
    /// first `plan().n_outputs(order)` entries of `out`, at time `t`, given the coefficient
    /// slots `c` and the integral values `ints`.
    fn outer(
        &self,
        order: Order,
        m: &ModeContext<'_>,
        t: f64,
        c: &[f64],
        ints: &[f64],
        out: &mut [f64],
    );
    /// A coupled model's kernels (state variables integrated in time); `None` for a
    /// closed-form model. A coupled model's [`Plan`] has no integrals or slots: its
    /// [`coefficients`](Kernels::coefficients), [`limits`](Kernels::limits) and
    /// [`outer`](Kernels::outer) are never called.
    fn coupled(&self) -> Option<&dyn super::system::Coupled> {
        None
    }
    /// The name of the closed-form response these kernels evaluate when it is not the model
    /// file's first (say `"A"` for `response A = d(W, t, 2)`); `None`, the default: the first.
    /// A coupled model's kernels hold every response ([`SystemPlan::responses`](super::system::SystemPlan::responses)).
    fn response(&self) -> Option<&str> {
        None
    }
}

/// The road profile an evaluation uses for `r(...)`; `None` is a smooth road (`r = 0`).
pub type Road<'a> = Option<&'a crate::road::Profile>;

#[cfg(test)]
mod tests {
    use super::Order;

    #[test]
    fn orders_index_the_per_order_arrays_and_count_outputs() {
        for (k, o) in Order::ALL.into_iter().enumerate() {
            assert_eq!(o.index(), k);
        }
        assert!(Order::Value < Order::Gradient && Order::Gradient < Order::Hessian);
        assert!(Order::Hessian >= Order::Gradient);
        assert_eq!(Order::Value.n_outputs(8), 1);
        assert_eq!(Order::Gradient.n_outputs(8), 9);
        assert_eq!(Order::Hessian.n_outputs(8), 1 + 8 + 36);
        assert_eq!(Order::Hessian.n_outputs(0), 1);
    }
}
