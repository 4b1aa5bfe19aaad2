//! Initial-temperature expressions such as `"300 + 10*sin(2*pi*x)*sin(2*pi*y)"`.
//!
//! Parsing and evaluation are evalexpr's; this module only binds the usual math names
//! (`sin`, `exp`, `pi`, ...) without evalexpr's `math::` prefix, and the coordinates `x, y, z`.

use evalexpr::{
    build_operator_tree, ContextWithMutableFunctions, ContextWithMutableVariables,
    DefaultNumericTypes, EvalexprError, Function, HashMapContext, Node, Value,
};

/// A parsed expression of the particle coordinates.
#[derive(Debug, Clone)]
pub struct Expr {
    source: String,
    tree: Node<DefaultNumericTypes>,
}

type Ctx = HashMapContext<DefaultNumericTypes>;
type MathFn = (&'static str, fn(f64) -> f64);

fn unary(ctx: &mut Ctx, name: &str, f: fn(f64) -> f64) {
    ctx.set_function(
        name.into(),
        Function::new(move |arg: &Value<DefaultNumericTypes>| {
            Ok(Value::Float(f(arg.as_number()?)))
        }),
    )
    .expect("function names are valid identifiers");
}

fn context(x: [f64; 3]) -> Ctx {
    let mut ctx = Ctx::new();
    let fns: [MathFn; 12] = [
        ("sin", f64::sin),
        ("cos", f64::cos),
        ("tan", f64::tan),
        ("exp", f64::exp),
        ("ln", f64::ln),
        ("sqrt", f64::sqrt),
        ("abs", f64::abs),
        ("tanh", f64::tanh),
        ("sinh", f64::sinh),
        ("cosh", f64::cosh),
        ("floor", f64::floor),
        ("ceil", f64::ceil),
    ];
    for (name, f) in fns {
        unary(&mut ctx, name, f);
    }
    let vars = [
        ("pi", std::f64::consts::PI),
        ("x", x[0]),
        ("y", x[1]),
        ("z", x[2]),
    ];
    for (name, v) in vars {
        ctx.set_value(name.into(), Value::Float(v))
            .expect("variable names are valid identifiers");
    }
    ctx
}

impl Expr {
    /// Parses `source` and evaluates it once at the origin so that unknown names and type
    /// errors surface when the case is loaded, not halfway through particle generation.
    pub fn parse(source: &str) -> Result<Self, String> {
        let tree = build_operator_tree::<DefaultNumericTypes>(source).map_err(|e| e.to_string())?;
        let expr = Expr {
            source: source.to_string(),
            tree,
        };
        expr.eval([0.0; 3]).map_err(|e| e.to_string())?;
        Ok(expr)
    }

    pub fn source(&self) -> &str {
        &self.source
    }

    /// Value at position `x` (z = 0 in 2D).
    pub fn eval(&self, x: [f64; 3]) -> Result<f64, EvalexprError<DefaultNumericTypes>> {
        self.tree.eval_number_with_context(&context(x))
    }

    /// An evaluator that reuses one context for many positions (particle generation).
    pub fn evaluator(&self) -> impl FnMut([f64; 3]) -> Result<f64, String> + '_ {
        let mut ctx = context([0.0; 3]);
        move |x| {
            for (name, v) in ["x", "y", "z"].into_iter().zip(x) {
                ctx.set_value(name.into(), Value::Float(v))
                    .map_err(|e| e.to_string())?;
            }
            self.tree
                .eval_number_with_context(&ctx)
                .map_err(|e| e.to_string())
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn evaluates_math_of_coordinates() {
        let e = Expr::parse("300 + sin(2*pi*x)*cos(pi*y) + z^2").unwrap();
        let v = e.eval([0.25, 1.0, 3.0]).unwrap();
        assert!((v - (300.0 - 1.0 + 9.0)).abs() < 1e-12, "{v}");
    }

    #[test]
    fn unknown_names_fail_at_parse() {
        let err = Expr::parse("300 + foo(x)").unwrap_err();
        assert!(err.contains("foo"), "{err}");
    }
}
