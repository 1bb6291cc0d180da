//! The WGSL module system: a small text preprocessor that composes the kernels from one source
//! per algorithm.
//!
//! Directives (a line whose first non-blank characters are `#`; the directive line itself is not
//! output):
//!
//! | directive | meaning |
//! |---|---|
//! | `#import NAME` | the expanded text of module `NAME` (from the table handed to [`compose`]), once per composition: a second import of the same module is empty |
//! | `#define NAME` | a flag for `#ifdef` |
//! | `#define NAME TEXT` | from here on, every identifier token `NAME` is written as `TEXT` (also a flag) |
//! | `#ifdef NAME` / `#ifndef NAME` / `#else` / `#endif` | conditional text, nested |
//! | `#real f64` / `#real f32` | `#define real f64` (`f32`); with `f32`, the `lf` suffix of every float literal that follows is written as `f` (`0.5lf` → `0.5f`), so one source serves both precisions |
//!
//! Token substitution applies to identifier tokens only (`[A-Za-z_][A-Za-z0-9_]*`), never
//! inside a number (`vec3`, `0x3f800000u` are single tokens), and is not recursive (a
//! replacement is not substituted again). Everything else, comments included, is copied as is.
//!
//! Why our own and not `naga_oil` (0.23 exists for naga 30): naga_oil composes at the naga-IR
//! level (it parses each module, mangles the names of imported items and hands back a naga
//! `Module` or re-emitted WGSL), which would make this crate depend on naga and its regex/
//! tracing stack at run time (it ships WGSL text only and never knows wgpu), would put an IR
//! round trip between our source and the driver, and would make the composed kernels no longer
//! plain text that can be diffed against the previous ones. What the kernels need is only
//! conditional text, one include per module and type/name substitution; this preprocessor is
//! ~150 lines, and its output is ordinary WGSL that naga validates in the kernels' tests.
use std::collections::{BTreeMap, BTreeSet};

/// Composition error: unknown module, unbalanced conditionals, a malformed directive.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ComposeError(pub String);

impl std::fmt::Display for ComposeError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for ComposeError {}

struct State<'a> {
    modules: &'a [(&'a str, &'a str)],
    defines: BTreeMap<String, String>,
    imported: BTreeSet<String>,
    f32_literals: bool,
    out: String,
}

/// Expand `root` with the modules `modules` (name, source) and the flags `flags` defined.
pub fn compose(root: &str, modules: &[(&str, &str)], flags: &[&str]) -> Result<String, ComposeError> {
    let mut st = State {
        modules,
        defines: flags.iter().map(|f| (f.to_string(), String::new())).collect(),
        imported: BTreeSet::new(),
        f32_literals: false,
        out: String::new(),
    };
    expand(&mut st, "<root>", root)?;
    Ok(st.out)
}

fn expand(st: &mut State, name: &str, src: &str) -> Result<(), ComposeError> {
    // per nesting level: (this branch is taken, some branch of this #if was taken, parent active)
    let mut stack: Vec<(bool, bool)> = vec![];
    let active = |stack: &Vec<(bool, bool)>| stack.iter().all(|(on, _)| *on);
    for (ln, line) in src.lines().enumerate() {
        let at = || format!("{name}:{}", ln + 1);
        let t = line.trim_start();
        let Some(d) = t.strip_prefix('#') else {
            if active(&stack) {
                substitute_line(st, line);
            }
            continue;
        };
        let mut words = d.split_whitespace();
        let kw = words.next().unwrap_or("");
        let arg = words.next();
        let rest: Vec<&str> = words.collect();
        let need = || arg.ok_or_else(|| ComposeError(format!("{}: #{kw} needs a name", at())));
        match kw {
            "ifdef" | "ifndef" => {
                let n = need()?;
                let on = st.defines.contains_key(n) == (kw == "ifdef");
                stack.push((on, on));
            }
            "else" => {
                let top = stack.last_mut().ok_or_else(|| ComposeError(format!("{}: #else without #ifdef", at())))?;
                top.0 = !top.1;
                top.1 = true;
            }
            "endif" => {
                stack.pop().ok_or_else(|| ComposeError(format!("{}: #endif without #ifdef", at())))?;
            }
            _ if !active(&stack) => {}
            "define" => {
                let n = need()?;
                st.defines.insert(n.to_string(), rest.join(" "));
            }
            "real" => {
                let ty = need()?;
                if ty != "f64" && ty != "f32" {
                    return Err(ComposeError(format!("{}: #real takes f64 or f32, not {ty}", at())));
                }
                st.defines.insert("real".into(), ty.into());
                st.f32_literals = ty == "f32";
            }
            "import" => {
                let n = need()?;
                if st.imported.insert(n.to_string()) {
                    let src = st
                        .modules
                        .iter()
                        .find(|(m, _)| *m == n)
                        .map(|(_, s)| *s)
                        .ok_or_else(|| ComposeError(format!("{}: no module {n}", at())))?;
                    expand(st, n, src)?;
                }
            }
            _ => return Err(ComposeError(format!("{}: unknown directive #{kw}", at()))),
        }
    }
    if !stack.is_empty() {
        return Err(ComposeError(format!("{name}: {} #ifdef without #endif", stack.len())));
    }
    Ok(())
}

/// One line with the substitutions applied, appended to the output.
fn substitute_line(st: &mut State, line: &str) {
    let b = line.as_bytes();
    let mut k = 0;
    while k < b.len() {
        let c = b[k];
        if c.is_ascii_alphabetic() || c == b'_' {
            let s = k;
            while k < b.len() && (b[k].is_ascii_alphanumeric() || b[k] == b'_') {
                k += 1;
            }
            let id = &line[s..k];
            match st.defines.get(id) {
                Some(v) if !v.is_empty() => st.out.push_str(v),
                _ => st.out.push_str(id),
            }
        } else if c.is_ascii_digit() || (c == b'.' && k + 1 < b.len() && b[k + 1].is_ascii_digit()) {
            let s = k;
            let hex = c == b'0' && k + 1 < b.len() && (b[k + 1] == b'x' || b[k + 1] == b'X');
            k += 1;
            while k < b.len() {
                let d = b[k];
                let exp_sign = !hex && (d == b'-' || d == b'+') && (b[k - 1] == b'e' || b[k - 1] == b'E');
                if d.is_ascii_alphanumeric() || d == b'.' || d == b'_' || exp_sign {
                    k += 1;
                } else {
                    break;
                }
            }
            let num = &line[s..k];
            match num.strip_suffix("lf") {
                Some(m) if st.f32_literals && !hex => {
                    st.out.push_str(m);
                    st.out.push('f');
                }
                _ => st.out.push_str(num),
            }
        } else {
            // copy up to the next ASCII byte that may start a token (multi-byte UTF-8 is copied whole)
            let s = k;
            k += 1;
            while k < b.len() && !(b[k].is_ascii_alphanumeric() || b[k] == b'_' || b[k] == b'.') {
                k += 1;
            }
            st.out.push_str(&line[s..k]);
        }
    }
    st.out.push('\n');
}

#[cfg(test)]
mod tests {
    use super::*;

    fn c(root: &str, modules: &[(&str, &str)], flags: &[&str]) -> String {
        compose(root, modules, flags).unwrap()
    }

    #[test]
    fn conditionals_nest_and_directive_lines_vanish() {
        let src = "a\n#ifdef X\nb\n#ifndef Y\nc\n#else\nd\n#endif\n#else\ne\n#endif\nf\n";
        assert_eq!(c(src, &[], &[]), "a\ne\nf\n");
        assert_eq!(c(src, &[], &["X"]), "a\nb\nc\nf\n");
        assert_eq!(c(src, &[], &["X", "Y"]), "a\nb\nd\nf\n");
        // a define inside an inactive branch does not happen
        assert_eq!(c("#ifdef X\n#define Z q\n#endif\nZ\n", &[], &[]), "Z\n");
    }

    #[test]
    fn imports_expand_once_and_see_the_defines() {
        let m = [("lib", "#ifdef F32\nfn f32_only() {}\n#endif\nfn lib() {}\n"), ("two", "#import lib\nfn two() {}\n")];
        assert_eq!(c("#import two\n#import lib\nmain\n", &m, &[]), "fn lib() {}\nfn two() {}\nmain\n");
        assert_eq!(c("#import lib\n", &m, &["F32"]), "fn f32_only() {}\nfn lib() {}\n");
        assert!(compose("#import nope\n", &m, &[]).unwrap_err().0.contains("no module nope"));
    }

    #[test]
    fn tokens_are_substituted_whole_and_not_in_numbers() {
        let src =
            "#define real f64\n#define skew_r skew_d\nlet a: vec3<real> = skew_r(x) * real(2u) + realx + vec3real;\n";
        assert_eq!(c(src, &[], &[]), "let a: vec3<f64> = skew_d(x) * f64(2u) + realx + vec3real;\n");
        // a define without text is only a flag; substitution is not recursive
        assert_eq!(c("#define A\n#define B A\nA B\n", &[], &[]), "A A\n");
        // numbers are single tokens: 0x3f800000u keeps its f, 1e-12lf its exponent sign
        assert_eq!(
            c("#define f g\n#define e E\nf(0x3f800000u, 1e-12lf, 2.5e+3)\n", &[], &[]),
            "g(0x3f800000u, 1e-12lf, 2.5e+3)\n"
        );
    }

    #[test]
    fn real_switches_the_float_literals() {
        let src = "x = 0.5lf * real(m) + 1e-12lf - .25lf + 3u + 0x1fu + 7.0f;\n";
        assert_eq!(
            c(&format!("#real f64\n{src}"), &[], &[]),
            "x = 0.5lf * f64(m) + 1e-12lf - .25lf + 3u + 0x1fu + 7.0f;\n"
        );
        assert_eq!(
            c(&format!("#real f32\n{src}"), &[], &[]),
            "x = 0.5f * f32(m) + 1e-12f - .25f + 3u + 0x1fu + 7.0f;\n"
        );
        // only after the directive
        assert_eq!(c("1.0lf\n#real f32\n1.0lf\n", &[], &[]), "1.0lf\n1.0f\n");
    }

    #[test]
    fn malformed_input_is_an_error() {
        assert!(compose("#ifdef A\nx\n", &[], &[]).is_err());
        assert!(compose("#endif\n", &[], &[]).is_err());
        assert!(compose("#else\n", &[], &[]).is_err());
        assert!(compose("#frobnicate\n", &[], &[]).is_err());
        assert!(compose("#real f16\n", &[], &[]).is_err());
        // unknown directives in an inactive branch are errors only when reached
        assert_eq!(c("#ifdef A\n#frobnicate\n#endif\nok\n", &[], &[]), "ok\n");
    }
}
