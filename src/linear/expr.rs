//! The expressions a model file's entries are written in: numbers, names
//! (parameters and constants), `+ - * / ^`, parentheses and a few functions
//! (`sqrt`, `exp`, `ln`, `sin`, `cos`, `tan`, `abs`).  An expression is parsed
//! once, its names resolved to slots, and evaluated at each parameter set.

use std::fmt;

/// An expression, its names resolved to slots of the values it is evaluated
/// at.
#[derive(Debug, Clone, PartialEq)]
pub enum Expr {
    Number(f64),
    /// The value in slot `.0` (a parameter or a constant).
    Slot(usize),
    Neg(Box<Expr>),
    Binary(Op, Box<Expr>, Box<Expr>),
    Call(Function, Box<Expr>),
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Op {
    Add,
    Sub,
    Mul,
    Div,
    Pow,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Function {
    Sqrt,
    Exp,
    Ln,
    Sin,
    Cos,
    Tan,
    Abs,
}

impl Function {
    const ALL: [(&'static str, Function); 7] = [
        ("sqrt", Function::Sqrt),
        ("exp", Function::Exp),
        ("ln", Function::Ln),
        ("sin", Function::Sin),
        ("cos", Function::Cos),
        ("tan", Function::Tan),
        ("abs", Function::Abs),
    ];

    fn apply(self, x: f64) -> f64 {
        match self {
            Function::Sqrt => x.sqrt(),
            Function::Exp => x.exp(),
            Function::Ln => x.ln(),
            Function::Sin => x.sin(),
            Function::Cos => x.cos(),
            Function::Tan => x.tan(),
            Function::Abs => x.abs(),
        }
    }
}

/// Why an expression does not parse: what, and at which character.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("`{text}`, at character {at}: {message}")]
pub struct ExprError {
    pub text: String,
    /// 1-based.
    pub at: usize,
    pub message: String,
}

impl Expr {
    /// Parse `text`, each name resolved by `resolve` to its slot (`None`: no
    /// such name, an error naming it).
    pub fn parse(text: &str, resolve: &dyn Fn(&str) -> Option<usize>) -> Result<Expr, ExprError> {
        let mut p = Parser { text, chars: text.char_indices().collect(), pos: 0, resolve };
        let e = p.sum()?;
        p.skip_space();
        if p.pos < p.chars.len() {
            return Err(p.error(format!("`{}` is not expected here", p.chars[p.pos].1)));
        }
        Ok(e)
    }

    /// The value at the slots' values `slots`.
    pub fn eval(&self, slots: &[f64]) -> f64 {
        match self {
            Expr::Number(v) => *v,
            Expr::Slot(i) => slots[*i],
            Expr::Neg(e) => -e.eval(slots),
            Expr::Binary(op, a, b) => {
                let (a, b) = (a.eval(slots), b.eval(slots));
                match op {
                    Op::Add => a + b,
                    Op::Sub => a - b,
                    Op::Mul => a * b,
                    Op::Div => a / b,
                    Op::Pow => a.powf(b),
                }
            }
            Expr::Call(f, e) => f.apply(e.eval(slots)),
        }
    }

    /// The slots the expression reads.
    pub fn slots(&self, out: &mut Vec<usize>) {
        match self {
            Expr::Number(_) => {}
            Expr::Slot(i) => {
                if !out.contains(i) {
                    out.push(*i);
                }
            }
            Expr::Neg(e) | Expr::Call(_, e) => e.slots(out),
            Expr::Binary(_, a, b) => {
                a.slots(out);
                b.slots(out);
            }
        }
    }

    /// Whether the expression is a number alone.
    pub fn number(&self) -> Option<f64> {
        match self {
            Expr::Number(v) => Some(*v),
            Expr::Neg(e) => e.number().map(|v| -v),
            _ => None,
        }
    }
}

impl fmt::Display for Op {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Op::Add => "+",
            Op::Sub => "-",
            Op::Mul => "*",
            Op::Div => "/",
            Op::Pow => "^",
        })
    }
}

struct Parser<'a> {
    text: &'a str,
    chars: Vec<(usize, char)>,
    pos: usize,
    resolve: &'a dyn Fn(&str) -> Option<usize>,
}

impl Parser<'_> {
    fn error(&self, message: String) -> ExprError {
        ExprError { text: self.text.to_string(), at: self.pos + 1, message }
    }

    fn skip_space(&mut self) {
        while self.pos < self.chars.len() && self.chars[self.pos].1.is_whitespace() {
            self.pos += 1;
        }
    }

    fn peek(&mut self) -> Option<char> {
        self.skip_space();
        self.chars.get(self.pos).map(|c| c.1)
    }

    /// sum := product (('+' | '-') product)*
    fn sum(&mut self) -> Result<Expr, ExprError> {
        let mut e = self.product()?;
        while let Some(c @ ('+' | '-')) = self.peek() {
            self.pos += 1;
            let rhs = self.product()?;
            e = Expr::Binary(if c == '+' { Op::Add } else { Op::Sub }, Box::new(e), Box::new(rhs));
        }
        Ok(e)
    }

    /// product := unary (('*' | '/') unary)*
    fn product(&mut self) -> Result<Expr, ExprError> {
        let mut e = self.unary()?;
        while let Some(c @ ('*' | '/')) = self.peek() {
            self.pos += 1;
            let rhs = self.unary()?;
            e = Expr::Binary(if c == '*' { Op::Mul } else { Op::Div }, Box::new(e), Box::new(rhs));
        }
        Ok(e)
    }

    /// unary := ('-' | '+') unary | power
    fn unary(&mut self) -> Result<Expr, ExprError> {
        match self.peek() {
            Some('-') => {
                self.pos += 1;
                Ok(Expr::Neg(Box::new(self.unary()?)))
            }
            Some('+') => {
                self.pos += 1;
                self.unary()
            }
            _ => self.power(),
        }
    }

    /// power := atom ('^' unary)?   (right-associative, above unary minus:
    /// `-x^2` is `-(x^2)`)
    fn power(&mut self) -> Result<Expr, ExprError> {
        let base = self.atom()?;
        if self.peek() == Some('^') {
            self.pos += 1;
            let exp = self.unary()?;
            return Ok(Expr::Binary(Op::Pow, Box::new(base), Box::new(exp)));
        }
        Ok(base)
    }

    fn atom(&mut self) -> Result<Expr, ExprError> {
        match self.peek() {
            None => Err(self.error("an expression ends where a number, a name or `(` is wanted".into())),
            Some('(') => {
                self.pos += 1;
                let e = self.sum()?;
                if self.peek() != Some(')') {
                    return Err(self.error("`(` is not closed".into()));
                }
                self.pos += 1;
                Ok(e)
            }
            Some(c) if c.is_ascii_digit() || c == '.' => self.number(),
            Some(c) if c.is_alphabetic() || c == '_' => {
                let start = self.pos;
                while self.pos < self.chars.len()
                    && (self.chars[self.pos].1.is_alphanumeric() || self.chars[self.pos].1 == '_')
                {
                    self.pos += 1;
                }
                let name: String = self.chars[start..self.pos].iter().map(|c| c.1).collect();
                if self.peek() == Some('(') {
                    let f = Function::ALL.iter().find(|(n, _)| *n == name).map(|(_, f)| *f).ok_or_else(|| {
                        let names: Vec<&str> = Function::ALL.iter().map(|(n, _)| *n).collect();
                        ExprError {
                            text: self.text.to_string(),
                            at: start + 1,
                            message: format!("`{name}` is not a function (they are {})", names.join(", ")),
                        }
                    })?;
                    let arg = self.atom()?;
                    return Ok(Expr::Call(f, Box::new(arg)));
                }
                match (self.resolve)(&name) {
                    Some(slot) => Ok(Expr::Slot(slot)),
                    None => Err(ExprError {
                        text: self.text.to_string(),
                        at: start + 1,
                        message: format!("`{name}` is neither a parameter nor a constant of the model"),
                    }),
                }
            }
            Some(c) => Err(self.error(format!("`{c}` is not expected here"))),
        }
    }

    fn number(&mut self) -> Result<Expr, ExprError> {
        let start = self.pos;
        let at = |p: &Self| p.chars.get(p.pos).map(|c| c.1);
        while at(self).is_some_and(|c| c.is_ascii_digit() || c == '.') {
            self.pos += 1;
        }
        if at(self).is_some_and(|c| c == 'e' || c == 'E') {
            let save = self.pos;
            self.pos += 1;
            if at(self).is_some_and(|c| c == '+' || c == '-') {
                self.pos += 1;
            }
            if at(self).is_some_and(|c| c.is_ascii_digit()) {
                while at(self).is_some_and(|c| c.is_ascii_digit()) {
                    self.pos += 1;
                }
            } else {
                self.pos = save;
            }
        }
        let s: String = self.chars[start..self.pos].iter().map(|c| c.1).collect();
        s.parse::<f64>().map(Expr::Number).map_err(|_| ExprError {
            text: self.text.to_string(),
            at: start + 1,
            message: format!("`{s}` is not a number"),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn names(n: &str) -> Option<usize> {
        ["a", "b", "qbar", "Clp"].iter().position(|x| *x == n)
    }

    fn eval(text: &str) -> f64 {
        Expr::parse(text, &names).unwrap().eval(&[2.0, 3.0, 100.0, -0.5])
    }

    #[test]
    fn expressions_follow_the_usual_precedence() {
        assert_eq!(eval("1 + 2*3"), 7.0);
        assert_eq!(eval("(1 + 2)*3"), 9.0);
        assert_eq!(eval("-a^2"), -4.0);
        assert_eq!(eval("a^b^2"), 2f64.powf(9.0));
        assert_eq!(eval("b/a/2"), 0.75);
        assert_eq!(eval("2 - 3 - 4"), -5.0);
        assert_eq!(eval("1.5e-1*a"), 0.3);
        assert_eq!(eval("sqrt(b*3) + abs(-a)"), 5.0);
        assert_eq!(eval("qbar*Clp*a/(2*b)"), 100.0 * -0.5 * 2.0 / 6.0);
        assert_eq!(eval("- -a"), 2.0);
    }

    #[test]
    fn bad_expressions_say_what_and_where() {
        let err = |t: &str| Expr::parse(t, &names).unwrap_err();
        let e = err("a * Cmq");
        assert_eq!((e.at, e.message.contains("`Cmq` is neither")), (5, true), "{e}");
        assert!(err("(a + b").message.contains("not closed"));
        assert!(err("a +").message.contains("ends"));
        assert!(err("a b").message.contains("not expected"));
        assert!(err("sinh(a)").message.contains("not a function"));
        assert!(err("1..2").message.contains("not a number"));
    }

    #[test]
    fn slots_and_plain_numbers_are_seen() {
        let e = Expr::parse("a*b + a", &names).unwrap();
        let mut s = Vec::new();
        e.slots(&mut s);
        assert_eq!(s, vec![0, 1]);
        assert_eq!(Expr::parse("-2.5", &names).unwrap().number(), Some(-2.5));
        assert_eq!(Expr::parse("a", &names).unwrap().number(), None);
    }
}
