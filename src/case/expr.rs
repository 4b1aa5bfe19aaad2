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

/// Longest expression accepted [bytes]. evalexpr parses and evaluates by recursion, as deep
/// as the expression's operator chain: a few thousand terms overflow a small thread stack (a
/// host may instantiate the FMU on one). 512 bytes is ample for an initial field and keeps
/// the deepest chain (256 terms, about 64 KiB of stack in a release build) well inside a
/// 256 KiB thread stack (tested).
pub const MAX_LENGTH: usize = 512;

/// Deepest nesting of parentheses accepted.
pub const MAX_DEPTH: usize = 16;

/// Checks length and nesting before anything recursive sees the text.
fn check_size(source: &str) -> Result<(), String> {
    if source.len() > MAX_LENGTH {
        return Err(format!(
            "it is {} bytes long; at most {MAX_LENGTH} are allowed",
            source.len()
        ));
    }
    let mut depth = 0usize;
    for c in source.chars() {
        match c {
            '(' => {
                depth += 1;
                if depth > MAX_DEPTH {
                    return Err(format!(
                        "its parentheses nest deeper than {MAX_DEPTH} levels"
                    ));
                }
            }
            ')' => depth = depth.saturating_sub(1),
            _ => {}
        }
    }
    Ok(())
}

impl Expr {
    /// Parses `source` and evaluates it once at the origin so that unknown names and type
    /// errors surface when the case is loaded, not halfway through particle generation.
    /// Expressions longer than [`MAX_LENGTH`] or nested deeper than [`MAX_DEPTH`] are refused
    /// before parsing.
    pub fn parse(source: &str) -> Result<Self, String> {
        check_size(source)?;
        Self::parse_unchecked(source)
    }

    fn parse_unchecked(source: &str) -> Result<Self, String> {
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
    fn long_and_deep_expressions_are_refused_before_parsing() {
        let long = vec!["1"; 2000].join("+");
        let err = Expr::parse(&long).unwrap_err();
        assert!(
            err.contains("3999 bytes long") && err.contains("512"),
            "{err}"
        );
        let err =
            Expr::parse(&format!("{}300{}", "(".repeat(40_000), ")".repeat(40_000))).unwrap_err();
        assert!(err.contains("80003 bytes long"), "{err}");
        let err = Expr::parse(&format!("{}300{}", "(".repeat(40), ")".repeat(40))).unwrap_err();
        assert!(err.contains("deeper than 16"), "{err}");
        // Within the limits nesting still works.
        let ok = format!("{}300{}", "(".repeat(16), ")".repeat(16));
        assert_eq!(Expr::parse(&ok).unwrap().eval([0.0; 3]).unwrap(), 300.0);
    }

    #[test]
    fn the_longest_accepted_expression_fits_a_small_thread_stack() {
        // The deepest chain within MAX_LENGTH: "x+x+...+x" (each term a variable lookup).
        let terms = MAX_LENGTH.div_ceil(2);
        let chain = vec!["x"; terms].join("+");
        let chain = &chain[..chain.len().min(MAX_LENGTH)];
        let nested = format!("{}x{}", "sin(".repeat(MAX_DEPTH), ")".repeat(MAX_DEPTH));
        let sources = [chain.to_string(), nested];
        let handle = std::thread::Builder::new()
            .stack_size(256 << 10)
            .spawn(move || {
                sources
                    .iter()
                    .map(|s| {
                        let e = Expr::parse(s).map_err(|e| e.to_string())?;
                        let mut eval = e.evaluator();
                        eval([1.0, 0.0, 0.0])
                    })
                    .collect::<Result<Vec<f64>, String>>()
            })
            .unwrap();
        let values = handle.join().expect("no stack overflow").unwrap();
        assert_eq!(values[0], MAX_LENGTH.div_ceil(2) as f64);
        println!(
            "{} terms and {MAX_DEPTH} nested calls on a 256 KiB stack",
            MAX_LENGTH.div_ceil(2)
        );
    }

    #[test]
    fn unknown_names_fail_at_parse() {
        let err = Expr::parse("300 + foo(x)").unwrap_err();
        assert!(err.contains("foo"), "{err}");
    }
}
